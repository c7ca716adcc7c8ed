"""Figures of a world run (several vehicles in one world): the vehicles' 3-D paths with
their references, each vehicle's height error, and the smallest separation over time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def plot_paths(res: Any, path: Path, *, world: int = 0) -> Path:
    """World ``world``'s vehicles: 3-D paths (solid) and references (dashed), start ○, end ×."""
    ds = res.dataset
    p = ds["p_W"].values[:, world]  # (vehicle, time, axis)
    ref = ds["p_ref_W"].values  # (vehicle, time, axis)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for j, name in enumerate(res.names):
        c = f"C{j % 10}"
        ok = np.isfinite(p[j, :, 0])
        ax.plot(*p[j, ok].T, color=c, lw=1.2, label=name)
        ax.plot(*ref[j].T, color=c, lw=0.8, ls="--", alpha=0.7)
        if ok.any():
            ax.scatter(*p[j, ok][0], color=c, marker="o", s=20)
            ax.scatter(*p[j, ok][-1], color=c, marker="x", s=30)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{res.scenario.get('name', '')}: paths (—) and references (- -)", fontsize=9)
    if len(res.names) <= 12:
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_separation(res: Any, path: Path, *, world: int = 0) -> Path:
    """The smallest distance between two vehicles' centres over time, and each vehicle's
    height error z − z_ref."""
    ds = res.dataset
    t = ds["time"].values
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    if "separation_min_W" in ds:
        a1.plot(t, ds["separation_min_W"].values[world], color="k", lw=1.2)
        a1.set_ylabel("min. separation [m]")
        a1.set_title("smallest distance between two vehicles' centres", fontsize=9)
    dz = ds["p_W"].values[:, world, :, 2] - ds["p_ref_W"].values[:, :, 2]
    for j, name in enumerate(res.names):
        a2.plot(t, dz[j], lw=1.0, color=f"C{j % 10}", label=name)
    a2.axhline(0.0, color="0.6", lw=0.6)
    a2.set_ylabel("z − z_ref [m]")
    a2.set_xlabel("t [s]")
    if len(res.names) <= 12:
        a2.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def world_figures(res: Any, out: Path) -> list[Path]:
    """The world run's figures into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    return [plot_paths(res, out / "paths.png"), plot_separation(res, out / "separation.png")]
