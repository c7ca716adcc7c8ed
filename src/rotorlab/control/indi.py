"""The ``indi`` controller: incremental nonlinear dynamic inversion of the angular
acceleration (Smeur, Chu & de Croon, "Adaptive incremental nonlinear dynamic inversion for
attitude control of micro air vehicles", JGCD 39(3), 2016, §II–III), under the geometric
outer loop of :mod:`rotorlab.control.se3` (the force wanted, R_d and the flatness feed-forward).

INDI does not invert a model of the moments; it asks for an *increment* on the moment the
rotors produce now. With ν the angular acceleration wanted (SE(3)'s attitude law per unit
inertia, ν = −k_R e_R − k_Ω e_Ω + a_ff: :func:`rotorlab.control.se3.attitude_errors`):

* the measured angular acceleration ω̇_f: the gyro through a second-order low-pass filter
  H(s) = ω_f² / (s² + 2 ζ ω_f s + ω_f²), whose second state is the filtered derivative
  (Smeur et al. §II-B: the angular acceleration from the filtered gyro);
* the moment the rotors produce, M̂: from the rotors' thrusts through rotorlab's layout,
  M̂ = M_layout[1:] f̂, with f̂ the actuator model's estimate — a first-order lag of time
  constant τ (the vehicle's ``motor_tau_s``) driven by the commands sent (Smeur et al. §II-C,
  the actuator dynamics A(z) used where the rotor speeds are not measured) — filtered by the
  same H(s) so that M̂_f and ω̇_f carry the same delay (their eq. 12: both through H);
* the increment (their eq. 10, written for moments: G = J⁻¹ ∂M/∂u, u the rotor thrusts):
  M_c = M̂_f + J (ν − ω̇_f);
* the thrust f = F · R e₃ as in SE(3), and [f, M_c] through rotorlab's allocation.

A disturbance torque, a damaged rotor or an error in J enter ω̇_f and are cancelled without
being modelled: INDI's robustness (tested: a constant disturbance torque on the Crazyflie —
its yaw excursion a fraction of the cascaded PID's and of SE(3)'s alone, its roll peak about
the cascaded PID's, whose 500 Hz rate integrators reject a roll torque as fast).

``rotor_speeds = "measured"``: f̂_i = b Ω_i² from the measured rotor speeds (the sensing
block's ``rotor_speed_<i>`` entries, ``[sensors] rotor_speeds = true``) instead of the actuator
model — what Tal & Karaman 2021 do with optical encoders on the motors. The actuator model lags
the *thrust* with τ; for a rotor-speed motor (a lag on Ω, thrust b Ω²) that is its first-order
linearisation about the operating point (a stated approximation).

``outer = "indi"``: INDI on the linear acceleration too (Smeur, de Croon & Chu, Control Eng.
Practice 73, 2018, §III; Tal & Karaman, IEEE TCST 29(3), 2021, §IV). SE(3)'s force law is
F = m (a_c + g e₃) with a_c = a_d − k_x e_x − k_v e_v; the increment replaces it by
F = T̂_f + m (a_c − a_f): the thrust vector T̂ = R e₃ Σ f̂_i and the velocity both through H(s)
at the outer rate, a_f the filtered velocity's derivative (the measurement has no
accelerometer: rotorlab differentiates the measured velocity, stated). R_d is rebuilt from F
and ψ_d. Equivalently F = m (a_c + g e₃) − D̂, D̂ = m (a_f + g e₃) − T̂_f the force the model does
not explain. Both filters start at their inputs at the first outer tick. The papers' equation
numbers are not quoted (neither is among rotorlab's source documents); the law is the one
written here.

``outer = "cascaded-pid"``: Beuchat's cascaded PID (S2 §4.3, :mod:`rotorlab.control.cascaded_pid`)
gives the total thrust and the body-rate references ω_ref from its position, attitude and yaw
loops; INDI replaces its body-rate PIDs: ν = k (ω_ref − ω) (Smeur et al. 2016's rate loop
ahead of the inversion), k = ``rate_gain_1_s`` (default the PID's rate k_p / J_ii), allocated
as the cascaded PID does. Record: the PID's, then INDI's own (:func:`own_record`); state: the
PID's, then INDI's own.

Parameters (``[controller]`` of kind ``indi``, besides every key of ``se3``): ``filter_hz``
(ω_f / 2π, default 20 Hz) and ``filter_damping`` ζ (default 0.707). The attitude gains must be
angular accelerations (``gains_per_inertia = true``, the default presets'). The filter is
discretised exactly (zero-order hold of its input at the inner rate: A_d = e^{A Δt},
B_d = A⁻¹ (A_d − I) B).

Controller state: SE(3)'s (:data:`rotorlab.control.se3.N_CS`), then the gyro filter (3 × 2),
the moment filter (3 × 2), f̂ (N), the last command (N), and the linear INDI's velocity filter
(3 × 2), thrust-vector filter (3 × 2) and started flag (:data:`N_LIN`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Self

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import kernel, scratch
from rotorlab.actuators.allocation import allocate, pack_allocation
from rotorlab.blocks import Block, BuildContext, controllers
from rotorlab.control import cascaded_pid, se3
from rotorlab.control.cascaded_pid import CascadedPIDGains
from rotorlab.sensors import rotor_speed_names

FloatArray = NDArray[np.float64]

# INDI's own state, from an offset o in the controller state (after the outer loop's state:
# SE(3)'s or the cascaded PID's): the gyro filter (x, ẋ per axis), the moment filter, f̂ (N),
# then the last command (N)
S_WF, S_MF, S_FHAT = 0, 6, 12
CS_WF = se3.N_CS + S_WF  # under SE(3)'s outer loop
CS_MF = se3.N_CS + S_MF
CS_FHAT = se3.N_CS + S_FHAT
# INDI's own parameter record, from an offset p (after the outer loop's record), then the
# rotor geometry rows M_layout[1:] (3 × N)
P_A, P_B, P_ALPHA = 0, 4, 6  # A_d (2 × 2, row-major), B_d (2), the actuator model's 1 − e^(−Δt/τ)
P_OMEGA_AT, P_THRUST_B = 7, 8  # where y has rotor_speed_0 (−1: the actuator model), b [N s²]
P_OUTER = 9  # the outer filter at the outer rate (A_d, B_d as at P_A, P_B from here: 6 entries)
P_OUTER_MODE = 15  # 0: SE(3)'s outer loop, 1: INDI on the linear acceleration, 2: the PID's
P_J = 16  # J (9, row-major) of the nominal vehicle
P_KRATE = 25  # the cascaded PID outer loop's rate gains k (3) [1/s]: ν = k (ω_ref − ω)
N_P = 28
OUTERS = {"se3": 0, "indi": 1, "cascaded-pid": 2}
N_LIN = 13  # the linear INDI's state after f̂ and the last command: v filter, T̂ filter, started


@kernel
def _filter(cs: FloatArray, o: int, u: float, cp: FloatArray, p: int) -> tuple[float, float]:
    """One exact ZOH step of H(s) on the state cs[o], cs[o + 1] with input u; returns it."""
    x, xd = cs[o], cs[o + 1]
    nx = cp[p + P_A] * x + cp[p + P_A + 1] * xd + cp[p + P_B] * u
    nxd = cp[p + P_A + 2] * x + cp[p + P_A + 3] * xd + cp[p + P_B + 1] * u
    cs[o], cs[o + 1] = nx, nxd
    return nx, nxd


@kernel
def thrust_estimate(y: FloatArray, cs: FloatArray, o: int, cp: FloatArray, p: int, n: int) -> None:
    """f̂ (cs[o + S_FHAT:]) for this inner tick: the actuator model over the last inner period,
    f̂ ← f̂ + α (u_last − f̂), or from the measured rotor speeds, f̂_i = b Ω_i²."""
    fh = o + S_FHAT
    at = int(cp[p + P_OMEGA_AT])
    if at < 0:
        alpha = cp[p + P_ALPHA]
        for i in range(n):
            cs[fh + i] += alpha * (cs[fh + n + i] - cs[fh + i])
    else:  # S0 / S3's rotor model
        b = cp[p + P_THRUST_B]
        for i in range(n):
            w_i = y[at + i]
            cs[fh + i] = b * w_i * w_i


@kernel
def increment(
    cs: FloatArray, o: int, cp: FloatArray, p: int, n: int, w: se3.V3, nu: se3.V3
) -> se3.V3:
    """M_c = M̂_f + J (ν − ω̇_f) (module text): M̂ = M_layout[1:] f̂ and the gyro ``w`` through
    H(s), ν the angular acceleration wanted."""
    fh = o + S_FHAT
    mx = my = mz = 0.0
    g = p + N_P  # the layout's rows, after the record
    for i in range(n):
        fi = cs[fh + i]
        mx += cp[g + i] * fi
        my += cp[g + n + i] * fi
        mz += cp[g + 2 * n + i] * fi
    wdot = scratch(3, 3)
    mf = scratch(3, 3)
    for i in range(3):
        _, wdot[i] = _filter(cs, o + S_WF + 2 * i, w[i], cp, p)
    mf[0], _ = _filter(cs, o + S_MF, mx, cp, p)
    mf[1], _ = _filter(cs, o + S_MF + 2, my, cp, p)
    mf[2], _ = _filter(cs, o + S_MF + 4, mz, cp, p)
    inc = se3.j_at(cp, p + P_J, (nu[0] - wdot[0], nu[1] - wdot[1], nu[2] - wdot[2]))
    return (mf[0] + inc[0], mf[1] + inc[1], mf[2] + inc[2])


@kernel
def remember(cs: FloatArray, o: int, n: int, cmd: FloatArray) -> None:
    """The command sent, for the actuator model's next step."""
    for i in range(n):
        cs[o + S_FHAT + n + i] = cmd[i]


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """The inner tick under SE(3)'s outer loop: ν = SE(3)'s attitude law + its feed-forward,
    M_c = M̂_f + J (ν − ω̇_f), allocated (module text)."""
    n = cmd.shape[0]
    p = se3.params_end(n)
    thrust_estimate(y, cs, se3.N_CS, cp, p, n)
    f, e_r, e_w, a_ff, psi, w = se3.attitude_errors(y, cs, cp)
    nu = se3.attitude_feedback(cp, e_r, e_w)
    m = increment(cs, se3.N_CS, cp, p, n, w, (nu[0] + a_ff[0], nu[1] + a_ff[1], nu[2] + a_ff[2]))
    cs[se3.CS_F] = f
    for i in range(3):
        cs[se3.CS_M + i] = m[i]
    cs[se3.CS_PSI] = psi
    nclip = allocate(f, cs[se3.CS_M], cs[se3.CS_M + 1], cs[se3.CS_M + 2], cp, se3.CP_ALLOC, cmd)
    remember(cs, se3.N_CS, n, cmd)
    return nclip


