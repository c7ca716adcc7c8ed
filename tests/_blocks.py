"""Blocks written as a user would: kernels in an importable module, bound into the loop."""

from __future__ import annotations

from rotorlab._jit import kernel
from rotorlab.actuators.allocation import allocate


@kernel
def idle_outer(t, y, r, cs, cp):
    return 0


@kernel
def pitch_torque_inner(t, y, cs, cp, cmd):
    """Hover thrust plus a constant pitch torque cp[1] [N m]; cp[0] = m g; cp[2:] allocation."""
    return allocate(cp[0], 0.0, cp[1], 0.0, cp, 2, cmd)


@kernel
def nan_inner(t, y, cs, cp, cmd):
    """Commands NaN after t = 0.1 s."""
    for i in range(cmd.shape[0]):
        cmd[i] = cp[0] / 4.0 if t < 0.1 else cp[0] * float("nan")
    return 0
