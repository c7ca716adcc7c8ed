"""What a tuning writes: ``trials.csv``, ``best.json``, ``report.md``, the figures, and the
held-out test of every variant's best gains."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rotorlab._io import write_whole
from rotorlab.experiments.output import json_nan, json_safe
from rotorlab.experiments.scenario import (
    Scenario,
    TuningSpec,
    dumps_toml,
    scenario_from_dict,
)
from rotorlab.experiments.tuning_core import (
    TEST_FIRST_RUN,
    _campaign_view,
    _cells_of,
    evaluate_cell,
    objective,
)


# --------------------------------------------------------------------------- outputs
def _trials_csv(studies: dict[str, Any], spec: TuningSpec) -> str:
    keys = list(dict.fromkeys(k for v in studies for k in spec.space(v)))
    lines = [
        ",".join(
            [
                "variant",
                "number",
                "state",
                "value",
                "train_metric_stat",
                "train_failure_rate",
                *keys,
            ]
        )
    ]
    for v, s in studies.items():
        for t in s.trials:
            tr = t.user_attrs.get("train", {})
            cells = [
                v,
                str(t.number),
                t.state.name.lower(),
                "" if t.value is None else repr(float(t.value)),
                repr(tr["metric_stat"]) if tr.get("metric_stat") is not None else "",
                repr(tr["failure_rate"]) if "failure_rate" in tr else "",
                *(repr(float(t.params[k])) if k in t.params else "" for k in keys),
            ]
            lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def _nested(changes: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in changes.items():
        cur = out
        parts = key.split(".")
        for p in parts[:-1]:
            cur = cur.setdefault(p, {})
        cur[parts[-1]] = value
    return out


def write_outputs(
    scn: Scenario,
    out: Path,
    studies: dict[str, Any],
    best: dict[str, dict[str, Any]],
    train: Any,
    *,
    plots: Any,
    notify: Callable[[str], None] | None,
    scheduler: str | None,
) -> tuple[list[Path], dict[str, Any]]:
    """best.toml, tuned-scenario.toml, trials.csv, the held-out campaign, figures, report."""
    from rotorlab.experiments.campaign import run_campaign

    spec = scn.tuning
    assert spec is not None
    files = []
    write_whole(
        out / "best.toml",
        "# the tuned values per variant (dotted keys of the scenario)\n"
        + dumps_toml({v: _nested(p) for v, p in best.items()}),
    )
    files.append(out / "best.toml")
    test_cases = list(spec.test_cases) or None
    tuned = _campaign_view(
        scn, runs=max(spec.test_runs, 1), first_run=TEST_FIRST_RUN, cases=test_cases, changes=best
    )
    tuned_data = copy.deepcopy(tuned.model_dump(mode="json"))
    tuned_data["campaign"]["log_hz"] = 10.0
    tuned_data["campaign"]["keep_worst"] = True
    from rotorlab.experiments.scenario import _jsonable

    write_whole(out / "tuned-scenario.toml", dumps_toml(_jsonable(tuned_data)))
    files.append(out / "tuned-scenario.toml")
    write_whole(out / "trials.csv", _trials_csv(studies, spec))
    files.append(out / "trials.csv")
    report: dict[str, Any] = {"variants": {}}
    test_stats = None
    if spec.test_runs > 0:
        test_dir = out / "test"
        test_scn = scenario_from_dict(tuned_data, origin="tuned-scenario.toml")
        if test_dir.exists():
            import shutil

            shutil.rmtree(test_dir)
        run_campaign(test_scn, test_dir, scheduler=scheduler, plots=plots, notify=notify)
        test_stats = json_nan(json.loads((test_dir / "statistics.json").read_text()))
    for v in best:
        if v in studies:
            bt = studies[v].best_trial
            entry = {
                "best_value": bt.value,
                "best_params": dict(bt.params),
                "trial": bt.number,
                "trials": _completed(studies[v]),
                "train": bt.user_attrs.get("train", {}),
            }
        else:  # not tuned: its J on the same training runs, for comparison
            cells = _cells_of(train, v)
            res = [evaluate_cell(train, c, [{}]) for c in cells]
            tr = objective(
                spec,
                *(
                    np.concatenate([r[k][0] for r in res])
                    for k in ("metric", "ok", "effort", "saturation")
                ),
            )
            entry = {
                "best_value": tr.value,
                "best_params": {},
                "trial": None,
                "train": {
                    "metric_stat": tr.metric_stat,
                    "failure_rate": tr.failure_rate,
                    "runs": tr.runs,
                },
            }
        if test_stats is not None:
            test_cells = [c for c in test_stats["cells"] if c["variant"] == v]
            entry["test"] = [
                {
                    "case": c["case"],
                    "failure_rate": c["failure_rate"],
                    **{
                        k: c["metrics"][spec.metric][k]
                        for k in ("n", "mean", "mean_ci_low", "mean_ci_high", "median")
                    },
                }
                for c in test_cells
            ]
        report["variants"][v] = entry
    report["paired"] = [
        p for p in (test_stats or {}).get("paired", []) if p["metric"] == spec.metric
    ]
    write_whole(out / "tuning-summary.json", json.dumps(json_safe(report), indent=2) + "\n")
    figs = plots.study_figures(studies, out) if plots is not None else []
    write_whole(out / "report.md", _report_md(scn, report, figs))
    files += [out / "tuning-summary.json", *figs, out / "report.md"]
    return files, report


def _completed(study: Any) -> int:
    """The trials of a study that were flown and told (what the best value was chosen from)."""
    import optuna

    return sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)


def _budget_text(spec: TuningSpec, report: dict[str, Any]) -> str:
    """The trials actually flown per tuned variant (a study may hold more than
    ``tuning.trials`` when an earlier run had a larger ``--trials``)."""
    runs = {v: e["trials"] for v, e in report["variants"].items() if e.get("trials") is not None}
    if not runs:
        return "no variant tuned"
    counts = set(runs.values())
    if counts == {spec.trials}:
        return f"{spec.trials} trials each"
    if len(counts) == 1:
        return f"{counts.pop()} trials each (tuning.trials = {spec.trials})"
    return ", ".join(f"{v} {n}" for v, n in runs.items()) + (
        f" trials (tuning.trials = {spec.trials})"
    )


def _sampler_text(spec: TuningSpec, variants: list[str]) -> str:
    """The samplers of the report's variants in words."""
    own = {v: spec.variant_sampler[v] for v in variants if v in spec.variant_sampler}
    if not own:
        return f"sampler `{spec.sampler}`"
    parts = [f"`{kind}` for {v}" for v, kind in own.items()]
    if len(own) < len(variants):
        parts.append(f"`{spec.sampler}` for the others")
    return "samplers " + ", ".join(parts)


