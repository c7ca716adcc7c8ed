"""Template: your own controller as a Python object (copy and edit).

Run it with the Python loop driver::

    import rotorlab as rl
    from controller_template import HoverPD
    scn = rl.load_scenario("beuchat-step")
    res = rl.simulate(scn, engine="python", controller=HoverPD(scn.vehicle.resolve()))

The driver calls ``outer`` at ``rates.outer_hz`` and ``inner`` at ``rates.inner_hz`` with the
measurement ``y`` and reference ``r`` laid out as in ``docs/conventions.md``. For speed, write
the two methods as ``@rotorlab._jit.kernel`` functions in a module and pass
``rotorlab.control.KernelController(outer, inner, cp, cs0)``: the compiled engine then binds
them into its loop (see ``tests/_blocks.py``).
"""

from __future__ import annotations

import numpy as np

from rotorlab.actuators.allocation import allocate, pack_allocation
from rotorlab.control import AbstractController
from rotorlab.vehicles import Vehicle


class HoverPD(AbstractController):
    """Altitude PD plus attitude PD to zero roll/pitch/yaw (x/y are not controlled)."""

    def __init__(self, vehicle: Vehicle, *, kp_z: float = 4.0, kd_z: float = 3.0,
                 kp_att: float = 100.0, kd_att: float = 20.0) -> None:  # fmt: skip
        self.vehicle = vehicle
        self.alloc = pack_allocation(vehicle)
        self.kp_z, self.kd_z, self.kp_att, self.kd_att = kp_z, kd_z, kp_att, kd_att
        self.reset()

    def reset(self) -> None:
        self.f_total = self.vehicle.weight_N

    def outer(self, t: float, y: np.ndarray, r: np.ndarray) -> int:
        m = self.vehicle.mass_kg
        self.f_total = m * (
            self.vehicle.gravity_m_s2 + self.kp_z * (r[2] - y[2]) - self.kd_z * y[5]
        )
        return 0  # or a rotorlab.status code to stop the run

    def inner(self, t: float, y: np.ndarray, cmd: np.ndarray) -> int:
        J = self.vehicle.J
        tau = J @ (-self.kp_att * y[6:9] - self.kd_att * y[9:12])
        return int(allocate(self.f_total, tau[0], tau[1], tau[2], self.alloc, 0, cmd))
