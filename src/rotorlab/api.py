"""``rotorlab.run_scenario``: run any scenario file into its folder, whatever it is.

A scenario with ``[campaign]`` is a campaign (every case × variant flown many times with
dispersions, stored chunk by chunk, resumable); one with ``[[cases]]`` / ``[[variants]]`` a
comparison (every case × variant once, with ``comparison.*`` and ``runs/``); any other a
single run or a batch (``log.nc``, ``metrics.json``, ``metrics.csv``, figures). This is what
``rotorlab run`` calls; it prints the outcome's ``lines``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from rotorlab.experiments.output import json_safe
from rotorlab.experiments.scenario import Scenario, ScenarioError, load_scenario


@dataclass(frozen=True)
class RunOutcome:
    """What :func:`run_scenario` did: the kind of scenario, the folder, the summary lines
    (what ``rotorlab run`` prints), whether every run completed, and the in-memory result of a
    single run or batch (None otherwise) or a campaign's outcome."""

    kind: Literal["run", "comparison", "campaign", "world"]
    out: Path
    lines: tuple[str, ...]
    ok: bool
    result: Any = None
    campaign: Any = None


def run_scenario(
    scenario: Scenario | str | Path,
    out: str | Path,
    *,
    seed: int | None = None,
    batch: int | None = None,
    engine: Literal["compiled", "python"] = "compiled",
    plots: bool = True,
    runs: int | None = None,
    resume: bool = False,
    scheduler: str | None = None,
    progress: bool = False,
    notify: Callable[[str], None] | None = None,
) -> RunOutcome:
    """Run ``scenario`` (a :class:`Scenario`, a built-in name or a TOML file) into ``out``.

    ``seed`` overrides the scenario's seed (≥ 0); ``batch`` (≥ 1) and ``engine`` apply to a
    single scenario; ``runs``, ``resume`` and ``scheduler`` (a ``dask.distributed`` address)
    to a campaign; ``plots`` draws the figures; ``progress`` shows a bar (a line every few
    seconds on a pipe); ``notify`` receives compile notes. A folder is written whole (a
    campaign's chunk by chunk): nothing half-made is left behind. Options that do not apply
    to the scenario's kind are refused with a :class:`ScenarioError` naming them.
    """
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    out = Path(out)
    if seed is not None and seed < 0:
        raise ScenarioError(f"--seed: must be ≥ 0, got {seed}")
    if batch is not None and batch < 1:
        raise ScenarioError(f"--batch: must be ≥ 1, got {batch}")
    if scn.campaign is not None:
        if batch is not None or engine != "compiled":
            raise ScenarioError(
                f"{scn.name} is a campaign: --batch and --engine do not apply (its runs come "
                "from [campaign]; --runs sets how many)"
            )
        return _campaign(
            scn.with_changes(seed=seed) if seed is not None else scn,
            out,
            runs=runs,
            resume=resume,
            scheduler=scheduler,
            plots=plots,
            bar=progress,
            notify=notify,
        )
    for name, given in (("--runs", runs), ("--scheduler", scheduler)):
        if given is not None:
            raise ScenarioError(f"{name}: applies to campaigns (a scenario with [campaign])")
    if resume:
        raise ScenarioError("--resume: applies to campaigns (a scenario with [campaign])")
    from rotorlab.experiments.output import staged_output

    what = f"rotorlab run {scn.name}"
    if scn.is_world:
        if engine != "compiled":
            raise ScenarioError(f"{scn.name} is a world: it flies the compiled engine only")
        if scn.is_comparison:
            if batch is not None:
                raise ScenarioError(f"{scn.name} is a comparison of worlds: --batch does not apply")
            from rotorlab.experiments.worlds import world_comparison
            from rotorlab.viz.worlds import world_figures

            with staged_output(out, what=what) as stage:
                lines = world_comparison(
                    scn.with_changes(seed=seed) if seed is not None else scn,
                    stage,
                    draw=world_figures if plots else None,
                    notify=notify,
                )
            return RunOutcome(
                "comparison", out, tuple(line.replace("{out}", str(out)) for line in lines), True
            )
        return _world(scn, out, seed=seed, batch=batch, plots=plots, notify=notify)
    if scn.is_comparison:
        if batch is not None or engine != "compiled":
            raise ScenarioError(
                f"{scn.name} is a comparison (cases × variants): --batch and --engine "
                "apply to single scenarios; run one row's runs/<row>/scenario.toml instead"
            )
        with staged_output(out, what=what) as stage:
            lines = _comparison(
                scn.with_changes(seed=seed) if seed is not None else scn,
                stage,
                plots=plots,
                bar=progress,
                notify=notify,
            )
        return RunOutcome(
            "comparison", out, tuple(line.replace("{out}", str(out)) for line in lines), True
        )
    return _single(
        scn, out, seed=seed, batch=batch, engine=engine, plots=plots, bar=progress, notify=notify
    )


