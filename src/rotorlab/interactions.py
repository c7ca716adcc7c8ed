"""What the vehicles of one world do to each other and what the ground does to them
(``[interactions]``): ground contact as a force, vehicle–vehicle collisions, downwash.

Every interaction is off by default and switched on per scenario; each is evaluated by
:func:`interact` once per physics step from every flying vehicle's true state at the step's
start, and added to that vehicle's disturbance input d (:data:`rotorlab.conventions.
DISTURBANCE`: wind, external force in the world frame, external torque in the body frame),
which the plant holds over the step as it holds the wind. The world driver (``run_worlds`` of
the loop template) calls it; the records it reads and writes are laid out here and nowhere
else (:data:`WP`, :data:`IP`, :data:`WR`).

**Ground contact** (``[interactions.contact]``; the ground is ``[world] ground_z_m``): a
vehicle whose contact point (the centre of mass lowered by ``height_m``) is below the ground
by δ > 0 gets the normal force F_n = max(0, k δ − c v_z) along +z, k = m (2π f)², c = 2 ζ m
(2π f) (the vehicle on its contact spring rings at f with damping ratio ζ; static sag
g / (2π f)²: 0.6 mm at the default 20 Hz), and the regularised Coulomb friction
F_t = −μ F_n v_t / √(|v_t|² + v_ε²) on its horizontal velocity v_t. The force acts at the
centre of mass (no torque: a tilted vehicle is not levelled by the ground). A vehicle that
reaches the ground faster than ``touchdown_speed_m_s`` stops as ``crashed``; slower, it
rests, takes off and lands. (Without contact, ``crashed`` stops any vehicle at the plane.)

**Collisions** (``[interactions.collisions]``): a sphere per vehicle, of radius
``radius_m`` (default: the farthest rotor's distance from the centre plus the propeller
radius ``vehicle.rotor_radius_m``). Two spheres that overlap collide: without a contact
response both vehicles stop as ``collided`` and the world's record names the first pair and
the time; with ``response = true`` they push each other apart with a spring–damper along the
line of centres, F = max(0, k δ − c v_n), k = μ_r (2π f)², c = 2 ζ μ_r (2π f) with μ_r the
pair's reduced mass — equal and opposite, so momentum is conserved — and fly on (each entry
into contact is counted).

**Downwash** (``[interactions.downwash] model``) on a vehicle a height Δz > 0 below another,
at horizontal distance r from its axis:

* ``gym-pybullet-drones``: the fit of gym-pybullet-drones (``BaseAviary._downwash``, after
  SiQi Zhou, UTIAS DSL): a force F_z = −α exp(−½ (r / β)²) with α = c₁ (r_p / 4Δz)²,
  β = c₂ Δz + c₃, c₁ = 2267.18, c₂ = 0.16, c₃ = −0.11 and r_p the upper vehicle's propeller
  radius [N with these constants]. Fitted for Crazyflies (r_p = 23 mm); β changes sign at
  Δz = −c₃/c₂ = 0.69 m, where the wake's width |β| vanishes (there the force is confined to
  r = 0): a feature of the fit, not of a wake, so read it as valid for Crazyflie-sized
  vehicles with Δz well away from 0.69 m. gym-pybullet-drones applies the force in the lower
  vehicle's body frame; here it is vertical in the world frame (the same at hover).
* ``jet``: the far-field round turbulent jet (Bauersfeld, Müller, Ziegler, Coletti,
  Scaramuzza, "Robotics meets fluid dynamics: a characterization of the induced airflow
  below a quadrotor as a turbulent jet", 2024, who found the far wake of a quadrotor a round
  turbulent jet; the jet's constants from Pope, "Turbulent Flows", 2000, §5.1): the upper
  vehicle's wake carries its thrust as momentum flux J = m g (hover), its centreline speed
  falls as u_c = B √(4J / πρ) / Δz with B = 5.8, capped at the fully developed slipstream's
  2 v_h = 2 √(J / 2ρA) (momentum theory, A the upper vehicle's total disc area N π r_p²), and
  its profile is Gaussian with the half-speed radius S Δz, S = 0.094:
  u = u_c exp(−ln 2 (r / S Δz)²). The lower vehicle sits in that downward **wind** (added to
  d's wind entries), so what it feels is its own aerodynamic model's answer to that wind
  (the drag of S3 eq. 9 through ``vehicle.drag_areas_m2``; none if the vehicle has no drag —
  the build warns). Valid in the far field, Δz ≳ 5 d, d = 2 √N r_p the diameter of a disc
  of the rotors' total area (0.46 m for a Crazyflie); nearer it is capped, not resolved.

**Ground effect** (``[interactions] ground_effect = true``): Cheeseman and Bennett (1955),
T_IGE / T_OGE = 1 / (1 − (R / 4z)²) with R the propeller radius and z the height above the
ground, added as (T_IGE / T_OGE − 1) m g along +z — the hover thrust standing in for the
thrust (the effect matters at take-off and landing, near hover); z is held at least R / 2
(the formula is singular at R / 4) and the effect left out above 20 R.

Only flying vehicles take part (one stopped or finished neither pushes nor is pushed).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from rotorlab._jit import exp, kernel
from rotorlab.conventions import MEASUREMENT
from rotorlab.references import follow_write
from rotorlab.status import COLLIDED, CRASHED
from rotorlab.vehicles.model import StrictModel, Vehicle

FloatArray = NDArray[np.float64]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]

DOWNWASH_MODELS = {"none": 0, "gym-pybullet-drones": 1, "jet": 2}
GPD = (2267.18, 0.16, -0.11)
"""gym-pybullet-drones' downwash constants c₁, c₂, c₃ (``BaseAviary``: DW_COEFF_1 … 3)."""
GROUND_EFFECT_REACH = 20.0
"""Ground effect is left out above this many rotor radii (there it is below 0.02 %)."""
JET_B, JET_S = 5.8, 0.094
"""The round jet's centreline decay constant B and spreading rate S (Pope 2000, §5.1)."""


