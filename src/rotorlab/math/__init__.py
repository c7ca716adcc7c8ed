"""Rotations: quaternions, rotation matrices, intrinsic z-y'-x'' Euler angles and T(ψ) maps.

Kernels (numba-compiled, one vehicle, float64 arrays) and vectorised NumPy helpers for
post-processing. Conventions: :mod:`rotorlab.conventions`.
"""

from rotorlab.math.rotations import (
    GimbalLockWarning,
    euler_from_quat,
    euler_from_rotmat,
    quat_from_euler,
    quat_multiply,
    quat_to_rotmat,
    rotmat_from_euler,
    t_dot_matrix,
    t_inv_matrix,
    t_matrix,
)

__all__ = [
    "GimbalLockWarning",
    "euler_from_quat",
    "euler_from_rotmat",
    "quat_from_euler",
    "quat_multiply",
    "quat_to_rotmat",
    "rotmat_from_euler",
    "t_dot_matrix",
    "t_inv_matrix",
    "t_matrix",
]
