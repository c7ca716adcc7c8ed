"""Actuators: motor models (kernels on the engine's actuator states) and thrust allocation.

Motor block interface (kernels):

* ``thrust(a, cmd, vp, f)`` — delivered per-rotor thrust ``f`` [N] from the actuator state
  ``a`` and the held command ``cmd``.
* ``deriv(a, cmd, vp, adot)`` — actuator state derivative, integrated with the plant.

Built in: :mod:`rotorlab.actuators.motors` (first-order thrust lag, τ = 0 → instant).
Allocation (:mod:`rotorlab.actuators.allocation`): hover thrusts (S2 eq. 4.1 / §4.3.1) and
the kernel that maps [f_total, τx, τy, τz] to clipped per-rotor commands.
"""

from rotorlab.actuators import allocation, motors

__all__ = ["allocation", "motors"]