class ContactSpec(StrictModel):
    """``[interactions.contact]``: the ground as a spring–damper with friction."""

    enabled: bool = False
    """On: the ground ``[world] ground_z_m`` pushes back (vehicles rest, take off, land)."""
    frequency_hz: Annotated[float, Field(gt=0, le=500, allow_inf_nan=False)] = 20.0
    """f: the vehicle on its contact spring rings at f [Hz] (k = m (2π f)²); keep 2π f h
    well below 1 (h the physics step: 0.13 at the defaults and 1 kHz)."""
    damping_ratio: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 1.0
    """ζ of the contact (c = 2 ζ m 2π f); 1: critically damped, no bounce."""
    friction: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 0.5
    """Coulomb friction coefficient μ [1]."""
    slip_speed_m_s: Positive = 0.01
    """v_ε: the friction's regularisation speed [m/s] (full friction above a few v_ε)."""
    touchdown_speed_m_s: Positive = 1.0
    """A vehicle reaching the ground faster than this [m/s] stops as ``crashed``."""
    height_m: NonNeg = 0.0
    """The centre of mass's height above the contact point when resting [m] (its legs)."""


class CollisionSpec(StrictModel):
    """``[interactions.collisions]``: a sphere per vehicle."""

    enabled: bool = False
    """On: overlapping spheres collide (and the world's record keeps the closest approach)."""
    radius_m: Positive | None = None
    """The sphere's radius [m] for every vehicle (default: each vehicle's farthest rotor
    distance + its propeller radius ``vehicle.rotor_radius_m``)."""
    response: bool = False
    """False: colliding vehicles stop as ``collided``; true: they bounce (spring–damper)."""
    frequency_hz: Annotated[float, Field(gt=0, le=500, allow_inf_nan=False)] = 50.0
    """The contact response's frequency f [Hz] (k = μ_r (2π f)², μ_r the reduced mass)."""
    damping_ratio: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 0.5
    """The contact response's damping ratio ζ."""


class DownwashSpec(StrictModel):
    """``[interactions.downwash]``: the wake of a vehicle on those below it."""

    model: Literal["none", "gym-pybullet-drones", "jet"] = "none"
    """none; ``gym-pybullet-drones`` (a force, the fit's constants); ``jet`` (a wind, the far
    field of a round turbulent jet) — the module text gives each formula and its range."""
    max_distance_m: Positive = 10.0
    """No downwash beyond this horizontal distance [m] (gym-pybullet-drones' 10 m)."""
    air_density_kg_m3: Positive = 1.225
    """ρ of the jet model [kg/m³]."""


