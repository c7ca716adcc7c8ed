"""Environment: disturbance blocks that produce the plant's disturbance input ``d`` (9):
``[wind_W(3) m/s, F_ext_W(3) N, tau_ext_B(3) N m]``.

Disturbance kernel interface: ``dist(t, xf, ds, dp, rng, d)`` — time [s], full engine state,
the block's own state ``ds`` (e.g. turbulence filter states), its parameters ``dp``, its
random stream state ``rng`` (4 uint64 words) and the output ``d`` (all 9 entries written).
It runs once per physics step and is held over the step. A scenario may list several
disturbance blocks (``[[disturbance]]``): their outputs add
(:func:`rotorlab.blocks.sum_disturbances`), each with its own parameters, state and stream.

Built in (:mod:`rotorlab.environment.wind`, kind ``wind``): ``wind_disturbance`` — constant
wind, external force and torque, 1−cos gusts and Dryden turbulence — and
``wind_no_turbulence``, the same without the Dryden branch, which its builder binds when
turbulence is off.
"""

from rotorlab.environment.wind import wind_disturbance, wind_no_turbulence

__all__ = ["wind_disturbance", "wind_no_turbulence"]
