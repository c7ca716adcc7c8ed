"""Beuchat's control architecture, S2 §4.3: feed-forward + cascaded + decoupled PID.

* **Feed-forward** (S2 §4.3.1, eq. 4.1): the hover thrusts f_eq; the controller outputs
  adjustments about them (eq. 4.9).
* **Outer loop** (S2 Fig. 4.3, at ``outer_hz``): the inertial x/y position error is rotated into
  the body-yaw frame ("rotate inertial error into body frame", §4.3.3), then four decoupled
  controllers (eq. 4.12):

  - x_B: pitch reference β_ref = (k_p e_x + k_i ∫e_x + k_d ė_x) / g, clipped to ±max_tilt,
    and ω_y,ref = k_att (β_ref − β);
  - y_B: roll reference γ_ref = −(k_p e_y + k_i ∫e_y + k_d ė_y) / g (p̈_y = −g γ in eq. 4.8),
    ω_x,ref = k_att (γ_ref − γ);
  - z: f_total = m g + m (k_p,z e_z + k_i,z ∫e_z + k_d,z ė_z);
  - yaw: ω_z,ref = k_yaw · wrap(α_ref − α).

  S2 fixes the structure but not the laws: the angle reference with a proportional attitude
  loop is rotorlab's concrete choice (the decoupled x-chain of eq. 4.12 is a triple integrator
  e → β → ω_y,ref, which needs the β feedback to be stabilisable by a PD on e). The error
  derivatives use the velocity error v_ref − v (no differentiation of a noisy signal).
* **Inner loop** (S2 Fig. 4.4, at ``inner_hz``): three decoupled body-rate PIDs
  τ = k_p e_ω + k_i ∫e_ω + k_d Δe_ω/Δt with the integrators clamped to ±limit.
* **Thrust conversion** (S2 Fig. 4.2): [f_total, τ] → per-rotor commands by
  :func:`rotorlab.actuators.allocation.allocate` (M⁻¹ for N = 4, M⁺ about f_eq for N ≥ 5),
  clipped to the thrust limits; the number of clipped rotors is returned for the log.

Kernel parameter vector ``cp`` and state ``cs`` layouts are the ``CP_*``/``CS_*`` constants.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from rotorlab._jit import helper, kernel
from rotorlab.actuators.allocation import (
    allocate,
    allocation_base,
    allocation_size,
    no_reallocation,
    pack_allocation,
    reallocation_for,
)
from rotorlab.blocks import Block, BlockSpec, BuildContext, controllers
from rotorlab.math.rotations import clip_abs, to_yaw_frame, wrap_pi
from rotorlab.vehicles.model import StrictModel, Vehicle

FloatArray = NDArray[np.float64]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]

# ----------------------------------------------------------------------- parameter layout
CP_KP_XY, CP_KI_XY, CP_KD_XY, CP_ILIM_XY = 0, 1, 2, 3
CP_KP_Z, CP_KI_Z, CP_KD_Z, CP_ILIM_Z = 4, 5, 6, 7
CP_K_ATT, CP_K_YAW, CP_MAX_TILT, CP_MAX_RATE_XY, CP_MAX_RATE_Z = 8, 9, 10, 11, 12
CP_MASS, CP_G, CP_DT_OUTER, CP_DT_INNER = 13, 14, 15, 16
CP_INNER = 17  # 3 axes × (kp, ki, kd, ilim)
CP_ALLOC = 29  # allocation record: N, f_eq (N), P (N×4 row-major), f_min (N), f_max (N)

CS_IPOS = 0  # 3 outer integrators (x_B, y_B, z)
CS_FT = 3  # total thrust reference [N]
CS_WREF = 4  # 3 body-rate references [rad/s]
CS_IRATE = 7  # 3 inner integrators [rad]
CS_EPREV = 10  # 3 previous rate errors [rad/s]
CS_INIT = 13  # 1 once the inner loop has run
CS_U = 14  # 4 last actuator demand [f_total, τx, τy, τz]
CS_SIZE = 18


def cp_size(n_rotors: int) -> int:
    """Nominal allocation record, then [t_switch, re-allocation record]."""
    return CP_ALLOC + 2 * allocation_size(n_rotors) + 1


@helper
def params_end(cp: FloatArray) -> int:
    """Where this block's parameter record ends in ``cp`` (a composing block appends after)."""
    n = int(cp[CP_ALLOC])  # the allocation record starts with N
    return CP_ALLOC + 3 + 14 * n  # = cp_size(N): two allocation records and the switch time


