"""Actuators: motor models (kernels on the engine's actuator states) and thrust allocation.

Actuator (motor) block interface (kernels; ``xf`` the engine state, the actuator's states
at ``xf[nx:]``, ``cmd`` (N) the held thrust command [N], ``vp`` the packed vehicle):

* ``thrust(xf, nx, cmd, vp, f)`` — the plant's input ``f`` (2 N + 2,
  :data:`rotorlab.conventions.ROTOR_INPUT_EXTRA`): delivered per-rotor thrust ``f[0:N]`` [N],
  the rotor speeds ``f[N:2N]`` [rad/s], the rotors' angular momentum ``f[2N]`` [N m s] and its
  rate ``f[2N+1]`` [N m] (a thrust model calls :func:`rotorlab.actuators.motors.thrust_speeds`
  for the last three);
* ``deriv(xf, nx, cmd, vp, xdot)`` — the actuator states' derivative ``xdot[nx:]``,
  integrated with the plant;
* ``limit(cmd, vp, out) -> int`` — the command clipped to the rotors' limits, and how many
  rotors were clipped;
* ``output(xf, nx, cmd, vp, out)`` — the per-rotor output the engine logs (e.g. Ω [rad/s]).

Built in (:mod:`rotorlab.actuators.motors`, the kind is ``vehicle.motor_model``): ``thrust``
(first-order thrust lag, τ = 0 → instant), ``rotor-speed`` (Ω lag, f = b Ω²) and
``thrust-command`` (the Crazyflie's integer command map, then the lag). Faults
(:mod:`rotorlab.actuators.faults`): the ``[[faults]]`` kinds ``effectiveness``, ``stuck``,
``lost``.
Allocation (:mod:`rotorlab.actuators.allocation`): hover thrusts (S2 eq. 4.1 / §4.3.1) and
the kernel that maps [f_total, τx, τy, τz] to clipped per-rotor commands.
"""

from rotorlab.actuators import allocation, motors

__all__ = ["allocation", "motors"]
