"""LQR controllers for the engine (S2 §4.3 with LQR in place of PID; docs/sources.md designs).

* ``lqr-full`` — the 12-state hover model (S2 eq. 4.8, actuator form) on [f_total, τx, τy, τz]:
  u = u0 − K Δx with Δx = [Δp, Δṗ, ψ − ψ_ref, ψ̇], u0 = [m g, 0, 0, 0], then the thrust
  conversion of S2 Fig. 4.2. Runs entirely at the inner rate (the reference is sampled at
  the outer rate).
* ``lqr-outer`` — the 9-state outer model (S2 eq. 4.10) on [f_total, ω_ref], at the outer
  rate, with the cascaded PID's inner body-rate loop below it (S2 Fig. 4.4).

Both designs are made at yaw 0; the x/y position and velocity errors are rotated into the
body-yaw frame first (S2 §4.3.3: the coupling at other yaw angles "is essentially a rotation
matrix"), so they hold at any heading. ψ̇ is computed from the measured body rates by
T⁻¹(ψ) (S2 eq. 2.13).

Kernel parameter layouts: ``lqr-full``: ``[m, g, K (4×12), allocation record, t_switch,
re-allocation record]``, state ``[u (4), reference (12)]``; ``lqr-outer`` composes the
cascaded PID: its ``cp`` is the cascaded PID's record followed by ``K (4×9)`` where that record
ends (:func:`rotorlab.control.cascaded_pid.params_end`), its state is the cascaded PID's, and
it sets the inner loop's demand through :func:`~rotorlab.control.cascaded_pid.hold_demand` —
it never indexes the cascaded PID's arrays.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import kernel
from rotorlab.actuators.allocation import (
    allocate,
    allocation_base,
    no_reallocation,
    pack_allocation,
    reallocation_for,
)
from rotorlab.analysis.linearize import hover_model, outer_model
from rotorlab.analysis.lqr import PRESETS, lqr
from rotorlab.blocks import Block, BlockSpec, BuildContext, controllers
from rotorlab.control import cascaded_pid
from rotorlab.conventions import MEASUREMENT, REFERENCE
from rotorlab.math.rotations import to_yaw_frame, wrap_pi
from rotorlab.vehicles.model import StrictModel, Vehicle

FloatArray = NDArray[np.float64]

LF_M, LF_G, LF_K = 0, 1, 2
LF_ALLOC = LF_K + 48
CS_U = 0  # 4: [f_total, τx, τy, τz] of the last inner tick
CS_REF = 4  # 12 entries: the reference sampled at the last outer tick
Y_X, Y_V, Y_W = MEASUREMENT.index("p_W_x"), MEASUREMENT.index("v_W_x"), MEASUREMENT.index("w_B_x")
Y_ROLL, Y_PITCH, Y_YAW = (MEASUREMENT.index(n) for n in ("roll", "pitch", "yaw"))
R_X, R_V = REFERENCE.index("p_W_x"), REFERENCE.index("v_W_x")
R_YAW, R_YAW_RATE = REFERENCE.index("yaw"), REFERENCE.index("yaw_rate")
CS_SIZE = CS_REF + 12


@kernel
def full_outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """Hold the reference for the inner-rate LQR."""
    for i in range(12):
        cs[CS_REF + i] = r[i]
    return 0


@kernel
def full_inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """u = u0 − K Δx on the 12-state hover model, then allocation with clipping."""
    yaw = y[Y_YAW]
    c, s = math.cos(yaw), math.sin(yaw)
    ex = y[Y_X] - cs[CS_REF + R_X]
    ey = y[Y_X + 1] - cs[CS_REF + R_X + 1]
    evx = y[Y_V] - cs[CS_REF + R_V]
    evy = y[Y_V + 1] - cs[CS_REF + R_V + 1]
    # body-yaw-frame errors (the design is at yaw 0)
    dx0, dx1 = to_yaw_frame(c, s, ex, ey)
    dx2 = y[Y_X + 2] - cs[CS_REF + R_X + 2]
    dx3, dx4 = to_yaw_frame(c, s, evx, evy)
    dx5 = y[Y_V + 2] - cs[CS_REF + R_V + 2]
    dx6 = y[Y_ROLL]
    dx7 = y[Y_PITCH]
    dx8 = wrap_pi(yaw - cs[CS_REF + R_YAW])
    # ψ̇ = T⁻¹(ψ) w (S2 eq. 2.13)
    sg, cg = math.sin(y[Y_ROLL]), math.cos(y[Y_ROLL])
    tb = math.tan(y[Y_PITCH])
    cb = math.cos(y[Y_PITCH])
    wx, wy, wz = y[Y_W], y[Y_W + 1], y[Y_W + 2]
    dx9 = wx + sg * tb * wy + cg * tb * wz
    dx10 = cg * wy - sg * wz
    dx11 = (sg * wy + cg * wz) / cb - cs[CS_REF + R_YAW_RATE]
    # u = −K Δx with the twelve products written out, not a loop over a work vector: the same
    # sum, but a loop is summed (and its multiply-adds fused) in another order, which would
    # move the LQR variants' numbers in the last bits
    for i in range(4):
        k = LF_K + 12 * i
        acc = (
            cp[k] * dx0
            + cp[k + 1] * dx1
            + cp[k + 2] * dx2
            + cp[k + 3] * dx3
            + cp[k + 4] * dx4
            + cp[k + 5] * dx5
            + cp[k + 6] * dx6
            + cp[k + 7] * dx7
            + cp[k + 8] * dx8
            + cp[k + 9] * dx9
            + cp[k + 10] * dx10
            + cp[k + 11] * dx11
        )
        cs[CS_U + i] = -acc
    cs[CS_U] += cp[LF_M] * cp[LF_G]
    base = allocation_base(t, cp, LF_ALLOC)
    return allocate(cs[CS_U], cs[CS_U + 1], cs[CS_U + 2], cs[CS_U + 3], cp, base, cmd)


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """u = u0 − K Δx on the 9-state outer model: total thrust and body-rate references."""
    base = cascaded_pid.params_end(cp)
    yaw = y[8]
    c, s = math.cos(yaw), math.sin(yaw)
    ex = y[0] - r[0]
    ey = y[1] - r[1]
    evx = y[3] - r[3]
    evy = y[4] - r[4]
    dx0, dx1 = to_yaw_frame(c, s, ex, ey)
    dx2 = y[2] - r[2]
    dx3, dx4 = to_yaw_frame(c, s, evx, evy)
    dx5 = y[5] - r[5]
    dx6 = y[6]
    dx7 = y[7]
    dx8 = wrap_pi(yaw - r[9])
    u0 = 0.0
    u1 = 0.0
    u2 = 0.0
    u3 = 0.0
    for i in range(4):
        k = base + 9 * i
        acc = (
            cp[k] * dx0
            + cp[k + 1] * dx1
            + cp[k + 2] * dx2
            + cp[k + 3] * dx3
            + cp[k + 4] * dx4
            + cp[k + 5] * dx5
            + cp[k + 6] * dx6
            + cp[k + 7] * dx7
            + cp[k + 8] * dx8
        )
        if i == 0:
            u0 = -acc
        elif i == 1:
            u1 = -acc
        elif i == 2:
            u2 = -acc
        else:
            u3 = -acc
    cascaded_pid.hold_demand(cs, cp, cascaded_pid.weight(cp) + u0, u1, u2, u3)
    return 0


def pack_full(vehicle: Vehicle, K: FloatArray, realloc: FloatArray | None = None) -> FloatArray:
    """``cp`` of ``lqr-full`` (K is 4×12), allocation record and re-allocation tail."""
    if K.shape != (4, 12):
        raise ValueError(f"lqr-full needs K of shape (4, 12), got {K.shape}")
    tail = realloc if realloc is not None else no_reallocation(vehicle)
    return np.concatenate(
        [[vehicle.mass_kg, vehicle.gravity_m_s2], K.ravel(), pack_allocation(vehicle), tail]
    )


def pack_outer(pid_cp: FloatArray, K: FloatArray, n_rotors: int) -> FloatArray:
    """``cp`` of ``lqr-outer``: the cascaded PID's cp (for the inner loop) and K (4×9)."""
    if K.shape != (4, 9):
        raise ValueError(f"lqr-outer needs K of shape (4, 9), got {K.shape}")
    if pid_cp.shape[0] != cascaded_pid.cp_size(n_rotors):
        raise ValueError("pid_cp is not a cascaded-PID parameter vector for this vehicle")
    return np.concatenate([pid_cp, K.ravel()])


