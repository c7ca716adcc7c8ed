"""The standard figures of a run (the picture of Beuchat S2 Fig. 3.18, split in three):

* ``position.png`` — x, y, z and yaw against their references;
* ``attitude.png`` — roll, pitch, yaw [deg];
* ``thrust.png`` — per-rotor delivered thrust with the commands dashed and the limits.

For a batch, up to ``max_runs`` logged runs are drawn faintly with run 0 on top.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rotorlab.sim.result import SimulationResult


def _runs(result: SimulationResult, max_runs: int) -> list[int]:
    return [int(r) for r in result.dataset["run_logged"].values[:max_runs]]


def plot_position(result: SimulationResult, path: Path, *, max_runs: int = 20) -> Path:
    ds = result.dataset
    t = ds["time"].values
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    runs = _runs(result, max_runs)
    for i, ax_name in enumerate("xyz"):
        ax = axes[i]
        for r in runs:
            alpha = 1.0 if r == runs[0] else 0.25
            ax.plot(
                t,
                ds["p_W"].sel(run_logged=r).values[:, i],
                color="C0",
                alpha=alpha,
                lw=1.2 if alpha == 1.0 else 0.7,
                label="vehicle" if r == runs[0] else None,
            )
        ax.plot(t, ds["p_ref_W"].values[:, i], "k--", lw=1.0, label="reference")
        ax.set_ylabel(f"{ax_name} [m]")
        ax.grid(alpha=0.3)
    for r in runs:
        alpha = 1.0 if r == runs[0] else 0.25
        axes[3].plot(
            t,
            np.degrees(ds["rpy"].sel(run_logged=r).values[:, 2]),
            color="C0",
            alpha=alpha,
            lw=1.2 if alpha == 1.0 else 0.7,
        )
    axes[3].plot(t, np.degrees(ds["yaw_ref"].values), "k--", lw=1.0)
    axes[3].set_ylabel("yaw [deg]")
    axes[3].set_xlabel("time [s]")
    axes[3].grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[0].set_title(
        f"{result.scenario.get('name', '')}: position and yaw vs reference "
        f"({result.status.name.lower()})"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_attitude(result: SimulationResult, path: Path, *, max_runs: int = 20) -> Path:
    ds = result.dataset
    t = ds["time"].values
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    runs = _runs(result, max_runs)
    for i, name in enumerate(("roll", "pitch", "yaw")):
        for r in runs:
            alpha = 1.0 if r == runs[0] else 0.25
            axes[i].plot(
                t,
                np.degrees(ds["rpy"].sel(run_logged=r).values[:, i]),
                color="C1",
                alpha=alpha,
                lw=1.2 if alpha == 1.0 else 0.7,
            )
        axes[i].set_ylabel(f"{name} [deg]")
        axes[i].grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("attitude (intrinsic z-y'-x'' Euler angles)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_thrust(result: SimulationResult, path: Path) -> Path:
    ds = result.dataset
    t = ds["time"].values
    r0 = int(ds["run_logged"].values[0])
    f = ds["thrust"].sel(run_logged=r0).values
    c = ds["thrust_cmd"].sel(run_logged=r0).values
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for i in range(f.shape[1]):
        ax.plot(t, f[:, i], color=f"C{i % 10}", lw=1.1, label=f"rotor {i + 1}")
        ax.plot(t, c[:, i], color=f"C{i % 10}", lw=0.8, ls="--", alpha=0.7)
    veh = result.scenario.get("vehicle", {})
    for key in ("thrust_min_N", "thrust_max_N"):
        vals = veh.get(key)
        if vals:
            ax.axhline(max(vals) if key.endswith("max_N") else min(vals), color="k", lw=0.8, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("thrust [N]")
    ax.set_title("per-rotor thrust (solid: delivered, dashed: command, dotted: limits)")
    ax.grid(alpha=0.3)
    ax.legend(ncol=min(4, f.shape[1]), fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(result: SimulationResult, out_dir: Path) -> list[Path]:
    """Write the standard figures into ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    return [
        plot_position(result, out_dir / "position.png"),
        plot_attitude(result, out_dir / "attitude.png"),
        plot_thrust(result, out_dir / "thrust.png"),
    ]