@helper
def allocation_of(t: float, cp: FloatArray) -> int:
    """Where in ``cp`` the allocation record in force at ``t`` starts: the nominal one, or from
    a known fault's time the re-allocation record (for an inner loop that replaces this one's)."""
    return allocation_base(t, cp, CP_ALLOC)


@helper
def rotor_count(cp: FloatArray) -> int:
    """N of the vehicle model this record is packed for."""
    return int(cp[CP_ALLOC])


@helper
def hold_demand(
    cs: FloatArray, cp: FloatArray, f_total: float, w0: float, w1: float, w2: float
) -> None:
    """Set the inner loop's held demand: total thrust [N] and body-rate references [rad/s]
    (clipped to the rate limits), for an outer loop that replaces this one's."""
    cs[CS_FT] = f_total
    cs[CS_WREF] = clip_abs(w0, cp[CP_MAX_RATE_XY])
    cs[CS_WREF + 1] = clip_abs(w1, cp[CP_MAX_RATE_XY])
    cs[CS_WREF + 2] = clip_abs(w2, cp[CP_MAX_RATE_Z])


@helper
def held_demand(cs: FloatArray) -> tuple[float, float, float, float]:
    """The demand the outer loop holds for the inner one: total thrust [N] and the body-rate
    references [rad/s] (for an inner loop that replaces this one's, e.g. INDI's)."""
    return cs[CS_FT], cs[CS_WREF], cs[CS_WREF + 1], cs[CS_WREF + 2]


@helper
def attitude_demand(
    cs: FloatArray,
    cp: FloatArray,
    y: FloatArray,
    f_total: float,
    roll_ref: float,
    pitch_ref: float,
    yaw_ref: float,
) -> None:
    """Set the inner loop's held demand from attitude references [rad] through this
    controller's attitude P loop (ω_ref = k_att (angle_ref − angle), yaw k_yaw wrap(α_ref − α),
    as :func:`outer`), for an outer loop that sets attitudes (the external controller)."""
    k_att = cp[CP_K_ATT]
    hold_demand(
        cs,
        cp,
        f_total,
        k_att * (roll_ref - y[6]),
        k_att * (pitch_ref - y[7]),
        cp[CP_K_YAW] * wrap_pi(yaw_ref - y[8]),
    )


@helper
def weight(cp: FloatArray) -> float:
    """m g of the controller's vehicle model [N]."""
    return cp[CP_MASS] * cp[CP_G]


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """Outer loop: position/yaw errors → total thrust and body-rate references (Fig. 4.3)."""
    dt = cp[CP_DT_OUTER]
    g = cp[CP_G]
    yaw = y[8]
    c, s = math.cos(yaw), math.sin(yaw)
    ex_w = r[0] - y[0]
    ey_w = r[1] - y[1]
    ez = r[2] - y[2]
    evx_w = r[3] - y[3]
    evy_w = r[4] - y[4]
    evz = r[5] - y[5]
    # rotate the inertial x/y error into the body-yaw frame (S2 §4.3.3, Fig. 4.3)
    ex, ey = to_yaw_frame(c, s, ex_w, ey_w)
    evx, evy = to_yaw_frame(c, s, evx_w, evy_w)
    ilim_xy = cp[CP_ILIM_XY]
    cs[CS_IPOS] = clip_abs(cs[CS_IPOS] + ex * dt, ilim_xy)
    cs[CS_IPOS + 1] = clip_abs(cs[CS_IPOS + 1] + ey * dt, ilim_xy)
    cs[CS_IPOS + 2] = clip_abs(cs[CS_IPOS + 2] + ez * dt, cp[CP_ILIM_Z])
    kp, ki, kd = cp[CP_KP_XY], cp[CP_KI_XY], cp[CP_KD_XY]
    tilt = cp[CP_MAX_TILT]
    pitch_ref = clip_abs((kp * ex + ki * cs[CS_IPOS] + kd * evx) / g, tilt)
    roll_ref = clip_abs(-(kp * ey + ki * cs[CS_IPOS + 1] + kd * evy) / g, tilt)
    k_att = cp[CP_K_ATT]
    rmax = cp[CP_MAX_RATE_XY]
    cs[CS_WREF] = clip_abs(k_att * (roll_ref - y[6]), rmax)
    cs[CS_WREF + 1] = clip_abs(k_att * (pitch_ref - y[7]), rmax)
    cs[CS_WREF + 2] = clip_abs(cp[CP_K_YAW] * wrap_pi(r[9] - yaw), cp[CP_MAX_RATE_Z])
    m = cp[CP_MASS]
    az = cp[CP_KP_Z] * ez + cp[CP_KI_Z] * cs[CS_IPOS + 2] + cp[CP_KD_Z] * evz
    cs[CS_FT] = m * g + m * az
    return 0


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """Inner loop: body-rate PIDs → torques → clipped rotor commands (Fig. 4.4, 4.2).

    Returns the number of rotors clipped to their limits.
    """
    dt = cp[CP_DT_INNER]
    first = cs[CS_INIT] == 0.0
    cs[CS_U] = cs[CS_FT]
    for a in range(3):
        base = CP_INNER + 4 * a
        e = cs[CS_WREF + a] - y[9 + a]
        integ = clip_abs(cs[CS_IRATE + a] + e * dt, cp[base + 3])
        cs[CS_IRATE + a] = integ
        de = 0.0 if first else (e - cs[CS_EPREV + a]) / dt
        cs[CS_EPREV + a] = e
        cs[CS_U + 1 + a] = cp[base] * e + cp[base + 1] * integ + cp[base + 2] * de
    cs[CS_INIT] = 1.0
    alloc = allocation_of(t, cp)
    return allocate(cs[CS_U], cs[CS_U + 1], cs[CS_U + 2], cs[CS_U + 3], cp, alloc, cmd)


