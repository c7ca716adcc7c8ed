"""The ``se3`` controller: geometric tracking on SE(3) (Lee, Leok & McClamroch, "Geometric
tracking control of a quadrotor UAV on SE(3)", CDC 2010, §III), with the differential-flatness
feed-forward of the desired body rates and angular accelerations from the reference's jerk
and snap (Mellinger & Kumar, "Minimum snap trajectory generation and control for
quadrotors", ICRA 2011, §III).

Lee et al. write the inertial frame z down and the thrust along −b₃; rotorlab's is z up with
the thrust along +b₃ (docs/conventions.md), so gravity and the thrust change sign together
and the laws read (e₃ = (0, 0, 1) up; the paper's equations with x ↦ (x, −y, −z)):

* position errors e_x = p − p_d, e_v = v − v_d;
* the force wanted F = −k_x e_x − k_v e_v + m g e₃ + m a_d (Lee's f R e₃ before projection;
  with ``gains_per_mass``, F = m (−k_x e_x − k_v e_v + g e₃ + a_d): RotorPy's form);
* the thrust f = F · R e₃ (Lee's f = −(…) · R e₃ in the paper's frame);
* the desired attitude b₃d = F / |F|, b₂d = b₃d × b₁c / |b₃d × b₁c| with
  b₁c = (cos ψ_d, sin ψ_d, 0), b₁d = b₂d × b₃d, R_d = [b₁d b₂d b₃d];
* the attitude errors e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨, e_Ω = Ω − Rᵀ R_d Ω_d, and the attitude
  error function Ψ = ½ tr(I − R_dᵀ R) ∈ [0, 2] (logged as ``se3_psi``);
* the moment M = −k_R e_R − k_Ω e_Ω + Ω × J Ω − J (Ω̂ Rᵀ R_d Ω_d − Rᵀ R_d Ω̇_d)
  (with ``gains_per_inertia``, the feedback part is J (−k_R e_R − k_Ω e_Ω): RotorPy's form);
* f and M through rotorlab's allocation (any N: M_layout's pseudo-inverse about the hover
  thrusts, clipped at the rotors' limits).

``feedforward``: ``"flatness"`` (default) — Ω_d and Ω̇_d of the attitude the reference itself
asks for: R_ff from the flat outputs' thrust direction a_d + g e₃ and the yaw ψ_d, its rates
and accelerations from the jerk, snap, ψ̇_d and ψ̈_d by differentiating the construction
above exactly (module text of :func:`flat_rates`), used in R_d's frame (Lee et al.
differentiate the commanded R_c itself, feedback terms included; the flat outputs' rates are
Mellinger & Kumar's, and what the controllers of RotorPy, Agilicious and the Crazyflie
firmware do: a stated deviation). ``"yaw-rate"`` — RotorPy's ``SE3Control`` exactly: Ω_d =
(0, 0, ψ̇_d) compared with Ω directly (e_Ω = Ω − Ω_d, no Rᵀ R_d), no angular-acceleration
terms. ``"none"``: Ω_d = Ω̇_d = 0.

Mellinger & Kumar's own body rates (p = −h_ω·y_B, q = h_ω·x_B, r = ψ̇ z_W·z_B) leave out a
term of r for this heading construction (Faessler et al., RA-L 2018, §III-B derive the exact
one); the exact derivative here equals their p and q and the exact r (tested against finite
differences of R_ff).

Rates: the force, R_d and the feed-forward at the outer tick (``rates.outer_hz``), the thrust
projection, attitude errors and moment at the inner tick (``rates.inner_hz``) from the held
F and R_d — a cascade as on a flight controller; with both rates equal it is the paper's one
law.

Controller state: ``[f [N], M (3) [N m], Ψ, F (3), R_d (9), Ω_d (3), Ω̇_d (3)]``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from rotorlab._jit import kernel, scratch
from rotorlab.actuators.allocation import allocate, pack_allocation
from rotorlab.blocks import Block, BlockSpec, BuildContext, LogVar, controllers

FloatArray = NDArray[np.float64]

# measurement and reference entries (rotorlab.conventions.MEASUREMENT / REFERENCE)
Y_P, Y_V, Y_RPY, Y_W = 0, 3, 6, 9
R_P, R_V, R_A, R_YAW, R_YAW_RATE, R_YAW_ACC, R_JERK, R_SNAP = 0, 3, 6, 9, 10, 11, 12, 15

# controller parameter record
CP_M, CP_G, CP_J = 0, 1, 2  # mass, gravity, J (9, row-major)
CP_KX, CP_KV, CP_KR, CP_KW = 11, 14, 17, 20  # gains (3 each)
CP_PER_MASS, CP_PER_INERTIA, CP_FF = 23, 24, 25
CP_ALLOC = 26
FF_NONE, FF_YAW_RATE, FF_FLATNESS = 0, 1, 2
FEEDFORWARD = {"none": FF_NONE, "yaw-rate": FF_YAW_RATE, "flatness": FF_FLATNESS}

# controller state
CS_F, CS_M, CS_PSI, CS_FW, CS_RD, CS_WD, CS_WDOT = 0, 1, 4, 5, 8, 17, 20
N_CS = 23
LOGS = (
    LogVar("se3_thrust", "N", "f = F · R e₃, the thrust asked for"),
    LogVar("se3_moment_x", "N m", "M_x"),
    LogVar("se3_moment_y", "N m", "M_y"),
    LogVar("se3_moment_z", "N m", "M_z"),
    LogVar("se3_psi", "1", "Ψ = ½ tr(I − R_dᵀ R), the attitude error function"),
)
TINY = 1e-9


V3 = tuple[float, float, float]


@kernel
def _dot(a: V3, b: V3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def _cross(a: V3, b: V3) -> V3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def _axpy(s: float, a: V3, b: V3) -> V3:
    """s a + b."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@kernel
