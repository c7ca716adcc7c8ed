"""Build the controller a scenario names: kernels, parameter vector, initial state, and the
resolved settings written back into ``scenario.toml``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.actuators.allocation import pack_reallocation
from rotorlab.analysis.linearize import hover_model, outer_model
from rotorlab.analysis.lqr import PRESETS, LQRResult, lqr
from rotorlab.control import cascaded_pid, decoupled_pid, feedback_linearization, lqr_control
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
    log_names: tuple[str, ...] = ()
    """Names of the leading controller-state entries the engine logs (may be empty)."""
    log_units: tuple[str, ...] = ()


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
    if spec.kind == "feedback-linearization":
        return _feedback_linearization(scn, vehicle)
    if spec.kind in ("lpid", "nlpid"):
        return _decoupled_pid(scn, vehicle)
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


def _feedback_linearization(scn: Scenario, vehicle: Vehicle) -> BuiltController:
    """S3's controller (on the literal S3 plant, or on a rotorlab plant through s3_view)."""
    from rotorlab.experiments.runner import reference_rows  # runner imports this module
    from rotorlab.references import evaluate

    fl = feedback_linearization
    spec = scn.controller.fl
    if scn.plant.model == "malkow":
        raise ScenarioError(
            "controller.kind: feedback-linearization needs body rates in the measurement; "
            "plant.model = 'malkow' reports Euler rates (use 'aboudonia', 'rigid-body' or 'euler')"
        )
    if scn.faults and any(f.known_to_controller for f in scn.faults):
        raise ScenarioError(
            "faults.known_to_controller: feedback-linearization does not re-allocate; "
            "its disturbance observer is what handles a fault"
        )
    if spec.psi_o_deg is not None:
        psi_o = math.radians(spec.psi_o_deg)
    else:
        psi_o = float(evaluate(reference_rows(scn), np.array([0.0]))[0, 9])
    try:
        cp = fl.pack_feedback_linearization(
            spec,
            vehicle,
            rate_hz=scn.rates.outer_hz,
            psi_o_rad=psi_o,
            s3_state=scn.plant.model == "aboudonia",
        )
    except ValueError as exc:
        raise ScenarioError(f"controller.fl: {exc}") from None
    kx, kp = spec.chain_gains()
    resolved: dict[str, Any] = {
        "kind": "feedback-linearization",
        "fl": {
            **spec.model_dump(mode="python", exclude_none=True),
            "psi_o_deg": math.degrees(psi_o),
            "k_xyz": list(kx),
            "k_psi": list(kp),
            "observer_gain_1_s": list(spec.observer_gains()),
        },
    }
    resolved["fl"].pop("poles_xyz_rad_s", None)
    resolved["fl"].pop("poles_psi_rad_s", None)
    return BuiltController(
        fl.outer, fl.inner, cp, fl.initial_state(vehicle), resolved,
        log_names=fl.LOG_NAMES, log_units=fl.LOG_UNITS,
    )  # fmt: skip


def _decoupled_pid(scn: Scenario, vehicle: Vehicle) -> BuiltController:
    """S0's decoupled LPID / NLPID (gains from the tuning rule where not given)."""
    dp = decoupled_pid
    spec = scn.controller.pid
    nonlinear = scn.controller.kind == "nlpid"
    try:
        cp = dp.pack_decoupled_pid(
            spec, vehicle, outer_hz=scn.rates.outer_hz, inner_hz=scn.rates.inner_hz,
            nonlinear=nonlinear,
        )  # fmt: skip
    except ValueError as exc:
        raise ScenarioError(f"controller.pid: {exc}") from None
    w_att, _ = dp.bandwidths(spec, vehicle, scn.rates.inner_hz)
    gains = dp.tuning_rule(spec, vehicle, scn.rates.inner_hz)
    pid: dict[str, Any] = {
        "attitude_bandwidth_rad_s": w_att,
        "bandwidth_ratio": spec.bandwidth_ratio,
        "max_tilt_deg": spec.max_tilt_deg,
        **{k: v.model_dump(mode="python") for k, v in gains.items()},
    }
    if nonlinear:
        pid["nonlinear"] = spec.nonlinear.model_dump(mode="python")
    resolved = {"kind": scn.controller.kind, "pid": pid}
    return BuiltController(
        dp.outer, dp.inner, cp, dp.initial_state(vehicle), resolved,
        log_names=dp.LOG_NAMES, log_units=dp.LOG_UNITS,
    )  # fmt: skip