# ----------------------------------------------------------------------- Python settings
class RateAxisGains(StrictModel):
    """One body-rate PID: torque [N m] from rate error [rad/s]."""

    kp_N_m_s_rad: NonNeg
    """Proportional gain k_p: torque per body-rate error [N m per rad/s]."""
    ki_N_m_rad: NonNeg = 0.0
    """Integral gain k_i: torque per integrated rate error [N m per rad]."""
    kd_N_m_s2_rad: NonNeg = 0.0
    """Derivative gain k_d on Δe_ω/Δt [N m per rad/s²]."""
    integral_limit_rad: NonNeg = 0.5
    """Clamp of the integrated rate error ∫e_ω [rad] (anti-windup)."""


class CascadedPIDGains(StrictModel):
    """Gains of the cascaded PID (all SI). Omitted fields take the tuning-rule defaults."""

    kp_xy_1_s2: NonNeg | None = None
    """x/y position k_p: tilt g·β_ref per metre of error in the body-yaw frame [1/s²]
    (unset: the tuning rule, ω_p²)."""
    ki_xy_1_s3: NonNeg | None = None
    """x/y position k_i on the integrated error [1/s³] (unset: 0)."""
    kd_xy_1_s: NonNeg | None = None
    """x/y position k_d on the velocity error v_ref − v [1/s] (unset: 1.8 ω_p)."""
    integral_limit_xy_m_s: NonNeg = 1.0
    """Clamp of each integrated x/y position error [m s]."""
    kp_z_1_s2: NonNeg | None = None
    """Altitude k_p: f_total = m g + m (k_p e_z + …) [1/s²] (unset: ω_p²)."""
    ki_z_1_s3: NonNeg | None = None
    """Altitude k_i on the integrated error [1/s³] (unset: 0)."""
    kd_z_1_s: NonNeg | None = None
    """Altitude k_d on the vertical velocity error [1/s] (unset: 1.8 ω_p)."""
    integral_limit_z_m_s: NonNeg = 1.0
    """Clamp of the integrated altitude error [m s]."""
    k_att_1_s: NonNeg | None = None
    """Attitude loop: body-rate reference per rad of roll/pitch error [1/s] (unset: ω_in/6)."""
    k_yaw_1_s: NonNeg | None = None
    """Yaw loop: yaw-rate reference per rad of yaw error [1/s] (unset: ω_in/20)."""
    max_tilt_deg: Annotated[float, Field(gt=0, le=80, allow_inf_nan=False)] = 30.0
    """Clip of the roll and pitch references [deg]."""
    max_rate_xy_deg_s: Pos = 720.0
    """Clip of the roll- and pitch-rate references [deg/s]."""
    max_rate_z_deg_s: Pos = 360.0
    """Clip of the yaw-rate reference [deg/s]."""
    roll_rate: RateAxisGains | None = None
    """`[…roll_rate]`: the roll body-rate PID (unset: the tuning rule, k_p = J_xx ω_in)."""
    pitch_rate: RateAxisGains | None = None
    """`[…pitch_rate]`: the pitch body-rate PID (unset: the tuning rule)."""
    yaw_rate: RateAxisGains | None = None
    """`[…yaw_rate]`: the yaw body-rate PID (unset: the tuning rule at ω_in/4)."""