def _normalised(v: V3, vd: V3, vdd: V3) -> tuple[V3, V3, V3, bool]:
    """u = v/|v| and its first two time derivatives from v's (module text of
    :func:`flat_rates`); False where |v| ≈ 0."""
    n = math.sqrt(_dot(v, v))
    if n < TINY:
        return v, vd, vdd, False
    k = 1.0 / n
    u = (v[0] * k, v[1] * k, v[2] * k)
    nd = _dot(u, vd)
    ud0 = _axpy(-nd, u, vd)
    ud = (ud0[0] * k, ud0[1] * k, ud0[2] * k)
    ndd = _dot(ud, vd) + _dot(u, vdd)
    a = _axpy(-ndd, u, vdd)
    b = _axpy(-2.0 * nd, ud, a)
    udd = (b[0] * k, b[1] * k, b[2] * k)
    return u, ud, udd, True


@kernel
def params_end(n: int) -> int:
    """Where this block's parameter record ends for N rotors (after its allocation record of
    1 + 7 N entries): a composing block (INDI) appends its own after it."""
    return CP_ALLOC + 1 + 7 * n


@kernel
def attitude_from(f: V3, yaw: float, rd: FloatArray, o: int) -> bool:
    """R_d = [b₁d b₂d b₃d] (row-major, at rd[o:o+9]) from the force wanted F and the heading
    ψ (module text); False (R_d left as it was) where F is zero or along b₁c."""
    zero = (0.0, 0.0, 0.0)
    b3, _, _, ok = _normalised(f, zero, zero)
    if not ok:
        return False
    b2, _, _, ok = _normalised(_cross(b3, (math.cos(yaw), math.sin(yaw), 0.0)), zero, zero)
    if not ok:
        return False
    b1 = _cross(b2, b3)
    for i in range(3):
        rd[o + 3 * i] = b1[i]
        rd[o + 3 * i + 1] = b2[i]
        rd[o + 3 * i + 2] = b3[i]
    return True