@kernel
def pid_inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """The inner tick under the cascaded PID's outer loop (its position, attitude and yaw loops
    give f and ω_ref, :func:`rotorlab.control.cascaded_pid.outer`): ν = k (ω_ref − ω) in place of
    its body-rate PIDs, M_c = M̂_f + J (ν − ω̇_f), allocated as the cascaded PID does (with its
    re-allocation from a known fault's time)."""
    n = cmd.shape[0]
    p = cascaded_pid.params_end(cp)
    o = cascaded_pid.CS_SIZE
    thrust_estimate(y, cs, o, cp, p, n)
    f, w0, w1, w2 = cascaded_pid.held_demand(cs)
    k = p + P_KRATE
    w = (y[se3.Y_W], y[se3.Y_W + 1], y[se3.Y_W + 2])
    nu = (cp[k] * (w0 - w[0]), cp[k + 1] * (w1 - w[1]), cp[k + 2] * (w2 - w[2]))
    m = increment(cs, o, cp, p, n, w, nu)
    alloc = cascaded_pid.allocation_of(t, cp)
    nclip = allocate(f, m[0], m[1], m[2], cp, alloc, cmd)
    remember(cs, o, n, cmd)
    return nclip


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """The outer tick: SE(3)'s (F, R_d, feed-forward); with the linear INDI, F replaced by the
    thrust-vector increment F = T̂_f + m (a_c − a_f) and R_d rebuilt from it (module text)."""
    se3.outer(t, y, r, cs, cp)
    n = int(cp[se3.CP_ALLOC])
    p = se3.params_end(n)
    if cp[p + P_OUTER_MODE] == 0.0:
        return 0
    o = CS_FHAT + 2 * n
    R = scratch(9, 9)
    se3.rotation_of(y, R)
    total = 0.0
    for i in range(n):
        total += cs[CS_FHAT + i]
    thrust = (R[2] * total, R[5] * total, R[8] * total)  # T̂ = R e₃ Σ f̂_i, world frame
    if cs[o + 12] == 0.0:  # the first tick: both filters start at their input, at rest
        for a in range(3):
            cs[o + 2 * a], cs[o + 2 * a + 1] = y[se3.Y_V + a], 0.0
            cs[o + 6 + 2 * a], cs[o + 6 + 2 * a + 1] = thrust[a], 0.0
        cs[o + 12] = 1.0
    m, g = cp[se3.CP_M], cp[se3.CP_G]
    for a in range(3):
        _, acc = _filter(cs, o + 2 * a, y[se3.Y_V + a], cp, p + P_OUTER)
        tf, _ = _filter(cs, o + 6 + 2 * a, thrust[a], cp, p + P_OUTER)
        # SE(3)'s F = m (a_c + g e₃); F_INDI = T̂_f + m (a_c − a_f) = F − m (a_f + g e₃) + T̂_f
        cs[se3.CS_FW + a] += tf - m * (acc + (g if a == 2 else 0.0))
    fw = (cs[se3.CS_FW], cs[se3.CS_FW + 1], cs[se3.CS_FW + 2])
    se3.attitude_from(fw, r[se3.R_YAW], cs, se3.CS_RD)
    return 0