def default_gains(vehicle: Vehicle, inner_hz: float) -> dict[str, Any]:
    """The tuning rule used where a scenario leaves a gain out.

    * roll/pitch rate loop crossover ω_in = min(0.5/τ_motor, 2π·inner_hz/20) [rad/s] (≥ 63°
      phase margin against the motor lag; ≥ 20 samples per period of the crossover);
      k_p = J_ii ω_in, k_i = k_p ω_in / 5, k_d = 0. Yaw rate: ω_in / 4.
    * attitude k_att = ω_in / 6, yaw k_yaw = ω_in / 20 (≥ 5× separation, S2 §4.3.2);
    * position: natural frequency ω_p = k_att / 4, damping 0.9: k_p = ω_p², k_d = 1.8 ω_p,
      k_i = 0; altitude likewise with ω_z = ω_p.
    """
    tau = max(vehicle.motor_tau_s)
    w_in = 2.0 * math.pi * inner_hz / 20.0
    if tau > 0.0:
        w_in = min(w_in, 0.5 / tau)
    J = vehicle.J
    w_yaw = w_in / 4.0
    k_att = w_in / 6.0
    w_p = k_att / 4.0

    def rate(jj: float, w: float) -> dict[str, float]:
        return {
            "kp_N_m_s_rad": jj * w,
            "ki_N_m_rad": jj * w * w / 5.0,
            "kd_N_m_s2_rad": 0.0,
            "integral_limit_rad": 0.5,
        }

    return {
        "kp_xy_1_s2": w_p**2,
        "ki_xy_1_s3": 0.0,
        "kd_xy_1_s": 1.8 * w_p,
        "kp_z_1_s2": w_p**2,
        "ki_z_1_s3": 0.0,
        "kd_z_1_s": 1.8 * w_p,
        "k_att_1_s": k_att,
        "k_yaw_1_s": w_in / 20.0,
        "roll_rate": rate(J[0, 0], w_in),
        "pitch_rate": rate(J[1, 1], w_in),
        "yaw_rate": rate(J[2, 2], w_yaw),
    }


def resolve_gains(gains: CascadedPIDGains, vehicle: Vehicle, inner_hz: float) -> CascadedPIDGains:
    """Fill every gain left out with :func:`default_gains`; the result has no ``None``."""
    data = gains.model_dump()
    for key, value in default_gains(vehicle, inner_hz).items():
        if data.get(key) is None:
            data[key] = value
    return CascadedPIDGains.model_validate(data)


def pack_cascaded_pid(
    gains: CascadedPIDGains,
    vehicle: Vehicle,
    *,
    outer_hz: float,
    inner_hz: float,
    realloc: FloatArray | None = None,
) -> FloatArray:
    """The kernel parameter vector ``cp`` (gains must be resolved, see :func:`resolve_gains`).

    ``vehicle`` is the controller's *model* of the vehicle (mass, layout, limits): in a batch
    with perturbed vehicles the controller keeps its nominal model.
    """
    unresolved = any(v is None for v in gains.model_dump().values())
    g = resolve_gains(gains, vehicle, inner_hz) if unresolved else gains
    n = vehicle.n_rotors
    cp = np.zeros(cp_size(n))
    cp[CP_KP_XY], cp[CP_KI_XY], cp[CP_KD_XY] = g.kp_xy_1_s2, g.ki_xy_1_s3, g.kd_xy_1_s
    cp[CP_ILIM_XY] = g.integral_limit_xy_m_s
    cp[CP_KP_Z], cp[CP_KI_Z], cp[CP_KD_Z] = g.kp_z_1_s2, g.ki_z_1_s3, g.kd_z_1_s
    cp[CP_ILIM_Z] = g.integral_limit_z_m_s
    cp[CP_K_ATT], cp[CP_K_YAW] = g.k_att_1_s, g.k_yaw_1_s
    cp[CP_MAX_TILT] = math.radians(g.max_tilt_deg)
    cp[CP_MAX_RATE_XY] = math.radians(g.max_rate_xy_deg_s)
    cp[CP_MAX_RATE_Z] = math.radians(g.max_rate_z_deg_s)
    cp[CP_MASS], cp[CP_G] = vehicle.mass_kg, vehicle.gravity_m_s2
    cp[CP_DT_OUTER], cp[CP_DT_INNER] = 1.0 / outer_hz, 1.0 / inner_hz
    for a, axis in enumerate((g.roll_rate, g.pitch_rate, g.yaw_rate)):
        assert axis is not None
        base = CP_INNER + 4 * a
        cp[base : base + 4] = (
            axis.kp_N_m_s_rad,
            axis.ki_N_m_rad,
            axis.kd_N_m_s2_rad,
            axis.integral_limit_rad,
        )
    cp[CP_ALLOC:] = np.concatenate(
        [pack_allocation(vehicle), realloc if realloc is not None else no_reallocation(vehicle)]
    )
    return cp


