"""Gain tuning with Optuna: every variant tuned with the same budget and objective, each
generation of trials flown as one compiled batch, studies that survive a kill.

A scenario with a ``[tuning]`` table (:class:`~rotorlab.experiments.scenario.TuningSpec`)
names the gains to tune (dotted keys with ranges), the sampler, the budget and the
objective. ``rotorlab tune FILE --out DIR`` runs one Optuna study per variant (all in one
RDB storage, SQLite ``DIR/study.db`` by default):

* **training set**: the scenario's cases × ``tuning.train_runs`` runs (run 0 nominal, runs 1…
  with ``[campaign.dispersions]`` if the file has them), the same for every trial (common
  random numbers);
* **objective** J = statistic of ``tuning.metric`` over the training runs that completed
  + ``failure_penalty`` × (fraction of training runs that failed)
  + ``effort_weight`` × mean ``effort_N2_s`` + ``saturation_weight`` × mean ``saturation_s``;
  a trial whose every run fails scores :data:`ALL_FAILED`;
* **generations**: ``tuning.batch`` trials are asked at once and flown as one batch per case
  (each run carries its own controller parameters); with ``scheduler`` the cases go to Dask;
* **resume**: run the same command again — finished trials are kept; a generation that was
  asked (wholly or partly) but not told when the process died is completed first — its
  missing trials asked, all of it flown with the parameters given, then told — and trial n
  is asked by a sampler seeded from (seed, n), so a resumed study asks and finds exactly what
  an uninterrupted one would (tested for TPE; random search is history-free; CMA-ES and
  NSGA-II keep their state in the storage). Not exact: raising ``--trials`` on a study whose
  budget ended mid-generation (the rest of that generation is asked with a longer history);
* **held-out test**: the best trial of each variant is flown on ``tuning.test_cases`` (default:
  the training cases) × ``tuning.test_runs`` runs with stream indices from 1,000,000 — a
  campaign in ``DIR/test/`` with statistics and paired differences between the tuned
  variants — and both train and test numbers are reported (overfitting visible).

Outputs: ``best.toml`` (per variant, the tuned values), ``tuned-scenario.toml`` (the
held-out campaign with the tuned gains: ``rotorlab run`` replays it), ``trials.csv``,
``history.png`` / ``importance-<variant>.png`` / ``parallel-<variant>.png`` (Optuna's
matplotlib plots), ``report.md``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rotorlab.experiments.scenario import (
    Scenario,
    ScenarioError,
    TuningSpec,
)
from rotorlab.experiments.tuning_core import (
    ALL_FAILED,
    TEST_FIRST_RUN,
    TuneOutcome,
    _campaign_view,
    _cells_of,
    _check_space,
    _distributions,
    _open,
    _resume_trial,
    _sampler,
    _variants,
    evaluate_cell,
    evaluate_task,
    objective,
)
from rotorlab.experiments.tuning_report import write_outputs


def check_search(scn: Scenario, trials: int | None) -> tuple[Scenario, TuningSpec]:
    """The scenario with ``--trials`` applied, after checking its search spaces: the
    ``[tuning]`` table exists, per-variant tables name variants, and every space is one the
    studies can search (:func:`_check_space`)."""
    if scn.tuning is None:
        raise ScenarioError(f"{scn.name}: no [tuning] table (nothing to tune)")
    spec = scn.tuning
    if trials is not None:
        if not 1 <= trials <= 100_000:
            raise ScenarioError(f"--trials: must be in [1, 100000], got {trials}")
        spec = spec.model_copy(update={"trials": trials})
        scn = scn.model_copy(update={"tuning": spec})
    names = _variants(scn)
    for table in ("variant_parameters", "variant_sampler"):
        for v in getattr(spec, table):
            if v not in names:
                raise ScenarioError(f"tuning.{table}.{v}: not a variant ({', '.join(names)})")
    for vs in scn.variants or [None]:
        _check_space(scn, spec, vs)
    return scn, spec


@dataclass
class _Flight:
    """What every generation of every study shares: the training plan and its cells, where
    to fly (a Dask client or here), the progress bar and the notices."""

    train: Any
    spec: TuningSpec
    client: Any
    payload: Any
    address: str
    bar: Any
    say: Callable[[str], None] | None
    flown: int = 0


def fly_generation(study: Any, v: str, dists: dict[str, Any], f: _Flight) -> bool:
    """Ask, fly and tell one generation of ``study`` (variant ``v``); False when the study
    has all its trials. A generation asked before a kill (trials left running) is flown again
    with the same parameters: its numbers are those the uninterrupted study would have."""
    import optuna

    spec = f.spec
    every = study.get_trials(deepcopy=False)
    running = [t for t in every if t.state == optuna.trial.TrialState.RUNNING]
    if running:
        g = running[0].number // spec.batch
    elif len(every) < spec.trials:
        g = len(every) // spec.batch
    else:
        return False
    end = min((g + 1) * spec.batch, spec.trials)
    asked = [_resume_trial(study, t, spec, dists, v) for t in running]
    for number in range(len(every), end):  # the generation's missing asks
        study.sampler = _sampler(spec, number, v)
        t = study.ask(dists)
        asked.append((t, dict(t.params)))
    cells = _cells_of(f.train, v)
    results = _evaluate(
        f.train, cells, [p for _n, p in asked], f.client, f.payload, f.address, f.say
    )
    for i, (trial, _params) in enumerate(asked):
        parts = (
            np.concatenate([r[k][i] for r in results])
            for k in ("metric", "ok", "effort", "saturation")
        )
        tr = objective(spec, *parts)
        trial.set_user_attr(
            "train",
            {"metric_stat": tr.metric_stat, "failure_rate": tr.failure_rate, "runs": tr.runs},
        )
        study.tell(trial, tr.value)
        f.flown += 1
        if f.bar is not None:
            f.bar.update(1)
    return True


def run_tuning(
    scn: Scenario,
    out: Path,
    *,
    storage: str | None = None,
    trials: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    notify: Callable[[str], None] | None = None,
    plots: Any = None,
    max_generations: int | None = None,
) -> TuneOutcome:
    """Run (or continue) every variant's study, then the held-out test and the outputs.

    ``plots``: the figure module (:mod:`rotorlab.viz.campaign_plots`) or None for no figures.
    ``max_generations`` stops after flying that many generations (tests of resuming)."""
    try:
        import optuna
    except ImportError:
        raise ScenarioError("rotorlab tune needs Optuna: pip install 'rotorlab[tune]'") from None

    from rotorlab.experiments.campaign import dask_client, plan_campaign

    scn, spec = check_search(scn, trials)
    out = Path(out)
    t0 = time.perf_counter()
    train = plan_campaign(_campaign_view(scn, runs=spec.train_runs, first_run=0))
    url = _open(out, scn, storage, train.code)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    variants = _variants(scn)
    studies = {}
    kept = 0
    bar = None
    if progress:
        from rotorlab.progress import Progress

        bar = Progress(spec.trials * len(variants), unit="trial", desc=f"tune {scn.name}")
    say = bar.write if bar is not None and notify is not None else notify
    client = dask_client(scheduler) if scheduler else None
    flight = _Flight(train, spec, client, train.payload(), scheduler or "", bar, say)
    generations = 0
    try:
        for v in variants:
            dists = _distributions(spec, v)
            if not dists:  # a reference variant (e.g. published gains): flown, not tuned
                continue
            study = optuna.create_study(
                study_name=f"{scn.name}/{v}", storage=url, direction="minimize", load_if_exists=True
            )
            studies[v] = study
            done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
            kept += len(done)
            if bar is not None:
                bar.update(len(done))
            while max_generations is None or generations < max_generations:
                if not fly_generation(study, v, dists, flight):
                    break
                generations += 1
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    if not studies:
        raise ScenarioError("tuning: no variant has a parameter to tune")
    complete = all(
        sum(t.state == optuna.trial.TrialState.COMPLETE for t in s.trials) >= spec.trials
        for s in studies.values()
    )
    best: dict[str, dict[str, Any]] = {}
    files: list[Path] = []
    report: dict[str, Any] = {}
    if complete:
        best = {v: dict(studies[v].best_params) if v in studies else {} for v in variants}
        files, report = write_outputs(
            scn, out, studies, best, train, plots=plots, notify=notify, scheduler=scheduler
        )
    return TuneOutcome(
        out, studies, flight.flown, kept, time.perf_counter() - t0, files, best, report
    )


def _evaluate(
    plan: Any,
    cells: list[int],
    changes: list[dict[str, Any]],
    client: Any,
    payload: Any,
    address: str = "",
    notify: Callable[[str], None] | None = None,
) -> list[dict[str, np.ndarray]]:
    if client is None:
        return [evaluate_cell(plan, c, changes) for c in cells]
    from rotorlab.experiments.campaign import dask_results

    futures = [
        client.submit(evaluate_task, payload, c, changes, pure=False, retries=3) for c in cells
    ]
    out: list[Any] = [None] * len(futures)
    for i, res in dask_results(client, futures, address, notify, "training case"):
        out[i] = res
    return out


__all__ = ["ALL_FAILED", "TEST_FIRST_RUN", "TuneOutcome", "objective", "run_tuning"]