def _f(v: Any) -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.4g}"


def _report_md(scn: Scenario, report: dict[str, Any], figs: list[Path]) -> str:
    spec = scn.tuning
    assert spec is not None
    terms = [
        f"{spec.statistic} of `{spec.metric}` over the completed training runs",
        f"{spec.failure_penalty:g} × failed fraction",
    ]
    if spec.effort_weight:
        terms.append(f"{spec.effort_weight:g} × mean `effort_N2_s`")
    if spec.saturation_weight:
        terms.append(f"{spec.saturation_weight:g} × mean `saturation_s`")
    out = [f"# Tuning: {scn.report.title or scn.name}", ""]
    if scn.description:
        out += [" ".join(scn.description.split()), ""]
    n_cases = max(1, len(scn.cases))
    out += [
        f"Every variant tuned with the same budget ({_budget_text(spec, report)}, "
        f"{_sampler_text(spec, list(report['variants']))}, generations of {spec.batch}, "
        f"seed {spec.seed}) on the same "
        f"objective J = {' + '.join(terms)}, over {n_cases} training case(s) × "
        f"{spec.train_runs} run(s). The best trial of each variant is re-flown on "
        f"{len(spec.test_cases) or n_cases} held-out case(s) × {spec.test_runs} runs "
        f"(streams from {TEST_FIRST_RUN:,}, never seen in training): `test/`.",
        "",
        "## Results",
        "",
        f"| variant | best J (train) | train {spec.statistic} {spec.metric} | train failed | "
        f"test case | test mean {spec.metric} [95 % CI] | test median | test failed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v, e in report["variants"].items():
        tr = e.get("train", {})
        for k, t in enumerate(e.get("test", [{}])):
            head = (
                (
                    f"| {v} | {_f(e['best_value'])} | {_f(tr.get('metric_stat'))} | "
                    f"{_f(100 * tr.get('failure_rate', math.nan))} % |"
                )
                if k == 0
                else "| | | | |"
            )
            out.append(
                f"{head} {t.get('case', '—')} | {_f(t.get('mean'))} "
                f"[{_f(t.get('mean_ci_low'))}, {_f(t.get('mean_ci_high'))}] | "
                f"{_f(t.get('median'))} | {_f(100 * t.get('failure_rate', math.nan))} % |"
            )
    if report.get("paired"):
        out += ["", "## Held-out comparison (paired, same runs)", ""]
        for p in report["paired"]:
            lo, hi = p["mean_diff_ci_low"], p["mean_diff_ci_high"]
            verdict = (
                ("better" if hi < 0 else "worse" if lo > 0 else "no significant difference")
                if math.isfinite(lo) and math.isfinite(hi)
                else "not comparable"
            )
            fails = {
                v: next(
                    (
                        t["failure_rate"]
                        for t in report["variants"][v].get("test", [])
                        if t["case"] == p["case"]
                    ),
                    math.nan,
                )
                for v in (p["variant"], p["baseline"])
            }
            failed = "; failed: " + ", ".join(f"{v} {_f(100 * f)} %" for v, f in fails.items())
            out.append(
                f"- {p['case']}: {p['variant']} − {p['baseline']}: mean {spec.metric} "
                f"difference {_f(p['mean_diff'])} [{_f(lo)}, {_f(hi)}] (95 % CI, {p['pairs']} "
                f"pairs both completed), {p['variant']} lower in {_f(100 * p['win_rate'])} % → "
                f"**{verdict}**{failed}."
            )
    out += ["", "## Tuned values", ""]
    for v, e in report["variants"].items():
        vals = ", ".join(f"`{k}` = {_f(x)}" for k, x in e["best_params"].items())
        out.append(
            f"- {v} (trial {e['trial']}): {vals}"
            if e["trial"] is not None
            else f"- {v}: not tuned (its own gains)"
        )
    out += ["", "## Search space", "", "| key | low | high | log |", "|---|---|---|---|"]
    out += [
        f"| `{k}` | {p.low:g} | {p.high:g} | {'yes' if p.log else 'no'} |"
        for k, p in {k: p for v in report["variants"] for k, p in spec.space(v).items()}.items()
    ]
    out += ["", "## Figures", "", *(f"![{f.stem}]({f.name})" for f in figs)]
    if scn.report.assumptions:
        out += ["", "## Assumptions", "", *(f"- {a}" for a in scn.report.assumptions)]
    return "\n".join(out) + "\n"