Rate = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class INDISpec(se3.SE3Spec):
    """``[controller] kind = "indi"``: INDI on the angular acceleration under SE(3)'s outer
    loop (module text); every key of ``se3`` plus the filter's."""

    kind: str = "indi"
    filter_hz: Annotated[float, Field(gt=0, le=500, allow_inf_nan=False)] = 20.0
    """ω_f / 2π of the second-order filter on the gyro and on the estimated moment [Hz]."""
    filter_damping: Annotated[float, Field(gt=0, le=5, allow_inf_nan=False)] = 0.707
    """ζ of that filter."""
    outer: Literal["se3", "indi", "cascaded-pid"] = "se3"
    """The outer loop: ``se3`` — SE(3)'s force law F = m (a_c + g e₃); ``indi`` — INDI on the
    linear acceleration (Smeur, de Croon & Chu 2018; Tal & Karaman 2021): F = T̂_f + m (a_c −
    a_f), the filtered thrust vector plus the acceleration still missing; ``cascaded-pid`` —
    Beuchat's cascaded PID (its position, attitude and yaw loops, ``[controller.gains]``) with
    INDI in place of its body-rate PIDs (module text)."""
    gains: CascadedPIDGains | None = None
    """``[controller.gains]``: the cascaded PID's gains (read with ``outer = "cascaded-pid"``;
    its body-rate gains set the default ``rate_gain_1_s``). With another outer loop they are
    ignored with a warning (a table switched from ``cascaded-pid`` keeps them)."""
    rate_gain_1_s: tuple[Rate, Rate, Rate] | None = None
    """``outer = "cascaded-pid"``: k [1/s] per body axis of ν = k (ω_ref − ω), the angular
    acceleration INDI tracks (default: the PID's rate k_p / J_ii, the same rate bandwidth)."""
    outer_filter_hz: Annotated[float, Field(gt=0, le=500, allow_inf_nan=False)] | None = None
    """ω_f / 2π of the outer loop's filter on the velocity and the thrust vector [Hz]
    (default: ``filter_hz``); discretised at the outer rate."""
    rotor_speeds: Literal["model", "measured"] = "model"
    """Where the rotors' thrusts f̂ come from: ``model`` — the actuator model driven by the
    commands sent (Smeur et al. 2016 §II-C); ``measured`` — the measured rotor speeds,
    f̂_i = b Ω_i² (needs ``[sensors] rotor_speeds = true`` and ``vehicle.rotor_b_N_s2``)."""

    @model_validator(mode="after")
    def _outer_keys(self) -> Self:
        pid = self.outer == "cascaded-pid"
        se3_keys = ("preset", "k_x", "k_v", "k_R", "k_omega", "gains_per_mass",
                    "gains_per_inertia", "feedforward", "outer_filter_hz")  # fmt: skip
        if pid:
            given = [k for k in se3_keys if getattr(self, k) is not None]
            if given:
                raise ValueError(
                    f"{given[0]}: outer = 'cascaded-pid' flies the cascaded PID's loops "
                    "([controller.gains]), not SE(3)'s; leave it out"
                )
        elif self.rate_gain_1_s is not None:
            raise ValueError("rate_gain_1_s: read only with outer = 'cascaded-pid'")
        return self


