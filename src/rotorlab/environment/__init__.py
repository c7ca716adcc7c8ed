"""Environment: disturbance blocks that produce the plant's disturbance input ``d`` (9):
``[wind_W(3) m/s, F_ext_W(3) N, tau_ext_B(3) N m]``.

Disturbance kernel interface: ``dist(t, xf, ds, dp, rng, d)`` — time, full engine state,
the block's own state ``ds`` (e.g. turbulence filter states), its parameters ``dp``, the
vehicle's random stream state ``rng`` (uint64) and the output ``d``. It runs once per physics
step and is held over the step.

Built in: :func:`constant_disturbance` (``d = dp[:9]``; all zeros means no wind). Gusts and
Dryden turbulence come with the disturbed-world issue and use the same interface.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel

FloatArray = NDArray[np.float64]


@kernel
def constant_disturbance(
    t: float,
    xf: FloatArray,
    ds: FloatArray,
    dp: FloatArray,
    rng: NDArray[np.uint64],
    d: FloatArray,
) -> None:
    """d = dp[0:9]: constant wind, external force and torque (zeros: calm air)."""
    for i in range(9):
        d[i] = dp[i]


__all__ = ["constant_disturbance"]
