"""How far does hover linearisation hold? (S2 §4.2, Malkow S0 eq. 12–17.)

The analysis flies the nonlinear quaternion rigid body and its hover linearisation (S2
eq. 4.8, actuator inputs) under the *same* discrete LQR (ZOH design at the inner rate, applied
at the inner rate in both), from the same initial offsets of growing size, and reports how far
the two trajectories drift apart. The motor lag is switched off and the limits are kept, so the
differences are the plant's nonlinearity and, for large offsets, rotor saturation (reported).

For small offsets δ the divergence must scale as O(δ²) (the linearisation error is second
order); the table shows where that stops and where the linear prediction is off by a chosen
fraction of the offset itself.

LQR weights (Bryson's rule, stated so a reader can change them): Q = diag(1/Δp², 1/Δv²,
1/Δψ², 1/Δψ̇²) with Δp = 0.1 m, Δv = 0.5 m/s, Δψ = 0.2 rad, Δψ̇ = 2 rad/s; R = diag(1/Δf²,
1/Δτ², …) with Δf = 0.3 m g and Δτ = 0.1 · f_max · (largest arm) for roll/pitch, 0.1 · f_max ·
max|c_i| for yaw.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rotorlab._io import write_whole
from rotorlab.analysis.linearize import hover_model
from rotorlab.analysis.lqr import lqr, zoh
from rotorlab.experiments.runner import simulate
from rotorlab.experiments.scenario import scenario_from_dict
from rotorlab.vehicles.model import Vehicle, load_vehicle

FloatArray = NDArray[np.float64]

DEFAULT_SIZES = {
    "position": (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 4.0),
    "attitude": (2.0, 5.0, 10.0, 20.0, 40.0, 60.0, 80.0),
}
UNITS = {"position": "m", "attitude": "deg"}


def bryson_weights(vehicle: Vehicle) -> tuple[list[float], list[float]]:
    """The Q, R diagonals stated in the module docstring."""
    q = [1 / 0.1**2] * 3 + [1 / 0.5**2] * 3 + [1 / 0.2**2] * 3 + [1 / 2.0**2] * 3
    arm = max(math.hypot(x, y) for x, y in zip(vehicle.rotor_x_m, vehicle.rotor_y_m))
    fmax = max(vehicle.thrust_max_N)
    tau_xy = 0.1 * fmax * arm
    tau_z = 0.1 * fmax * max(abs(c) for c in vehicle.rotor_c_m)
    r = [1 / (0.3 * vehicle.weight_N) ** 2, 1 / tau_xy**2, 1 / tau_xy**2, 1 / tau_z**2]
    return q, r


@dataclass(frozen=True)
class ValidityRow:
    offset: float
    unit: str
    max_divergence_m: float
    relative_divergence: float
    max_attitude_divergence_deg: float
    saturation_time_s: float
    status: str
    verdict: str = ""
    """holds (relative divergence ≤ 10 %), degraded (≤ 100 %) or fails (beyond, or the
    nonlinear run stopped early): whether the hover-linear model describes this offset."""


def _initial(kind: str, size: float) -> dict[str, Any]:
    if kind == "position":
        return {"p_W_m": [size, -0.5 * size, 0.5 * size]}
    return {"rpy_deg": [size, -0.5 * size, 0.0]}


def run(
    vehicle_name: str,
    *,
    kind: Literal["position", "attitude"] = "position",
    sizes: tuple[float, ...] | None = None,
    duration_s: float = 5.0,
    inner_hz: float = 500.0,
) -> tuple[list[ValidityRow], dict[str, Any]]:
    """Fly nonlinear and linear closed loops from growing offsets; returns rows and traces."""
    base_vehicle = load_vehicle(vehicle_name)
    vehicle = base_vehicle.replace(motor_tau_s=[0.0] * base_vehicle.n_rotors)
    q, r = bryson_weights(vehicle)
    model = hover_model(vehicle, inputs="actuators")
    design = lqr(model, q, r, rate_hz=inner_hz)
    Ad, Bd = zoh(model.A, model.B, 1.0 / inner_hz)
    Acl = Ad - Bd @ design.K
    sizes = sizes or DEFAULT_SIZES[kind]
    rows: list[ValidityRow] = []
    traces: dict[str, Any] = {"time": None, "runs": []}
    log_hz = 100.0
    every = round(inner_hz / log_hz)
    for size in sizes:
        data = {
            "name": f"validity-{vehicle_name}-{kind}-{size:g}",
            "duration_s": duration_s,
            "vehicle": {**vehicle.model_dump(mode="python")},
            "rates": {
                "physics_hz": 1000.0,
                "inner_hz": inner_hz,
                "outer_hz": 100.0,
                "log_hz": log_hz,
            },
            "initial": _initial(kind, size),
            "controller": {"kind": "lqr-full", "lqr": {"q": q, "r": r, "design": "discrete"}},
            "limits": {"max_distance_m": 1e3, "tumble_tilt_deg": 180.0},
        }
        res = simulate(scenario_from_dict(data))
        ds = res.dataset
        p_nl = ds["p_W"].values[0]
        rpy_nl = ds["rpy"].values[0]
        # linear closed loop from the same deviation, sampled on the log grid
        x = np.zeros(12)
        init = _initial(kind, size)
        if "p_W_m" in init:
            x[0:3] = init["p_W_m"]
        else:
            x[6:9] = np.radians(init["rpy_deg"])
        n_log = p_nl.shape[0]
        lin = np.empty((n_log, 12))
        for k in range(n_log):
            lin[k] = x
            for _ in range(every):
                x = Acl @ x
        ok = np.all(np.isfinite(p_nl), axis=1)
        dp = np.linalg.norm(p_nl[ok] - lin[ok, 0:3], axis=1)
        datt = np.degrees(np.max(np.abs(rpy_nl[ok] - lin[ok, 6:9]), axis=1))
        scale = size if kind == "position" else 1.0
        rel = float(dp.max() / size) if kind == "position" else float(datt.max() / size)
        complete = res.status.name == "COMPLETE"
        verdict = "holds" if rel <= 0.1 else "degraded" if rel <= 1.0 else "fails"
        rows.append(
            ValidityRow(
                offset=size,
                unit=UNITS[kind],
                max_divergence_m=float(dp.max()),
                relative_divergence=float(dp.max() / scale),
                max_attitude_divergence_deg=float(datt.max()),
                saturation_time_s=float(ds["saturation_time"].item()),
                status=res.status.name.lower(),
                verdict=verdict if complete else "fails",
            )
        )
        traces["time"] = ds["time"].values
        traces["runs"].append({"size": size, "p_nonlinear": p_nl, "p_linear": lin[:, 0:3]})
    return rows, traces


def write_report(
    rows: list[ValidityRow], traces: dict[str, Any], out: Path, *, title: str
) -> list[Path]:
    """Write ``validity.csv`` and ``validity.md`` into ``out`` (the figure is
    :func:`rotorlab.viz.validity_plots.validity_figure`, drawn by the caller)."""
    import csv

    out.mkdir(parents=True, exist_ok=True)
    fields = list(ValidityRow.__dataclass_fields__)
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(fields)
    for row in rows:
        w.writerow([getattr(row, f) for f in fields])
    write_whole(out / "validity.csv", buf.getvalue())
    md = [
        f"# {title}",
        "",
        "| offset | max ‖p_nl − p_lin‖ [m] | relative | max attitude "
        "divergence [deg] | saturated [s] | status | linear model |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        md.append(
            f"| {row.offset:g} {row.unit} | {row.max_divergence_m:.3g} | "
            f"{row.relative_divergence:.3g} | {row.max_attitude_divergence_deg:.3g} | "
            f"{row.saturation_time_s:.3g} | {row.status} | {row.verdict} |"
        )
    md += [
        "",
        "linear model: holds (divergence ≤ 10 % of the offset), degraded (≤ 100 %), "
        "fails (beyond, or the nonlinear run stopped early).",
    ]
    write_whole(out / "validity.md", "\n".join(md) + "\n")
    return [out / "validity.csv", out / "validity.md"]
