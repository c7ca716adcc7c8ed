"""Frames of flying vehicles, headless (matplotlib's Agg canvas: no window, no display): each
vehicle's arms from its centre to every rotor in the rotor's colour (``C0``, ``C1``, … as
rotorlab's thrust plots), its body z axis, its trail, its reference (a cross), the time. One
drawer serves the Gymnasium environments' ``rgb_array`` render (a view that follows the
vehicle) and ``rotorlab animate`` (a fixed view over every path); frames are uint8 RGB of
constant size, as video writers and Gymnasium's ``RecordVideo`` need."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass
class Body:
    """One vehicle in a frame: position [m], attitude R_WB, rotor positions (N, 3) in the
    body frame [m], and optionally its trail (k, 3), reference point and label."""

    p: FloatArray
    R: FloatArray
    rotors: FloatArray
    trail: FloatArray | None = None
    reference: FloatArray | None = None
    label: str = ""
    colour: str = "0.4"
    wind: FloatArray | None = None
    """The wind at the vehicle [m/s] (drawn as an arrow from it, :data:`WIND_M_PER_M_S`)."""


WIND_M_PER_M_S = 0.15
"""A wind arrow's length per m/s of wind [m]."""


def rotation(rpy: FloatArray) -> FloatArray:
    """R_WB of z-y′-x″ Euler angles [roll, pitch, yaw] [rad] (rotorlab's convention)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


class FrameDrawer:
    """Draws :class:`Body` lists into RGB frames of ``size_px``."""

    def __init__(self, size_px: tuple[int, int] = (320, 320), dpi: int = 80) -> None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)

    def draw(
        self,
        bodies: Sequence[Body],
        *,
        bounds: tuple[FloatArray, FloatArray],
        title: str = "",
        arm_scale: float = 1.0,
        legend: bool = False,
    ) -> NDArray[np.uint8]:
        """One frame: ``bounds`` (low, high) of the 3-D view [m]; ``arm_scale`` enlarges the
        arms (a 9 cm Crazyflie in a 10 m view is a dot)."""
        self.fig.clear()
        ax = self.fig.add_subplot(projection="3d")
        self.fig.subplots_adjust(left=0.0, right=0.88, bottom=0.04, top=0.92)
        for b in bodies:
            arms = (b.rotors * arm_scale) @ b.R.T + b.p
            for i, tip in enumerate(arms):
                ax.plot(*np.column_stack([b.p, tip]), color=f"C{i % 10}", lw=2.5)
                ax.scatter(*tip, color=f"C{i % 10}", s=18)
            reach = float(np.abs(b.rotors).max()) * arm_scale
            up = b.p + b.R[:, 2] * max(reach, 1e-3)
            ax.plot(*np.column_stack([b.p, up]), color="k", lw=1)
            if b.trail is not None and len(b.trail) > 1:
                ax.plot(*b.trail.T, color=b.colour, lw=1, label=b.label or None)
            if b.reference is not None:
                ax.scatter(*b.reference, marker="x", color=b.colour, s=40)
            if b.wind is not None and np.all(np.isfinite(b.wind)) and np.any(b.wind != 0.0):
                arrow = b.wind * WIND_M_PER_M_S
                ax.quiver(*b.p, *arrow, color="tab:cyan", linewidth=1.5, arrow_length_ratio=0.25)
        lo, hi = bounds
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]", labelpad=2)
        if legend and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="upper left")
        ax.set_title(title, fontsize=8)
        self.canvas.draw()
        buf = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    def close(self) -> None:
        self.fig.clear()