class FormationSpec(StrictModel):
    """``[formation]`` of a world's vehicle (set per vehicle in ``[[vehicles]]``): fly at an
    offset from another vehicle instead of the own reference."""

    leader: str | None = None
    """The vehicle (a ``[[vehicles]]`` name) this one follows; unset: its own reference."""
    offset_m: tuple[
        Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)],
        Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)],
        Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)],
    ] = (0.0, 0.0, 0.0)
    """The follower's place in the leader's heading frame [m] (x along the leader's yaw,
    z up): its reference is p_L + R_z(ψ_L) offset with the leader's velocity and yaw, from
    the leader's measurement (its y_ctrl: the estimate with sensors on) at every outer tick."""
    neighbours: tuple[str, ...] = ()
    """Consensus instead of a leader: the vehicles (``[[vehicles]]`` names, at most
    :data:`MAX_NEIGHBOURS`) whose measurements this one's reference averages: p_ref =
    mean_j (p_j − slot_j) + slot, with their mean velocity, at every outer tick."""
    slot_m: tuple[
        Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)],
        Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)],
        Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)],
    ] = (0.0, 0.0, 0.0)
    """This vehicle's place in a consensus formation, world frame [m] (relative places are
    what the consensus holds; the formation as a whole is where the vehicles agree)."""


class InteractionsSpec(StrictModel):
    """``[interactions]``: what the ground and the vehicles of one world do to each other."""

    contact: ContactSpec = Field(default_factory=ContactSpec)
    collisions: CollisionSpec = Field(default_factory=CollisionSpec)
    downwash: DownwashSpec = Field(default_factory=DownwashSpec)
    ground_effect: bool = False
    """On: Cheeseman–Bennett's ground effect near ``[world] ground_z_m`` (module text)."""
    rate_hz: Positive | None = None
    """How often the interactions are evaluated (held between) [Hz]; unset: every physics
    step. A divisor of the physics rate that the outer rate divides (followers move at every
    outer tick); slower is faster to fly (each vehicle then flies several steps a call) and
    coarser (a contact spring's 2π f / rate_hz must stay well below 1)."""

    @property
    def active(self) -> bool:
        """Whether any interaction is on (a loop with none is today's loop)."""
        return (
            self.contact.enabled
            or self.collisions.enabled
            or self.downwash.model != "none"
            or self.ground_effect
        )


# ----------------------------------------------------------------------------- records
# the world's parameters (one row shared by every world of a batch)
(
    W_CONTACT, W_GROUND, W_FRICTION, W_SLIP, W_TOUCHDOWN, W_HEIGHT,
    W_COLLIDE, W_RESPONSE, W_DOWNWASH, W_DW_RANGE, W_RHO, W_R_OUTER, W_GROUND_EFFECT,
) = range(13)  # fmt: skip
N_WP = 13
# each vehicle's parameters (a row per vehicle)
I_MASS, I_RADIUS, I_ROTOR_R, I_AREA, I_K, I_C, I_WEIGHT, I_OMEGA_C, I_ZETA_C = range(9)
I_LEADER, I_OFF, I_FOLLOW_ROW = 9, 10, 13  # the leader's index (−1: none), offset (3), row
I_SLOT, I_YAW, I_N_NEIGH, I_NEIGH = 14, 17, 18, 19  # consensus: slot (3), yaw, count, indices
MAX_NEIGHBOURS = 8
N_IP = I_NEIGH + MAX_NEIGHBOURS
# each world's record: the closest approach (centre distance), its time and pair; the
# collisions (entries into contact), the first one's time and pair; then a flag per vehicle
# (in contact with another at the last step)
R_MIN_SEP, R_MIN_T, R_MIN_I, R_MIN_J, R_COLLISIONS, R_FIRST_T, R_FIRST_I, R_FIRST_J = range(8)
N_WR_HEAD = 8
RECORD_NAMES = (
    ("min_separation_m", "m", "the closest approach of two vehicles' centres"),
    ("min_separation_time_s", "s", "when it happened"),
    ("min_separation_a", "1", "the first vehicle of that pair (index)"),
    ("min_separation_b", "1", "the second vehicle of that pair (index)"),
    ("collisions", "count", "entries of a vehicle into another's sphere"),
    ("first_collision_time_s", "s", "the first collision's time (NaN: none)"),
    ("first_collision_a", "1", "the first collision's first vehicle (−1: none)"),
    ("first_collision_b", "1", "the first collision's second vehicle (−1: none)"),
)
"""The world record's entries: (name, unit, meaning)."""

