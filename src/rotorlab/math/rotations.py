"""Rotation kernels and helpers.

Quaternions are Hamilton, scalar first ``[w, x, y, z]``; ``q_WB`` maps body vectors to world
vectors. Euler angles are intrinsic z-y'-x'' with vectors ordered ``[roll γ, pitch β, yaw α]``
(Beuchat S2 §2.3.1). ``R_WB = Rz(α) Ry(β) Rx(γ)`` is S2 eq. (2.3); ``T(ψ)`` is S2 eq. (2.11),
``T⁻¹(ψ)`` eq. (2.13) and ``Ṫ(ψ, ψ̇)`` Appendix A eq. (A.6).

The ``*_k`` functions are numba kernels writing into an output array (no allocation in the
hot loop). The functions without suffix are NumPy conveniences for post-processing and
tests; they accept stacked inputs (leading dimensions) where stated.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from rotorlab._jit import helper, kernel

FloatArray = NDArray[np.float64]

GIMBAL_TOL = 1e-9
"""|cos β| below this counts as gimbal lock in Euler extraction (roll set to 0 there)."""


class GimbalLockWarning(RuntimeWarning):
    """An Euler-angle extraction met pitch ±90°: roll and yaw are not unique there."""


# --------------------------------------------------------------------------------- kernels
@helper
def clip_abs(v: float, lim: float) -> float:
    """v clipped to [−lim, lim]."""
    if v > lim:
        return lim
    if v < -lim:
        return -lim
    return v


@helper
def wrap_pi(a: float) -> float:
    """Wrap an angle to [−π, π)."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@helper
def to_yaw_frame(c: float, s: float, ax: float, ay: float) -> tuple[float, float]:
    """Rotate a world x/y vector into the body-yaw frame (c, s = cos, sin of yaw):
    the "rotate inertial error into body frame" block of S2 Fig. 4.3."""
    return c * ax + s * ay, -s * ax + c * ay


