"""Figures of a comparison (cases × variants); see :mod:`rotorlab.experiments.comparison`.

Per case: ``<case>-position.png`` (x, y, z against the reference, every variant; S3 Figs. 2/5),
``<case>-error.png`` (the position-error norm of every variant),
``<case>-attitude.png`` (roll, pitch, yaw; S3 Figs. 3/6), ``<case>-actuators.png`` (one panel
per variant: commanded rotor speeds or thrusts; S3 Figs. 4/7), ``<case>-path.png`` (3-D path),
and with ``report.disturbance_plot`` ``<case>-disturbance.png`` (observer estimate vs the true
terms of S3 eq. 58 for the feedback-linearising variants).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rotorlab.experiments.comparison import RunRecord
from rotorlab.experiments.scenario import Scenario
from rotorlab.viz.plots import rotor_style

DIST_SHOWN = (
    ("dhat_x2", "x accel. [m/s²]"),
    ("dhat_y2", "y accel. [m/s²]"),
    ("dhat_z2", "z accel. [m/s²]"),
    ("dhat_psi", "heading rate [rad/s]"),
    ("dhat_r", "yaw accel. [rad/s²]"),
)


def _by_case(records: list[RunRecord]) -> dict[str, list[RunRecord]]:
    out: dict[str, list[RunRecord]] = {}
    for rec in records:
        out.setdefault(rec.case_name, []).append(rec)
    return out


def _label(rec: RunRecord) -> str:
    """Legend text; a run that stopped says so (its curve may leave the axes)."""
    if rec.result.ok:
        return rec.variant_title
    stop = float(rec.result.dataset.stop_time.values[0])
    return f"{rec.variant_title} ({rec.result.status.name.lower()} at {stop:.3g} s)"


def _limits(ax: Any, series: list[np.ndarray]) -> None:
    """Fit the axis to the reference and the completed runs (a fly-away would flatten them);
    none completed: the axis as matplotlib drew it."""
    if not series:
        return
    vals = np.concatenate([np.ravel(v) for v in series])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.1 * (hi - lo) if hi > lo else max(0.1, 0.1 * abs(hi))
    ax.set_ylim(lo - pad, hi + pad)


def _legend(fig: Any, ax: Any, ncol: int = 3) -> None:
    """The axes' legend below all axes, outside the data (constrained layout), in as many
    columns as fit the figure's width (long variant labels in 3 columns ran off its edges)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        # an entry's width at 8 pt: ~0.6 em per character, plus the line handle and gaps
        entry_pt = 0.6 * 8.0 * max(len(str(lab)) for lab in labels) + 40.0
        fits = max(1, int(fig.get_figwidth() * 72.0 // entry_pt))
        fig.legend(
            handles,
            labels,
            loc="outside lower center",
            fontsize=8,
            ncol=min(ncol, len(handles), fits),
        )


def _save(fig: Any, path: Path) -> Path:
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def comparison_figures(scn: Scenario, records: list[RunRecord], out: Path) -> list[Path]:
    paths = []
    for case, recs in _by_case(records).items():
        ds0 = recs[0].result.dataset
        t = ds0.time.values
        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, layout="constrained")
        ok = [r for r in recs if r.result.ok]
        for i, ax in enumerate(axes):
            ax.plot(t, ds0.p_ref_W.values[:, i], "k--", lw=1.2, label="reference")
            for rec in recs:
                ds = rec.result.dataset
                ax.plot(ds.time.values, ds.p_W.values[0, :, i], lw=1.0, label=_label(rec))
            if len(ok) < len(recs):
                _limits(
                    ax,
                    [ds0.p_ref_W.values[:, i]] + [r.result.dataset.p_W.values[0, :, i] for r in ok],
                )
            ax.set_ylabel(f"{'xyz'[i]} [m]")
            ax.grid(alpha=0.3)
        _legend(fig, axes[0])
        fig.suptitle(f"{scn.name} · {case}: position")
        axes[-1].set_xlabel("t [s]")
        paths.append(_save(fig, out / f"{case}-position.png"))

        fig, ax = plt.subplots(figsize=(9, 4.5), layout="constrained")
        for rec in recs:
            ds = rec.result.dataset
            err = np.linalg.norm(ds.p_ref_W.values - ds.p_W.values[0], axis=1)
            ax.plot(ds.time.values, err, lw=1.0, label=_label(rec))
        if len(ok) < len(recs):
            done = [r.result.dataset for r in ok]
            _limits(ax, [np.linalg.norm(d.p_ref_W.values - d.p_W.values[0], axis=1) for d in done])
        ax.set_ylabel("‖p_ref − p‖ [m]")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        _legend(fig, ax)
        fig.suptitle(f"{scn.name} · {case}: position error")
        paths.append(_save(fig, out / f"{case}-error.png"))

        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, layout="constrained")
        for i, (ax, name) in enumerate(zip(axes, ("roll", "pitch", "yaw"), strict=True)):
            if i == 2:
                ax.plot(t, np.degrees(ds0.yaw_ref.values), "k--", lw=1.2, label="reference")
            for rec in recs:
                ds = rec.result.dataset
                ax.plot(
                    ds.time.values, np.degrees(ds.rpy.values[0, :, i]), lw=1.0, label=_label(rec)
                )
            if len(ok) < len(recs):
                _limits(ax, [np.degrees(r.result.dataset.rpy.values[0, :, i]) for r in ok])
            ax.set_ylabel(f"{name} [deg]")
            ax.grid(alpha=0.3)
        handles, labels = axes[2].get_legend_handles_labels()
        fig.legend(
            handles, labels, loc="outside lower center", fontsize=8, ncol=min(3, len(handles))
        )
        fig.suptitle(f"{scn.name} · {case}: attitude")
        axes[-1].set_xlabel("t [s]")
        paths.append(_save(fig, out / f"{case}-attitude.png"))

        fig, axes = plt.subplots(
            len(recs),
            1,
            figsize=(9, 2.2 * len(recs) + 1.4),
            sharex=True,
            squeeze=False,
            layout="constrained",
        )
        for ax, rec in zip(axes[:, 0], recs, strict=True):
            ds = rec.result.dataset
            cmd = ds.thrust_cmd.values[0]
            b = ds.attrs.get("rotor_speed_b_N_s2")  # set where the rotors fly rotor speeds
            if b:
                vals, unit = np.sqrt(np.maximum(cmd, 0.0) / b), "Ω_cmd [rad/s]"
            else:
                vals, unit = cmd, "f_cmd [N]"
            every = max(1, len(ds.time.values) // 12)
            for j in range(vals.shape[1]):
                st = rotor_style(j)
                ax.plot(
                    ds.time.values,
                    vals[:, j],
                    lw=0.9,
                    color=st["color"],
                    ls=st["ls"],
                    marker=st["marker"],
                    markevery=every,
                    ms=3.5,
                    label=f"rotor {j + 1}",
                )
            ax.set_ylabel(unit)
            ax.set_title(_label(rec), fontsize=9)
            ax.grid(alpha=0.3)
        _legend(fig, axes[0, 0], ncol=8)
        axes[-1, 0].set_xlabel("t [s]")
        paths.append(_save(fig, out / f"{case}-actuators.png"))

        fig = plt.figure(figsize=(7, 6.5), layout="constrained")
        ax3 = fig.add_subplot(projection="3d")
        ref = ds0.p_ref_W.values
        ax3.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1.2, label="reference")
        for rec in ok:  # a run that stopped would stretch the box; it is in the 2-D plots
            p = rec.result.dataset.p_W.values[0]
            ax3.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.0, label=rec.variant_title)
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m]")
        _legend(fig, ax3)
        fig.suptitle(f"{scn.name} · {case}: path")
        paths.append(_save(fig, out / f"{case}-path.png"))

        if scn.report.disturbance_plot:
            path = _disturbance_figure(scn, case, recs, out)
            if path is not None:
                paths.append(path)
    return paths


