"""Estimators: S2's steady-state per-axis point-mass Kalman filter and a full linear Kalman
filter on the hover model (gains here; the filters run inside the sensing kernel,
:mod:`rotorlab.sensors`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PointMassKF:
    """Steady-state KF of x = [position, rate] with white acceleration, position measured.

    Model (period T): x⁺ = F x + G a, F = [[1, T], [0, 1]], G = [T²/2, T], a ~ N(0, σ_a²);
    z = H x + n, H = [1, 0], n ~ N(0, σ_z²). Gain K = P Hᵀ (H P Hᵀ + R)⁻¹ with P the
    predicted covariance from the discrete Riccati equation (S2: "a steady-state per-axis
    point-mass Kalman filter at 200 Hz, white acceleration process noise").
    """

    gain: FloatArray
    """K (2,) applied to the innovation after the prediction."""
    P_pred: FloatArray
    """Steady-state predicted covariance (2, 2)."""
    F: FloatArray
    Q: FloatArray
    R: float


def point_mass_kf(period_s: float, accel_std: float, meas_std: float) -> PointMassKF:
    """Steady-state gains of the per-axis filter (see :class:`PointMassKF`)."""
    if not (period_s > 0 and accel_std > 0 and meas_std > 0):
        raise ValueError(
            "Kalman filter: period_s, accel noise and measurement noise must all be > 0 "
            f"(got {period_s}, {accel_std}, {meas_std})"
        )
    T = period_s
    F = np.array([[1.0, T], [0.0, 1.0]])
    G = np.array([[0.5 * T * T], [T]])
    Q = G @ G.T * accel_std**2
    H = np.array([[1.0, 0.0]])
    R = meas_std**2
    P = sla.solve_discrete_are(F.T, H.T, Q, np.array([[R]]))
    K = (P @ H.T / (H @ P @ H.T + R)).ravel()
    return PointMassKF(gain=K, P_pred=P, F=F, Q=Q, R=R)


def steady_state_kf(
    A: FloatArray, H: FloatArray, Q: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Steady-state Kalman update gain K = P Hᵀ (H P Hᵀ + R)⁻¹ and predicted covariance P
    of x⁺ = A x + w (cov Q), z = H x + v (cov R), from the discrete Riccati equation."""
    P = sla.solve_discrete_are(A.T, H.T, Q, R)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return np.asarray(K, dtype=np.float64), np.asarray(P, dtype=np.float64)


def hover_kf_noise(T: float, accel_std: float, angular_accel_std: float) -> FloatArray:
    """Process noise of the 12-state hover model: white linear and angular accelerations
    entering [p, ṗ, ψ, ψ̇] through G = [[T²/2 I, 0], [T I, 0], [0, T²/2 I], [0, T I]]."""
    G = np.zeros((12, 6))
    G[0:3, 0:3] = 0.5 * T * T * np.eye(3)
    G[3:6, 0:3] = T * np.eye(3)
    G[6:9, 3:6] = 0.5 * T * T * np.eye(3)
    G[9:12, 3:6] = T * np.eye(3)
    S = np.diag([accel_std**2] * 3 + [angular_accel_std**2] * 3)
    return np.asarray(G @ S @ G.T, dtype=np.float64)


HOVER_KF_H = np.zeros((9, 12))
"""Measured: position (3), Euler angles (3), gyro as ψ̇ (3)."""
HOVER_KF_H[0:3, 0:3] = np.eye(3)
HOVER_KF_H[3:6, 6:9] = np.eye(3)
HOVER_KF_H[6:9, 9:12] = np.eye(3)