# ----------------------------------------------------------------------- blocks
class LQRWeights(StrictModel):
    """``[controller.lqr]``: LQR weights (diagonals, in the model's state/input order)."""

    preset: Literal["template-full", "crazyflie-outer"] | None = None
    """Published weights: template-full (S2's Simulink template, 12-state model, lqr-full),
    crazyflie-outer (the course's outer LQR, lqr-outer); q, r given beside it override."""
    q: tuple[Annotated[float, Field(ge=0, allow_inf_nan=False)], ...] | None = None
    """Diagonal of the state weight Q, in the model's state order (12 for lqr-full: p, v,
    roll/pitch/yaw, ω_B; 9 for lqr-outer: p, v, roll/pitch/yaw)."""
    r: tuple[Annotated[float, Field(gt=0, allow_inf_nan=False)], ...] | None = None
    """Diagonal of the input weight R (lqr-full: total thrust and three torques; lqr-outer:
    total thrust and three body-rate references)."""
    design: Literal["continuous", "discrete"] | None = None
    """discrete: ZOH model at the loop rate (inner_hz for lqr-full, outer_hz for lqr-outer),
    then discrete Riccati; continuous: CARE. Default: the preset's, else discrete."""

    @model_validator(mode="after")
    def _weights_given(self) -> Self:
        if self.preset is None and (self.q is None or self.r is None):
            raise ValueError("give q and r (diagonal weights) or a preset")
        return self