Y_X, Y_Y, Y_Z = (MEASUREMENT.index(n) for n in ("p_W_x", "p_W_y", "p_W_z"))
Y_VX, Y_VY, Y_VZ = (MEASUREMENT.index(n) for n in ("v_W_x", "v_W_y", "v_W_z"))
Y_YAW = MEASUREMENT.index("yaw")
D_WIND_Z, D_FX, D_FY, D_FZ = 2, 3, 4, 5  # rotorlab.conventions.DISTURBANCE


def collision_radius(v: Vehicle) -> float:
    """The default sphere radius: the farthest rotor's distance + the propeller radius."""
    arm = max(math.hypot(x, y) for x, y in zip(v.rotor_x_m, v.rotor_y_m, strict=True))
    return arm + (v.rotor_radius_m or 0.0)


def world_params(spec: InteractionsSpec, ground_z: float | None, r_outer: int = 1) -> FloatArray:
    """The world's parameter row (:data:`N_WP`); ``r_outer`` physics steps per outer tick."""
    c, k, d = spec.contact, spec.collisions, spec.downwash
    wp = np.zeros(N_WP)
    wp[W_CONTACT] = float(c.enabled)
    wp[W_GROUND] = -math.inf if ground_z is None else ground_z
    wp[W_FRICTION] = c.friction
    wp[W_SLIP] = c.slip_speed_m_s
    wp[W_TOUCHDOWN] = c.touchdown_speed_m_s
    wp[W_HEIGHT] = c.height_m
    wp[W_COLLIDE] = float(k.enabled)
    wp[W_RESPONSE] = float(k.response)
    wp[W_DOWNWASH] = DOWNWASH_MODELS[d.model]
    wp[W_DW_RANGE] = d.max_distance_m
    wp[W_RHO] = d.air_density_kg_m3
    wp[W_R_OUTER] = r_outer
    wp[W_GROUND_EFFECT] = float(spec.ground_effect)
    return wp


def vehicle_params(spec: InteractionsSpec, v: Vehicle) -> FloatArray:
    """One vehicle's parameter row (:data:`N_IP`)."""
    c, k = spec.contact, spec.collisions
    w = 2.0 * math.pi * c.frequency_hz
    ip = np.zeros(N_IP)
    ip[I_MASS] = v.mass_kg
    ip[I_RADIUS] = k.radius_m if k.radius_m is not None else collision_radius(v)
    ip[I_ROTOR_R] = v.rotor_radius_m or 0.0
    ip[I_AREA] = v.n_rotors * math.pi * (v.rotor_radius_m or 0.0) ** 2
    ip[I_K] = v.mass_kg * w * w
    ip[I_C] = 2.0 * c.damping_ratio * v.mass_kg * w
    ip[I_WEIGHT] = v.mass_kg * v.gravity_m_s2
    ip[I_OMEGA_C] = 2.0 * math.pi * k.frequency_hz
    ip[I_ZETA_C] = k.damping_ratio
    ip[I_LEADER] = -1.0
    return ip


def world_record(m: int, worlds: int) -> FloatArray:
    """Fresh world records (worlds, 8 + m): no approach yet (+inf), no collision."""
    wr = np.zeros((worlds, N_WR_HEAD + m))
    wr[:, R_MIN_SEP] = math.inf
    wr[:, R_MIN_T] = math.nan
    wr[:, (R_MIN_I, R_MIN_J, R_FIRST_I, R_FIRST_J)] = -1.0
    wr[:, R_FIRST_T] = math.nan
    return wr