def _disturbance_figure(scn: Scenario, case: str, recs: list[RunRecord], out: Path) -> Path | None:
    # only runs whose result carries the true disturbance next to the estimate (the blocks say
    # so through their post-processing); others (e.g. an LPID in the same comparison) have none
    fl_recs = [r for r in recs if "disturbance_true" in r.result.dataset]
    if not fl_recs:
        return None
    fig, axes = plt.subplots(
        len(DIST_SHOWN), 1, figsize=(9, 10.5), sharex=True, layout="constrained"
    )
    for rec in fl_recs:
        ds = rec.result.dataset
        t = ds.time.values
        cs = ds.controller_state.values[0]
        ok = np.all(np.isfinite(cs), axis=1)
        d_true = ds.disturbance_true.values[0]
        names = list(ds.controller_state_name.values)
        for ax, (name, label) in zip(axes, DIST_SHOWN, strict=True):
            j = names.index(name)
            line = ax.plot(t[ok], cs[ok, j], lw=1.0, label=f"estimate, {rec.variant_title}")
            ax.plot(
                t[ok],
                d_true[ok, j],
                lw=0.8,
                ls=":",
                color=line[0].get_color(),
                label=f"true (eq. 58), {rec.variant_title}",
            )
            ax.set_ylabel(label, fontsize=8)
            ax.grid(alpha=0.3)
    _legend(fig, axes[0], ncol=2)
    fig.suptitle(f"{scn.name} · {case}: disturbance observer")
    axes[-1].set_xlabel("t [s]")
    return _save(fig, out / f"{case}-disturbance.png")
