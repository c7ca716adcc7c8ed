"""The standard figures of a run (the picture of Beuchat S2 Fig. 3.18, split in three):

* ``position.png`` — x, y, z and yaw against their references;
* ``attitude.png`` — roll, pitch, yaw [deg];
* ``thrust.png`` — one panel per rotor: delivered thrust, command dashed, limits dotted.

For a batch, up to ``max_runs`` logged runs are drawn faintly with run 0 (the nominal) on
top; the legend says which is which. Legends sit below the axes, never over the data.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from rotorlab.sim.result import SimulationResult

LINESTYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")


def rotor_style(i: int) -> dict[str, object]:
    """Colour, line style and marker of rotor i (0-based): distinct for up to 32 rotors."""
    return {
        "color": f"C{i % 10}",
        "ls": LINESTYLES[(i // 2) % len(LINESTYLES)],
        "marker": MARKERS[i % len(MARKERS)],
    }


def _runs(result: SimulationResult, max_runs: int) -> list[int]:
    return [int(r) for r in result.dataset["run_logged"].values[:max_runs]]


def _batch_handles(result: SimulationResult, runs: list[int], color: str) -> list[Line2D]:
    """Legend entries that say what the bold and the light lines are."""
    if len(runs) == 1:
        return [Line2D([], [], color=color, lw=1.2, label="vehicle")]
    return [
        Line2D([], [], color=color, lw=1.2, label="run 0 (nominal)"),
        Line2D(
            [],
            [],
            color=color,
            lw=0.7,
            alpha=0.35,
            label=f"runs {runs[1]}–{runs[-1]} (perturbed, of {result.n_runs})",
        ),
    ]


def plot_position(result: SimulationResult, path: Path, *, max_runs: int = 20) -> Path:
    ds = result.dataset
    t = ds["time"].values
    fig, axes = plt.subplots(4, 1, figsize=(9, 9.5), sharex=True, layout="constrained")
    runs = _runs(result, max_runs)
    p = ds["p_W"].values
    yaw = np.degrees(ds["rpy"].values[:, :, 2])
    for i, ax_name in enumerate("xyz"):
        ax = axes[i]
        for k, _r in enumerate(runs):
            first = k == 0
            ax.plot(
                t,
                p[k, :, i],
                color="C0",
                alpha=1.0 if first else 0.25,
                lw=1.2 if first else 0.7,
                zorder=3 if first else 2,
            )
        ax.plot(t, ds["p_ref_W"].values[:, i], "k--", lw=1.0)
        ax.set_ylabel(f"{ax_name} [m]")
        ax.grid(alpha=0.3)
    for k, _r in enumerate(runs):
        first = k == 0
        axes[3].plot(
            t,
            yaw[k],
            color="C0",
            alpha=1.0 if first else 0.25,
            lw=1.2 if first else 0.7,
            zorder=3 if first else 2,
        )
    axes[3].plot(t, np.degrees(ds["yaw_ref"].values), "k--", lw=1.0)
    axes[3].set_ylabel("yaw [deg]")
    axes[3].set_xlabel("time [s]")
    axes[3].grid(alpha=0.3)
    handles = [
        *_batch_handles(result, runs, "C0"),
        Line2D([], [], color="k", ls="--", lw=1.0, label="reference"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    fig.suptitle(
        f"{result.scenario.get('name', '')}: position and yaw vs reference "
        f"({result.status.name.lower()})"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_attitude(result: SimulationResult, path: Path, *, max_runs: int = 20) -> Path:
    ds = result.dataset
    t = ds["time"].values
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True, layout="constrained")
    runs = _runs(result, max_runs)
    rpy = np.degrees(ds["rpy"].values)
    for i, name in enumerate(("roll", "pitch", "yaw")):
        for k, _r in enumerate(runs):
            first = k == 0
            axes[i].plot(
                t,
                rpy[k, :, i],
                color="C1",
                alpha=1.0 if first else 0.25,
                lw=1.2 if first else 0.7,
                zorder=3 if first else 2,
            )
        axes[i].set_ylabel(f"{name} [deg]")
        axes[i].grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    handles = _batch_handles(result, runs, "C1")
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    fig.suptitle("attitude (intrinsic z-y'-x'' Euler angles)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def thrust_figure(result: SimulationResult) -> Figure:
    """Run 0's per-rotor thrust: one panel per rotor (delivered solid in the rotor's colour and
    marker, command dashed grey, limits dotted), so rotors that overlap stay apart."""
    ds = result.dataset
    t = ds["time"].values
    f = ds["thrust"].values[0]
    c = ds["thrust_cmd"].values[0]
    n = f.shape[1]
    ncol = 1 if n <= 4 else 2
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(
        nrow,
        ncol,
        figsize=(9 if ncol == 1 else 11, 1.6 * nrow + 1.2),
        sharex=True,
        sharey=True,
        squeeze=False,
        layout="constrained",
    )
    veh = result.scenario.get("vehicle", {})
    lo, hi = veh.get("thrust_min_N"), veh.get("thrust_max_N")
    every = max(1, len(t) // 12)
    for i in range(n):
        ax = axes[i // ncol, i % ncol] if ncol > 1 else axes[i, 0]
        st = rotor_style(i)
        ax.plot(t, c[:, i], color="0.45", lw=0.8, ls="--", label="command")
        ax.plot(
            t,
            f[:, i],
            color=st["color"],
            ls="-",
            marker=st["marker"],
            markevery=every,
            ms=4,
            lw=1.2,
            label=f"rotor {i + 1} delivered",
        )
        for vals in (lo, hi):
            if vals:
                ax.axhline(vals[i], color="k", lw=0.8, ls=":")
        ax.set_ylabel(f"rotor {i + 1} [N]")
        ax.grid(alpha=0.3)
    for j in range(n, nrow * ncol):
        axes[j // ncol, j % ncol].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    handles = [
        Line2D([], [], color="C0", lw=1.2, label="delivered (rotor's colour)"),
        Line2D([], [], color="0.45", lw=0.8, ls="--", label="command"),
        Line2D([], [], color="k", lw=0.8, ls=":", label="limits"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle("per-rotor thrust [N] (run 0)")
    return fig


def plot_thrust(result: SimulationResult, path: Path) -> Path:
    fig = thrust_figure(result)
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
