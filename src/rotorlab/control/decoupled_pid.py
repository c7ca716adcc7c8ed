"""Malkow (S0): decoupled linear PID (LPID) and nonlinear PID (NLPID) per degree of freedom.

S0 §III leaves the controller empty; it names the structure (decoupled PIDs on the linearised
model, eqs. 16–17 and 26) and asks for a simple tuning rule. rotorlab's concrete controller:

* **Outer loop** (``outer_hz``): PIDs on the position errors e = p_ref − p give the virtual
  inputs u_x, u_y [m/s²] (S0 eq. 16: ẍ = u_x, ÿ = u_y) and the altitude acceleration a_z;
  u_z = m g + m a_z (S0: "adding a constant m g to the control input u_z"). The virtual inputs
  become attitude references by inverting eq. (11) to first order about hover at the current
  yaw ψ: ẍ ≈ g(θ cψ + φ sψ), ÿ ≈ g(θ sψ − φ cψ), so
  θ_ref = (u_x cψ + u_y sψ)/g, φ_ref = (u_x sψ − u_y cψ)/g (clipped to ±max_tilt); at ψ = 0
  this is eq. (26): ẍ = gθ, ÿ = −gφ. The derivative terms use the velocity error v_ref − v.
* **Inner loop** (``inner_hz``): PIDs on φ, θ, ψ (ψ error wrapped) give the torques u_φ, u_θ,
  u_ψ [N m] (S0 eq. 17: Φ/U_φ = 1/(I_x s²)); the derivative terms use the rate error
  (ψ̇_ref − ψ̇ for yaw, −φ̇ and −θ̇ for roll and pitch).
* **Conversion** (S0's empty "conversions"): [u_z, u_φ, u_θ, u_ψ] → rotor thrusts by M_layout⁻¹
  (the inverse of eq. 2 times b: Ω_i² = f_i/b) clipped to the thrust limits, i.e. to the rotor
  speed limits; the rotor-speed motors take √(f/b).
* **Tuning rule** (``tuning_rule``): every loop is a double integrator with gain 1/J (J = m for
  the position loops in acceleration units, I_ii for attitude); the PID places a triple
  closed-loop pole at −ω: s³ + (k_d/J)s² + (k_p/J)s + k_i/J = (s + ω)³, i.e.
  k_p = 3Jω², k_i = Jω³, k_d = 3Jω. Attitude and yaw use ω_att = min(1/(4 τ_motor),
  2π inner_hz/60, bandwidth_ratio · 2π outer_hz/60) unless given (each loop's crossover,
  ≈ 3ω, within a twentieth of its sample rate, also without a motor lag), and each attitude
  axis further within what its rotors can carry (``authority_bandwidths``: the proportional
  torque of a 5° error fits the torque room at hover); position and altitude use
  ω_pos = min(ω_roll, ω_pitch) / bandwidth_ratio with the ratio 5 by default (the lower
  end of S2's 5–10 time-scale separation). Integrators are clamped to ±integral_limit (anti-windup).
* **NLPID** (after Najm & Ibraheem 2019, whose text we do not have, docs/sources.md): every term of
  every PID of a group (position: x, y, z; attitude: φ, θ, ψ) passes through a pluggable
  nonlinear gain:

  - ``linear``: the term unchanged (LPID);
  - ``fal`` (Han): the term's own signal s (e, ∫e or ė) is replaced by fal(s, α_j, δ) =
    |s|^α_j sign(s) for |s| > δ, s/δ^(1−α_j) otherwise (continuous at |s| = δ);
    α_j = 1 gives s exactly;
  - ``cosh`` (Su et al.): the term is multiplied by k_j(e) = cosh(ω_j e) with |e| capped at
    e_max (e: the loop's error); ω_j = 0 gives 1;
  - ``sech`` (sector gain): the term is multiplied by k_j(e) = a_j + b_j (1 − sech(c_j e)),
    between a_j (at e = 0) and a_j + b_j; a_j = 1, b_j = 0 gives 1.

  With every gain ≡ 1 the NLPID is the LPID, operation for operation (tested). fal is not
  scale-free: with the SI units here it raises the small-signal gain by δ^(α−1) and equals
  the linear term at |s| = 1 m (or rad).

Kernel layouts: ``CP_*``, ``CS_*``; the first ``len(LOG_NAMES)`` state entries are logged.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from rotorlab._jit import helper, kernel
from rotorlab.actuators.allocation import allocate, hover_thrusts, pack_allocation
from rotorlab.blocks import Block, BlockSpec, BuildContext, LogVar, controllers
from rotorlab.math.rotations import wrap_pi
from rotorlab.vehicles.model import StrictModel, Vehicle

FloatArray = NDArray[np.float64]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Terms = tuple[NonNeg, NonNeg, NonNeg]

# ------------------------------------------------------------------ layouts
LOOPS = ("x", "y", "z", "roll", "pitch", "yaw")
CP_PID = 0  # 6 loops × (kp, ki, kd, integral limit)
CP_MASS, CP_G, CP_DT_OUTER, CP_DT_INNER, CP_MAX_TILT = 24, 25, 26, 27, 28
NL_SIZE = 18  # [family, α(3), δ, ω(3), e_max, a(3), b(3), c(3)]
CP_NL_POS = 29
CP_NL_ATT = CP_NL_POS + NL_SIZE
CP_ALLOC = CP_NL_ATT + NL_SIZE
FAMILIES = {"linear": 0, "fal": 1, "cosh": 2, "sech": 3}

CS_UX, CS_UY, CS_UZ = 0, 1, 2
CS_REF = 3  # φ_ref, θ_ref, ψ_ref, ψ̇_ref
CS_TAU = 7  # u_φ, u_θ, u_ψ
CS_INT = 10  # 6 integrators
CS_SIZE = 16
LOG_NAMES = (
    "u_x",
    "u_y",
    "u_z",
    "roll_ref",
    "pitch_ref",
    "yaw_ref",
    "yaw_rate_ref",
    "u_roll",
    "u_pitch",
    "u_yaw",
)
LOG_UNITS = ("m/s2", "m/s2", "N", "rad", "rad", "rad", "rad/s", "N m", "N m", "N m")


# ------------------------------------------------------------------ nonlinear gains
@helper
def fal(s: float, alpha: float, delta: float) -> float:
    """Han's fal(s, α, δ): |s|^α sign(s) for |s| > δ, s / δ^(1−α) otherwise."""
    a = abs(s)
    if a > delta:
        return math.copysign(a**alpha, s)
    return s / delta ** (1.0 - alpha)


