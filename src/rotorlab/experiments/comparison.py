"""Comparisons: a scenario's cases × variants, run, measured per window, reported.

A scenario with ``[[cases]]`` and/or ``[[variants]]`` (see :class:`ChangeSet`) is a
comparison: every case is run with every variant, and :func:`write_comparison` writes

* ``runs/<case>--<variant>/``: ``scenario.toml`` (resolved, re-runnable) and ``log.nc``;
* ``comparison.csv`` / ``comparison.md``: one row per case × variant × window with the
  metrics of :func:`window_metrics`;
* ``report.md``: the title and description, the verdict per case and window (variants ranked
  by ``report.primary_metric``, with the margins), the table, the assumptions of
  ``[report]`` and the resolved controller settings of every run;
* the figures of :mod:`rotorlab.viz.comparison_plots` (drawn by the caller, linked from the
  report).

Window metrics: the comparison columns of the metric registry
(:mod:`rotorlab.experiments.metrics`, ``TABLE_METRICS``), sampled at the log rate from t0 up
to t1 or the stop time; with the status and stop time of each run.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab._io import write_whole
from rotorlab.experiments.metrics import METRICS, TABLE_METRICS, Signals
from rotorlab.experiments.metrics import evaluate as evaluate_metrics
from rotorlab.experiments.scenario import ChangeSet, Scenario, dumps_toml, pair_key
from rotorlab.sim.result import SimulationResult
from rotorlab.status import Status

FloatArray = NDArray[np.float64]

TABLE_KEYS = tuple((name, METRICS[name].label) for name in TABLE_METRICS)
"""(metric, column label) of the comparison table, from the metric registry."""


@dataclass
class RunRecord:
    """One case × variant run and its result."""

    case: ChangeSet | None
    variant: ChangeSet | None
    scenario: Scenario
    result: SimulationResult

    @property
    def key(self) -> str:
        return pair_key(self.case, self.variant)

    @property
    def case_name(self) -> str:
        return self.case.name if self.case is not None else "all"

    @property
    def variant_title(self) -> str:
        return self.variant.title if self.variant is not None else "run"


def run_comparison(
    scn: Scenario, *, progress: bool = False, notify: Callable[[str], None] | None = None
) -> list[RunRecord]:
    """Simulate every case × variant of ``scn`` (single runs, compiled engine); ``notify``
    receives a line before and after each compilation."""
    from rotorlab.experiments.runner import simulate

    pairs = scn.comparison_runs()
    bar = None
    if progress:
        from rotorlab.progress import Progress

        bar = Progress(len(pairs), unit="run", desc=scn.name)
    records = []
    try:
        for case, variant in pairs:
            sub = scn.run_of(case, variant)
            records.append(RunRecord(case, variant, sub, simulate(sub, notify=notify)))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return records


def window_metrics(
    result: SimulationResult, t0: float, t1: float, hover: FloatArray | None = None
) -> dict[str, Any]:
    """The comparison metrics (:data:`TABLE_METRICS` of the metric registry) of run 0 over
    [t0, t1).

    ``hover``: the vehicle's hover thrusts [N] (the effort's zero), computed if not given.
    """
    if hover is None:
        hover = _hover_thrusts(result)
    sig = Signals.from_result(result, hover)
    values = evaluate_metrics(sig, TABLE_METRICS, t0, t1)
    out: dict[str, Any] = {
        "window_s": f"{t0:g}-{t1:g}",
        "status": result.statuses[0].name.lower(),
        "stop_time_s": float(result.dataset.stop_time.values[0]),
    }
    out.update({k: float(v[0]) for k, v in values.items()})
    if not np.isnan(out["peak_actuator"]):
        out["peak_actuator_unit"] = "rad/s" if sig.rotor_b else "N"
    return out


def _hover_thrusts(result: SimulationResult) -> FloatArray:
    from rotorlab.analysis.trim import hover_thrusts
    from rotorlab.vehicles.model import Vehicle

    vehicle = Vehicle.model_validate(result.scenario["vehicle"])
    return hover_thrusts(vehicle).thrusts_N


def comparison_rows(scn: Scenario, records: list[RunRecord]) -> list[dict[str, Any]]:
    """One row per run × window (no ``report.windows_s``: the whole of each run, its case's
    own duration — a case may set another ``duration_s`` than the scenario's)."""
    rows = []
    for rec in records:
        hover = _hover_thrusts(rec.result)  # once per run (an LP for N ≥ 5), not per window
        whole = [(0.0, float(rec.result.scenario["duration_s"]) + 1e-9)]
        for t0, t1 in list(scn.report.windows_s) or whole:
            row = {
                "case": rec.case_name,
                "variant": rec.variant.name if rec.variant is not None else "run",
                **window_metrics(rec.result, t0, t1, hover),
            }
            rows.append(row)
    return rows


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "—"
        return f"{v:.4g}"
    return str(v)


def md_cell(text: str) -> str:
    """A Markdown table cell: pipes escaped (GitHub splits cells on unescaped ones)."""
    return str(text).replace("|", "\\|")


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The comparison rows as a GitHub Markdown table (every cell escaped)."""
    cols = [("case", "case"), ("variant", "variant"), ("window_s", "window [s]")]
    cols += [*list(TABLE_KEYS), ("status", "status")]
    lines = ["| " + " | ".join(md_cell(h) for _, h in cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(md_cell(_fmt(r.get(k, ""))) for k, _ in cols) + " |")
    return "\n".join(lines)


def verdict(scn: Scenario, rows: list[dict[str, Any]]) -> list[str]:
    """Per case and window: variants ranked by the primary metric, with the margins."""
    key = scn.report.primary_metric
    out = []
    titles = {v.name: v.title for v in scn.variants}
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["case"], r["window_s"]), []).append(r)
    for (case, window), group in groups.items():
        done = [r for r in group if r["status"] == "complete" and np.isfinite(r[key])]
        failed = [r for r in group if r not in done]
        done.sort(key=lambda r: r[key])
        if not done:
            out.append(f"- **{case}**, {window} s: no variant completed.")
            continue
        best = done[0]
        base = group[0]  # the first variant is the baseline the others are measured against
        base_title = titles.get(base["variant"], base["variant"])
        base_ok = base in done and base[key] > 0

        rel = {
            id(r): (
                f" ({r[key] / base[key]:.3g}× {base_title})" if base_ok and r is not base else ""
            )
            for r in done
        }
        parts = [
            f"{titles.get(r['variant'], r['variant'])} {_fmt(r[key])}{rel[id(r)]}" for r in done[1:]
        ]
        text = (
            f"- **{case}**, {window} s: best {titles.get(best['variant'], best['variant'])} "
            f"with {key} = {_fmt(best[key])}{rel[id(best)]}"
        )
        if parts:
            text += "; then " + ", ".join(parts)
        if failed:
            text += "; did not complete: " + ", ".join(
                f"{titles.get(r['variant'], r['variant'])} ({r['status']} at "
                f"{_fmt(r['stop_time_s'])} s)"
                for r in failed
            )
        out.append(text + ".")
    return out


def write_comparison(
    scn: Scenario, records: list[RunRecord], out: Path, *, figures: Sequence[Path] = ()
) -> list[Path]:
    """Write the comparison folder (module docstring); returns the files written.

    ``figures`` are already written image files (``rotorlab.viz.comparison_plots``) that
    ``report.md`` links; the CLI draws them first (imports run experiments → viz, not back).
    """
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for rec in records:
        d = out / "runs" / rec.key
        d.mkdir(parents=True, exist_ok=True)
        write_whole(d / "scenario.toml", dumps_toml(rec.result.scenario))
        rec.result.to_netcdf(d / "log.nc")
    rows = comparison_rows(scn, records)
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    path = out / "comparison.csv"
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=fields)
    writer.writeheader()
    writer.writerows(rows)
    written.append(write_whole(path, buf.getvalue()))
    table = markdown_table(rows)
    path = out / "comparison.md"
    write_whole(path, f"# {scn.report.title or scn.name}: comparison\n\n{table}\n")
    written.append(path)
    written += list(figures)
    path = out / "report.md"
    write_whole(path, report_text(scn, records, rows, table, figures))
    written.append(path)
    return written


def report_text(
    scn: Scenario,
    records: list[RunRecord],
    rows: list[dict[str, Any]],
    table: str,
    figures: Sequence[Path],
) -> str:
    lines = [f"# {scn.report.title or scn.name}", ""]
    if scn.description:
        lines += [scn.description.strip(), ""]
    lines += [
        f"Scenario `{scn.name}`, seed {scn.seed}, {scn.duration_s:g} s, "
        f"plant `{scn.plant.model}`, physics {scn.rates.physics_hz:g} Hz, "
        f"controller {scn.rates.outer_hz:g}/{scn.rates.inner_hz:g} Hz (outer/inner), "
        f"log {scn.rates.log_hz:g} Hz. Re-run one row with "
        "`rotorlab run <out>/runs/<row>/scenario.toml`.",
        "",
        f"## Verdict (ranked by `{scn.report.primary_metric}`, lower is better)",
        "",
        *verdict(scn, rows),
        "",
        "## Measured",
        "",
        table,
        "",
        "Metrics: see `rotorlab.experiments.comparison` (sampled at the log rate; windows "
        "end early where a run stopped).",
        "",
    ]
    if scn.report.assumptions:
        lines += ["## Assumptions and errata this reproduction relies on", ""]
        lines += [f"- {a}" for a in scn.report.assumptions] + [""]
    lines += ["## Resolved settings of every run", ""]
    for rec in records:
        settings = rec.result.scenario.get("controller", {})  # what the block resolved
        veh = rec.result.scenario["vehicle"]
        lines.append(
            f"- `{rec.key}`: vehicle `{veh.get('name')}` (motor model {veh.get('motor_model')}, "
            f"τ = {veh.get('motor_tau_s')} s, thrust {veh.get('thrust_min_N')}…"
            f"{veh.get('thrust_max_N')} N), plant `{rec.scenario.plant.model}`, "
            f"status {rec.result.status.name.lower()} — {rec.result.message}; controller "
            f"`{_short(settings)}`"
        )
    lines.append("")
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{f.stem}]({f.name})" for f in figures] + [""]
    return "\n".join(lines)


def _short(obj: Any, limit: int = 900) -> str:
    import json

    text = json.dumps(obj, default=str, separators=(", ", ": "))
    return text if len(text) <= limit else text[: limit - 1] + "…"


def all_complete(records: list[RunRecord]) -> bool:
    return all(rec.result.status == Status.COMPLETE for rec in records)
