"""Rotations: S2 eq. (2.3), (2.11), (2.13), (A.6); quaternion ↔ Euler; gimbal lock."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rotorlab.math import (
    GimbalLockWarning,
    euler_from_quat,
    euler_from_rotmat,
    quat_from_euler,
    quat_to_rotmat,
    rotmat_from_euler,
    t_dot_matrix,
    t_inv_matrix,
    t_matrix,
)
from rotorlab.math.rotations import euler_from_quat_k, rotmat_from_euler_k

# Euler angles away from gimbal lock (|pitch| ≤ 85°)
angles = st.tuples(
    st.floats(-np.pi + 1e-6, np.pi - 1e-6),
    st.floats(-np.radians(85), np.radians(85)),
    st.floats(-np.pi + 1e-6, np.pi - 1e-6),
)

ROUNDOFF = 1e-12  # a few hundred ulps of the trigonometric chains


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@given(angles)
def test_rotmat_is_intrinsic_zyx_product(psi):
    g, b, a = psi
    R = rotmat_from_euler(psi)
    np.testing.assert_allclose(R, _rz(a) @ _ry(b) @ _rx(g), atol=ROUNDOFF)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=ROUNDOFF)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=ROUNDOFF)


@given(angles)
def test_quaternion_and_matrix_agree_and_round_trip(psi):
    q = quat_from_euler(psi)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=ROUNDOFF)
    np.testing.assert_allclose(quat_to_rotmat(q), rotmat_from_euler(psi), atol=ROUNDOFF)
    np.testing.assert_allclose(euler_from_quat(q), psi, atol=1e-9)
    np.testing.assert_allclose(euler_from_rotmat(rotmat_from_euler(psi)), psi, atol=1e-9)


@given(angles)
def test_kernels_match_numpy(psi):
    R = np.empty((3, 3))
    rotmat_from_euler_k(np.array(psi), R)
    np.testing.assert_allclose(R, rotmat_from_euler(psi), atol=ROUNDOFF)
    out = np.empty(3)
    locked = euler_from_quat_k(quat_from_euler(psi), out)
    assert not locked
    np.testing.assert_allclose(out, psi, atol=1e-9)


@given(angles)
def test_t_matrix_inverse_and_body_rate_map(psi):
    T = t_matrix(psi)
    np.testing.assert_allclose(T @ t_inv_matrix(psi), np.eye(3), atol=1e-9)
    assert np.linalg.det(T) == pytest.approx(np.cos(psi[1]), abs=ROUNDOFF)


@given(angles, st.tuples(*[st.floats(-3.0, 3.0)] * 3))
def test_t_dot_is_time_derivative(psi, psidot):
    """Ṫ of S2 eq. (A.6) equals the central difference of T along ψ + t ψ̇."""
    psi, psidot = np.array(psi), np.array(psidot)
    h = 1e-6
    fd = (t_matrix(psi + h * psidot) - t_matrix(psi - h * psidot)) / (2 * h)
    # central difference error O(h²·|ψ̇|³) ≈ 3e-11, round-off ε/h ≈ 2e-10
    np.testing.assert_allclose(t_dot_matrix(psi, psidot), fd, atol=1e-8)


def test_body_rates_from_rotation_derivative():
    """ω = T(ψ) ψ̇ (S2 eq. 2.10): compare with R_WBᵀ Ṙ_WB = [ω]×."""
    psi = np.array([0.3, -0.4, 1.1])
    psidot = np.array([0.7, -0.2, 0.5])
    h = 1e-6
    Rdot = (rotmat_from_euler(psi + h * psidot) - rotmat_from_euler(psi - h * psidot)) / (2 * h)
    W = rotmat_from_euler(psi).T @ Rdot
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(w, t_matrix(psi) @ psidot, atol=1e-8)


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2])
def test_gimbal_lock_warns_and_round_trips_by_matrix(pitch):
    psi = np.array([0.4, pitch, -0.9])
    R = rotmat_from_euler(psi)
    with pytest.warns(GimbalLockWarning, match="gimbal lock"):
        back = euler_from_rotmat(R)
    assert back[0] == 0.0
    np.testing.assert_allclose(rotmat_from_euler(back), R, atol=1e-9)


def test_kernel_flags_gimbal_lock():
    out = np.empty(3)
    assert euler_from_quat_k(quat_from_euler([0.2, np.pi / 2, 0.1]), out)
    np.testing.assert_allclose(out[1], np.pi / 2, atol=1e-7)