@kernel
def flat_rates(r: FloatArray, g: float, out: FloatArray) -> None:
    """The body rates Ω_ff and accelerations Ω̇_ff (out[0:3], out[3:6]) of the attitude R_ff
    the reference's flat outputs ask for (R_ff from t = a_d + g e₃ and ψ_d as in
    :func:`attitude_from`), from the jerk ṫ, snap ẗ, ψ̇_d and ψ̈_d, exactly.

    With f = |t|, z = t/f: ḟ = z·ṫ, ż = (ṫ − ḟ z)/f, f̈ = ż·ṫ + z·ẗ, z̈ = (ẗ − f̈ z − 2 ḟ ż)/f;
    the heading c = (cos ψ, sin ψ, 0) with ċ, c̈; w = z × c (ẇ, ẅ by the product rule), y = w/|w|
    (its derivatives as z's), x = y × z; then Ṙ = [ẋ ẏ ż] and Ω̂ = Rᵀ Ṙ: Ω = (z·ẏ, x·ż, y·ẋ),
    Ω̇ = (ż·ẏ + z·ÿ, ẋ·ż + x·z̈, ẏ·ẋ + y·ẍ). Zero where t is zero or along c."""
    for i in range(6):
        out[i] = 0.0
    t = (r[R_A], r[R_A + 1], r[R_A + 2] + g)
    td = (r[R_JERK], r[R_JERK + 1], r[R_JERK + 2])
    tdd = (r[R_SNAP], r[R_SNAP + 1], r[R_SNAP + 2])
    z, zd, zdd, ok = _normalised(t, td, tdd)
    if not ok:
        return
    psi, psid, psidd = r[R_YAW], r[R_YAW_RATE], r[R_YAW_ACC]
    cs, sn = math.cos(psi), math.sin(psi)
    c = (cs, sn, 0.0)
    cd = (-sn * psid, cs * psid, 0.0)
    cdd = (-cs * psid * psid - sn * psidd, -sn * psid * psid + cs * psidd, 0.0)
    w = _cross(z, c)
    wd = _axpy(1.0, _cross(zd, c), _cross(z, cd))
    wdd = _axpy(1.0, _cross(zdd, c), _axpy(2.0, _cross(zd, cd), _cross(z, cdd)))
    y, yd, ydd, ok = _normalised(w, wd, wdd)
    if not ok:
        return
    x = _cross(y, z)
    xd = _axpy(1.0, _cross(yd, z), _cross(y, zd))
    xdd = _axpy(1.0, _cross(ydd, z), _axpy(2.0, _cross(yd, zd), _cross(y, zdd)))
    out[0] = _dot(z, yd)
    out[1] = _dot(x, zd)
    out[2] = _dot(y, xd)
    out[3] = _dot(zd, yd) + _dot(z, ydd)
    out[4] = _dot(xd, zd) + _dot(x, zdd)
    out[5] = _dot(yd, xd) + _dot(y, xdd)


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """The outer tick: F, R_d and the feed-forward Ω_d, Ω̇_d, held for the inner ticks."""
    m, g = cp[CP_M], cp[CP_G]
    per_mass = cp[CP_PER_MASS] != 0.0
    for i in range(3):
        e_x = y[Y_P + i] - r[R_P + i]
        e_v = y[Y_V + i] - r[R_V + i]
        fb = -cp[CP_KX + i] * e_x - cp[CP_KV + i] * e_v
        ff = r[R_A + i] + (g if i == 2 else 0.0)
        cs[CS_FW + i] = m * (fb + ff) if per_mass else fb + m * ff
    attitude_from((cs[CS_FW], cs[CS_FW + 1], cs[CS_FW + 2]), r[R_YAW], cs, CS_RD)
    mode = int(cp[CP_FF])
    w = scratch(6, 6)
    if mode == FF_YAW_RATE:
        w[2] = r[R_YAW_RATE]
    elif mode == FF_FLATNESS:
        flat_rates(r, g, w)
    for i in range(6):
        cs[CS_WD + i] = w[i]
    return 0


@kernel
def rotation_of(y: FloatArray, R: FloatArray) -> None:
    """R = Rz(yaw) Ry(pitch) Rx(roll) from the measured angles into R (9, row-major):
    rotorlab's z-y'-x'', the rotation of rotorlab.math.rotations.rotmat_from_euler_k."""
    sg, cg = math.sin(y[Y_RPY]), math.cos(y[Y_RPY])
    sb, cb = math.sin(y[Y_RPY + 1]), math.cos(y[Y_RPY + 1])
    sa, ca = math.sin(y[Y_RPY + 2]), math.cos(y[Y_RPY + 2])
    R[0], R[1], R[2] = ca * cb, -sa * cg + ca * sb * sg, sa * sg + ca * sb * cg
    R[3], R[4], R[5] = sa * cb, ca * cg + sa * sb * sg, -ca * sg + sa * sb * cg
    R[6], R[7], R[8] = -sb, cb * sg, cb * cg


