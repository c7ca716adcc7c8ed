"""Sensors and the sensing block: motion capture and gyro at their own rates, noise from the
vehicle's seeded stream, and S2's per-axis Kalman filter.

Sensing kernel (runs at every physics step the engine marks as a sensing step)::

    sense(k, y_true, es, ep, rng, y_ctrl) -> None

* motion capture every ``r_mocap`` steps: position and Euler angles plus white noise
  (S2 defaults: position [5, 5, 10] mm, angles [0.1, 0.1, 0.2]°);
* gyro every ``r_gyro`` steps: body rates plus white noise (S2 default 1°/s);
* at each motion-capture sample the steady-state point-mass Kalman filter
  (:func:`rotorlab.estimation.point_mass_kf`) predicts and updates each position axis
  ([p, ṗ]) and each Euler angle ([angle, angle rate]; yaw innovation wrapped);
* ``y_ctrl`` — what the controller reads: the truth (``use_estimate = 0``) or
  ``[p̂, v̂, angles from the filter, latest gyro sample]``.

Parameter vector ``ep``: ``[enabled, use_estimate, r_mocap, r_gyro, σ_p (3), σ_angle (3),
σ_gyro (3), K_pos (3×2), K_angle (3×2), T_mocap]``. State ``es``: ``[filter (12), gyro (3),
initialised]``. With ``enabled = 0`` the block copies the truth and draws nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel
from rotorlab.environment.random import normal
from rotorlab.estimation import point_mass_kf

FloatArray = NDArray[np.float64]

EP_SIZE = 29
ES_SIZE = 16


@kernel
def sense(
    k: int, y: FloatArray, es: FloatArray, ep: FloatArray, rng: NDArray[np.uint64], yc: FloatArray
) -> None:
    """One sensing step (see module docstring)."""
    if ep[0] == 0.0:
        for i in range(12):
            yc[i] = y[i]
        return
    r_m = int(ep[2])
    r_g = int(ep[3])
    if es[15] == 0.0:  # initialise the filter at the first (noise-free) state
        for a in range(3):
            es[2 * a] = y[a]
            es[2 * a + 1] = y[3 + a]
            es[6 + 2 * a] = y[6 + a]
            es[6 + 2 * a + 1] = 0.0
            es[12 + a] = y[9 + a]
        es[15] = 1.0
    if k % r_g == 0:
        for a in range(3):
            es[12 + a] = y[9 + a] + ep[10 + a] * normal(rng)
    if k % r_m == 0:
        T = ep[28]
        for a in range(3):
            # position axis a: predict, then update with the noisy motion-capture sample
            p, v = es[2 * a], es[2 * a + 1]
            p = p + T * v
            z = y[a] + ep[4 + a] * normal(rng)
            innov = z - p
            es[2 * a] = p + ep[13 + 2 * a] * innov
            es[2 * a + 1] = v + ep[14 + 2 * a] * innov
            # Euler angle a
            q, w = es[6 + 2 * a], es[6 + 2 * a + 1]
            q = q + T * w
            za = y[6 + a] + ep[7 + a] * normal(rng)
            innov = za - q
            if a == 2:
                innov = innov - 2.0 * math.pi * math.floor((innov + math.pi) / (2.0 * math.pi))
            es[6 + 2 * a] = q + ep[19 + 2 * a] * innov
            es[6 + 2 * a + 1] = w + ep[20 + 2 * a] * innov
    if ep[1] != 0.0:
        for a in range(3):
            yc[a] = es[2 * a]
            yc[3 + a] = es[2 * a + 1]
            yc[6 + a] = es[6 + 2 * a]
            yc[9 + a] = es[12 + a]
        yc[8] = yc[8] - 2.0 * math.pi * math.floor((yc[8] + math.pi) / (2.0 * math.pi))
    else:
        for i in range(12):
            yc[i] = y[i]


def pack_sensing(
    *,
    enabled: bool,
    use_estimate: bool,
    r_mocap: int,
    r_gyro: int,
    physics_hz: float,
    position_std_m: tuple[float, float, float],
    angle_std_rad: tuple[float, float, float],
    gyro_std_rad_s: tuple[float, float, float],
    accel_std_m_s2: float,
    angular_accel_std_rad_s2: float,
) -> FloatArray:
    """The sensing parameter vector (gains from :func:`rotorlab.estimation.point_mass_kf`)."""
    ep = np.zeros(EP_SIZE)
    if not enabled:
        return ep
    T = r_mocap / physics_hz
    ep[0], ep[1], ep[2], ep[3] = 1.0, float(use_estimate), r_mocap, r_gyro
    ep[4:7], ep[7:10], ep[10:13] = position_std_m, angle_std_rad, gyro_std_rad_s
    for a in range(3):
        ep[13 + 2 * a : 15 + 2 * a] = point_mass_kf(
            T, accel_std_m_s2, max(position_std_m[a], 1e-9)
        ).gain
        ep[19 + 2 * a : 21 + 2 * a] = point_mass_kf(
            T, angular_accel_std_rad_s2, max(angle_std_rad[a], 1e-9)
        ).gain
    ep[28] = T
    return ep


__all__ = ["EP_SIZE", "ES_SIZE", "pack_sensing", "sense"]