class _NeedsWeights(BlockSpec):
    lqr: LQRWeights | None = None
    """`[controller.lqr]`: the LQR weights (q and r, or a preset); required."""

    @model_validator(mode="after")
    def _lqr_given(self) -> Self:
        if self.lqr is None:
            raise ValueError(
                f"kind = {self.kind!r} needs a [controller.lqr] table (q, r or preset)"
            )
        return self

    @property
    def weights(self) -> LQRWeights:
        assert self.lqr is not None
        return self.lqr


class LQRFullSpec(_NeedsWeights):
    """``[controller]`` of kind lqr-full: the ``lqr`` table."""

    kind: str = "lqr-full"


class LQROuterSpec(_NeedsWeights):
    """``[controller]`` of kind lqr-outer: the ``lqr`` table and the inner loop's ``gains``."""

    kind: str = "lqr-outer"
    gains: cascaded_pid.CascadedPIDGains = Field(default_factory=cascaded_pid.CascadedPIDGains)
    """`[controller.gains]`: the inner body-rate PIDs (``roll_rate`` …) and limits; the
    position gains of the table are not used (the LQR replaces the outer loop)."""


def lqr_weights(spec: LQRWeights, model_kind: str) -> tuple[list[float], list[float], str]:
    """(q, r, design) of a ``[controller.lqr]`` table, presets filled in."""
    q, r, design = spec.q, spec.r, spec.design
    if spec.preset is not None:
        pre = PRESETS[spec.preset]
        if pre["model"] != model_kind:
            raise ValueError(
                f"controller.lqr.preset: {spec.preset!r} is a design for the {pre['model']} "
                f"model, not for lqr-{model_kind}"
            )
        q = q if q is not None else pre["q"]
        r = r if r is not None else pre["r"]
        design = design or ("continuous" if pre["rate_hz"] is None else "discrete")
    assert q is not None and r is not None
    return [float(v) for v in q], [float(v) for v in r], design or "discrete"


@controllers.register(
    "lqr-full", spec=LQRFullSpec, description="LQR on the 12-state hover model (S2 eq. 4.8)"
)
def build_full(spec: LQRFullSpec, ctx: BuildContext) -> Block:
    vehicle, rates = ctx.vehicle, ctx.rates
    q, r, design = lqr_weights(spec.weights, "full")
    try:
        res = lqr(
            hover_model(vehicle, inputs="actuators"),
            q,
            r,
            rate_hz=rates.inner_hz if design == "discrete" else None,
        )
    except ValueError as exc:
        raise ValueError(f"controller.lqr: {exc}") from None
    realloc = reallocation_for(ctx.faults, vehicle)
    return Block(
        kernels={"outer": full_outer, "inner": full_inner},
        params=pack_full(vehicle, res.K, realloc),
        state0=np.zeros(CS_SIZE),
        resolved={"kind": spec.kind, "lqr": {"q": q, "r": r, "design": design}},
        info={"lqr": res},
    )


@controllers.register(
    "lqr-outer",
    spec=LQROuterSpec,
    description="LQR on the 9-state outer model (S2 eq. 4.10) over the cascaded rate PIDs",
)
def build_outer(spec: LQROuterSpec, ctx: BuildContext) -> Block:
    vehicle, rates = ctx.vehicle, ctx.rates
    q, r, design = lqr_weights(spec.weights, "outer")
    gains, pid_cp = cascaded_pid.design(spec.gains, ctx)
    try:
        res = lqr(
            outer_model(vehicle), q, r, rate_hz=rates.outer_hz if design == "discrete" else None
        )
    except ValueError as exc:
        raise ValueError(f"controller.lqr: {exc}") from None
    return Block(
        kernels={"outer": outer, "inner": cascaded_pid.inner},
        params=pack_outer(pid_cp, res.K, vehicle.n_rotors),
        state0=cascaded_pid.initial_state(vehicle),
        resolved={
            "kind": spec.kind,
            "gains": gains.model_dump(mode="python"),
            "lqr": {"q": q, "r": r, "design": design},
        },
        info={"lqr": res},
    )