@helper
def shaped(cp: FloatArray, nl: int, term: int, s: float, e: float) -> float:
    """Term ``term`` (0 P, 1 I, 2 D) with signal ``s`` and loop error ``e`` through the gain."""
    family = cp[nl]
    if family == 1.0:
        return fal(s, cp[nl + 1 + term], cp[nl + 4])
    if family == 2.0:
        emax = cp[nl + 8]
        ec = e if abs(e) < emax else math.copysign(emax, e)
        return math.cosh(cp[nl + 5 + term] * ec) * s
    if family == 3.0:
        k = cp[nl + 9 + term] + cp[nl + 12 + term] * (1.0 - 1.0 / math.cosh(cp[nl + 15 + term] * e))
        return k * s
    return s


@helper
def _pid(
    cp: FloatArray, loop: int, nl: int, e: float, de: float, cs: FloatArray, dt: float
) -> float:
    """One (N)LPID: k_p N_P(e) + k_i N_I(∫e) + k_d N_D(ė), integrator clamped."""
    base = CP_PID + 4 * loop
    lim = cp[base + 3]
    integ = cs[CS_INT + loop] + e * dt
    if integ > lim:
        integ = lim
    elif integ < -lim:
        integ = -lim
    cs[CS_INT + loop] = integ
    return (
        cp[base] * shaped(cp, nl, 0, e, e)
        + cp[base + 1] * shaped(cp, nl, 1, integ, e)
        + cp[base + 2] * shaped(cp, nl, 2, de, e)
    )


