"""First-order motor (thrust) lag with the vehicle's thrust limits.

State: the delivered thrust of each rotor, ``a = xf[nx:nx+N]`` [N] (the engine state after
the plant's ``nx`` states; kernels index it in place instead of slicing, see
``rotorlab._jit.kernel``). For rotor i with τ_i > 0::

    ȧ_i = (cmd_i − a_i) / τ_i,      f_i = a_i

and with τ_i = 0 the thrust follows the command at once (f_i = cmd_i, ȧ_i = 0): S2's model,
in which the thrusts are the inputs. Commands arrive already clipped to [f_min, f_max] by the
allocation, so the lagged thrust stays within the limits too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel
from rotorlab.vehicles.kernel import R_TAU, VP_ROTORS

FloatArray = NDArray[np.float64]


@kernel
def thrust(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, f: FloatArray) -> None:
    """Delivered thrust: the lag state xf[nx + i] where τ > 0, the command where τ = 0."""
    n = cmd.shape[0]
    base = VP_ROTORS + R_TAU * n
    for i in range(n):
        if vp[base + i] > 0.0:
            f[i] = xf[nx + i]
        else:
            f[i] = cmd[i]


@kernel
def deriv(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, xdot: FloatArray) -> None:
    """ȧ = (cmd − a)/τ where τ > 0, else 0; a = xf[nx:], written to xdot[nx:]."""
    n = cmd.shape[0]
    base = VP_ROTORS + R_TAU * n
    for i in range(n):
        tau = vp[base + i]
        if tau > 0.0:
            xdot[nx + i] = (cmd[i] - xf[nx + i]) / tau
        else:
            xdot[nx + i] = 0.0