def filter_matrices(omega: float, zeta: float, dt: float) -> tuple[FloatArray, FloatArray]:
    """(A_d, B_d) of H(s) = ω² / (s² + 2 ζ ω s + ω²) with a zero-order hold over dt."""
    a = np.array([[0.0, 1.0], [-omega * omega, -2.0 * zeta * omega]])
    b = np.array([0.0, omega * omega])
    ad = scipy.linalg.expm(a * dt)
    bd = np.linalg.solve(a, (ad - np.eye(2)) @ b)
    return ad, bd


def own_record(
    spec: INDISpec,
    vehicle: Any,
    inner_hz: float,
    measurement: tuple[str, ...] = (),
    outer_hz: float | None = None,
    rate_gains: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> FloatArray:
    """INDI's own record (:data:`N_P` entries, then M_layout[1:], 3 × N): the filters, the
    actuator model (or where the measured rotor speeds are in ``measurement``, the controller's
    layout), the outer loop's mode, J and the rate gains of the cascaded PID outer loop."""
    n = vehicle.n_rotors
    dt = 1.0 / inner_hz
    ad, bd = filter_matrices(2.0 * math.pi * spec.filter_hz, spec.filter_damping, dt)
    tau = float(np.mean(vehicle.motor_tau_s))
    alpha = 1.0 if tau <= 0.0 else 1.0 - math.exp(-dt / tau)
    extra = np.zeros(N_P)
    extra[P_A : P_A + 4] = ad.ravel()
    extra[P_B : P_B + 2] = bd
    extra[P_ALPHA] = alpha
    extra[P_OMEGA_AT] = -1.0
    extra[P_OUTER_MODE] = OUTERS[spec.outer]
    extra[P_J : P_J + 9] = np.asarray(vehicle.J, dtype=float).ravel()
    extra[P_KRATE : P_KRATE + 3] = rate_gains
    if spec.outer == "indi":
        if outer_hz is None:
            raise ValueError("controller.outer = 'indi' needs the outer rate")
        hz = spec.outer_filter_hz if spec.outer_filter_hz is not None else spec.filter_hz
        oad, obd = filter_matrices(2.0 * math.pi * hz, spec.filter_damping, 1.0 / outer_hz)
        extra[P_OUTER + P_A : P_OUTER + P_A + 4] = oad.ravel()
        extra[P_OUTER + P_B : P_OUTER + P_B + 2] = obd
    if spec.rotor_speeds == "measured":
        first = rotor_speed_names(n)[0]
        if first not in measurement:
            raise ValueError(
                'controller.rotor_speeds = "measured": the measurement has no rotor speeds; '
                "set [sensors] rotor_speeds = true (its noise: rotor_speed_noise_rad_s)"
            )
        if vehicle.rotor_b_N_s2 is None:
            raise ValueError(
                'controller.rotor_speeds = "measured": needs vehicle.rotor_b_N_s2 (f = b Ω²)'
            )
        extra[P_OMEGA_AT] = measurement.index(first)
        extra[P_THRUST_B] = vehicle.rotor_b_N_s2
    M = vehicle.M_layout  # rows: thrust, τx, τy, τz
    return np.concatenate([extra, M[1], M[2], M[3]])


def pack_indi(
    spec: INDISpec,
    vehicle: Any,
    inner_hz: float,
    measurement: tuple[str, ...] = (),
    outer_hz: float | None = None,
) -> FloatArray:
    """Under SE(3)'s outer loop: SE(3)'s record, then INDI's own (:func:`own_record`)."""
    if not spec.resolved_gains()["gains_per_inertia"]:
        raise ValueError(
            "controller.gains_per_inertia: indi's attitude gains are angular accelerations "
            "[1/s², 1/s] (gains_per_inertia = true, as the presets set)"
        )
    base = se3.pack_se3(spec, vehicle)
    assert base.shape[0] == se3.params_end(vehicle.n_rotors)
    return np.concatenate([base, own_record(spec, vehicle, inner_hz, measurement, outer_hz)])


def own_state(vehicle: Any) -> FloatArray:
    """INDI's own state at rest: filters at 0, f̂ and the last command the hover thrusts, the
    linear INDI's filters not started (they start at their inputs at the first tick)."""
    n = vehicle.n_rotors
    hover = pack_allocation(vehicle)[1 : 1 + n]
    return np.concatenate([np.zeros(12), hover, hover, np.zeros(N_LIN)])


def initial_state(vehicle: Any, yaw: float = 0.0) -> FloatArray:
    """Hovering at rest under SE(3)'s outer loop: SE(3)'s state, then INDI's own."""
    return np.concatenate([se3.initial_state(vehicle, yaw), own_state(vehicle)])


def pid_rate_gains(spec: INDISpec, g: Any, vehicle: Any) -> tuple[float, float, float]:
    """k [1/s] of ν = k (ω_ref − ω): the spec's, else the cascaded PID's body-rate k_p over
    the inertia's diagonal (the same proportional rate loop, in angular acceleration)."""
    if spec.rate_gain_1_s is not None:
        return spec.rate_gain_1_s
    J = np.asarray(vehicle.J, dtype=float)
    axes = (g.roll_rate, g.pitch_rate, g.yaw_rate)
    return tuple(float(a.kp_N_m_s_rad / J[i, i]) for i, a in enumerate(axes))  # type: ignore[return-value]


@controllers.register(
    "indi",
    spec=INDISpec,
    description="INDI on the angular (and linear) acceleration, SE(3)'s or the PID's outer loop",
)
def build(spec: INDISpec, ctx: BuildContext) -> Block:
    common = {
        "filter_hz": spec.filter_hz,
        "filter_damping": spec.filter_damping,
        "rotor_speeds": spec.rotor_speeds,
        "outer": spec.outer,
    }
    if spec.outer == "cascaded-pid":
        if ctx.plant == "malkow":
            se3.start_yaw(ctx, spec.kind)  # the same refusal: INDI needs body rates
        g, pid_cp = cascaded_pid.design(spec.gains or CascadedPIDGains(), ctx)
        k = pid_rate_gains(spec, g, ctx.vehicle)
        own = own_record(spec, ctx.vehicle, ctx.rates.inner_hz, ctx.measurement, None, k)
        return Block(
            kernels={"outer": cascaded_pid.outer, "inner": pid_inner},
            params=np.concatenate([pid_cp, own]),
            state0=np.concatenate(
                [cascaded_pid.initial_state(ctx.vehicle), own_state(ctx.vehicle)]
            ),
            resolved={
                "kind": spec.kind,
                **common,
                "gains": g.model_dump(mode="python"),
                "rate_gain_1_s": list(k),
            },
        )
    yaw0 = se3.start_yaw(ctx, spec.kind)
    resolved = {
        "kind": spec.kind,
        **se3._plain(spec.resolved_gains()),
        **common,
        "outer_filter_hz": spec.outer_filter_hz,
    }
    cp = pack_indi(spec, ctx.vehicle, ctx.rates.inner_hz, ctx.measurement, ctx.rates.outer_hz)
    # [controller.gains] kept from a cascaded PID this table switched from (a variant's
    # "controller.kind" = "indi", or extends): said, not refused
    said = (
        (f"controller.gains: read only with outer = 'cascaded-pid'; outer = '{spec.outer}' "
         "flies SE(3)'s gains (ignored)",)
        if spec.gains is not None
        else ()
    )  # fmt: skip
    return Block(
        kernels={"outer": outer if spec.outer == "indi" else se3.outer, "inner": inner},
        params=cp,
        state0=initial_state(ctx.vehicle, yaw0),
        logs=se3.LOGS,
        resolved=resolved,
        warnings=said,
    )


__all__ = ["INDISpec", "filter_matrices", "inner", "outer", "own_record", "pack_indi", "pid_inner"]
