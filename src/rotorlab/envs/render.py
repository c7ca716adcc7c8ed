"""``rgb_array`` frames of an environment's first vehicle, headless (matplotlib's Agg canvas,
no window, no display): a 3-D view following the vehicle, its arms from the body frame to each
rotor in the rotor's colour (``C0``, ``C1``, … as rotorlab's thrust plots), the body z axis,
the reference (a cross), and the trail of the last :data:`TRAIL` control steps. Usable by
Gymnasium's ``RecordVideo`` (frames of constant size, uint8 RGB)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.sim.records import LoopState

SIZE_PX = 320
TRAIL = 200
VIEW_M = 0.8
"""Half-width of the view about the vehicle [m]."""


class Renderer:
    """Frames of vehicle 0 of a :class:`~rotorlab.envs.core.Core` (rotorlab.viz.frames)."""

    def __init__(self, core: Any) -> None:
        from rotorlab.viz.frames import FrameDrawer

        self.core = core
        v = core.world.setup.vehicle
        self.arms = np.column_stack([v.rotor_x_m, v.rotor_y_m, np.zeros(v.n_rotors)])
        self.arm_scale = max(1.0, 0.15 / max(float(np.abs(self.arms).max()), 1e-6))
        self.drawer = FrameDrawer((SIZE_PX, SIZE_PX))
        self.trail: list[NDArray[np.float64]] = []

    def clear(self) -> None:
        self.trail.clear()

    def record(self) -> None:
        y = self.core.world.state.ls[0, self.core.world.loop_view()[1].y]
        self.trail.append(y[0:3].copy())
        del self.trail[:-TRAIL]

    def frame(self, b: int) -> NDArray[np.uint8]:
        from rotorlab.viz.frames import Body, rotation

        w = self.core.world
        _, lay = w.loop_view()
        y = w.state.ls[b, lay.y]
        r = w.state.ls[b, lay.r]
        p = y[0:3].copy()
        body = Body(
            p=p,
            R=rotation(y[6:9]),
            rotors=self.arms,
            trail=np.array(self.trail) if self.trail else None,
            reference=r[0:3].copy(),
            colour="0.5",
        )
        return self.drawer.draw(
            [body],
            bounds=(p - VIEW_M, p + VIEW_M),
            title=f"t = {w.state.ls[b, LoopState.K] * w.h:5.2f} s",
            arm_scale=self.arm_scale,
        )

    def close(self) -> None:
        self.drawer.close()