# ------------------------------------------------------------------ kernels
@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """Position PIDs → u_x, u_y → attitude references; altitude PID → u_z (module docstring)."""
    dt = cp[CP_DT_OUTER]
    g = cp[CP_G]
    ux = _pid(cp, 0, CP_NL_POS, r[0] - y[0], r[3] - y[3], cs, dt)
    uy = _pid(cp, 1, CP_NL_POS, r[1] - y[1], r[4] - y[4], cs, dt)
    az = _pid(cp, 2, CP_NL_POS, r[2] - y[2], r[5] - y[5], cs, dt)
    cs[CS_UX], cs[CS_UY] = ux, uy
    cs[CS_UZ] = cp[CP_MASS] * (g + az)
    c, s = math.cos(y[8]), math.sin(y[8])
    tilt = cp[CP_MAX_TILT]
    th = (ux * c + uy * s) / g
    ph = (ux * s - uy * c) / g
    cs[CS_REF] = min(max(ph, -tilt), tilt)
    cs[CS_REF + 1] = min(max(th, -tilt), tilt)
    cs[CS_REF + 2] = r[9]
    cs[CS_REF + 3] = r[10]
    return 0


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """Attitude PIDs → torques → clipped rotor thrusts (M_layout⁻¹, inverse of S0 eq. 2)."""
    dt = cp[CP_DT_INNER]
    cs[CS_TAU] = _pid(cp, 3, CP_NL_ATT, cs[CS_REF] - y[6], -y[9], cs, dt)
    cs[CS_TAU + 1] = _pid(cp, 4, CP_NL_ATT, cs[CS_REF + 1] - y[7], -y[10], cs, dt)
    cs[CS_TAU + 2] = _pid(
        cp, 5, CP_NL_ATT, wrap_pi(cs[CS_REF + 2] - y[8]), cs[CS_REF + 3] - y[11], cs, dt
    )
    return allocate(cs[CS_UZ], cs[CS_TAU], cs[CS_TAU + 1], cs[CS_TAU + 2], cp, CP_ALLOC, cmd)


# ------------------------------------------------------------------ settings (Python)
class PIDAxis(StrictModel):
    """One loop's gains (SI: position loops in m/s² per m, attitude in N m per rad)."""

    kp: NonNeg
    """Proportional gain k_p (position loops [m/s² per m], attitude [N m per rad])."""
    ki: NonNeg = 0.0
    """Integral gain k_i on ∫e (position [m/s² per m s], attitude [N m per rad s])."""
    kd: NonNeg = 0.0
    """Derivative gain k_d on the rate error (position [m/s² per m/s], attitude [N m per
    rad/s])."""
    integral_limit: Pos = 1.0
    """Clamp of ∫e [m s or rad s]."""


class NonlinearGain(StrictModel):
    """The nonlinear gain of one group of loops (module docstring); tuples are (P, I, D)."""

    family: Literal["linear", "fal", "cosh", "sech"] = "linear"
    """The nonlinear gain of every term of the group's PIDs (module docstring); linear = LPID."""
    fal_alpha: Terms = (0.75, 0.5, 1.0)
    """fal: exponents α_j of the (P, I, D) terms' signals, |s|^α sign(s) (1: linear)."""
    fal_delta: Pos = 0.05
    """fal: δ, the half-width of the linear zone around 0 [m or rad]."""
    cosh_omega: Terms = (1.5, 1.5, 1.5)
    """cosh: ω_j of the (P, I, D) gains k_j(e) = cosh(ω_j e) [1/m or 1/rad] (0: linear)."""
    cosh_e_max: Pos = 1.0
    """cosh: |e| is capped at e_max in the gain [m or rad]."""
    sech_a: Terms = (1.0, 1.0, 1.0)
    """sech: a_j, the (P, I, D) gains at e = 0 (k_j = a_j + b_j (1 − sech(c_j e)))."""
    sech_b: Terms = (1.0, 1.0, 1.0)
    """sech: b_j, the rise of the gains for large errors (0: constant a_j)."""
    sech_c: Terms = (3.0, 3.0, 3.0)
    """sech: c_j, how fast the gains rise with |e| [1/m or 1/rad]."""

    def pack(self) -> FloatArray:
        return np.array(
            [
                FAMILIES[self.family],
                *self.fal_alpha,
                self.fal_delta,
                *self.cosh_omega,
                self.cosh_e_max,
                *self.sech_a,
                *self.sech_b,
                *self.sech_c,
            ],
            dtype=float,
        )


