"""Aboudonia et al. (S3): feedback linearisation with dynamic extension + disturbance observer.

The controller inverts S3's own model (eq. 24: its eq. 5, 7 and the heading kinematics of
eq. 2 linearised about ψ_o). On the literal S3 plant (``plant.model = "aboudonia"``) the
measurement vector is S3's state ``[x, y, z, ẋ, ẏ, ż, φ, θ, ψ, p, q, r]``; on rotorlab's
physically consistent plants (rigid body, Euler model) :func:`s3_view` maps the measurement
and the reference into S3's frame (x, y negated, attitude in the x-y′-z″ sequence of eq. 2),
in which S3's equations hold for a real rigid body.

* **Dynamic extension** (S3 eq. 23, 28): the thrust U1 and its rate U̇1 are controller states;
  the input is ``u = [Ü1, U2, U3, U4]``. U1 is integrated exactly over each controller period
  with Ü1 held (U1 += U̇1 Δt + ½ Ü1 Δt², U̇1 += Ü1 Δt). *Erratum/gap:* S3 starts "all other
  states at zero", which makes β singular (eq. 44 at U1 = 0); rotorlab starts at U1 = m g,
  U̇1 = 0 (docs/sources.md).
* **New state** w = h(x) (S3 eq. 34–35): position, velocity, nominal acceleration and jerk per
  axis, then ψ and r. With p_n = c_ψo p − s_ψo q, q_n = s_ψo p + c_ψo q (eq. 26), φ̇ ≈ p_n,
  θ̇ ≈ q_n (eq. 24):
  w3 = −sθ U1/m, w4 = −q_n cθ U1/m − sθ U̇1/m;
  w7 = sφ cθ U1/m, w8 = (p_n cφ cθ − q_n sφ sθ) U1/m + sφ cθ U̇1/m;
  w11 = cφ cθ U1/m − g, w12 = −(p_n sφ cθ + q_n cφ sθ) U1/m + cφ cθ U̇1/m.
* **α(x), β(x)** of S3 eq. (37)–(38). *Erratum:* α_x's second term is −2 q_n cθ U̇1/m (the
  print has U1). det β = cθ U1²/(m³ I_x I_y I_z) (eq. 44).
* **Singularity guard**: the run stops with status CONTROLLER_SINGULAR when cθ < min_cos_theta
  or U1 < min_thrust_ratio · m g, instead of dividing by a nearly singular β.
* **Linear state feedback** (S3 eq. 53–56): v = −K w + B_r r as printed (the reference enters
  only through B_r = diag(k_x0, k_y0, k_z0, k_ψ0)), or with ``feedforward = "full"``
  v = −K (w − w_r) + r⁽⁴⁾ with w_r = [r, ṙ, r̈, r⃛] per axis and [ψ_d, ψ̇_d] (ψ̈_d added).
  Gains: the paper's k0…k3 = 625, 500, 150, 20 (poles (s + 5)⁴, eq. 75) and k_ψ = 1, 2; or
  poles given in the scenario.
* **Disturbance observer** (S3 eq. 58–66): d̂ = z + L w, ż = −L B_d z − L(A w + B v + B_d L w)
  with L = L_d B_d⁺ (eq. 65). B_d's columns are unit vectors, so B_d⁺ = B_dᵀ, L B_d = L_d and
  the observer is 11 decoupled first-order filters; each is advanced by its exact
  zero-order-hold solution over the controller period. The observer always runs (its estimate
  is logged); ``dob = true`` feeds it back through K_d of eq. (72):
  v = −K w + B_r r − K_d d̂ (eq. 68).
* **Mixing**: [U1, U2, U3, U4] → rotor thrusts by the vehicle's M_layout⁻¹ (= S3 eq. 19 for the
  ``aboudonia`` preset), clipped to the thrust limits (the rotor-speed motors clip Ω likewise,
  the inverse of eq. 8).

Kernel layouts: ``CP_*`` (parameters) and ``CS_*`` (state). The first ``len(LOG_NAMES)`` state
entries — U1, U̇1, d̂ (11), v (4) — are logged by the engine. The work arrays of one call
(S3's state and reference, w, α, β, u) are :func:`rotorlab._jit.scratch` arrays on the
loop's stack: no allocation per call, and LLVM keeps them in registers (measured +22 % on the
FL + DOB loop against work arrays at the end of the controller state, which it must assume
any store may change; +4 % more from taking the guard's cos θ from the attitude terms).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import helper, kernel, scratch
from rotorlab.actuators.allocation import allocate, pack_allocation
from rotorlab.blocks import Block, BlockSpec, BuildContext, LogVar, controllers
from rotorlab.conventions import REFERENCE
from rotorlab.math.rotations import rotmat_from_euler_k, xyz_angles_from_rotmat_k
from rotorlab.plants import ABOUDONIA, EULER, MALKOW, RIGID_BODY
from rotorlab.references import REF_SIZE
from rotorlab.status import CONTROLLER_SINGULAR
from rotorlab.vehicles.model import StrictModel, Vehicle

FloatArray = NDArray[np.float64]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NegPole = Annotated[float, Field(lt=0, allow_inf_nan=False)]

# ------------------------------------------------------------------ parameter layout
CP_MASS, CP_G, CP_IX, CP_IY, CP_IZ, CP_DT = 0, 1, 2, 3, 4, 5
CP_CPSI0, CP_SPSI0 = 6, 7
CP_K = 8  # K_x (4), K_y (4), K_z (4), K_ψ (2): [k0, k1, (k2, k3)]
CP_DOB = 22  # 1: compensate with K_d d̂ (eq. 68)
CP_FF = 23  # 0: B_r r as printed; 1: full derivative feed-forward
CP_MIN_COS, CP_MIN_U1 = 24, 25
CP_LD = 26  # 11 observer gains L_d [1/s]
CP_KD = 37  # K_d (4 × 11, row-major), eq. (72)
CP_FRAME = 81  # 0: y is S3's state (literal plant); 1: rotorlab's measurement (rigid body)
CP_DECAY = 82  # 11 observer decay factors e^(−L_d dt) of the exact ZOH (eq. 62), from CP_LD
CP_ALLOC = 93  # allocation record (M_layout⁻¹)

CS_U1, CS_U1D = 0, 1
CS_DHAT = 2  # 11 disturbance estimates, order of eq. (47)
CS_V = 13  # 4 new inputs v
CS_U = 17  # 4 [U1, U2, U3, U4] sent to the mixer
CS_Z = 21  # 11 observer states z (eq. 61)
CS_INIT = 32
CS_U1DD = 33  # Ü1 of the last call
CS_SIZE = 34

LOG_NAMES = (
    "U1",
    "U1_dot",
    "dhat_x2",
    "dhat_x3",
    "dhat_x4",
    "dhat_y2",
    "dhat_y3",
    "dhat_y4",
    "dhat_z2",
    "dhat_z3",
    "dhat_z4",
    "dhat_psi",
    "dhat_r",
    "v_x",
    "v_y",
    "v_z",
    "v_psi",
)
LOG_UNITS = (
    "N",
    "N/s",
    "m/s2",
    "m/s3",
    "m/s4",
    "m/s2",
    "m/s3",
    "m/s4",
    "m/s2",
    "m/s3",
    "m/s4",
    "rad/s",
    "rad/s2",
    "m/s4",
    "m/s4",
    "m/s4",
    "rad/s2",
)
W_SEL = (1, 2, 3, 5, 6, 7, 9, 10, 11, 12, 13)
"""0-based rows of w that the disturbances enter (the columns e2, e3, e4, … e14 of B_d, eq. 50)."""


# ------------------------------------------------------------------ model pieces
@helper
def _attitude_terms(
    y: FloatArray, cpo: float, spo: float
) -> tuple[float, float, float, float, float, float]:
    """cφ, sφ, cθ, sθ and p_n, q_n of S3 eq. (26): what w = h(x) and α, β are built from."""
    ph, th = y[6], y[7]
    pn = cpo * y[9] - spo * y[10]
    qn = spo * y[9] + cpo * y[10]
    return math.cos(ph), math.sin(ph), math.cos(th), math.sin(th), pn, qn


Attitude = tuple[float, float, float, float, float, float]


@helper
def transformed_state(
    y: FloatArray, att: Attitude, U1: float, U1d: float, m: float, g: float, w: FloatArray
) -> None:
    """w = h(x) of S3 eq. (35) (module docstring) from S3's state ``y``, its attitude terms
    ``att`` = :func:`_attitude_terms` (computed once per call of the controller: four
    trigonometric calls) and U1, U̇1."""
    cph, sph, cth, sth, pn, qn = att
    a = U1 / m
    ad = U1d / m
    w[0], w[1] = y[0], y[3]
    w[2] = -sth * a
    w[3] = -qn * cth * a - sth * ad
    w[4], w[5] = y[1], y[4]
    w[6] = sph * cth * a
    w[7] = (pn * cph * cth - qn * sph * sth) * a + sph * cth * ad
    w[8], w[9] = y[2], y[5]
    w[10] = cph * cth * a - g
    w[11] = -(pn * sph * cth + qn * cph * sth) * a + cph * cth * ad
    w[12], w[13] = y[8], y[11]


@helper
def alpha_beta(
    att: Attitude,
    U1: float,
    U1d: float,
    m: float,
    Ix: float,
    Iy: float,
    Iz: float,
    cpo: float,
    spo: float,
    alpha: FloatArray,
    beta: FloatArray,
) -> None:
    """α(x) (4) and β(x) (4×4, row-major in 16 entries: β_ij = beta[4 i + j]) of S3 eq.
    (37)–(38), α_x corrected (module docstring), from the attitude terms ``att`` =
    :func:`_attitude_terms`."""
    cph, sph, cth, sth, pn, qn = att
    a = U1 / m
    ad = U1d / m
    s2 = pn * pn + qn * qn
    alpha[0] = qn * qn * sth * a - 2.0 * qn * cth * ad  # erratum: U̇1, not U1
    alpha[1] = (
        -s2 * sph * cth * a
        - 2.0 * pn * qn * cph * sth * a
        + 2.0 * (pn * cph * cth - qn * sph * sth) * ad
    )
    alpha[2] = (
        -s2 * cph * cth * a
        + 2.0 * pn * qn * sph * sth * a
        - 2.0 * (pn * sph * cth + qn * cph * sth) * ad
    )
    alpha[3] = 0.0
    for i in range(16):
        beta[i] = 0.0
    beta[0] = -sth / m
    beta[1] = -spo * cth * a / Ix
    beta[2] = -cpo * cth * a / Iy
    beta[4] = sph * cth / m
    beta[5] = (cpo * cph * cth - spo * sph * sth) * a / Ix
    beta[6] = -(spo * cph * cth + cpo * sph * sth) * a / Iy
    beta[8] = cph * cth / m
    beta[9] = -(cpo * sph * cth + spo * cph * sth) * a / Ix
    beta[10] = (spo * sph * cth - cpo * cph * sth) * a / Iy
    beta[15] = 1.0 / Iz


@helper
def _solve3(beta: FloatArray, b0: float, b1: float, b2: float, out: FloatArray) -> None:
    """out[0:3] = β[0:3, 0:3]⁻¹ b by Cramer's rule (the guard keeps det β away from 0); β
    row-major in 16 entries as :func:`alpha_beta` writes it."""
    a00, a01, a02 = beta[0], beta[1], beta[2]
    a10, a11, a12 = beta[4], beta[5], beta[6]
    a20, a21, a22 = beta[8], beta[9], beta[10]
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    out[0] = (b0 * c00 + b1 * (a02 * a21 - a01 * a22) + b2 * (a01 * a12 - a02 * a11)) / det
    out[1] = (b0 * c01 + b1 * (a00 * a22 - a02 * a20) + b2 * (a02 * a10 - a00 * a12)) / det
    out[2] = (b0 * c02 + b1 * (a01 * a20 - a00 * a21) + b2 * (a00 * a11 - a01 * a10)) / det


@helper
def s3_view(
    y: FloatArray, r: FloatArray, ys: FloatArray, rs: FloatArray, R: FloatArray, ang: FloatArray
) -> None:
    """rotorlab's measurement ``y`` and reference ``r`` as S3's state and reference.

    S3's kinematics (eq. 2) are those of R_WB = Rx(φ) Ry(θ) Rz(ψ), whose thrust axis is
    [sθ, −sφ cθ, cφ cθ]; S3's eq. (5) has [−sθ, sφ cθ, cφ cθ] (its mirrored conventions,
    docs/sources.md). Both hold for a physical rigid body with x_S3 = −x, y_S3 = −y: positions,
    velocities and the reference's x, y chains are negated, the attitude is re-expressed in the
    x-y′-z″ sequence, body rates are unchanged. ``R`` (3×3) and ``ang`` (3) are work arrays.
    """
    rotmat_from_euler_k(y[6:9], R)
    xyz_angles_from_rotmat_k(R, ang)
    ys[0], ys[1], ys[2] = -y[0], -y[1], y[2]
    ys[3], ys[4], ys[5] = -y[3], -y[4], y[5]
    ys[6], ys[7], ys[8] = ang[0], ang[1], ang[2]
    ys[9], ys[10], ys[11] = y[9], y[10], y[11]
    for i in range(r.shape[0]):
        rs[i] = r[i]
    for i in (0, 1, 3, 4, 6, 7, 12, 13, 15, 16):
        rs[i] = -r[i]


# ------------------------------------------------------------------ kernels
@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """The whole controller at the outer rate: guard, w, v (53/68), DOB update, u (32), U1."""
    m, g = cp[CP_MASS], cp[CP_G]
    Ix, Iy, Iz = cp[CP_IX], cp[CP_IY], cp[CP_IZ]
    dt = cp[CP_DT]
    cpo, spo = cp[CP_CPSI0], cp[CP_SPSI0]
    if cs[CS_INIT] != 0.0:
        # dynamic extension: U1, U̇1 advanced over the last period with its Ü1 held
        ddu = cs[CS_U1DD]
        cs[CS_U1] = cs[CS_U1] + cs[CS_U1D] * dt + 0.5 * ddu * dt * dt
        cs[CS_U1D] = cs[CS_U1D] + ddu * dt
    U1, U1d = cs[CS_U1], cs[CS_U1D]
    ys = scratch(12, 12)  # S3's state and reference
    rs = scratch(REF_SIZE, r.shape[0])
    if cp[CP_FRAME] != 0.0:  # rotorlab's measurement and reference in S3's frame
        s3_view(y, r, ys, rs, scratch(9, 9).reshape((3, 3)), scratch(3, 3))
    else:
        for i in range(12):
            ys[i] = y[i]
        for i in range(r.shape[0]):
            rs[i] = r[i]
    att = _attitude_terms(ys, cpo, spo)
    if att[2] < cp[CP_MIN_COS] or U1 < cp[CP_MIN_U1]:  # att[2] = cos θ
        return CONTROLLER_SINGULAR
    w = scratch(14, 14)
    transformed_state(ys, att, U1, U1d, m, g, w)
    if cs[CS_INIT] == 0.0:  # d̂(0) = 0: z(0) = −L w(0) (eq. 61)
        for i in range(11):
            cs[CS_Z + i] = -cp[CP_LD + i] * w[W_SEL[i]]
        cs[CS_INIT] = 1.0
    for i in range(11):
        cs[CS_DHAT + i] = cs[CS_Z + i] + cp[CP_LD + i] * w[W_SEL[i]]
    full_ff = cp[CP_FF] != 0.0
    for ax in range(3):
        k = CP_K + 4 * ax
        b = 4 * ax
        if full_ff:
            v = rs[15 + ax]
            v -= cp[k] * (w[b] - rs[ax]) + cp[k + 1] * (w[b + 1] - rs[3 + ax])
            v -= cp[k + 2] * (w[b + 2] - rs[6 + ax]) + cp[k + 3] * (w[b + 3] - rs[12 + ax])
        else:
            v = cp[k] * rs[ax]
            v -= cp[k] * w[b] + cp[k + 1] * w[b + 1] + cp[k + 2] * w[b + 2] + cp[k + 3] * w[b + 3]
        cs[CS_V + ax] = v
    kp0, kp1 = cp[CP_K + 12], cp[CP_K + 13]
    if full_ff:
        cs[CS_V + 3] = rs[11] - kp0 * (w[12] - rs[9]) - kp1 * (w[13] - rs[10])
    else:
        cs[CS_V + 3] = kp0 * rs[9] - kp0 * w[12] - kp1 * w[13]
    if cp[CP_DOB] != 0.0:
        for i in range(4):
            acc = 0.0
            for j in range(11):
                acc += cp[CP_KD + 11 * i + j] * cs[CS_DHAT + j]
            cs[CS_V + i] -= acc
    # observer: ż = −L_d (z + (A w + B v)_sel + L_d w_sel), exact ZOH over dt (eq. 62)
    for ax in range(3):
        b = 4 * ax
        drive = (w[b + 2], w[b + 3], cs[CS_V + ax])
        for j in range(3):
            i = 3 * ax + j
            ld = cp[CP_LD + i]
            target = -(drive[j] + ld * w[W_SEL[i]])
            a = cp[CP_DECAY + i]
            cs[CS_Z + i] = a * cs[CS_Z + i] + (1.0 - a) * target
    for j in range(2):
        i = 9 + j
        ld = cp[CP_LD + i]
        drive_h = w[13] if j == 0 else cs[CS_V + 3]
        a = cp[CP_DECAY + i]
        cs[CS_Z + i] = a * cs[CS_Z + i] + (1.0 - a) * (-(drive_h + ld * w[W_SEL[i]]))
    # u = β⁻¹(−α + v) (eq. 32)
    alpha = scratch(4, 4)
    beta = scratch(16, 16)  # row-major 4 × 4
    alpha_beta(att, U1, U1d, m, Ix, Iy, Iz, cpo, spo, alpha, beta)
    u = scratch(3, 3)
    _solve3(beta, cs[CS_V] - alpha[0], cs[CS_V + 1] - alpha[1], cs[CS_V + 2] - alpha[2], u)
    cs[CS_U] = U1
    cs[CS_U + 1] = u[1]
    cs[CS_U + 2] = u[2]
    cs[CS_U + 3] = (cs[CS_V + 3] - alpha[3]) / beta[15]  # β_33
    cs[CS_U1DD] = u[0]  # Ü1, held until the next call integrates it
    return 0


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """Mixing of [U1, U2, U3, U4] to rotor thrusts (M_layout⁻¹, S3 eq. 19) with clipping."""
    return allocate(cs[CS_U], cs[CS_U + 1], cs[CS_U + 2], cs[CS_U + 3], cp, CP_ALLOC, cmd)


# ------------------------------------------------------------------ design (Python)
def linear_model() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """A, B, B_d, C of the feedback-linearised model, S3 eq. (46)–(52)."""
    A = np.zeros((14, 14))
    for base in (0, 4, 8):
        A[base : base + 3, base + 1 : base + 4] += np.eye(3)  # A_p
    A[12, 13] = 1.0  # A_a
    I14 = np.eye(14)
    B = I14[:, [3, 7, 11, 13]]
    B_d = I14[:, list(W_SEL)]
    C = I14[[0, 4, 8, 12], :]
    return A, B, B_d, C


def gain_matrix(k_xyz: tuple[float, ...], k_psi: tuple[float, ...]) -> FloatArray:
    """K of S3 eq. (54): K_x = K_y = K_z = [k0, k1, k2, k3], K_ψ = [k_ψ0, k_ψ1]."""
    K = np.zeros((4, 14))
    for ax in range(3):
        K[ax, 4 * ax : 4 * ax + 4] = k_xyz
    K[3, 12:14] = k_psi
    return K


def compensation_gain(K: FloatArray) -> FloatArray:
    """K_d = (C (A − BK)⁻¹ B)⁻¹ C (A − BK)⁻¹ B_d, S3 eq. (72) (4 × 11)."""
    A, B, B_d, C = linear_model()
    Acl_inv = np.linalg.inv(A - B @ K)
    return np.asarray(np.linalg.solve(C @ Acl_inv @ B, C @ Acl_inv @ B_d), dtype=np.float64)


def gains_from_poles(poles: tuple[float, ...]) -> tuple[float, ...]:
    """[k0, k1, …] with s^n + k_{n−1} s^{n−1} + … + k0 = Π (s − p_i) (S3 eq. 75)."""
    coeffs = np.real(np.poly(np.asarray(poles, dtype=float)))  # [1, c1, …, cn]
    return tuple(float(c) for c in coeffs[::-1][:-1])


class FeedbackLinearizationSpec(StrictModel):
    """``[controller.fl]``: S3's controller (defaults: the paper's values)."""

    psi_o_deg: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)] | None = None
    """Heading the kinematics are linearised about (S3 gives none); default: ψ_d at t = 0."""
    k_xyz: tuple[Pos, Pos, Pos, Pos] = (625.0, 500.0, 150.0, 20.0)
    """[k0, k1, k2, k3] of the x, y and z chains (S3: poles (s + 5)⁴)."""
    k_psi: tuple[Pos, Pos] = (1.0, 2.0)
    """[k_ψ0, k_ψ1] of the heading chain (S3)."""
    poles_xyz_rad_s: tuple[NegPole, NegPole, NegPole, NegPole] | None = None
    """Real closed-loop poles of each position chain; replace k_xyz when given."""
    poles_psi_rad_s: tuple[NegPole, NegPole] | None = None
    """Real closed-loop poles of the heading chain; replace k_psi when given."""
    dob: bool = True
    """Compensate with the disturbance observer's estimate (eq. 68); it is logged either way."""
    observer_gain_1_s: Pos | tuple[Pos, ...] = 10.0
    """L_d of eq. (65): one value for all 11 channels, or 11 values (S3: 10)."""
    feedforward: Literal["printed", "full"] = "printed"
    """printed: the reference enters through B_r r only (eq. 53); full: derivative feed-forward."""
    min_cos_theta: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] = 0.05
    """Guard: stop (CONTROLLER_SINGULAR) when cos θ falls below this."""
    min_thrust_ratio: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] = 0.05
    """Guard: stop when U1 falls below this fraction of m g."""

    @model_validator(mode="after")
    def _gain_count(self) -> FeedbackLinearizationSpec:
        if isinstance(self.observer_gain_1_s, tuple) and len(self.observer_gain_1_s) != 11:
            raise ValueError(
                f"observer_gain_1_s: give 1 or 11 values, got {len(self.observer_gain_1_s)}"
            )
        return self

    def chain_gains(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        kx = gains_from_poles(self.poles_xyz_rad_s) if self.poles_xyz_rad_s else self.k_xyz
        kp = gains_from_poles(self.poles_psi_rad_s) if self.poles_psi_rad_s else self.k_psi
        return tuple(kx), tuple(kp)

    def observer_gains(self) -> tuple[float, ...]:
        ld = self.observer_gain_1_s
        return tuple(ld) if isinstance(ld, tuple) else (float(ld),) * 11


def pack_feedback_linearization(
    spec: FeedbackLinearizationSpec,
    vehicle: Vehicle,
    *,
    rate_hz: float,
    psi_o_rad: float,
    s3_state: bool = True,
) -> FloatArray:
    """The kernel parameter vector (the vehicle is the controller's model of it).

    ``s3_state``: the measurement is S3's state (the literal plant); False: rotorlab's
    measurement (rigid body, Euler model), converted by :func:`s3_view`.
    """
    if vehicle.n_rotors != 4:
        raise ValueError(
            f"feedback linearisation (S3) is for quadrotors; the vehicle has {vehicle.n_rotors} "
            "rotors"
        )
    J = vehicle.J
    if np.max(np.abs(J - np.diag(np.diag(J)))) > 1e-12 * np.max(np.abs(J)):
        raise ValueError("feedback linearisation (S3) assumes a diagonal inertia matrix")
    kx, kp = spec.chain_gains()
    K = gain_matrix(kx, kp)
    alloc = pack_allocation(vehicle)
    cp = np.zeros(CP_ALLOC + len(alloc))
    cp[CP_MASS], cp[CP_G] = vehicle.mass_kg, vehicle.gravity_m_s2
    cp[CP_IX], cp[CP_IY], cp[CP_IZ] = J[0, 0], J[1, 1], J[2, 2]
    cp[CP_DT] = 1.0 / rate_hz
    cp[CP_CPSI0], cp[CP_SPSI0] = math.cos(psi_o_rad), math.sin(psi_o_rad)
    cp[CP_K : CP_K + 12] = np.tile(kx, 3)
    cp[CP_K + 12 : CP_K + 14] = kp
    cp[CP_DOB] = 1.0 if spec.dob else 0.0
    cp[CP_FF] = 1.0 if spec.feedforward == "full" else 0.0
    cp[CP_MIN_COS] = spec.min_cos_theta
    cp[CP_MIN_U1] = spec.min_thrust_ratio * vehicle.weight_N
    cp[CP_LD : CP_LD + 11] = spec.observer_gains()
    # e^(−L_d dt) once per design, not 11 exponentials per call (the same libm exp: same bits)
    cp[CP_DECAY : CP_DECAY + 11] = [math.exp(-ld * cp[CP_DT]) for ld in cp[CP_LD : CP_LD + 11]]
    cp[CP_KD : CP_KD + 44] = compensation_gain(K).ravel()
    cp[CP_FRAME] = 0.0 if s3_state else 1.0
    cp[CP_ALLOC:] = alloc
    return cp


def initial_state(vehicle: Vehicle) -> FloatArray:
    """U1(0) = m g, U̇1(0) = 0 (the erratum: U1 = 0 would make β singular), observer unset."""
    cs = np.zeros(CS_SIZE)
    cs[CS_U1] = vehicle.weight_N
    cs[CS_U] = vehicle.weight_N
    return cs


def true_disturbance(
    t: FloatArray, y: FloatArray, cs_log: FloatArray, mass_kg: float, g: float, psi_o_rad: float
) -> FloatArray:
    """The disturbance vector d of S3 eq. (47) that the loop actually met, from the logs.

    d = B_d⁺ (ẇ − A w − B v) (eq. 58) with w = h(x) from the logged state and the U1, U̇1 the
    controller used at that tick, the logged v, and ẇ by central differences at the log rate
    (O(Δt²) truncation; it smooths what varies faster than the log and v's zero-order hold).
    ``cs_log`` (T, ≥ 17) holds the logged controller state (``LOG_NAMES``). Returns (T, 11),
    in the order of eq. (47).
    """
    A, B, _, _ = linear_model()
    cpo, spo = math.cos(psi_o_rad), math.sin(psi_o_rad)
    w = np.empty((len(t), 14))
    for k in range(len(t)):
        att = _attitude_terms(y[k], cpo, spo)
        transformed_state(y[k], att, cs_log[k, CS_U1], cs_log[k, CS_U1D], mass_kg, g, w[k])
    wdot = np.gradient(w, t, axis=0)
    v = cs_log[:, CS_V : CS_V + 4]
    resid = wdot - w @ A.T - v @ B.T
    return resid[:, list(W_SEL)]


# ----------------------------------------------------------------------- block
class FeedbackLinearizationControllerSpec(BlockSpec):
    """``[controller]`` of kind feedback-linearization: the ``fl`` table."""

    kind: str = "feedback-linearization"
    fl: FeedbackLinearizationSpec = Field(default_factory=FeedbackLinearizationSpec)
    """`[controller.fl]`: gains or poles, the disturbance observer and the feed-forward."""


def _true_disturbance_vars(
    ctx: Any, *, psi_o_rad: float, s3_state: bool
) -> dict[str, tuple[Any, ...]]:
    """``disturbance_true`` next to ``dhat_*``: d of eq. (58) from each run's logs."""
    t, yc_all, cs_all = ctx.time, ctx.y_ctrl, ctx.controller_state
    m, g = ctx.vehicle.mass_kg, ctx.vehicle.gravity_m_s2
    out = np.full(cs_all.shape, np.nan)
    r, rs = np.zeros(REF_SIZE), np.zeros(REF_SIZE)  # s3_view's work arrays
    R, ang = np.empty((3, 3)), np.empty(3)
    for b in range(cs_all.shape[0]):
        yc, cs = yc_all[b], cs_all[b]
        if not s3_state:  # the controller's own view of the state
            yc = np.array(yc)
            for k in range(len(t)):
                if np.all(np.isfinite(yc[k])):
                    s3_view(yc_all[b, k], r, yc[k], rs, R, ang)
        ok = np.all(np.isfinite(cs), axis=1) & np.all(np.isfinite(yc), axis=1)
        if ok.sum() >= 3:
            out[b, ok, CS_DHAT : CS_DHAT + 11] = true_disturbance(
                t[ok], yc[ok], cs[ok], m, g, psi_o_rad
            )
    return {
        "disturbance_true": (
            ("run_logged", "time", "controller_state_name"),
            out,
            {"units": "as dhat_*; d of S3 eq. (58) from the logs (U1, v entries: NaN)"},
        )
    }


@controllers.register(
    "feedback-linearization",
    spec=FeedbackLinearizationControllerSpec,
    description="S3 feedback linearisation with dynamic extension and disturbance observer",
)
def build(spec: FeedbackLinearizationControllerSpec, ctx: BuildContext) -> Block:
    fl = spec.fl
    plant_model = ctx.plant or ABOUDONIA.name
    if plant_model == MALKOW.name:
        raise ValueError(
            "controller.kind: feedback-linearization needs body rates in the measurement; "
            f"plant.model = {MALKOW.name!r} reports Euler rates (use {ABOUDONIA.name!r}, "
            f"{RIGID_BODY.name!r} or {EULER.name!r})"
        )
    if any(getattr(f, "known_to_controller", False) for f in ctx.faults):
        raise ValueError(
            "faults.known_to_controller: feedback-linearization does not re-allocate; "
            "its disturbance observer is what handles a fault"
        )
    if fl.psi_o_deg is not None:
        psi_o = math.radians(fl.psi_o_deg)
    else:
        r0 = ctx.reference_at_0
        psi_o = float(r0[REFERENCE.index("yaw")]) if r0 is not None else 0.0
    s3_state = plant_model == ABOUDONIA.name
    try:
        cp = pack_feedback_linearization(
            fl, ctx.vehicle, rate_hz=ctx.rates.outer_hz, psi_o_rad=psi_o, s3_state=s3_state
        )
    except ValueError as exc:
        raise ValueError(f"controller.fl: {exc}") from None
    kx, kp = fl.chain_gains()
    resolved_fl = {
        **fl.model_dump(mode="python", exclude_none=True),
        "psi_o_deg": math.degrees(psi_o),
        "k_xyz": list(kx),
        "k_psi": list(kp),
        "observer_gain_1_s": list(fl.observer_gains()),
    }
    resolved_fl.pop("poles_xyz_rad_s", None)
    resolved_fl.pop("poles_psi_rad_s", None)

    def post(pctx: Any) -> dict[str, tuple[Any, ...]]:
        return _true_disturbance_vars(pctx, psi_o_rad=psi_o, s3_state=s3_state)

    return Block(
        kernels={"outer": outer, "inner": inner},
        params=cp,
        state0=initial_state(ctx.vehicle),
        logs=tuple(LogVar(n, u) for n, u in zip(LOG_NAMES, LOG_UNITS)),
        resolved={"kind": spec.kind, "fl": resolved_fl},
        postprocess=post,
    )
