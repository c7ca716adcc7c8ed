"""Figures of a campaign (see :mod:`rotorlab.experiments.campaign`):

* ``box.png`` — one panel per metric, a box per cell (median, quartiles, whiskers at
  p5/p95, the mean as a white dot), completed runs only;
* ``ecdf.png`` — per case, the empirical CDF of the primary metric per variant;
* ``envelope.png`` — per case, the median and the p5–p95 band over the runs of the position
  error norm over time, per variant (from the decimated logs in ``logs.zarr``);
* ``failures.png`` — failure and saturation rates per cell with their Wilson intervals;
* ``vehicles.png`` — a campaign of worlds: per vehicle, a box per cell of its primary metric;

and a tuning's (:mod:`rotorlab.experiments.tuning`) ``history.png``, ``importance-<v>.png``,
``parallel-<v>.png``. The experiments take this module as their ``plots`` argument (they do
not import the figures layer).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rotorlab.experiments.campaign_report import vehicle_names
from rotorlab.experiments.metrics import METRICS
from rotorlab.experiments.output import rows_column


def _cases(plan: Any) -> list[str]:
    return list(dict.fromkeys(c.case_name for c in plan.cells))


def _colors(plan: Any) -> dict[str, Any]:
    names = list(dict.fromkeys(c.variant_name for c in plan.cells))
    cmap = plt.get_cmap("tab10")
    return {n: cmap(i % 10) for i, n in enumerate(names)}


def _legend(fig: Any, handles: list[Any], labels: list[str]) -> None:
    if handles:
        fig.legend(
            handles, labels, loc="outside lower center", ncol=min(4, len(labels)), frameon=False
        )


def _case_panels(plan: Any) -> tuple[Any, list[tuple[Any, str]], dict[str, Any]]:
    """One panel per case, side by side: (figure, [(axes, case)], variant colours)."""
    cases = _cases(plan)
    fig, axes = plt.subplots(
        1,
        len(cases),
        figsize=(max(7.0, 4.6 * len(cases)), 4.2),
        layout="constrained",
        squeeze=False,
    )
    return fig, list(zip(axes[0], cases)), _colors(plan)


def _save(fig: Any, panels: list[tuple[Any, str]], title: str, path: Path) -> Path:
    """The first panel's legend below the axes, the title, the PNG."""
    h, lab = panels[0][0].get_legend_handles_labels()
    _legend(fig, h, lab)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _grid(n: int, most: int, size: tuple[float, float], **kw: Any) -> tuple[Any, Any]:
    """A figure of ``n`` panels, at most ``most`` a row, each ``size`` inches."""
    ncol = min(most, n)
    nrow = math.ceil(n / ncol)
    return plt.subplots(
        nrow,
        ncol,
        figsize=(max(7.0, size[0] * ncol), size[1] * nrow + 0.8),
        layout="constrained",
        squeeze=False,
        **kw,
    )


def _boxes(ax: Any, data: list[Any], labels: list[str], cols: list[Any]) -> None:
    """A box per entry (median, quartiles, whiskers p5/p95, ○ mean), coloured."""
    bp = ax.boxplot(
        data,
        whis=(5, 95),
        showfliers=False,
        patch_artist=True,
        showmeans=True,
        meanprops={
            "marker": "o",
            "markerfacecolor": "white",
            "markeredgecolor": "black",
            "markersize": 4,
        },
    )
    for patch, col in zip(bp["boxes"], cols):
        patch.set_facecolor(col)
        patch.set_alpha(0.6)
    for k, d in enumerate(data):  # a cell with no completed run says so, not a gap
        if d.size == 0:
            ax.text(
                k + 1,
                0.5,
                "no completed run",
                transform=ax.get_xaxis_transform(),
                rotation=90,
                ha="center",
                va="center",
                fontsize=7,
                color="0.3",
            )
    ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right", fontsize=7)
    ax.grid(True, axis="y", alpha=0.3)