def _attitude_default() -> NonlinearGain:
    """Attitude errors are radians: smaller scales than the position group's metres."""
    return NonlinearGain(
        fal_delta=0.02, cosh_omega=(3.0, 3.0, 3.0), cosh_e_max=0.5, sech_c=(6.0, 6.0, 6.0)
    )


class NonlinearSpec(StrictModel):
    """``[controller.pid.nonlinear]``: one gain per group (NLPID only)."""

    position: NonlinearGain = Field(default_factory=NonlinearGain)
    """`[…nonlinear.position]`: the gain of the x, y, z loops (errors in metres)."""
    attitude: NonlinearGain = Field(default_factory=_attitude_default)
    """`[…nonlinear.attitude]`: the gain of the roll, pitch, yaw loops (errors in radians;
    smaller default scales: fal_delta 0.02, cosh_omega 3, cosh_e_max 0.5, sech_c 6)."""


class DecoupledPIDSpec(StrictModel):
    """``[controller.pid]``: S0's decoupled (N)LPID. Gains left out follow the tuning rule."""

    attitude_bandwidth_rad_s: Pos | None = None
    """ω_att of the tuning rule; default min(1/(4 τ_motor), 2π inner_hz / 60,
    bandwidth_ratio · 2π outer_hz / 60)."""
    bandwidth_ratio: Annotated[float, Field(ge=1, le=100, allow_inf_nan=False)] = 5.0
    """ω_att / ω_pos (time-scale separation of the cascade)."""
    max_tilt_deg: Annotated[float, Field(gt=0, le=80, allow_inf_nan=False)] = 30.0
    """Clip of the roll and pitch references [deg]."""
    x: PIDAxis | None = None
    """`[controller.pid.x]`: the x position PID (unset: the tuning rule at ω_pos)."""
    y: PIDAxis | None = None
    """`[controller.pid.y]`: the y position PID (unset: the tuning rule)."""
    z: PIDAxis | None = None
    """`[controller.pid.z]`: the altitude PID (unset: the tuning rule)."""
    roll: PIDAxis | None = None
    """`[controller.pid.roll]`: the roll PID (unset: the tuning rule at ω_roll)."""
    pitch: PIDAxis | None = None
    """`[controller.pid.pitch]`: the pitch PID (unset: the tuning rule)."""
    yaw: PIDAxis | None = None
    """`[controller.pid.yaw]`: the yaw PID (unset: the tuning rule)."""
    nonlinear: NonlinearSpec = Field(default_factory=NonlinearSpec)
    """`[controller.pid.nonlinear]`: the NLPID's nonlinear gains (kind nlpid only)."""


SAMPLE_RATIO = 60.0
"""Sample rate / closed-loop bandwidth (rad/s per 2π Hz) of the default tuning rule."""


def bandwidths(
    spec: DecoupledPIDSpec, vehicle: Vehicle, inner_hz: float, outer_hz: float | None = None
) -> tuple[float, float]:
    """(ω_att, ω_pos) [rad/s] of the tuning rule.

    Default ω_att = min(1/(4 τ_motor), 2π inner_hz/SAMPLE_RATIO, ratio · 2π outer_hz /
    SAMPLE_RATIO). A triple-pole PID crosses over near 3ω (the loop gain tends to k_d/(J s)
    = 3ω/s), and the sample-and-hold plus the one-tick command delay cost ≈ 1.5 ω_c T of
    phase there; SAMPLE_RATIO = 60 keeps that below ~15°, so each loop stays within what its
    own sample rate allows — also when the vehicle has no motor lag and the sample rates alone
    bound it (at 1 kHz without it, the former 2π f/20 rule put ω_att at 314 rad/s and
    tumbled the S3 vehicle).
    """
    w_att = spec.attitude_bandwidth_rad_s
    if w_att is None:
        w_att = 2.0 * math.pi * inner_hz / SAMPLE_RATIO
        if outer_hz is not None:
            w_att = min(w_att, spec.bandwidth_ratio * 2.0 * math.pi * outer_hz / SAMPLE_RATIO)
        tau = max(vehicle.motor_tau_s)
        if tau > 0.0:
            w_att = min(w_att, 1.0 / (4.0 * tau))
    return w_att, w_att / spec.bandwidth_ratio


