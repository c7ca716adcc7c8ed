"""Wrap a flown setup's raw logs into a :class:`~rotorlab.sim.result.SimulationResult`: the
labelled Dataset (names and units from the blocks), the metrics from the accumulators, the
blocks' post-processing (:class:`rotorlab.blocks.PostContext`), the statuses with their
messages and the warnings of settings that cannot act."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from rotorlab.blocks import (
    PostContext,
)
from rotorlab.conventions import DISTURBANCE
from rotorlab.experiments.assemble import FAMILIES, Setup, block_kinds
from rotorlab.experiments.drive import RunLogs
from rotorlab.experiments.metrics import (
    METRICS,
    RUN_METRICS,
    evaluate_totals,
)
from rotorlab.experiments.scenario import resolved_dict
from rotorlab.sim.result import SimulationResult, versions
from rotorlab.status import Status

FloatArray = NDArray[np.float64]


def _message(code: int, stop_time: float, duration: float, kinds: dict[str, str]) -> str:
    st = Status(code)
    if st == Status.COMPLETE:
        return f"complete: reached t = {duration:g} s"
    which = {Status.CONTROLLER_BAD_STATUS: "controller", Status.PLANT_BAD_STATUS: "plant"}
    block = f"; {which[st]} {kinds[which[st]]!r}" if st in which else ""
    return f"{st.name.lower()}: {st.describe} (at t = {stop_time:.4g} s{block})"


def _quaternions(s: Setup, x: FloatArray, rpy: FloatArray) -> FloatArray:
    """q_WB [w, x, y, z] per logged sample: from the state where the plant carries it, else
    from the z-y'-x'' angles of the measurement."""
    sl = s.blocks["plant"].q_WB_slice
    if sl is not None:
        return np.asarray(x[..., sl[0] : sl[1]])
    q = np.full((*rpy.shape[:-1], 4), np.nan)
    ok = np.all(np.isfinite(rpy), axis=-1)
    if ok.any():
        q[ok] = Rotation.from_euler("ZYX", rpy[ok][:, ::-1]).as_quat(scalar_first=True)
    return q