@kernel
def attitude_errors(
    y: FloatArray, cs: FloatArray, cp: FloatArray
) -> tuple[float, V3, V3, V3, float, V3]:
    """From the measurement and the held F, R_d, Ω_d, Ω̇_d: the thrust f = F · R e₃, e_R,
    e_Ω, the feed-forward angular acceleration a_ff = Rᵀ R_d Ω̇_d − Ω × Rᵀ R_d Ω_d (so that Lee's
    −J (Ω̂ Rᵀ R_d Ω_d − Rᵀ R_d Ω̇_d) = J a_ff; 0 in RotorPy's yaw-rate form, where
    e_Ω = Ω − Ω_d), Ψ and Ω (module text). Shared by :func:`inner` and the INDI inner loop
    (:mod:`rotorlab.control.indi`)."""
    R = scratch(9, 9)
    rotation_of(y, R)
    rd = CS_RD
    E = scratch(9, 9)  # R_dᵀ R
    for i in range(3):
        for j in range(3):
            E[3 * i + j] = cs[rd + i] * R[j] + cs[rd + 3 + i] * R[3 + j] + cs[rd + 6 + i] * R[6 + j]
    f = cs[CS_FW] * R[2] + cs[CS_FW + 1] * R[5] + cs[CS_FW + 2] * R[8]
    e_r = (0.5 * (E[7] - E[5]), 0.5 * (E[2] - E[6]), 0.5 * (E[3] - E[1]))
    psi = 0.5 * (3.0 - E[0] - E[4] - E[8])
    w = (y[Y_W], y[Y_W + 1], y[Y_W + 2])
    wd = (cs[CS_WD], cs[CS_WD + 1], cs[CS_WD + 2])
    wdd = (cs[CS_WDOT], cs[CS_WDOT + 1], cs[CS_WDOT + 2])
    a_ff = (0.0, 0.0, 0.0)
    if int(cp[CP_FF]) == FF_YAW_RATE:  # RotorPy: e_Ω = Ω − Ω_d, no angular-acceleration terms
        e_w = _axpy(-1.0, wd, w)
    else:  # Lee: e_Ω = Ω − Rᵀ R_d Ω_d and the angular acceleration's feed-forward
        wb = (_dot((E[0], E[3], E[6]), wd), _dot((E[1], E[4], E[7]), wd),
              _dot((E[2], E[5], E[8]), wd))  # fmt: skip
        ab = (_dot((E[0], E[3], E[6]), wdd), _dot((E[1], E[4], E[7]), wdd),
              _dot((E[2], E[5], E[8]), wdd))  # fmt: skip
        e_w = _axpy(-1.0, wb, w)
        q = _axpy(-1.0, ab, _cross(w, wb))
        a_ff = (-q[0], -q[1], -q[2])
    return f, e_r, e_w, a_ff, psi, w


@kernel
def j_at(cp: FloatArray, j: int, v: V3) -> V3:
    """J v with J row-major at cp[j:j + 9]."""
    return (_dot((cp[j], cp[j + 1], cp[j + 2]), v),
            _dot((cp[j + 3], cp[j + 4], cp[j + 5]), v),
            _dot((cp[j + 6], cp[j + 7], cp[j + 8]), v))  # fmt: skip


@kernel
def j_times(cp: FloatArray, v: V3) -> V3:
    """J v with J the record's inertia (row-major at CP_J)."""
    return j_at(cp, CP_J, v)