# ----------------------------------------------------------------------------- kernels
@kernel
def agree(ycs: FloatArray, ip: FloatArray, j: int, rp: FloatArray, t: float) -> None:
    """Vehicle j's consensus reference: mean over its neighbours n of (p_n − slot_n) + slot_j
    with their mean velocity and its own yaw (:func:`rotorlab.references.follow_write`)."""
    p = np.zeros(3)
    v = np.zeros(3)
    count = int(ip[j, I_N_NEIGH])
    for q in range(count):
        n = int(ip[j, I_NEIGH + q])
        for i in range(3):
            p[i] += ycs[n, Y_X + i] - ip[n, I_SLOT + i]
            v[i] += ycs[n, Y_VX + i]
    for i in range(3):
        p[i] = p[i] / count + ip[j, I_SLOT + i]
        v[i] /= count
    follow_write(rp, int(ip[j, I_FOLLOW_ROW]), p, ip[j, I_YAW], v, t)


@kernel
def follow(yc: FloatArray, off: FloatArray, rp: FloatArray, row: int, t: float) -> None:
    """A follower's reference from its leader's measurement ``yc``: p_L + R_z(ψ_L) offset,
    the leader's velocity and yaw (:func:`rotorlab.references.follow_write`)."""
    yaw = yc[Y_YAW]
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.empty(3)
    v = np.empty(3)
    p[0] = yc[Y_X] + c * off[0] - s * off[1]
    p[1] = yc[Y_Y] + s * off[0] + c * off[1]
    p[2] = yc[Y_Z] + off[2]
    v[0], v[1], v[2] = yc[Y_VX], yc[Y_VY], yc[Y_VZ]
    follow_write(rp, row, p, yaw, v, t)


@kernel
def ground_effect(height: float, rotor_r: float, weight: float) -> float:
    """Cheeseman–Bennett's extra lift [N] at ``height`` above the ground: (T_IGE / T_OGE − 1)
    times the hover thrust ``weight``, T_IGE / T_OGE = 1 / (1 − (R / 4z)²), with z held at
    least R / 2 (the formula is singular at R / 4; at R / 2 the ratio is 4/3)."""
    if rotor_r <= 0.0 or height > GROUND_EFFECT_REACH * rotor_r:
        return 0.0
    z = height if height > 0.5 * rotor_r else 0.5 * rotor_r
    q = rotor_r / (4.0 * z)
    return weight * (1.0 / (1.0 - q * q) - 1.0)


GATE = 1.0 + 1e-12
"""A pair's squared-distance tests pass a little more than the exact ones (which follow on
the square root): rounding in x² can then never hide a pair the exact test would take."""

EXP_ZERO = -746.0
"""Below this, exp(x) is exactly 0.0 in binary64 (it underflows past half the smallest
subnormal, 4.9e-324, at x ≈ −745.13): a wake's Gaussian there needs no call."""


@kernel
def gauss(x: float) -> float:
    """exp(x) for x ≤ 0, without the call where it is exactly 0.0 (:data:`EXP_ZERO`): the
    same bits, and a sparse world's far pairs cost a comparison (the wakes' exp was a quarter
    of a 16-vehicle world's time; the call itself skips glibc's compatibility wrapper,
    :func:`rotorlab._jit.exp`)."""
    return 0.0 if x < EXP_ZERO else exp(x)


@kernel
def gpd_terms(dz: float, r: float, rotor_r: float) -> tuple[float, float]:
    """gym-pybullet-drones' downwash force at Δz > 0 below, r off axis, as (c, x): the force
    [N] (≤ 0, along z) is c exp(x) (x = −inf: none)."""
    a = GPD[0] * (rotor_r / (4.0 * dz)) ** 2
    b = GPD[1] * dz + GPD[2]
    if b == 0.0:
        return -a, 0.0 if r == 0.0 else -math.inf
    return -a, -0.5 * (r / b) ** 2


@kernel
def jet_terms(dz: float, r: float, thrust: float, area: float, rho: float) -> tuple[float, float]:
    """The round jet's downward speed at Δz > 0 below its source, r off axis, as (u_c, x):
    the speed [m/s] (≥ 0) is u_c exp(x)."""
    uc = JET_B * math.sqrt(4.0 * thrust / (math.pi * rho)) / dz
    cap = 2.0 * math.sqrt(thrust / (2.0 * rho * area)) if area > 0.0 else math.inf
    if uc > cap:
        uc = cap
    half = JET_S * dz
    return uc, -math.log(2.0) * (r / half) ** 2