def to_result(s: Setup, raw: RunLogs, *, keep_runs: int | None = None) -> SimulationResult:
    """Wrap the raw logs into a :class:`SimulationResult` with a labelled Dataset.

    ``keep_runs`` limits how many runs keep their full time histories (batches); the per-run
    summary variables (status, stop time, saturation time, final state, metrics) are kept for
    all. Variable names and units come from the blocks (controller and actuator logs, each
    block's post-processing).
    """
    logs = raw.logs
    size = raw.status.shape[0]
    keep = min(raw.logged, size if keep_runs is None else keep_runs)
    t = np.arange(s.n_log, dtype=np.float64) * (s.clock.h * s.clock.r_log)
    ref = s.reference(t)
    runs = np.arange(size)
    sl = slice(0, keep)
    totals = s.totals(logs)
    mets = evaluate_totals(totals, RUN_METRICS)
    metric_vars = {
        f"metric_{k}": (("run",), v, {"units": METRICS[k].unit, "long_name": METRICS[k].meaning})
        for k, v in mets.items()
    }
    plant, act, ctrl = s.blocks["plant"], s.blocks["actuator"], s.controller
    extra_vars: dict[str, Any] = {}
    names = tuple(v.name for v in ctrl.logs)
    if names:
        extra_vars["controller_state"] = (
            ("run_logged", "time", "controller_state_name"),
            logs.cs[sl],
            {"units": "; ".join(f"{v.name} [{v.unit}]" for v in ctrl.logs)},
        )
    for var in act.logs[:1]:
        extra_vars[var.name] = (
            ("run_logged", "time", "rotor"),
            logs.act[sl],
            {"units": var.unit, "long_name": var.description},
        )
    post = PostContext(
        time=t,
        y_ctrl=logs.yc[sl],
        controller_state=logs.cs[sl],
        actuator_output=logs.act[sl],
        x=logs.x[sl],
        vehicle=s.vehicle,
        measurement=s.measurement,
    )
    for family in ("plant", "actuator", "controller", "disturbance", "fault", "sensing"):
        fn = s.blocks[family].postprocess
        if fn is not None:
            extra_vars.update(fn(post))
    ds = xr.Dataset(
        data_vars={
            "p_W": (("run_logged", "time", "axis"), logs.y[sl, :, 0:3], {"units": "m"}),
            "v_W": (("run_logged", "time", "axis"), logs.y[sl, :, 3:6], {"units": "m/s"}),
            "rpy": (("run_logged", "time", "angle"), logs.y[sl, :, 6:9], {"units": "rad"}),
            "q_WB": (
                ("run_logged", "time", "component"),
                _quaternions(s, logs.x[sl], logs.y[sl, :, 6:9]),
                {"units": "1", "long_name": "attitude quaternion, scalar first"},
            ),
            "w_B": (("run_logged", "time", "axis"), logs.y[sl, :, 9:12], {"units": "rad/s"}),
            "x": (
                ("run_logged", "time", "state"),
                logs.x[sl],
                {"units": "SI (see state names)"},
            ),
            "thrust_cmd": (("run_logged", "time", "rotor"), logs.cmd[sl], {"units": "N"}),
            "thrust": (("run_logged", "time", "rotor"), logs.f[sl], {"units": "N"}),
            "clipped_rotors": (("run_logged", "time"), logs.sat[sl], {"units": "count"}),
            "p_ref_W": (("time", "axis"), ref[:, 0:3], {"units": "m"}),
            "v_ref_W": (("time", "axis"), ref[:, 3:6], {"units": "m/s"}),
            "yaw_ref": (("time",), ref[:, 9], {"units": "rad"}),
            "status": (("run",), raw.status, {"units": "code (rotorlab.status.Status)"}),
            "stop_time": (("run",), logs.stats[:, 0], {"units": "s"}),
            "saturation_time": (("run",), logs.stats[:, 1], {"units": "s"}),
            "x_final": (("run", "state"), raw.xf_final, {"units": "SI"}),
            "wind_W": (
                ("run_logged", "time", "axis"),
                logs.d[sl, :, 0:3],
                {
                    "units": "m/s",
                    "long_name": "the wind of the step from each sample (the disturbance's, "
                    "with a world's downwash jet); NaN at the last sample, and everywhere "
                    "when no block moves air (not logged)",
                },
            ),
            "disturbance": (
                ("run_logged", "time", "disturbance_name"),
                logs.d[sl],
                {"units": "SI (wind m/s, force N in the world frame, torque N m in the body)"},
            ),
            "y_ctrl": (
                ("run_logged", "time", "measurement"),
                logs.yc[sl],
                {"units": "SI (measurement layout); what the controller read: truth or estimate"},
            ),
            **metric_vars,
            **extra_vars,
        },
        coords={
            "time": ("time", t, {"units": "s"}),
            "run": ("run", runs),
            "run_logged": ("run_logged", runs[sl]),
            "axis": ["x", "y", "z"],
            "angle": ["roll", "pitch", "yaw"],
            "component": ["w", "x", "y", "z"],
            "rotor": np.arange(s.n_rotors),
            "measurement": list(s.measurement),
            "disturbance_name": list(DISTURBANCE),
            "state": [*plant.state_names, *act.state_names],
            **({"controller_state_name": list(names)} if names else {}),
        },
        attrs={
            "plant": s.scenario.plant.model,
            "integrator": s.scenario.plant.integrator,
            "physics_hz": 1.0 / s.clock.h,
            "log_hz": 1.0 / (s.clock.h * s.clock.r_log),
            "logged_runs": keep,
            "vehicle": s.vehicle.name,
            "inertia_violation": s.vehicle.inertia_violation,
            **({"rotor_speed_b_N_s2": s.speed_b} if s.speed_b is not None else {}),
        },
    )
    statuses = tuple(Status(int(c)) for c in raw.status)
    kinds = block_kinds(s.scenario, s.vehicle)
    messages = tuple(
        _message(int(c), float(logs.stats[i, 0]), s.scenario.duration_s, kinds)
        for i, c in enumerate(raw.status)
    )
    scenario = resolved_dict(s.scenario, s.vehicle, dict(ctrl.resolved or {"kind": "?"}))
    return SimulationResult(
        dataset=ds,
        scenario=scenario,
        seed=s.scenario.seed,
        versions=versions(),
        statuses=statuses,
        messages=messages,
        warnings=setup_warnings(s),
    )


def setup_warnings(s: Setup) -> tuple[str, ...]:
    """What in the scenario cannot act on this vehicle in this run (blocks' own warnings, and
    wind on a plant whose drag terms are all zero for this vehicle)."""
    out: list[str] = []
    for family in FAMILIES:
        out += s.blocks[family].warnings
    acts = s.blocks["plant"].wind_acts
    if s.blocks["disturbance"].moving_air and acts is not None and not acts(s.vehicle):
        out.append(
            f"disturbance: the wind cannot act: plant {s.scenario.plant.model!r} feels wind only "
            "through aerodynamic drag, and this vehicle's drag terms are zero (give "
            "vehicle.body_drag_N_s2_m2, or drag_areas_m2 and drag_coefficients)"
        )
    shares = s.hover_N / np.asarray(s.vehicle.thrust_max_N)  # each rotor's share at hover
    share = float(np.max(shares))
    if share > HOVER_SHARE_WARN:
        rotor = int(np.argmax(shares)) + 1
        out.append(
            f"vehicle: hovering takes {100 * share:.0f} % of rotor {rotor}'s thrust_max_N "
            f"(more than {100 * HOVER_SHARE_WARN:.0f} %): little thrust is left to climb and "
            "to steer, so the controller saturates easily"
        )
    return tuple(out)


HOVER_SHARE_WARN = 0.75
"""A run warns when hovering takes more than this fraction of some rotor's ``thrust_max_N``
(less than 25 % left to climb and to make torques; the presets use 5-49 %)."""