AUTHORITY_ERROR_RAD = math.radians(5.0)
"""The attitude error whose proportional torque may use all the rotors' room at hover."""


def authority_bandwidths(vehicle: Vehicle) -> tuple[float, float, float]:
    """(ω_roll, ω_pitch, ω_yaw) [rad/s] the rotors can carry: k_p e = 3 J ω² e ≤ τ_max at
    e = 5°, where τ_max = Σ_i |M_layout[axis, i]| · min(f_max − f_hover, f_hover − f_min)_i is
    the torque about that axis with every rotor moved as far as its limits allow from hover.

    Without it a vehicle with little torque room (S3's: ±0.55 N m of yaw) saturates its
    rotors at the first error, the clipping couples the axes and the vehicle tumbles
    whatever the sample rate (measured: S3's vehicle on the rigid body tumbles at ω_att ≥ 20
    rad/s and flies at 10 rad/s).
    """
    hover = hover_thrusts(vehicle).thrusts_N
    room = np.minimum(
        np.asarray(vehicle.thrust_max_N) - hover, hover - np.asarray(vehicle.thrust_min_N)
    )
    rows = np.vstack([vehicle.rotor_y_m, -np.asarray(vehicle.rotor_x_m), vehicle.rotor_c_m])
    tau = np.abs(rows) @ np.maximum(room, 0.0)
    w = np.sqrt(tau / (3.0 * np.diag(vehicle.J) * AUTHORITY_ERROR_RAD))
    return float(w[0]), float(w[1]), float(w[2])


def loop_bandwidths(
    spec: DecoupledPIDSpec, vehicle: Vehicle, inner_hz: float, outer_hz: float | None = None
) -> dict[str, float]:
    """ω [rad/s] of every loop: attitude loops min(ω_att, the axis's authority bound) unless
    ``attitude_bandwidth_rad_s`` is given; position loops ω_pos = min(ω_roll, ω_pitch) / ratio."""
    w_att, _ = bandwidths(spec, vehicle, inner_hz, outer_hz)
    if spec.attitude_bandwidth_rad_s is None:
        roll, pitch, yaw = (min(w_att, w) for w in authority_bandwidths(vehicle))
    else:
        roll = pitch = yaw = w_att
    w_pos = min(roll, pitch) / spec.bandwidth_ratio
    return {"x": w_pos, "y": w_pos, "z": w_pos, "roll": roll, "pitch": pitch, "yaw": yaw}


def tuning_rule(
    spec: DecoupledPIDSpec, vehicle: Vehicle, inner_hz: float, outer_hz: float | None = None
) -> dict[str, PIDAxis]:
    """Every loop's gains: the scenario's where given, else the triple-pole rule."""
    w = loop_bandwidths(spec, vehicle, inner_hz, outer_hz)
    J = vehicle.J
    scale = {
        "x": (1.0, w["x"]),
        "y": (1.0, w["y"]),
        "z": (1.0, w["z"]),
        "roll": (J[0, 0], w["roll"]),
        "pitch": (J[1, 1], w["pitch"]),
        "yaw": (J[2, 2], w["yaw"]),
    }
    out = {}
    for name in LOOPS:
        given = getattr(spec, name)
        if given is not None:
            out[name] = given
            continue
        j, om = scale[name]
        out[name] = PIDAxis(
            kp=3.0 * j * om * om,
            ki=j * om**3,
            kd=3.0 * j * om,
            integral_limit=1.0 if name in ("x", "y", "z") else 0.5,
        )
    return out