@kernel
def interact(
    t: float,
    k: int,
    ys: FloatArray,
    ycs: FloatArray,
    alive: NDArray[np.bool_],
    ip: FloatArray,
    wp: FloatArray,
    iw: FloatArray,
    st: NDArray[np.int64],
    wr: FloatArray,
    rps: FloatArray,
    wk: FloatArray | None = None,
) -> None:
    """One world's interactions at step k, time t (module text): from the vehicles' true
    outputs ``ys`` (m, N_Y), their measurements ``ycs`` (m, N_YC) and which fly (``alive``),
    each vehicle's share of d into ``iw`` (m, 9), a stop it causes into ``st`` (0: none), the
    world's record ``wr`` updated, and at outer ticks each follower's reference in ``rps``
    (m, ·: the vehicles' reference records) moved to its place by its leader. ``wk``: a
    work array of at least (m (m − 1) / 2, 3) for the wakes (the world driver's, made once;
    None: made here).

    The wakes' exponentials are taken after the pair loop, in a loop of their own: called
    inside it, each exp made LLVM save and restore the pair loop's registers around the call
    (~25 loads and stores per pair in the machine code). The pairs' terms (c exp x) are
    added in pair order, after the loop, as before; only a collision's contact response,
    added in the loop, now precedes the wakes in a vehicle's sum.
    """
    m = ys.shape[0]
    if wk is None:
        wk = np.zeros((max(1, m * (m - 1) // 2), 3))
    if k % int(wp[W_R_OUTER]) == 0:
        for j in range(m):
            if not alive[j]:
                continue
            lead = int(ip[j, I_LEADER])
            if lead >= 0:
                follow(ycs[lead], ip[j, I_OFF : I_OFF + 3], rps[j], int(ip[j, I_FOLLOW_ROW]), t)
            elif ip[j, I_N_NEIGH] > 0:
                agree(ycs, ip, j, rps[j], t)
    for j in range(m):
        st[j] = 0
        for i in range(iw.shape[1]):
            iw[j, i] = 0.0
    if wp[W_CONTACT] != 0.0:
        ground, mu, slip = wp[W_GROUND], wp[W_FRICTION], wp[W_SLIP]
        for j in range(m):
            if not alive[j]:
                continue
            depth = ground - (ys[j, Y_Z] - wp[W_HEIGHT])
            if depth <= 0.0:
                continue
            vz = ys[j, Y_VZ]
            if -vz > wp[W_TOUCHDOWN]:
                st[j] = CRASHED
                continue
            fn = ip[j, I_K] * depth - ip[j, I_C] * vz
            if fn <= 0.0:
                continue
            vx, vy = ys[j, Y_VX], ys[j, Y_VY]
            g = mu * fn / math.sqrt(vx * vx + vy * vy + slip * slip)
            iw[j, D_FX] -= g * vx
            iw[j, D_FY] -= g * vy
            iw[j, D_FZ] += fn
    if wp[W_GROUND_EFFECT] != 0.0 and wp[W_GROUND] > -math.inf:
        for j in range(m):
            if alive[j]:
                iw[j, D_FZ] += ground_effect(
                    ys[j, Y_Z] - wp[W_GROUND], ip[j, I_ROTOR_R], ip[j, I_WEIGHT]
                )
    collide, dw = wp[W_COLLIDE] != 0.0, int(wp[W_DOWNWASH])
    dw_range = wp[W_DW_RANGE]
    range2 = dw_range * dw_range * GATE
    # the closest approach held in a local while the pairs run (written back below): a store
    # into wr inside the loop made every pair reload it and the vehicles' positions
    best = wr[R_MIN_SEP]
    best2 = best * best * GATE
    n_wake = 0  # wakes to add (wk)
    for a in range(m):
        if not alive[a]:
            continue
        xa, ya, za = ys[a, Y_X], ys[a, Y_Y], ys[a, Y_Z]
        ra = ip[a, I_RADIUS]
        for b in range(a + 1, m):
            if not alive[b]:
                continue
            dx = xa - ys[b, Y_X]
            dy = ya - ys[b, Y_Y]
            dz = za - ys[b, Y_Z]
            h2 = dx * dx + dy * dy
            d2 = h2 + dz * dz
            reach = ra + ip[b, I_RADIUS]
            near = collide and d2 < reach * reach * GATE
            if d2 < best2 or near:  # the square root only where it is used
                dist = math.sqrt(d2)
                if dist < best:
                    best = dist
                    best2 = d2 * GATE
                    wr[R_MIN_SEP] = dist
                    wr[R_MIN_T] = t
                    wr[R_MIN_I] = a
                    wr[R_MIN_J] = b
            if near:
                dist = math.sqrt(d2)
                if dist < reach:
                    new = wr[N_WR_HEAD + a] == 0.0 or wr[N_WR_HEAD + b] == 0.0
                    if new:
                        wr[R_COLLISIONS] += 1.0
                        if wr[R_FIRST_I] < 0.0:
                            wr[R_FIRST_T] = t
                            wr[R_FIRST_I] = a
                            wr[R_FIRST_J] = b
                    wr[N_WR_HEAD + a] = 2.0  # in contact this step (aged below)
                    wr[N_WR_HEAD + b] = 2.0
                    if wp[W_RESPONSE] == 0.0:
                        st[a] = COLLIDED
                        st[b] = COLLIDED
                    elif dist > 0.0:
                        nx, ny, nz = dx / dist, dy / dist, dz / dist
                        vn = (
                            (ys[a, Y_VX] - ys[b, Y_VX]) * nx
                            + (ys[a, Y_VY] - ys[b, Y_VY]) * ny
                            + (ys[a, Y_VZ] - ys[b, Y_VZ]) * nz
                        )
                        mr = ip[a, I_MASS] * ip[b, I_MASS] / (ip[a, I_MASS] + ip[b, I_MASS])
                        w = 0.5 * (ip[a, I_OMEGA_C] + ip[b, I_OMEGA_C])
                        z = 0.5 * (ip[a, I_ZETA_C] + ip[b, I_ZETA_C])
                        f = mr * w * w * (reach - dist) - 2.0 * z * mr * w * vn
                        if f > 0.0:
                            iw[a, D_FX] += f * nx
                            iw[a, D_FY] += f * ny
                            iw[a, D_FZ] += f * nz
                            iw[b, D_FX] -= f * nx
                            iw[b, D_FY] -= f * ny
                            iw[b, D_FZ] -= f * nz
            if dw != 0 and dz != 0.0 and h2 < range2:
                up, low = (a, b) if dz > 0.0 else (b, a)
                h = abs(dz)
                r = math.sqrt(h2)
                if r < dw_range:
                    if dw == 1:
                        c, x = gpd_terms(h, r, ip[up, I_ROTOR_R])
                    else:
                        c, x = jet_terms(h, r, ip[up, I_WEIGHT], ip[up, I_AREA], wp[W_RHO])
                    if x >= EXP_ZERO:  # else exactly 0 (gauss)
                        wk[n_wake, 0] = low
                        wk[n_wake, 1] = c
                        wk[n_wake, 2] = x
                        n_wake += 1
    for q in range(n_wake):  # the wakes' exponentials, in a loop of their own (docstring)
        wk[q, 2] = exp(wk[q, 2])
    # added in pair order and rounded as when each pair added its own: gym-pybullet-drones'
    # force c e^x rounded, then added to the vehicle's force (its own loop: in one statement
    # LLVM fuses the product into the sum); the jet's speed taken from the vehicle's wind in
    # one fused multiply-add
    if dw == 1:
        for q in range(n_wake):
            wk[q, 2] = wk[q, 1] * wk[q, 2]
        for q in range(n_wake):
            iw[int(wk[q, 0]), D_FZ] += wk[q, 2]
    else:
        for q in range(n_wake):
            iw[int(wk[q, 0]), D_WIND_Z] -= wk[q, 1] * wk[q, 2]
    for j in range(m):  # contact flags: 2 this step → 1; 1 (not renewed) → 0
        f = wr[N_WR_HEAD + j]
        wr[N_WR_HEAD + j] = 1.0 if f == 2.0 else 0.0