def _single(
    scn: Scenario,
    out: Path,
    *,
    seed: int | None,
    batch: int | None,
    engine: Any,
    plots: bool,
    bar: bool,
    notify: Any,
) -> RunOutcome:
    from rotorlab.experiments.metrics import summary
    from rotorlab.experiments.output import staged_output, write_run
    from rotorlab.experiments.runner import simulate

    with staged_output(out, what=f"rotorlab run {scn.name}") as stage:
        result = simulate(scn, seed=seed, batch=batch, engine=engine, progress=bar, notify=notify)
        if result.n_runs > 1000 and notify is not None:
            notify(f"writing {result.n_runs} runs' metrics and logs...")
        figures = []
        if plots:
            from rotorlab.viz.plots import write_plots

            figures = write_plots(result, stage)
        write_run(result, stage, figures=figures)
    m = json_safe(summary(result))["metrics"]
    keys = ("rmse_x_m", "rmse_y_m", "rmse_z_m", "rmse_yaw_rad", "saturation_time_s")
    vals = [m[k] if m[k] is not None else float("nan") for k in keys]
    lines = [
        f"{result.scenario['name']}: {result.message}",
        *(f"  warning: {w}" for w in result.warnings),
        "  rmse x/y/z = {:.4g}/{:.4g}/{:.4g} m, rmse yaw = {:.4g} rad, saturated {:.4g} s".format(
            *vals
        ),
        f"  wrote {out}/: scenario.toml log.nc metrics.json metrics.csv"
        + "".join(" " + p.name for p in figures),
    ]
    return RunOutcome("run", out, tuple(lines), bool(result.ok), result=result)


def _world(
    scn: Scenario, out: Path, *, seed: int | None, batch: int | None, plots: bool, notify: Any
) -> RunOutcome:
    from rotorlab.experiments.output import staged_output
    from rotorlab.experiments.worlds import simulate_world, world_summary, write_world

    with staged_output(out, what=f"rotorlab run {scn.name}") as stage:
        result = simulate_world(scn, seed=seed, batch=batch, notify=notify)
        figures = []
        if plots:
            from rotorlab.viz.worlds import world_figures

            figures = world_figures(result, stage)
        write_world(result, stage, figures=figures)
    w = json_safe(world_summary(result))["world"]
    sag = w["worst_height_sag_m"]
    lines = [
        f"{scn.name}: {result.message}",
        *(f"  warning: {x}" for x in result.warnings),
        f"  closest approach {w['min_separation_m']:.4g} m at {w['min_separation_time_s']:.4g} s"
        f" ({' and '.join(str(n) for n in w['min_separation_pair'])}); collisions "
        f"{w['collisions']}; worst height sag " + (f"{sag:.4g} m" if sag is not None else "n/a"),
        f"  wrote {out}/: scenario.toml log.nc metrics.json metrics.csv"
        + "".join(" " + p.name for p in figures),
    ]
    return RunOutcome("world", out, tuple(lines), bool(result.ok), result=result)


def _comparison(scn: Scenario, out: Path, *, plots: bool, bar: bool, notify: Any) -> list[str]:
    """Every case × variant into ``out``; the lines to print once it is in place."""
    from rotorlab.experiments.comparison import (
        comparison_rows,
        run_comparison,
        verdict,
        write_comparison,
    )

    records = run_comparison(scn, progress=bar, notify=notify)
    figures = []
    if plots:
        from rotorlab.viz.comparison_plots import comparison_figures

        figures = comparison_figures(scn, records, out)
    written = write_comparison(scn, records, out, figures=figures)
    lines = [f"{scn.name}: {len(records)} runs"]
    for line in verdict(scn, comparison_rows(scn, records)):
        lines.append("  " + line.lstrip("- ").replace("**", ""))
    lines.append("  wrote {out}/: " + " ".join(p.name for p in written) + " runs/")
    return lines


def campaign_plots() -> Any:
    """The figure module campaigns and tunings draw with (this module joins the layers)."""
    from rotorlab.viz import campaign_plots as figures

    return figures


def _campaign(
    scn: Scenario,
    out: Path,
    *,
    runs: int | None,
    resume: bool,
    scheduler: str | None,
    plots: bool,
    bar: bool,
    notify: Any,
) -> RunOutcome:
    """A campaign into ``out`` (in place, chunk by chunk; see rotorlab.experiments.campaign)."""
    from rotorlab.experiments.campaign import run_campaign
    from rotorlab.experiments.campaign_report import verdict_lines

    o = run_campaign(
        scn,
        out,
        runs=runs,
        resume=resume,
        scheduler=scheduler,
        progress=bar,
        notify=notify,
        plots=campaign_plots() if plots else None,
    )
    p = o.plan
    kept = f", {o.kept_chunks} kept from before" if o.kept_chunks else ""
    lines = [
        f"{p.scenario.name}: {len(p.cells)} cells × {p.runs} runs, {o.flown_chunks} chunks "
        f"flown{kept} in {o.seconds:.1f} s" + (f" on {scheduler}" if scheduler else "")
    ]
    lines += ["  " + line for line in verdict_lines(o)]
    lines += [f"  warning: {w}" for w in o.warnings[:5]]
    if len(o.warnings) > 5:
        lines.append(f"  ({len(o.warnings) - 5} more warnings in report.md)")
    lines.append(f"  wrote {out}/: " + " ".join(f.name for f in o.files) + " logs.zarr worst/")
    return RunOutcome("campaign", out, tuple(lines), True, campaign=o)


__all__ = ["RunOutcome", "campaign_plots", "run_scenario"]