@kernel
def quat_to_rotmat_k(q: FloatArray, R: FloatArray) -> None:
    """R_WB from a unit quaternion q_WB = [w, x, y, z] (Hamilton), written into R (3×3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@kernel
def rotmat_from_euler_k(psi: FloatArray, R: FloatArray) -> None:
    """R_WB = Rz(α) Ry(β) Rx(γ) from ψ = [γ, β, α] — S2 eq. (2.3)."""
    sg, cg = math.sin(psi[0]), math.cos(psi[0])
    sb, cb = math.sin(psi[1]), math.cos(psi[1])
    sa, ca = math.sin(psi[2]), math.cos(psi[2])
    R[0, 0] = ca * cb
    R[0, 1] = -sa * cg + ca * sb * sg
    R[0, 2] = sa * sg + ca * sb * cg
    R[1, 0] = sa * cb
    R[1, 1] = ca * cg + sa * sb * sg
    R[1, 2] = -ca * sg + sa * sb * cg
    R[2, 0] = -sb
    R[2, 1] = cb * sg
    R[2, 2] = cb * cg


@kernel
def euler_from_rotmat_k(R: FloatArray, psi: FloatArray) -> bool:
    """ψ = [γ, β, α] from R_WB (inverse of S2 eq. 2.3). Returns True at gimbal lock.

    At |cos β| < ``GIMBAL_TOL`` roll is not observable separately from yaw; roll is set to 0
    and yaw absorbs the whole rotation about z (the rotation matrix is still reproduced).
    """
    s = -R[2, 0]
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    beta = math.asin(s)
    cb = math.sqrt(R[2, 1] * R[2, 1] + R[2, 2] * R[2, 2])
    if cb < GIMBAL_TOL:
        psi[0] = 0.0
        psi[1] = beta
        # with γ = 0: R[0,1] = -sin α, R[1,1] = cos α
        psi[2] = math.atan2(-R[0, 1], R[1, 1])
        return True
    psi[0] = math.atan2(R[2, 1], R[2, 2])
    psi[1] = math.atan2(s, cb)
    psi[2] = math.atan2(R[1, 0], R[0, 0])
    return False


@kernel
def xyz_angles_from_rotmat_k(R: FloatArray, out: FloatArray) -> None:
    """[φ, θ, ψ] with R_WB = Rx(φ) Ry(θ) Rz(ψ) (intrinsic x-y′-z″), the sequence whose
    kinematics are Aboudonia S3 eq. (2): R[0, 2] = sθ, R[1, 2] = −sφ cθ, R[2, 2] = cφ cθ,
    R[0, 0] = cθ cψ, R[0, 1] = −cθ sψ. Used to give S3's controller the rigid body's attitude;
    singular at θ = ±90° like eq. (2) itself (the controller's guard stops before that).
    """
    s = R[0, 2]
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    out[0] = math.atan2(-R[1, 2], R[2, 2])
    out[1] = math.asin(s)
    out[2] = math.atan2(-R[0, 1], R[0, 0])


@register_jitable
def clear_angle(c: float) -> float:
    """The largest |a| at which ``cos a < c`` surely fails: acos(c) less a 1e-9 rad margin for
    the rounding of acos and cos (for :func:`cos_below`). Plain Python, and compiled where a
    kernel calls it."""
    return math.acos(max(-1.0, min(1.0, c))) - 1e-9


@helper
def cos_below(a: float, c: float, a_clear: float) -> bool:
    """``cos a < c``, without the cosine while |a| < ``a_clear`` = :func:`clear_angle` (c):
    cos is even and decreasing on [0, π], so there cos a > c. The same answer as the cosine
    test for every a (a plant's singularity check at every step: one cosine saved per step,
    measured +3 % on the FL + DOB loop)."""
    return abs(a) >= a_clear and math.cos(a) < c


@helper
def euler_from_quat_scalars(
    w: float, x: float, y: float, z: float
) -> tuple[float, float, float, bool]:
    """(roll γ, pitch β, yaw α, gimbal_locked) from q_WB = (w, x, y, z) without slicing."""
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    s = -r20
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    cb = math.sqrt(r21 * r21 + r22 * r22)
    if cb < GIMBAL_TOL:
        r01 = 2.0 * (x * y - w * z)
        r11 = 1.0 - 2.0 * (x * x + z * z)
        return 0.0, math.asin(s), math.atan2(-r01, r11), True
    r10 = 2.0 * (x * y + w * z)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    return math.atan2(r21, r22), math.atan2(s, cb), math.atan2(r10, r00), False


@kernel
def euler_from_quat_k(q: FloatArray, psi: FloatArray) -> bool:
    """ψ = [γ, β, α] from q_WB into ``psi``. Returns True at gimbal lock."""
    g, b, a, locked = euler_from_quat_scalars(q[0], q[1], q[2], q[3])
    psi[0] = g
    psi[1] = b
    psi[2] = a
    return locked


@kernel
def t_inv_times_k(psi: FloatArray, w: FloatArray, out: FloatArray) -> None:
    """ψ̇ = T⁻¹(ψ) ω — S2 eq. (2.13). Singular at cos β = 0."""
    sg, cg = math.sin(psi[0]), math.cos(psi[0])
    sb, cb = math.sin(psi[1]), math.cos(psi[1])
    tb = sb / cb
    out[0] = w[0] + sg * tb * w[1] + cg * tb * w[2]
    out[1] = cg * w[1] - sg * w[2]
    out[2] = (sg * w[1] + cg * w[2]) / cb


@kernel
def t_times_k(psi: FloatArray, psidot: FloatArray, out: FloatArray) -> None:
    """ω = T(ψ) ψ̇ — S2 eq. (2.10)–(2.11)."""
    sg, cg = math.sin(psi[0]), math.cos(psi[0])
    sb, cb = math.sin(psi[1]), math.cos(psi[1])
    out[0] = psidot[0] - sb * psidot[2]
    out[1] = cg * psidot[1] + sg * cb * psidot[2]
    out[2] = -sg * psidot[1] + cg * cb * psidot[2]


# ------------------------------------------------------------------------ NumPy conveniences
def _as_float(a: object) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    return arr


def quat_multiply(p: object, q: object) -> FloatArray:
    """Hamilton product p ⊗ q of scalar-first quaternions, shapes (..., 4)."""
    p_, q_ = _as_float(p), _as_float(q)
    pw, px, py, pz = np.moveaxis(p_, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q_, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_to_rotmat(q: object) -> FloatArray:
    """R_WB from q_WB, shapes (..., 4) → (..., 3, 3)."""
    q_ = _as_float(q)
    q_ = q_ / np.linalg.norm(q_, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q_, -1, 0)
    R = np.empty((*q_.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def rotmat_from_euler(psi: object) -> FloatArray:
    """R_WB from ψ = [roll, pitch, yaw] (rad), shapes (..., 3) → (..., 3, 3) — S2 eq. (2.3)."""
    psi_ = _as_float(psi)
    g, b, a = np.moveaxis(psi_, -1, 0)
    sg, cg, sb, cb, sa, ca = np.sin(g), np.cos(g), np.sin(b), np.cos(b), np.sin(a), np.cos(a)
    R = np.empty((*psi_.shape[:-1], 3, 3))
    R[..., 0, 0] = ca * cb
    R[..., 0, 1] = -sa * cg + ca * sb * sg
    R[..., 0, 2] = sa * sg + ca * sb * cg
    R[..., 1, 0] = sa * cb
    R[..., 1, 1] = ca * cg + sa * sb * sg
    R[..., 1, 2] = -ca * sg + sa * sb * cg
    R[..., 2, 0] = -sb
    R[..., 2, 1] = cb * sg
    R[..., 2, 2] = cb * cg
    return R


def euler_from_rotmat(R: object, *, warn: bool = True) -> FloatArray:
    """ψ = [roll, pitch, yaw] from R_WB, shapes (..., 3, 3) → (..., 3).

    At pitch ±90° (gimbal lock) roll is set to 0, yaw takes the whole rotation about z, and a
    :class:`GimbalLockWarning` is issued (unless ``warn=False``); ``rotmat_from_euler`` of the
    result still reproduces ``R``.
    """
    R_ = _as_float(R)
    s = np.clip(-R_[..., 2, 0], -1.0, 1.0)
    cb = np.hypot(R_[..., 2, 1], R_[..., 2, 2])
    locked = cb < GIMBAL_TOL
    roll = np.where(locked, 0.0, np.arctan2(R_[..., 2, 1], R_[..., 2, 2]))
    pitch = np.arctan2(s, cb)
    yaw = np.where(
        locked,
        np.arctan2(-R_[..., 0, 1], R_[..., 1, 1]),
        np.arctan2(R_[..., 1, 0], R_[..., 0, 0]),
    )
    if warn and np.any(locked):
        warnings.warn(
            "Euler extraction at pitch ±90° (gimbal lock): roll set to 0, yaw carries the "
            "rotation about z",
            GimbalLockWarning,
            stacklevel=2,
        )
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_from_quat(q: object, *, warn: bool = True) -> FloatArray:
    """ψ = [roll, pitch, yaw] from q_WB, shapes (..., 4) → (..., 3)."""
    return euler_from_rotmat(quat_to_rotmat(q), warn=warn)


def quat_from_euler(psi: object) -> FloatArray:
    """q_WB (scalar first, w ≥ 0) from ψ = [roll, pitch, yaw], shapes (..., 3) → (..., 4)."""
    half = _as_float(psi) / 2.0
    g, b, a = half[..., 0], half[..., 1], half[..., 2]  # (np.moveaxis: 25 µs a call)
    cg, sg, cb, sb, ca, sa = np.cos(g), np.sin(g), np.cos(b), np.sin(b), np.cos(a), np.sin(a)
    # q = qz(α) ⊗ qy(β) ⊗ qx(γ), the quaternion form of S2 eq. (2.3)
    q = np.stack(
        [
            ca * cb * cg + sa * sb * sg,
            ca * cb * sg - sa * sb * cg,
            ca * sb * cg + sa * cb * sg,
            sa * cb * cg - ca * sb * sg,
        ],
        axis=-1,
    )
    return np.where(q[..., :1] < 0.0, -q, q)


def t_matrix(psi: object) -> FloatArray:
    """T(ψ) with ω = T(ψ) ψ̇ — S2 eq. (2.11). Shape (3,) → (3, 3)."""
    g, b, _ = _as_float(psi)
    return np.array(
        [
            [1.0, 0.0, -np.sin(b)],
            [0.0, np.cos(g), np.sin(g) * np.cos(b)],
            [0.0, -np.sin(g), np.cos(g) * np.cos(b)],
        ]
    )


def t_inv_matrix(psi: object) -> FloatArray:
    """T⁻¹(ψ) — S2 eq. (2.13); raises ``ZeroDivisionError`` semantics as inf at cos β = 0."""
    g, b, _ = _as_float(psi)
    return np.array(
        [
            [1.0, np.sin(g) * np.tan(b), np.cos(g) * np.tan(b)],
            [0.0, np.cos(g), -np.sin(g)],
            [0.0, np.sin(g) / np.cos(b), np.cos(g) / np.cos(b)],
        ]
    )


def t_dot_matrix(psi: object, psidot: object) -> FloatArray:
    """Ṫ(ψ, ψ̇) — S2 Appendix A eq. (A.6)."""
    g, b, _ = _as_float(psi)
    gd, bd, _ = _as_float(psidot)
    sg, cg, sb, cb = np.sin(g), np.cos(g), np.sin(b), np.cos(b)
    return np.array(
        [
            [0.0, 0.0, -bd * cb],
            [0.0, -gd * sg, gd * cg * cb - bd * sg * sb],
            [0.0, -gd * cg, -gd * sg * cb - bd * cg * sb],
        ]
    )
