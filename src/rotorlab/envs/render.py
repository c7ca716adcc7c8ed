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
    """Frames of vehicle 0 of a :class:`~rotorlab.envs.core.Core`."""

    def __init__(self, core: Any) -> None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.core = core
        v = core.world.setup.vehicle
        self.arms = np.column_stack([v.rotor_x_m, v.rotor_y_m, np.zeros(v.n_rotors)])
        self.arm_scale = max(1.0, 0.15 / max(float(np.abs(self.arms).max()), 1e-6))
        self.fig = Figure(figsize=(SIZE_PX / 80, SIZE_PX / 80), dpi=80)
        self.canvas = FigureCanvasAgg(self.fig)
        self.trail: list[NDArray[np.float64]] = []

    def clear(self) -> None:
        self.trail.clear()

    def record(self) -> None:
        y = self.core.world.state.ls[0, self.core.world.loop_view()[1].y]
        self.trail.append(y[0:3].copy())
        del self.trail[:-TRAIL]

    def frame(self, b: int) -> NDArray[np.uint8]:
        w = self.core.world
        _, lay = w.loop_view()
        y = w.state.ls[b, lay.y]
        r = w.state.ls[b, lay.r]
        p = y[0:3]
        roll, pitch, yaw = y[6], y[7], y[8]
        from scipy.spatial.transform import Rotation

        R = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        self.fig.clear()
        ax = self.fig.add_subplot(projection="3d")
        self.fig.subplots_adjust(left=0.0, right=0.88, bottom=0.04, top=0.94)
        arms = (self.arms * self.arm_scale) @ R.T + p
        for i, tip in enumerate(arms):
            ax.plot(*np.column_stack([p, tip]), color=f"C{i % 10}", lw=3)
            ax.scatter(*tip, color=f"C{i % 10}", s=30)
        up = p + R[:, 2] * 0.1 * self.arm_scale
        ax.plot(*np.column_stack([p, up]), color="k", lw=1)
        ax.scatter(*r[0:3], marker="x", color="r", s=60)
        if self.trail:
            tr = np.array(self.trail)
            ax.plot(tr[:, 0], tr[:, 1], tr[:, 2], color="0.5", lw=1)
        for axis, c in zip("xyz", p):
            getattr(ax, f"set_{axis}lim")(c - VIEW_M, c + VIEW_M)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]", labelpad=2)
        ax.set_title(f"t = {w.state.ls[b, LoopState.K] * w.h:5.2f} s", fontsize=9)
        self.canvas.draw()
        buf = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    def close(self) -> None:
        self.fig.clear()