@kernel
def attitude_feedback(cp: FloatArray, e_r: V3, e_w: V3) -> V3:
    """−k_R e_R − k_Ω e_Ω per axis (an angular acceleration with gains_per_inertia, else a
    moment)."""
    return (
        -cp[CP_KR] * e_r[0] - cp[CP_KW] * e_w[0],
        -cp[CP_KR + 1] * e_r[1] - cp[CP_KW + 1] * e_w[1],
        -cp[CP_KR + 2] * e_r[2] - cp[CP_KW + 2] * e_w[2],
    )


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """The inner tick: f = F · R e₃, e_R, e_Ω, M (module text), allocated to the rotors."""
    f, e_r, e_w, a_ff, psi, w = attitude_errors(y, cs, cp)
    fb = attitude_feedback(cp, e_r, e_w)
    if cp[CP_PER_INERTIA] != 0.0:
        fb = j_times(cp, fb)
    gyro = _cross(w, j_times(cp, w))  # Ω × J Ω
    extra = j_times(cp, a_ff)
    cs[CS_F] = f
    for i in range(3):
        cs[CS_M + i] = fb[i] + gyro[i] + extra[i]
    cs[CS_PSI] = psi
    return allocate(f, cs[CS_M], cs[CS_M + 1], cs[CS_M + 2], cp, CP_ALLOC, cmd)


# ---------------------------------------------------------------------- the block
Gains = tuple[
    Annotated[float, Field(ge=0, allow_inf_nan=False)],
    Annotated[float, Field(ge=0, allow_inf_nan=False)],
    Annotated[float, Field(ge=0, allow_inf_nan=False)],
]

# RotorPy 3.0.0's SE3Control: the position gains of rotorpy/controllers/quadrotor_control.py
# (kp_pos, kd_pos, per unit mass), its attitude law per unit inertia and yaw-rate form; the
# attitude gains (kp_att, kd_att) from each vehicle's rotorpy/vehicles/*_params.py
_ROTORPY: dict[str, Any] = {
    "k_x": (6.5, 6.5, 15.0),
    "k_v": (4.0, 4.0, 9.0),
    "gains_per_mass": True,
    "gains_per_inertia": True,
    "feedforward": "yaw-rate",
}

PRESETS: dict[str, dict[str, Any]] = {
    "rotorpy-crazyflie": {**_ROTORPY, "k_R": (310.0, 310.0, 310.0), "k_omega": (57.0, 57.0, 57.0)},
    "rotorpy-hummingbird": {
        **_ROTORPY,
        "k_R": (544.0, 544.0, 544.0),
        "k_omega": (46.64, 46.64, 46.64),
    },
    # Lee, Leok & McClamroch 2010, §V (numerical example): k_x = 16, k_v = 5.6, k_R = 8.81,
    # k_Ω = 2.54 for m = 4.34 kg, J = diag(0.0820, 0.0845, 0.1377) kg m²
    "lee-2010": {
        "k_x": (16.0, 16.0, 16.0),
        "k_v": (5.6, 5.6, 5.6),
        "k_R": (8.81, 8.81, 8.81),
        "k_omega": (2.54, 2.54, 2.54),
        "gains_per_mass": False,
        "gains_per_inertia": False,
        "feedforward": "flatness",
    },
}


class SE3Spec(BlockSpec):
    """``[controller] kind = "se3"``: Lee et al. 2010's geometric controller (module text).

    Gains per axis (x, y, z of the world for k_x, k_v; of the body for k_R, k_Ω). Units:
    k_x [N/m], k_v [N s/m], or, with ``gains_per_mass``, [1/s²], [1/s] (multiplied by m);
    k_R [N m/rad], k_Ω [N m s/rad], or, with ``gains_per_inertia``, [1/s²], [1/s]
    (multiplied by J). A ``preset`` fills every gain and switch it names; keys given beside it
    win."""

    kind: str = "se3"
    preset: Literal["rotorpy-crazyflie", "rotorpy-hummingbird", "lee-2010"] | None = None
    """RotorPy's ``SE3Control`` gains for its Crazyflie or Hummingbird (its files, 3.0.0), or
    Lee et al.'s numerical example; unset: ``rotorpy-crazyflie``'s (mass- and inertia-scaled,
    so they suit any vehicle's size)."""
    k_x: Gains | None = None
    """Position gain (3) [N/m], or [1/s²] with gains_per_mass."""
    k_v: Gains | None = None
    """Velocity gain (3) [N s/m], or [1/s] with gains_per_mass."""
    k_R: Gains | None = None
    """Attitude gain (3) [N m/rad], or [1/s²] with gains_per_inertia."""
    k_omega: Gains | None = None
    """Body-rate gain (3) [N m s/rad], or [1/s] with gains_per_inertia."""
    gains_per_mass: bool | None = None
    """k_x, k_v are per unit mass (F = m (−k_x e_x − k_v e_v + g e₃ + a_d), RotorPy's)."""
    gains_per_inertia: bool | None = None
    """k_R, k_Ω are per unit inertia (the feedback moment J (−k_R e_R − k_Ω e_Ω), RotorPy's)."""
    feedforward: Literal["flatness", "yaw-rate", "none"] | None = None
    """Ω_d, Ω̇_d from the reference's jerk and snap (flatness), RotorPy's (0, 0, ψ̇_d), or none."""

    def resolved_gains(self) -> dict[str, Any]:
        """Every gain and switch, the preset's where not given."""
        base = dict(PRESETS[self.preset or "rotorpy-crazyflie"])
        if self.preset is None:
            base["feedforward"] = "flatness"
        for key in ("k_x", "k_v", "k_R", "k_omega", "gains_per_mass", "gains_per_inertia",
                    "feedforward"):  # fmt: skip
            value = getattr(self, key)
            if value is not None:
                base[key] = value
        return base


