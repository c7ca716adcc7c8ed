"""Rotor faults as scheduled events (S3 eq. 17–20 and beyond).

Between the controller's demanded thrusts and the motors, :func:`apply_faults` turns the
demand into what each rotor is asked to deliver from each fault's start time on:

* ``effectiveness`` λ ∈ [0, 1] — Ū_i = λ U_i (S3 eq. 17, any rotor);
* ``stuck`` — the rotor delivers a fixed thrust whatever is demanded;
* ``lost`` — the rotor delivers nothing.

The controller does not know (S3's case); the log keeps the demanded and the delivered thrust
per rotor. Faults act on the command from the first inner-loop tick at or after their time,
so a rotor with motor lag reaches its faulty thrust with its motor time constant (a lost
rotor spins down rather than vanishing in one step).

Parameter vector ``fp``: ``[n, (t_s, rotor index from 0, kind code, value) × n]``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel

FloatArray = NDArray[np.float64]

KIND_EFFECTIVENESS = 0
KIND_STUCK = 1
KIND_LOST = 2
KINDS = {"effectiveness": KIND_EFFECTIVENESS, "stuck": KIND_STUCK, "lost": KIND_LOST}
FAULT_COLS = 4


@kernel
def apply_faults(t: float, cmd: FloatArray, fp: FloatArray, out: FloatArray) -> None:
    """``out`` = the thrusts the rotors are asked for, after the faults active at ``t``."""
    for i in range(cmd.shape[0]):
        out[i] = cmd[i]
    n = int(fp[0])
    for k in range(n):
        row = 1 + FAULT_COLS * k
        if t >= fp[row]:
            i = int(fp[row + 1])
            kind = int(fp[row + 2])
            if kind == KIND_EFFECTIVENESS:
                out[i] = fp[row + 3] * out[i]
            elif kind == KIND_STUCK:
                out[i] = fp[row + 3]
            else:
                out[i] = 0.0


@kernel
def no_faults(t: float, cmd: FloatArray, fp: FloatArray, out: FloatArray) -> None:
    """No faults scheduled: the rotors are asked for the demand."""
    for i in range(cmd.shape[0]):
        out[i] = cmd[i]


def pack_faults(faults: list[tuple[float, int, str, float]]) -> FloatArray:
    """``fp`` from (t_s, rotor index from 0, kind, value) tuples."""
    fp = np.zeros(1 + FAULT_COLS * len(faults))
    fp[0] = len(faults)
    for k, (t, i, kind, value) in enumerate(faults):
        fp[1 + FAULT_COLS * k : 1 + FAULT_COLS * (k + 1)] = (t, i, KINDS[kind], value)
    return fp


def effectiveness_map(M: FloatArray, lam: FloatArray) -> FloatArray:
    """Ū = M diag(λ) M⁻¹ U: actuator demand → delivered actuators (S3 eq. 20 for N = 4)."""
    return np.asarray(M @ np.diag(lam) @ np.linalg.pinv(M), dtype=np.float64)