def pack_decoupled_pid(
    spec: DecoupledPIDSpec, vehicle: Vehicle, *, outer_hz: float, inner_hz: float, nonlinear: bool
) -> FloatArray:
    """The kernel parameter vector; ``nonlinear = False`` packs linear gains (LPID)."""
    if vehicle.n_rotors != 4:
        raise ValueError(
            f"the decoupled (N)LPID of S0 is for quadrotors; the vehicle has {vehicle.n_rotors} "
            "rotors"
        )
    gains = tuning_rule(spec, vehicle, inner_hz, outer_hz)
    alloc = pack_allocation(vehicle)
    cp = np.zeros(CP_ALLOC + len(alloc))
    for k, name in enumerate(LOOPS):
        a = gains[name]
        cp[CP_PID + 4 * k : CP_PID + 4 * k + 4] = (a.kp, a.ki, a.kd, a.integral_limit)
    cp[CP_MASS], cp[CP_G] = vehicle.mass_kg, vehicle.gravity_m_s2
    cp[CP_DT_OUTER], cp[CP_DT_INNER] = 1.0 / outer_hz, 1.0 / inner_hz
    cp[CP_MAX_TILT] = math.radians(spec.max_tilt_deg)
    linear = NonlinearGain().pack()
    cp[CP_NL_POS : CP_NL_POS + NL_SIZE] = spec.nonlinear.position.pack() if nonlinear else linear
    cp[CP_NL_ATT : CP_NL_ATT + NL_SIZE] = spec.nonlinear.attitude.pack() if nonlinear else linear
    cp[CP_ALLOC:] = alloc
    return cp


def initial_state(vehicle: Vehicle) -> FloatArray:
    """Integrators zero, u_z = m g."""
    cs = np.zeros(CS_SIZE)
    cs[CS_UZ] = vehicle.weight_N
    return cs


class DecoupledPIDControllerSpec(BlockSpec):
    """``[controller]`` of kind lpid / nlpid: the ``pid`` table."""

    kind: str = "lpid"
    pid: DecoupledPIDSpec = Field(default_factory=DecoupledPIDSpec)
    """`[controller.pid]`: the loops' gains (any loop left out: the tuning rule)."""


class NonlinearPIDControllerSpec(DecoupledPIDControllerSpec):
    """``[controller]`` of kind nlpid: the ``pid`` table with its ``nonlinear`` gains."""

    kind: str = "nlpid"


def _build(spec: DecoupledPIDControllerSpec, ctx: BuildContext, *, nonlinear: bool) -> Block:
    """S0's decoupled LPID / NLPID (gains from the tuning rule where not given)."""
    vehicle, rates, pid = ctx.vehicle, ctx.rates, spec.pid
    try:
        cp = pack_decoupled_pid(
            pid, vehicle, outer_hz=rates.outer_hz, inner_hz=rates.inner_hz, nonlinear=nonlinear
        )
    except ValueError as exc:
        raise ValueError(f"controller.pid: {exc}") from None
    w_att, _ = bandwidths(pid, vehicle, rates.inner_hz, rates.outer_hz)
    gains = tuning_rule(pid, vehicle, rates.inner_hz, rates.outer_hz)
    resolved: dict[str, object] = {
        "attitude_bandwidth_rad_s": w_att,
        "bandwidth_ratio": pid.bandwidth_ratio,
        "max_tilt_deg": pid.max_tilt_deg,
        **{k: v.model_dump(mode="python") for k, v in gains.items()},
    }
    if nonlinear:
        resolved["nonlinear"] = pid.nonlinear.model_dump(mode="python")
    return Block(
        kernels={"outer": outer, "inner": inner},
        params=cp,
        state0=initial_state(vehicle),
        logs=tuple(LogVar(n, u) for n, u in zip(LOG_NAMES, LOG_UNITS)),
        resolved={"kind": spec.kind, "pid": resolved},
    )


@controllers.register(
    "lpid", spec=DecoupledPIDControllerSpec, description="S0 decoupled linear PIDs per DOF"
)
def build_lpid(spec: DecoupledPIDControllerSpec, ctx: BuildContext) -> Block:
    return _build(spec, ctx, nonlinear=False)


@controllers.register(
    "nlpid", spec=NonlinearPIDControllerSpec, description="S0 decoupled nonlinear PIDs (fal, …)"
)
def build_nlpid(spec: DecoupledPIDControllerSpec, ctx: BuildContext) -> Block:
    return _build(spec, ctx, nonlinear=True)