def initial_state(vehicle: Vehicle) -> FloatArray:
    """Controller state at t = 0: integrators zero, thrust reference m g."""
    cs = np.zeros(CS_SIZE)
    cs[CS_FT] = vehicle.weight_N
    return cs


def crazyflie_firmware_rate_gains() -> dict[str, dict[str, float]]:
    """The course's firmware body-rate gains (docs/sources.md) converted to SI torque gains.

    Firmware gains map deg/s (and deg, deg/s²) to motor-command units (0…65535). One roll
    command unit changes two motors by +½ and two by −½ unit, so
    τ_x = 4 · ½ · k_c · b = 2 k_c b per unit, with b = 0.046/√2 m the arm offset and
    k_c = dF/dcmd of the thrust map F = 5.484560e-4 + 1.032633e-6 cmd + 2.130295e-11 cmd²
    at the hover command (F = m g / 4). Yaw: one unit changes all four motors by ±1 unit,
    τ_z = 4 k_c |c| with |c| = 0.00596 m. Degrees are converted to radians (× 180/π).
    This linearisation at hover is rotorlab's assumption: the course's own conversion is not
    in the seed documents.
    """
    c0, c1, c2 = 5.484560e-4, 1.032633e-6, 2.130295e-11
    f_hover = 0.032 * 9.81 / 4.0
    cmd_h = (-c1 + math.sqrt(c1 * c1 - 4.0 * c2 * (c0 - f_hover))) / (2.0 * c2)
    k_c = c1 + 2.0 * c2 * cmd_h
    arm = 0.046 / math.sqrt(2.0)
    tau_xy = 2.0 * k_c * arm
    tau_z = 4.0 * k_c * 0.00596
    deg = 180.0 / math.pi

    def conv(kp: float, ki: float, kd: float, ilim_deg: float, unit: float) -> dict[str, float]:
        return {
            "kp_N_m_s_rad": kp * deg * unit,
            "ki_N_m_rad": ki * deg * unit,
            "kd_N_m_s2_rad": kd * deg * unit,
            "integral_limit_rad": math.radians(ilim_deg),
        }

    rp = conv(250.0, 500.0, 0.25, 33.3, tau_xy)
    return {
        "roll_rate": rp,
        "pitch_rate": dict(rp),
        "yaw_rate": conv(120.0, 16.7, 0.0, 166.7, tau_z),
    }


class CascadedPIDSpec(BlockSpec):
    """``[controller]`` of kind cascaded-pid: the gains table."""

    kind: str = "cascaded-pid"
    gains: CascadedPIDGains = Field(default_factory=CascadedPIDGains)
    """`[controller.gains]`: the outer- and inner-loop gains (any left out: the tuning rule of
    ``rotorlab.control.cascaded_pid.default_gains``)."""


def design(gains: CascadedPIDGains, ctx: BuildContext) -> tuple[CascadedPIDGains, FloatArray]:
    """Resolved gains and ``cp`` on the nominal vehicle (re-allocation if a fault is known)."""
    vehicle, rates = ctx.vehicle, ctx.rates
    g = resolve_gains(gains, vehicle, rates.inner_hz)
    realloc = reallocation_for(ctx.faults, vehicle)
    cp = pack_cascaded_pid(
        g, vehicle, outer_hz=rates.outer_hz, inner_hz=rates.inner_hz, realloc=realloc
    )
    return g, cp


@controllers.register(
    "cascaded-pid", spec=CascadedPIDSpec, description="S2 §4.3 feed-forward + cascaded PID"
)
def build(spec: CascadedPIDSpec, ctx: BuildContext) -> Block:
    g, cp = design(spec.gains, ctx)
    return Block(
        kernels={"outer": outer, "inner": inner},
        params=cp,
        state0=initial_state(ctx.vehicle),
        resolved={"kind": spec.kind, "gains": g.model_dump(mode="python")},
    )
