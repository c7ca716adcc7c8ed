"""Running metric accumulators, updated inside the compiled loop at every metric tick.

The run metrics (``metrics.json``, ``metrics.csv``, a batch's ``metric_*`` variables) come
from these sums, not from the log, so they do not depend on the log rate: run 0 of a batch
logged at 10 Hz has the metrics of the same scenario run alone. The metric ticks run at
``rates.metrics_hz`` (default: the outer-loop rate, where the controller samples the
reference; at the physics rate the loop ran ~17 % slower, measured). Each sample is taken
where the log would take it (after the controller's inner tick of that step), with the
position error e = p_ref − p, the wrapped heading error and the thrust demand. A run that
stops before its first tick has ``count`` = 0 and NaN metrics.

:data:`ACC_NAMES` lists the slots; :mod:`rotorlab.experiments.metrics` turns them into
metrics (RMS = √(Σ e² / n), integrals = Σ · Δt_metric, the rectangle rule of the log-based
metrics).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import helper
from rotorlab.math.rotations import wrap_pi

FloatArray = NDArray[np.float64]

ACC_NAMES = (
    "count",  # samples taken
    "sum_ex2", "sum_ey2", "sum_ez2",  # Σ e_x², Σ e_y², Σ e_z² [m²]
    "sum_eyaw2",  # Σ e_ψ² (wrapped) [rad²]
    "sum_norm2",  # Σ ‖e‖² [m²]
    "sum_norm",  # Σ ‖e‖ [m]
    "sum_t_norm",  # Σ t ‖e‖ [s m]
    "max_ex", "max_ey", "max_ez",  # max |e_x|, |e_y|, |e_z| [m]
    "max_eyaw",  # max |e_ψ| [rad]
    "max_norm",  # max ‖e‖ [m]
    "sum_effort",  # Σ Σ_i (f_cmd,i − f_hover,i)² [N²]
    "max_cmd",  # largest thrust demand [N] (−inf before any sample)
    "sat_samples",  # samples with a clipped rotor
)  # fmt: skip
N_ACC = len(ACC_NAMES)
ACC = {name: i for i, name in enumerate(ACC_NAMES)}


def empty(size: int) -> FloatArray:
    """Accumulators of ``size`` runs before the first sample."""
    acc = np.zeros((size, N_ACC))
    acc[:, ACC["max_cmd"]] = -np.inf
    return acc


@helper
def accumulate(
    t: float, y: FloatArray, r: FloatArray, cmd: FloatArray, hover: FloatArray, clipped: float,
    acc: FloatArray,
) -> None:  # fmt: skip
    """Add one sample: measurement ``y`` (p at 0:3, yaw at 8), reference ``r`` (p at 0:3, yaw
    at 9), thrust demand ``cmd`` against the hover thrusts ``hover``, clipped-rotor count."""
    ex = r[0] - y[0]
    ey = r[1] - y[1]
    ez = r[2] - y[2]
    eyaw = wrap_pi(r[9] - y[8])
    n2 = ex * ex + ey * ey + ez * ez
    nrm = math.sqrt(n2)
    acc[0] += 1.0
    acc[1] += ex * ex
    acc[2] += ey * ey
    acc[3] += ez * ez
    acc[4] += eyaw * eyaw
    acc[5] += n2
    acc[6] += nrm
    acc[7] += t * nrm
    acc[8] = max(acc[8], abs(ex))
    acc[9] = max(acc[9], abs(ey))
    acc[10] = max(acc[10], abs(ez))
    acc[11] = max(acc[11], abs(eyaw))
    acc[12] = max(acc[12], nrm)
    eff = 0.0
    top = acc[14]
    for i in range(cmd.shape[0]):
        dv = cmd[i] - hover[i]
        eff += dv * dv
        top = max(top, cmd[i])
    acc[13] += eff
    acc[14] = top
    if clipped > 0.0:
        acc[15] += 1.0