def box_figure(plan: Any, rows: list[dict[str, str]], path: Path) -> Path:
    metrics = list(plan.spec.metrics)
    colors = _colors(plan)
    fig, axes = _grid(len(metrics), 3, (4.2, 3.4))
    for ax, m in zip(axes.ravel(), metrics):
        data, labels, cols = [], [], []
        for c in plan.cells:
            rs = [r for r in rows if r["cell"] == c.key and r["status"] == "complete"]
            v = rows_column(rs, m)
            data.append(v[np.isfinite(v)])
            labels.append(c.case_name if len(_cases(plan)) > 1 else c.variant_name)
            cols.append(colors[c.variant_name])
        _boxes(ax, data, labels, cols)
        ax.set_title(f"{m} [{METRICS[m].unit}]", fontsize=9)
    for ax in axes.ravel()[len(metrics) :]:
        ax.set_visible(False)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c, alpha=0.6) for c in colors.values()]
    _legend(fig, handles, list(colors))
    fig.suptitle(
        f"{plan.scenario.name}: completed runs per cell (whiskers p5–p95, ○ mean)", fontsize=10
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def ecdf_figure(plan: Any, rows: list[dict[str, str]], path: Path) -> Path:
    m = plan.primary
    fig, panels, colors = _case_panels(plan)
    for ax, case in panels:
        for c in plan.cells:
            if c.case_name != case:
                continue
            rs = [r for r in rows if r["cell"] == c.key]
            v = np.where([r["status"] == "complete" for r in rs], rows_column(rs, m), np.inf)
            v = np.sort(v)
            y = np.arange(1, v.size + 1) / v.size
            ax.step(
                v[np.isfinite(v)],
                y[np.isfinite(v)],
                where="post",
                color=colors[c.variant_name],
                label=c.variant_name,
            )
        ax.set_xlabel(f"{m} [{METRICS[m].unit}]")
        ax.set_ylabel("fraction of runs ≤ x")
        ax.set_title(case, fontsize=9)
        ax.set_ylim(0, 1.02)
        ax.grid(True, alpha=0.3)
    return _save(
        fig, panels, f"{plan.scenario.name}: empirical CDF of {m} (failed runs never reach 1)", path
    )


def envelope_figure(plan: Any, zarr_path: Path, path: Path) -> Path:
    import xarray as xr

    ds = xr.open_zarr(zarr_path, consolidated=False)
    t = ds["time"].values
    fig, panels, colors = _case_panels(plan)
    for ax, case in panels:
        for c in plan.cells:
            if c.case_name != case:
                continue
            # one cell at a time (bounded memory): runs × time of float32
            e = ds["position_error_m"].isel(cell=c.index).values.astype(float)
            with warnings.catch_warnings():  # times after every run stopped: all NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, med, hi = (
                    np.nanpercentile(e, q, axis=0)
                    if np.isfinite(e).any()
                    else np.full(t.shape, np.nan)
                    for q in (5, 50, 95)
                )
            col = colors[c.variant_name]
            ax.fill_between(t, lo, hi, color=col, alpha=0.2, lw=0)
            ax.plot(t, med, color=col, label=f"{c.variant_name} (median, p5–p95)")
            flying = np.isfinite(e).sum(axis=0)
            if flying.size and flying[-1] < e.shape[0]:  # some runs stopped early
                ax.plot(
                    [],
                    [],
                    " ",
                    label=f"{c.variant_name}: {flying[-1]}/{e.shape[0]} runs "
                    "still flying at the end",
                )
        ax.set_xlabel("t [s]")
        ax.set_ylabel("‖p − p_ref‖ [m]")
        ax.set_title(case, fontsize=9)
        ax.grid(True, alpha=0.3)
    return _save(
        fig,
        panels,
        f"{plan.scenario.name}: position error over time across the runs "
        "(median and p5–p95 of the runs still flying at t: a run that stopped drops "
        "out)",
        path,
    )