def pack_se3(spec: SE3Spec, vehicle: Any) -> FloatArray:
    """The parameter record of the controller for ``vehicle`` (its nominal model)."""
    g = spec.resolved_gains()
    alloc = pack_allocation(vehicle)
    cp = np.zeros(CP_ALLOC + len(alloc))
    cp[CP_M], cp[CP_G] = vehicle.mass_kg, vehicle.gravity_m_s2
    cp[CP_J : CP_J + 9] = np.asarray(vehicle.J, dtype=float).ravel()
    cp[CP_KX : CP_KX + 3] = g["k_x"]
    cp[CP_KV : CP_KV + 3] = g["k_v"]
    cp[CP_KR : CP_KR + 3] = g["k_R"]
    cp[CP_KW : CP_KW + 3] = g["k_omega"]
    cp[CP_PER_MASS] = float(g["gains_per_mass"])
    cp[CP_PER_INERTIA] = float(g["gains_per_inertia"])
    cp[CP_FF] = FEEDFORWARD[g["feedforward"]]
    cp[CP_ALLOC:] = alloc
    return cp


def initial_state(vehicle: Any, yaw: float = 0.0) -> FloatArray:
    """Hovering: f = mg, F = mg e₃, R_d level at ``yaw``."""
    cs = np.zeros(N_CS)
    cs[CS_F] = vehicle.weight_N
    cs[CS_FW + 2] = vehicle.weight_N
    cy, sy = math.cos(yaw), math.sin(yaw)
    cs[CS_RD : CS_RD + 9] = [cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0]
    return cs


def start_yaw(ctx: BuildContext, kind: str) -> float:
    """The reference's heading at t = 0 (the held R_d before the first outer tick); a plant
    that reports Euler rates instead of body rates is refused for ``kind``."""
    if ctx.plant == "malkow":
        raise ValueError(
            f"controller.kind: {kind} needs body rates in the measurement; plant.model = "
            "'malkow' reports Euler rates (use 'rigid-body', 'euler' or 'aboudonia')"
        )
    r0 = ctx.reference_at_0
    return float(r0[R_YAW]) if r0 is not None else 0.0


@controllers.register(
    "se3",
    spec=SE3Spec,
    description="geometric tracking on SE(3) (Lee et al. 2010) with flatness feed-forward",
)
def build(spec: SE3Spec, ctx: BuildContext) -> Block:
    yaw0 = start_yaw(ctx, spec.kind)
    return Block(
        kernels={"outer": outer, "inner": inner},
        params=pack_se3(spec, ctx.vehicle),
        state0=initial_state(ctx.vehicle, yaw0),
        logs=LOGS,
        resolved={"kind": spec.kind, **_plain(spec.resolved_gains())},
    )


def _plain(g: dict[str, Any]) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in g.items()}


__all__ = ["PRESETS", "SE3Spec", "attitude_from", "flat_rates", "inner", "outer", "pack_se3"]
