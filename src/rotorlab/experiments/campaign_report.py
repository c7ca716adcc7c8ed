"""A finished campaign's results: runs.csv, statistics, paired differences, worst runs, figures
and report.md (see :mod:`rotorlab.experiments.campaign` for the folder layout and
:mod:`rotorlab.experiments.statistics` for the conventions)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rotorlab._io import write_whole
from rotorlab.experiments import statistics as st
from rotorlab.experiments.metrics import METRICS
from rotorlab.experiments.output import json_nan, json_safe, rows_column

SATURATED = "saturation_s"
"""The metric whose being > 0 marks a run that hit an actuator limit (rotor speed/thrust)."""


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow(
                {
                    k: (
                        repr(v)
                        if isinstance(v, float) and math.isfinite(v)
                        else ""
                        if isinstance(v, float)
                        else v
                    )
                    for k, v in r.items()
                }
            )
    return buf.getvalue()


def cell_statistics(plan: Any, rows: list[dict[str, str]]) -> dict[str, Any]:
    """Per cell: failures, saturated runs, and :func:`statistics.describe` of every metric
    over the completed runs; per case and variant ≠ baseline: paired differences."""
    spec = plan.spec
    seed = plan.scenario.seed
    by_cell: dict[str, list[dict[str, str]]] = {c.key: [] for c in plan.cells}
    for r in rows:
        by_cell[r["cell"]].append(r)
    cells = []
    for c in plan.cells:
        rs = by_cell[c.key]
        status = [r["status"] for r in rs]
        ok = np.array([s == "complete" for s in status])
        sat = rows_column(rs, SATURATED) > 0 if SATURATED in rs[0] else np.zeros(len(rs), bool)
        k_sat = int(np.sum(sat))
        entry: dict[str, Any] = {
            "key": c.key,
            "case": c.case_name,
            "variant": c.variant_name,
            **st.failures(status, spec.confidence),
            "saturated_runs": k_sat,
            "saturated_rate": k_sat / len(rs),
            "metrics": {},
        }
        entry["saturated_rate_ci"] = list(st.wilson(k_sat, len(rs), spec.confidence))
        for m in spec.metrics:
            vals = rows_column(rs, m)[ok]
            entry["metrics"][m] = st.describe(
                vals,
                seed=seed,
                label=f"{c.key}/{m}",
                resamples=spec.bootstrap_resamples,
                confidence=spec.confidence,
            )
        if c.scenario.is_world:
            entry.update(_world_statistics(plan, c.key, rs))
        cells.append(entry)
    pairs = []
    survival: list[dict[str, Any]] = []
    base = plan.baseline
    for case in dict.fromkeys(c.case_name for c in plan.cells):
        ref = next((c for c in plan.cells if c.case_name == case and c.variant_name == base), None)
        if ref is None:
            continue
        rb = by_cell[ref.key]
        ok_b = np.array([r["status"] == "complete" for r in rb])
        for c in plan.cells:
            if c.case_name != case or c is ref:
                continue
            rv = by_cell[c.key]
            ok_v = np.array([r["status"] == "complete" for r in rv])
            survival.append(
                {
                    "case": case,
                    "variant": c.variant_name,
                    "baseline": base,
                    "both_completed": int(np.sum(ok_v & ok_b)),
                    "only_variant_completed": int(np.sum(ok_v & ~ok_b)),
                    "only_baseline_completed": int(np.sum(~ok_v & ok_b)),
                    "both_failed": int(np.sum(~ok_v & ~ok_b)),
                }
            )
            for m in spec.metrics:
                pairs.append(
                    {
                        "case": case,
                        "variant": c.variant_name,
                        "baseline": base,
                        "metric": m,
                        **st.paired(
                            rows_column(rv, m),
                            rows_column(rb, m),
                            ok_v & ok_b,
                            seed=seed,
                            label=f"{c.key}/{m}",
                            resamples=spec.bootstrap_resamples,
                            confidence=spec.confidence,
                        ),
                    }
                )
            for v in vehicle_names(rv):
                if v not in vehicle_names(rb):
                    continue  # a case's variants fly the same vehicles; a guard, not a rule
                ok_vb = _vehicle_ok(rv, v) & _vehicle_ok(rb, v)
                for m in spec.metrics:
                    col = f"vehicle:{v}:{m}"
                    pairs.append(
                        {
                            "case": case,
                            "variant": c.variant_name,
                            "baseline": base,
                            "metric": col,
                            **st.paired(
                                _column(rv, col),
                                _column(rb, col),
                                ok_vb,
                                seed=seed,
                                label=f"{c.key}/{col}",
                                resamples=spec.bootstrap_resamples,
                                confidence=spec.confidence,
                            ),
                        }
                    )
    return {"cells": cells, "paired": pairs, "survival": survival}


WORLD_STATISTICS = ("min_separation_m", "collisions")
"""The world records a campaign of worlds summarises (over all its runs: a record holds up
to the run's stop, and a collision is often why it stopped)."""


def _world_sections(plan: Any, stats: dict[str, Any], m: str, level: str) -> list[str]:
    """A campaign of worlds' per-vehicle table (the primary metric, paired against the
    baseline vehicle by vehicle) and its world records; nothing for single vehicles."""
    cells = [c for c in stats["cells"] if "vehicles" in c]
    if not cells:
        return []
    unit = METRICS[m].unit
    out = [
        "## Per vehicle",
        "",
        f"Each vehicle's `{m}` [{unit}] over the runs it completed (the tables above are the "
        "means over a world's vehicles); Δ is paired, vehicle by vehicle, against the same "
        f"vehicle under `{plan.baseline}`.",
        "",
        f"| case | variant | vehicle | failed | saturated | mean [{level} CI] | p95 | "
        f"Δ mean vs {plan.baseline} [{level} CI] | win rate |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        for v, dv in c["vehicles"].items():
            d = dv["metrics"][m]
            col = f"vehicle:{v}:{m}"
            p = next(
                (
                    q
                    for q in stats["paired"]
                    if q["case"] == c["case"]
                    and q["variant"] == c["variant"]
                    and q["metric"] == col
                ),
                None,
            )
            delta = (
                "—"
                if p is None
                else f"{_fmt(p['mean_diff'])} {_ci(p['mean_diff_ci_low'], p['mean_diff_ci_high'])}"
            )
            out.append(
                f"| {c['case']} | {c['variant']} | {v} | {dv['failures']} "
                f"({_pct(dv['failure_rate'])}) | {dv['saturated_runs']} | {_fmt(d['mean'])} "
                f"{_ci(d['mean_ci_low'], d['mean_ci_high'])} | {_fmt(d['p95'])} | {delta} | "
                f"{'—' if p is None else _pct(p['win_rate'])} |"
            )
    out += [
        "",
        "## World records",
        "",
        "Over every run (a record holds up to the run's stop): the closest approach of two "
        "vehicles' centres and the collisions (entries of a vehicle into another's sphere).",
        "",
        f"| cell | min separation [m], mean [{level} CI] | p5 | collisions, mean | "
        f"runs with a collision [{level} CI] |",
        "|---|---|---|---|---|",
    ]
    for c in cells:
        sep, hits, cr = (c["world"][k] for k in ("min_separation_m", "collisions", "collided_runs"))
        out.append(
            f"| {c['key']} | {_fmt(sep['mean'])} {_ci(sep['mean_ci_low'], sep['mean_ci_high'])} | "
            f"{_fmt(sep['p5'])} | {_fmt(hits['mean'])} | {cr['count']}/{cr['runs']} "
            f"({_pct(cr['rate'])}) {_ci(cr['rate_ci_low'], cr['rate_ci_high'])} |"
        )
    return [*out, ""]


def _record_unit(name: str) -> str:
    from rotorlab.interactions import RECORD_NAMES

    return next(u for n, u, _m in RECORD_NAMES if n == name)


def vehicle_names(rows: list[dict[str, str]]) -> list[str]:
    """The vehicles of a campaign of worlds' rows, in their columns' order (``vehicle:<name>:
    status``; none for single vehicles)."""
    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            if k.startswith("vehicle:") and k.endswith(":status"):
                seen[k[len("vehicle:") : -len(":status")]] = None
    return list(seen)


def _column(rows: list[dict[str, str]], name: str) -> Any:
    """A column's floats; NaN in a row without it (a chunk stored before the column was
    written: statistics skip NaN)."""
    return np.array([float(r[name]) if r.get(name, "") != "" else math.nan for r in rows])


def _vehicle_ok(rows: list[dict[str, str]], name: str) -> Any:
    return np.array([r.get(f"vehicle:{name}:status") == "complete" for r in rows])


def _world_statistics(plan: Any, key: str, rs: list[dict[str, str]]) -> dict[str, Any]:
    """A cell of worlds: per vehicle its failures and :func:`statistics.describe` of every
    metric over the runs it completed; the world records over every run, and the runs with a
    collision (a Wilson interval)."""
    spec, seed = plan.spec, plan.scenario.seed
    kw = {"seed": seed, "resamples": spec.bootstrap_resamples, "confidence": spec.confidence}
    vehicles: dict[str, Any] = {}
    for v in vehicle_names(rs):
        ok = _vehicle_ok(rs, v)
        statuses = [r.get(f"vehicle:{v}:status", "") for r in rs]
        k_sat = int(np.sum(_column(rs, f"vehicle:{v}:{SATURATED}") > 0))
        vehicles[v] = {
            **st.failures([s for s in statuses if s], spec.confidence),
            "saturated_runs": k_sat,
            "saturated_rate": k_sat / len(rs),
            "metrics": {
                m: st.describe(_column(rs, f"vehicle:{v}:{m}")[ok], label=f"{key}/{v}/{m}", **kw)
                for m in spec.metrics
            },
        }
    world = {
        name: st.describe(_column(rs, f"world:{name}"), label=f"{key}/world/{name}", **kw)
        for name in WORLD_STATISTICS
    }
    hits = _column(rs, "world:collisions")
    n = int(np.isfinite(hits).sum())
    k = int(np.sum(hits > 0))
    lo, hi = st.wilson(k, n, spec.confidence)
    world["collided_runs"] = {"runs": n, "count": k, "rate": k / n if n else math.nan}
    world["collided_runs"].update(rate_ci_low=lo, rate_ci_high=hi)
    return {"vehicles": vehicles, "world": world}


def _worst_run(plan: Any, rows: list[dict[str, str]], key: str) -> tuple[int, str]:
    """The first failed run of the cell, else the one with the largest primary metric."""
    rs = [r for r in rows if r["cell"] == key]
    for r in rs:
        if r["status"] != "complete":
            return int(r["run"]), f"{r['status']} (first failed run)"
    vals = rows_column(rs, plan.primary)
    if not np.any(np.isfinite(vals)):
        return int(rs[0]["run"]), "no finite metric"
    i = int(np.nanargmax(vals))
    return int(rs[i]["run"]), f"largest {plan.primary} = {vals[i]:.4g}"


def write_worst(
    plan: Any, rows: list[dict[str, str]], out: Path, notify: Callable[[str], None] | None
) -> list[dict[str, Any]]:
    """Re-run the worst run of each cell alone, with full logs, into ``worst/<cell>/``."""
    from rotorlab.experiments.output import write_run
    from rotorlab.experiments.runner import simulate

    found = []
    root = out / "worst"
    for k, c in enumerate(plan.cells):
        run, why = _worst_run(plan, rows, c.key)
        folder = root / c.key
        tmp = root / f".{c.key}.tmp-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        result = simulate(plan.run_scenario(k, run), notify=notify)
        write_run(result, tmp)
        shutil.rmtree(folder, ignore_errors=True)
        tmp.replace(folder)
        found.append(
            {
                "cell": c.key,
                "run": run,
                "why": why,
                "status": result.status.name.lower(),
                "folder": f"worst/{c.key}",
            }
        )
    return found


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _ci(lo: float, hi: float, digits: int = 4) -> str:
    return f"[{_fmt(lo, digits)}, {_fmt(hi, digits)}]"


def _pct(v: float) -> str:
    return "—" if not math.isfinite(v) else f"{100 * v:.1f} %"


def _verdict(plan: Any, stats: dict[str, Any]) -> list[str]:
    m = plan.primary
    unit = METRICS[m].unit
    level = f"{100 * plan.spec.confidence:g} %"
    lines = []
    for p in stats["paired"]:
        if p["metric"] != m:
            continue
        lo, hi = p["mean_diff_ci_low"], p["mean_diff_ci_high"]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            verdict = "not enough paired runs to compare"
        elif hi < 0:
            verdict = f"**{p['variant']} is better** (lower {m})"
        elif lo > 0:
            verdict = f"**{p['variant']} is worse** (higher {m})"
        else:
            verdict = f"no significant difference at {level}"
        lines.append(
            f"- {p['case']}: {p['variant']} − {p['baseline']}: mean {m} difference "
            f"{_fmt(p['mean_diff'])} {unit} {_ci(lo, hi)} ({level} CI, {p['pairs']} paired runs); "
            f"{p['variant']} lower in {_pct(p['win_rate'])} of pairs → {verdict}."
        )
    for c in stats["cells"]:
        if c["failures"]:
            reasons = ", ".join(f"{k} {v}" for k, v in c["reasons"].items())
            lo, hi = c["failure_rate_ci_low"], c["failure_rate_ci_high"]
            lines.append(
                f"- {c['key']}: {c['failures']} of {c['runs']} runs failed, "
                f"{_pct(c['failure_rate'])} ({level} CI {_pct(lo)} – {_pct(hi)}; {reasons})."
            )
    for s in stats.get("survival", []):
        if s["only_variant_completed"] or s["only_baseline_completed"]:
            lines.append(
                f"- {s['case']}: on the same runs, {s['variant']} completed "
                f"{s['only_variant_completed']} that {s['baseline']} failed, and failed "
                f"{s['only_baseline_completed']} that {s['baseline']} completed "
                f"({s['both_failed']} failed with both)."
            )
    if not any(c["failures"] for c in stats["cells"]):
        lines.append("- No run of any cell failed.")
    return lines


def report_text(
    plan: Any,
    stats: dict[str, Any],
    worst: list[dict[str, Any]],
    figures: list[Path],
    warnings: list[str],
) -> str:
    scn = plan.scenario
    spec = plan.spec
    m = plan.primary
    unit = METRICS[m].unit
    level = f"{100 * spec.confidence:g} %"
    title = scn.report.title or scn.name
    out = [f"# {title} — campaign", ""]
    if scn.description:
        out += [" ".join(scn.description.split()), ""]
    out += [
        f"{len(plan.cells)} cells (cases × variants) × {plan.runs} runs = "
        f"{len(plan.cells) * plan.runs} runs; seed {scn.seed}; run 0 of every cell is the "
        "nominal scenario, runs 1… draw the dispersions below. Run i of every cell uses the "
        "same draws, wind and sensor streams (common random numbers): differences are paired.",
        "",
        "## Answer",
        "",
        f"Primary metric: `{m}` [{unit}] — {METRICS[m].meaning}. Lower is better. Baseline: "
        f"`{plan.baseline}`.",
        "",
        *_verdict(plan, stats),
        "",
    ]
    for case in dict.fromkeys(c["case"] for c in stats["cells"]):
        out += [f"### Case `{case}`", ""]
        out += [
            f"| variant | runs | failed | saturated | mean {m} [{level} CI] | "
            f"median [{level} CI] | p95 | Δ mean vs {plan.baseline} [{level} CI] | win rate |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for c in stats["cells"]:
            if c["case"] != case:
                continue
            d = c["metrics"][m]
            p = next(
                (
                    q
                    for q in stats["paired"]
                    if q["case"] == case and q["variant"] == c["variant"] and q["metric"] == m
                ),
                None,
            )
            delta = (
                "—"
                if p is None
                else f"{_fmt(p['mean_diff'])} {_ci(p['mean_diff_ci_low'], p['mean_diff_ci_high'])}"
            )
            win = "—" if p is None else _pct(p["win_rate"])
            out.append(
                f"| {c['variant']} | {c['runs']} | {c['failures']} ({_pct(c['failure_rate'])}) | "
                f"{c['saturated_runs']} ({_pct(c['saturated_rate'])}) | {_fmt(d['mean'])} "
                f"{_ci(d['mean_ci_low'], d['mean_ci_high'])} | {_fmt(d['median'])} "
                f"{_ci(d['median_ci_low'], d['median_ci_high'])} | {_fmt(d['p95'])} | {delta} | "
                f"{win} |"
            )
        out.append("")
    out += _world_sections(plan, stats, m, level)
    out += ["## Dispersions", ""]
    if plan.cells[0].dispersions:
        out += ["| key | distribution | mode | unit | bounds | note |", "|---|---|---|---|---|---|"]
        for d in plan.cells[0].dispersions:
            s = d.spec
            if s.dist in ("normal", "truncnormal"):
                params = f"mean {s.mean:g}, std {s.std:g}"
                if s.dist == "truncnormal":
                    params += f", in [{s.low:g}, {s.high:g}]"
            elif s.dist == "choice":
                params = "one of " + ", ".join(map(str, s.values))
            else:
                params = f"[{s.low:g}, {s.high:g}]"
            note = "truncated at the bounds" if d.truncated else ""
            if d.decl.per_rotor:
                note = (note + "; " if note else "") + "one draw per rotor"
            elif d.decl.joint:
                note = (note + "; " if note else "") + "one draw for the whole value"
            out.append(
                f"| `{d.key}` | {s.dist} ({params}) | {s.mode} | {d.decl.unit} | "
                f"[{d.decl.lower:g}, {d.decl.upper:g}] | {note} |"
            )
    else:
        out.append("None: the runs differ only in their random streams (wind, sensors).")
    out += [
        "",
        "Modes: absolute v = x, offset v = nominal + x, relative v = nominal (1 + x), scale "
        "v = nominal x. The controller keeps its nominal design (`design_vehicle`).",
        "",
        "## All metrics",
        "",
        f"Over the completed runs of each cell; {level} percentile-bootstrap intervals "
        f"({spec.bootstrap_resamples} resamples, seeded). `statistics.csv` has every column.",
        "",
        "| cell | metric | n | mean [CI] | median [CI] | std | p5 | p95 | max |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in stats["cells"]:
        for name, d in c["metrics"].items():
            out.append(
                f"| {c['key']} | `{name}` [{METRICS[name].unit}] | {d['n']} | {_fmt(d['mean'])} "
                f"{_ci(d['mean_ci_low'], d['mean_ci_high'])} | {_fmt(d['median'])} "
                f"{_ci(d['median_ci_low'], d['median_ci_high'])} | {_fmt(d['std'])} | "
                f"{_fmt(d['p5'])} | {_fmt(d['p95'])} | {_fmt(d['max'])} |"
            )
    out += ["", "## Figures", ""]
    out += [f"![{f.stem}]({f.name})" for f in figures] or ["(not drawn: --no-plots)"]
    if worst:
        out += [
            "",
            "## Worst runs",
            "",
            "Each re-run alone with full logs; `rotorlab run <folder>/scenario.toml` replays it.",
            "",
        ]
        out += [f"- {w['cell']}: run {w['run']} ({w['why']}) → `{w['folder']}/`" for w in worst]
    out += [
        "",
        "## How to read it",
        "",
        "- A run *fails* when it stops before the end (diverged, tumbled, crashed, non-finite "
        "state, …); failure rates carry Wilson score intervals. Metric statistics are over the "
        "completed runs only, so read them with the failure rate.",
        f"- *Saturated*: runs in which some actuator was clipped for a while (`{SATURATED}` > 0).",
        "- Paired difference: variant − baseline on the same run i (same draws and streams), "
        "over the runs both completed; win rate: share of pairs where the variant is lower "
        "(ties count half).",
    ]
    if scn.report.assumptions:
        out += ["", "## Assumptions", "", *(f"- {a}" for a in scn.report.assumptions)]
    if warnings:
        out += ["", "## Warnings", "", *(f"- {w}" for w in warnings)]
    return "\n".join(out) + "\n"


def write_results(
    plan: Any,
    store: Any,
    *,
    plots: Any = None,
    notify: Callable[[str], None] | None = None,
    warnings: list[str] | None = None,
) -> list[Path]:
    """Every final file of a finished campaign (each written whole, then renamed)."""
    out = store.out
    rows = store.rows()
    header = list(rows[0])
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    files = [write_whole(out / "runs.csv", buf.getvalue())]
    stats = cell_statistics(plan, rows)
    flat = []
    for c in stats["cells"]:
        base = {
            k: c[k]
            for k in (
                "key",
                "case",
                "variant",
                "runs",
                "failures",
                "failure_rate",
                "failure_rate_ci_low",
                "failure_rate_ci_high",
                "saturated_runs",
                "saturated_rate",
            )
        }
        for name, d in c["metrics"].items():
            flat.append({**base, "metric": name, "unit": METRICS[name].unit, **d})
        for v, dv in c.get("vehicles", {}).items():  # a campaign of worlds: per vehicle
            vb = {**base, **{k: dv[k] for k in base if k in dv}}
            for name, d in dv["metrics"].items():
                vb_name = f"vehicle:{v}:{name}"
                flat.append({**vb, "metric": vb_name, "unit": METRICS[name].unit, **d})
        for name in WORLD_STATISTICS if "world" in c else ():
            flat.append(
                {**base, "metric": f"world:{name}", "unit": _record_unit(name), **c["world"][name]}
            )
    files.append(write_whole(out / "statistics.csv", _csv(flat)))
    files.append(
        write_whole(out / "statistics.json", json.dumps(json_safe(stats), indent=2) + "\n")
    )
    files.append(write_whole(out / "paired.csv", _csv(stats["paired"])))
    worst = write_worst(plan, rows, out, notify) if plan.spec.keep_worst else []
    figures: list[Path] = []
    if plots is not None:  # the figure module (rotorlab.viz.campaign_plots)
        figures = plots.campaign_figures(plan, rows, stats, store.zarr, out)
    files.append(
        write_whole(out / "report.md", report_text(plan, stats, worst, figures, warnings or []))
    )
    from rotorlab.experiments.output import MARKER

    write_whole(out / MARKER, json.dumps({"written_by": f"campaign {plan.scenario.name}"}) + "\n")
    return [*files, *figures]


def verdict_lines(outcome: Any) -> list[str]:
    """The report's answer as plain lines (for the terminal), from ``statistics.json``."""
    path = outcome.out / "statistics.json"
    if not path.is_file():
        return ["(unfinished: rerun with --resume)"]
    stats = json_nan(json.loads(path.read_text()))
    return [line.lstrip("- ").replace("**", "") for line in _verdict(outcome.plan, stats)]


__all__ = ["cell_statistics", "report_text", "verdict_lines", "write_results", "write_worst"]