def failures_figure(plan: Any, stats: dict[str, Any], path: Path) -> Path:
    cells = stats["cells"]
    x = np.arange(len(cells))
    colors = _colors(plan)  # the variants' colours, as in every campaign figure
    cols = [colors.get(c["variant"], "0.5") for c in cells]
    fig, ax = plt.subplots(figsize=(max(7.0, 0.9 * len(cells) + 2), 4.2), layout="constrained")
    for off, key, lo, hi, hatch in (
        (-0.2, "failure_rate", "failure_rate_ci_low", "failure_rate_ci_high", ""),
        (0.2, "saturated_rate", None, None, "///"),
    ):
        vals = np.array([100 * c[key] for c in cells])
        if lo is not None:
            err = np.array(
                [[100 * (c[key] - c[lo]) for c in cells], [100 * (c[hi] - c[key]) for c in cells]]
            )
        else:
            ci = np.array([c["saturated_rate_ci"] for c in cells]) * 100
            err = np.array([vals - ci[:, 0], ci[:, 1] - vals])
        ax.bar(
            x + off,
            vals,
            width=0.4,
            yerr=np.maximum(err, 0),
            capsize=3,
            color=cols,
            alpha=0.9 if not hatch else 0.35,
            hatch=hatch,
            edgecolor=cols,
        )
    ax.set_xticks(x, [c["key"] for c in cells], rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("runs [%]")
    ax.set_ylim(0, 105)
    ax.grid(True, axis="y", alpha=0.3)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colors.values()]
    handles += [
        plt.Rectangle((0, 0), 1, 1, facecolor="0.4", edgecolor="0.4"),
        plt.Rectangle((0, 0), 1, 1, facecolor="0.4", alpha=0.35, hatch="///", edgecolor="0.4"),
    ]
    _legend(fig, handles, [*colors, "failed (solid)", "saturated (hatched)"])
    fig.suptitle(
        f"{plan.scenario.name}: failure and saturation rates (Wilson intervals)", fontsize=10
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def campaign_figures(
    plan: Any, rows: list[dict[str, str]], stats: dict[str, Any], zarr_path: Path, out: Path
) -> list[Path]:
    """Every campaign figure into ``out``."""
    return [
        box_figure(plan, rows, out / "box.png"),
        ecdf_figure(plan, rows, out / "ecdf.png"),
        envelope_figure(plan, zarr_path, out / "envelope.png"),
        failures_figure(plan, stats, out / "failures.png"),
        *([vehicles_figure(plan, rows, out / "vehicles.png")] if vehicle_names(rows) else []),
    ]


def vehicles_figure(plan: Any, rows: list[dict[str, str]], path: Path) -> Path:
    """A campaign of worlds: one panel per vehicle, a box per cell of its primary metric over
    the runs it completed."""
    names = vehicle_names(rows)
    m = plan.primary
    colors = _colors(plan)
    fig, axes = _grid(len(names), 4, (3.6, 3.2), sharey=True)
    for ax, v in zip(axes.ravel(), names):
        data, labels, cols = [], [], []
        for c in plan.cells:
            rs = [
                r for r in rows if r["cell"] == c.key and r.get(f"vehicle:{v}:status") == "complete"
            ]
            x = rows_column(rs, f"vehicle:{v}:{m}")
            data.append(x[np.isfinite(x)])
            labels.append(c.key if len(_cases(plan)) > 1 else c.variant_name)
            cols.append(colors[c.variant_name])
        _boxes(ax, data, labels, cols)
        ax.set_title(v, fontsize=9)
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    axes[0][0].set_ylabel(f"{m} [{METRICS[m].unit}]", fontsize=8)
    fig.suptitle(f"{plan.scenario.name}: each vehicle's {m} (whiskers p5–p95, ○ mean)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def study_figures(studies: dict[str, Any], out: Path) -> list[Path]:
    """A tuning's figures: ``history.png`` (J per trial and best so far, every variant),
    ``importance-<v>.png`` and ``parallel-<v>.png`` (Optuna's matplotlib plots)."""
    import optuna
    from optuna.visualization import matplotlib as ovm

    paths = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Optuna marks its matplotlib backend experimental
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.0, 4.4), layout="constrained")
        finals = []
        for v, s in studies.items():
            vals = np.array(
                [t.value for t in s.trials if t.state == optuna.trial.TrialState.COMPLETE]
            )
            if vals.size == 0:
                continue
            best = np.minimum.accumulate(vals)
            finals.append(best[-1])
            (line,) = ax.plot(np.arange(vals.size), best, label=f"{v}")
            ax.plot(np.arange(vals.size), vals, ".", ms=3, alpha=0.25, color=line.get_color())
            gap = best / best[-1] - 1.0  # how far above its final best the study still was
            ax2.plot(np.arange(vals.size), np.maximum(gap, 1e-4), color=line.get_color())
        if finals:  # the best values' range, not the failed trials' 1e9
            ax.set_ylim(0.8 * min(finals), 30 * max(finals))
        ax.set_xlabel("trial")
        ax.set_ylabel("objective J (training): dots per trial, line best so far")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax2.set_xlabel("trial")
        ax2.set_ylabel("best so far / final best − 1")
        ax2.set_yscale("log")
        ax2.set_ylim(1e-4, None)
        ax2.set_title(
            "how far above its final best each study still was (0 from its last "
            "improvement on; floor 1e-4)",
            fontsize=9,
        )
        ax2.grid(True, alpha=0.3)
        fig.legend(
            *ax.get_legend_handles_labels(),
            loc="outside lower center",
            ncol=min(6, len(studies)),
            frameon=False,
        )
        fig.suptitle("optimisation history per variant (same budget, same objective)", fontsize=10)
        paths.append(out / "history.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
        for v, s in studies.items():
            n_params = len(s.best_params)
            short = short_study(s)
            for name, fn in (
                ("importance", ovm.plot_param_importances),
                ("parallel", ovm.plot_parallel_coordinate),
            ):
                if name == "importance" and n_params < 2:
                    continue
                axes: Any = fn(short)
                f2: Any = axes.figure if hasattr(axes, "figure") else axes[0].figure
                f2.set_size_inches(7.5, 4.2)
                f2.suptitle(f"{v}: {name}", fontsize=10)
                p = out / f"{name}-{v}.png"
                f2.savefig(p, dpi=110, bbox_inches="tight")
                plt.close(f2)
                paths.append(p)
    return paths


def short_labels(keys: list[str]) -> dict[str, str]:
    """The shortest dotted suffix that tells each key apart (``controller.pid.nonlinear.
    position.fal_delta`` → ``position.fal_delta`` beside ``attitude.fal_delta``)."""
    out: dict[str, str] = {}
    for key in keys:
        parts = key.split(".")
        for n in range(1, len(parts) + 1):
            label = ".".join(parts[-n:])
            if sum(k.split(".")[-n:] == parts[-n:] for k in keys) == 1:
                break
        out[key] = label
    return out


def short_study(study: Any) -> Any:
    """An in-memory copy of ``study``'s finished trials with every parameter named by
    :func:`short_labels`: Optuna's plots label (and cut at ~20 characters) the whole dotted
    key, which made every axis read ``controller.pid.no...``."""
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    names = short_labels(list(dict.fromkeys(k for t in done for k in t.params)))
    copy = optuna.create_study(direction=study.direction)
    for t in done:
        copy.add_trial(
            optuna.trial.create_trial(
                params={names[k]: v for k, v in t.params.items()},
                distributions={names[k]: d for k, d in t.distributions.items()},
                value=t.value,
            )
        )
    return copy


__all__ = ["campaign_figures", "short_labels", "short_study", "study_figures"]
