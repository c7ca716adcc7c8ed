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
from rotorlab.conventions import MEASUREMENT, REFERENCE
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
# the slots as module integers (numba folds them: the same machine code as literal indices)
A_COUNT, A_EX2, A_EY2, A_EZ2, A_EYAW2, A_NORM2, A_NORM, A_T_NORM = (
    ACC[n] for n in ACC_NAMES[:8]
)  # fmt: skip
A_MAX_EX, A_MAX_EY, A_MAX_EZ, A_MAX_EYAW, A_MAX_NORM, A_EFFORT, A_MAX_CMD, A_SAT = (
    ACC[n] for n in ACC_NAMES[8:]
)  # fmt: skip
Y_X, Y_Y, Y_Z, Y_YAW = (MEASUREMENT.index(n) for n in ("p_W_x", "p_W_y", "p_W_z", "yaw"))
R_X, R_Y, R_Z, R_YAW = (REFERENCE.index(n) for n in ("p_W_x", "p_W_y", "p_W_z", "yaw"))


def empty(size: int) -> FloatArray:
    """Accumulators of ``size`` runs before the first sample."""
    acc = np.zeros((size, N_ACC))
    acc[:, A_MAX_CMD] = -np.inf
    return acc


@helper
def accumulate(
    t: float, y: FloatArray, r: FloatArray, cmd: FloatArray, hover: FloatArray, clipped: float,
    acc: FloatArray,
) -> None:  # fmt: skip
    """Add one sample: measurement ``y`` and reference ``r`` (their position and yaw by name,
    :data:`rotorlab.conventions.MEASUREMENT`, :data:`~rotorlab.conventions.REFERENCE`), thrust
    demand ``cmd`` [N] against the hover thrusts ``hover`` [N], clipped-rotor count."""
    ex = r[R_X] - y[Y_X]
    ey = r[R_Y] - y[Y_Y]
    ez = r[R_Z] - y[Y_Z]
    eyaw = wrap_pi(r[R_YAW] - y[Y_YAW])
    n2 = ex * ex + ey * ey + ez * ez
    nrm = math.sqrt(n2)
    acc[A_COUNT] += 1.0
    acc[A_EX2] += ex * ex
    acc[A_EY2] += ey * ey
    acc[A_EZ2] += ez * ez
    acc[A_EYAW2] += eyaw * eyaw
    acc[A_NORM2] += n2
    acc[A_NORM] += nrm
    acc[A_T_NORM] += t * nrm
    acc[A_MAX_EX] = max(acc[A_MAX_EX], abs(ex))
    acc[A_MAX_EY] = max(acc[A_MAX_EY], abs(ey))
    acc[A_MAX_EZ] = max(acc[A_MAX_EZ], abs(ez))
    acc[A_MAX_EYAW] = max(acc[A_MAX_EYAW], abs(eyaw))
    acc[A_MAX_NORM] = max(acc[A_MAX_NORM], nrm)
    eff = 0.0
    top = acc[A_MAX_CMD]
    for i in range(cmd.shape[0]):
        dv = cmd[i] - hover[i]
        eff += dv * dv
        top = max(top, cmd[i])
    acc[A_EFFORT] += eff
    acc[A_MAX_CMD] = top
    if clipped > 0.0:
        acc[A_SAT] += 1.0
