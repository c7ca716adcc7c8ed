"""Build the controller a scenario names: kernels, parameter vector, initial state, and the
resolved settings written back into ``scenario.toml``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.actuators.allocation import pack_reallocation
from rotorlab.analysis.linearize import hover_model, outer_model
from rotorlab.analysis.lqr import PRESETS, LQRResult, lqr
from rotorlab.control import cascaded_pid, lqr_control
from rotorlab.experiments.scenario import Scenario, ScenarioError
from rotorlab.vehicles.model import Vehicle

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BuiltController:
    """A controller ready for the engine."""

    outer: Any
    inner: Any
    cp: FloatArray
    cs0: FloatArray
    resolved: dict[str, Any]
    lqr: LQRResult | None = None


def lqr_weights(spec: Any, model_kind: str) -> tuple[list[float], list[float], str]:
    """(q, r, design) of a ``[controller.lqr]`` table, presets filled in."""
    q, r, design = spec.q, spec.r, spec.design
    if spec.preset is not None:
        pre = PRESETS[spec.preset]
        if pre["model"] != model_kind:
            raise ScenarioError(
                f"controller.lqr.preset: {spec.preset!r} is a design for the {pre['model']} "
                f"model, not for lqr-{model_kind}"
            )
        q = q if q is not None else pre["q"]
        r = r if r is not None else pre["r"]
        design = design or ("continuous" if pre["rate_hz"] is None else "discrete")
    return [float(v) for v in q], [float(v) for v in r], design or "discrete"


def reallocation_tail(scn: Scenario, vehicle: Vehicle) -> FloatArray | None:
    """The re-allocation record for faults the controller knows, or None."""
    known = [f for f in scn.faults if f.known_to_controller]
    if not known:
        return None
    lam = np.ones(vehicle.n_rotors)
    for f in known:
        if f.rotor > vehicle.n_rotors:
            raise ScenarioError(
                f"faults: rotor {f.rotor} but the vehicle has {vehicle.n_rotors} rotors"
            )
        lam[f.rotor - 1] *= f.effectiveness if f.kind == "effectiveness" else 0.0
    try:
        return pack_reallocation(vehicle, known[0].t_s, lam)
    except ValueError as exc:
        raise ScenarioError(f"faults: {exc}") from None


def build_controller(scn: Scenario, vehicle: Vehicle) -> BuiltController:
    """The controller of ``scn`` designed on the (nominal) ``vehicle``."""
    rates = scn.rates
    spec = scn.controller
    realloc = reallocation_tail(scn, vehicle)
    gains = cascaded_pid.resolve_gains(spec.gains, vehicle, rates.inner_hz)
    pid_cp = cascaded_pid.pack_cascaded_pid(
        gains, vehicle, outer_hz=rates.outer_hz, inner_hz=rates.inner_hz, realloc=realloc
    )
    resolved: dict[str, Any] = {"kind": spec.kind, "gains": gains.model_dump(mode="python")}
    if spec.kind == "cascaded-pid":
        return BuiltController(
            cascaded_pid.outer, cascaded_pid.inner, pid_cp,
            cascaded_pid.initial_state(vehicle), resolved,
        )  # fmt: skip
    assert spec.lqr is not None
    kind = "full" if spec.kind == "lqr-full" else "outer"
    q, r, design = lqr_weights(spec.lqr, kind)
    resolved["lqr"] = {"q": q, "r": r, "design": design}
    try:
        if kind == "full":
            model = hover_model(vehicle, inputs="actuators")
            res = lqr(model, q, r, rate_hz=rates.inner_hz if design == "discrete" else None)
            cp = lqr_control.pack_full(vehicle, res.K, realloc)
            cs0 = np.zeros(lqr_control.CS_SIZE)
            cs0[cascaded_pid.CS_FT] = vehicle.weight_N
            return BuiltController(
                lqr_control.full_outer, lqr_control.full_inner, cp, cs0, resolved, res
            )
        model = outer_model(vehicle)
        res = lqr(model, q, r, rate_hz=rates.outer_hz if design == "discrete" else None)
    except ValueError as exc:
        raise ScenarioError(f"controller.lqr: {exc}") from None
    cp = lqr_control.pack_outer(pid_cp, res.K, vehicle.n_rotors)
    return BuiltController(
        lqr_control.outer, cascaded_pid.inner, cp, cascaded_pid.initial_state(vehicle),
        resolved, res,
    )  # fmt: skip
