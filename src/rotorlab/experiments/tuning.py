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

import copy
import hashlib
import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rotorlab._io import write_whole
from rotorlab.experiments.dispersion import get_dotted
from rotorlab.experiments.output import OutputError, json_nan, json_safe
from rotorlab.experiments.scenario import (
    CampaignSpec,
    Scenario,
    ScenarioError,
    TuningSpec,
    dumps_toml,
    scenario_from_dict,
)
from rotorlab.status import Status

TEST_FIRST_RUN = 1_000_000
"""Held-out runs start at this stream index."""
ALL_FAILED = 1e9
"""The objective of a trial whose every training run failed."""
TUNE_LOG_HZ = 1.0
"""Log rate while tuning (the objective comes from the in-loop accumulators)."""


def _campaign_view(
    scn: Scenario,
    *,
    runs: int,
    first_run: int,
    cases: Sequence[Any] | None = None,
    changes: dict[str, dict[str, Any]] | None = None,
) -> Scenario:
    """The scenario as a campaign of ``runs`` runs per cell from stream ``first_run``."""
    data = scn.model_dump(mode="json")
    data.pop("tuning", None)
    spec = (scn.campaign or CampaignSpec()).model_dump(mode="json")
    spec.update(
        runs=runs,
        first_run=first_run,
        log_hz=TUNE_LOG_HZ,
        keep_worst=False,
        metrics=[scn.tuning.metric] if scn.tuning else spec["metrics"],
        chunk_runs=max(runs, 1),
    )
    if scn.tuning is not None and scn.tuning.metric not in spec["metrics"]:
        spec["metrics"] = [scn.tuning.metric, *spec["metrics"]]
    data["campaign"] = spec
    if cases is not None:
        data["cases"] = [c.model_dump(mode="json") for c in cases]
    if not data.get("variants"):  # its one variant, named as in the studies (_variants)
        data["variants"] = [{"name": "tuned", "set": {}}]
    if changes:
        for v in data["variants"]:
            v["set"] = {**v.get("set", {}), **changes.get(v["name"], {})}
    return scenario_from_dict(data, origin=f"{scn.name} (tuning view)")


def _variants(scn: Scenario) -> list[str]:
    return [v.name for v in scn.variants] or ["tuned"]


def _cells_of(plan: Any, variant: str) -> list[int]:
    """The cells of ``variant`` in a plan of :func:`_campaign_view`."""
    return [c.index for c in plan.cells if c.variant_name == variant]


@dataclass
class Trial:
    """One evaluated trial."""

    value: float
    metric_stat: float
    failure_rate: float
    runs: int


def objective(
    spec: TuningSpec,
    metric: np.ndarray,
    ok: np.ndarray,
    effort: np.ndarray,
    saturation: np.ndarray,
) -> Trial:
    """J of module docstring from the training runs' metric, completion, effort, saturation."""
    n = int(metric.size)
    done = metric[ok & np.isfinite(metric)]
    fail = 1.0 - float(np.mean(ok)) if n else 1.0
    if done.size == 0:
        return Trial(ALL_FAILED, math.nan, fail, n)
    q = {"mean": None, "median": 50.0, "max": 100.0, "p95": 95.0}[spec.statistic]
    stat = np.mean(done) if q is None else np.percentile(done, q)
    value = float(stat) + spec.failure_penalty * fail
    value += spec.effort_weight * float(np.nanmean(effort)) if spec.effort_weight else 0.0
    value += (
        spec.saturation_weight * float(np.nanmean(saturation)) if spec.saturation_weight else 0.0
    )
    return Trial(value, float(stat), fail, n)


def evaluate_cell(plan: Any, cell: int, changes: Sequence[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Fly every trial's training runs of one cell as one batch: per trial × run, the
    objective's inputs."""
    from rotorlab.experiments.campaign import fly_setups
    from rotorlab.experiments.metrics import Totals, evaluate_totals
    from rotorlab.experiments.runner import Design, build

    c = plan.cells[cell]
    if c.design is None:
        c.design = Design.of(c.scenario)
    setups = [
        build(plan.run_scenario(cell, r, ch), batch=1, design=c.design, log_hz=TUNE_LOG_HZ)
        for ch in changes
        for r in range(plan.runs)
    ]
    s, raw = fly_setups(setups)
    logs = raw.logs
    totals = Totals(
        acc=logs.acc,
        dt=s.clock.h * s.clock.r_metric,
        stop_time=logs.stats[:, 0],
        saturation_time=logs.stats[:, 1],
        rotor_b=s.speed_b,
    )
    metric = plan.scenario.tuning.metric if plan.scenario.tuning else plan.spec.metrics[0]
    m = evaluate_totals(totals, (metric, "effort_N2_s", "saturation_s"))
    shape = (len(changes), plan.runs)
    return {
        "metric": m[metric].reshape(shape),
        "ok": (raw.status == int(Status.COMPLETE)).reshape(shape),
        "effort": m["effort_N2_s"].reshape(shape),
        "saturation": m["saturation_s"].reshape(shape),
    }


def evaluate_task(payload: dict[str, Any], cell: int, changes: list[dict[str, Any]]) -> Any:
    """:func:`evaluate_cell` from a self-contained payload (what a Dask worker runs)."""
    from rotorlab.experiments.campaign import plan_from_payload

    return evaluate_cell(plan_from_payload(payload), cell, changes)


def _sampler(spec: TuningSpec, number: int, variant: str = "") -> Any:
    """The sampler that asks trial ``number`` of ``variant`` (``tuning.sampler``, or the
    variant's own in ``tuning.variant_sampler``), seeded from (seed, number): a resumed study
    asks each trial with the seed an uninterrupted one used."""
    import optuna

    seed = (spec.seed * 1_000_003 + number) % 2**31
    kind = spec.sampler_of(variant)
    if kind == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=max(10, spec.batch))
    if kind == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if kind == "cmaes":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return optuna.samplers.CmaEsSampler(
                seed=seed, popsize=max(4, spec.batch), warn_independent_sampling=False
            )
    return optuna.samplers.NSGAIISampler(seed=seed, population_size=max(2, spec.batch))


def _resume_trial(
    study: Any, frozen: Any, spec: TuningSpec, dists: dict[str, Any], variant: str = ""
) -> Any:
    """A trial asked before a kill, as (Trial, params). A kill inside Optuna's ``ask`` can
    leave it without some parameters: those are drawn now by the sampler seeded for its
    number, every parameter drawn in order (the stored ones kept), which repeats the original
    draws for samplers that draw parameters independently (random, TPE's start-up trials)."""
    import optuna

    missing = [k for k in dists if k not in frozen.params]
    if missing:
        sampler = _sampler(spec, frozen.number, variant)
        drawn = {k: sampler.sample_independent(study, frozen, k, d) for k, d in dists.items()}
        study.sampler = optuna.samplers.PartialFixedSampler({k: drawn[k] for k in missing}, sampler)
    trial = optuna.trial.Trial(study, frozen._trial_id)
    for k in missing:
        d = dists[k]
        trial.suggest_float(k, d.low, d.high, log=d.log)
    return trial, {**frozen.params, **{k: trial.params[k] for k in missing}}


def _distributions(spec: TuningSpec, variant: str) -> dict[str, Any]:
    import optuna

    return {
        k: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log)
        for k, p in spec.space(variant).items()
    }


@dataclass
class TuneOutcome:
    """What :func:`run_tuning` did."""

    out: Path
    studies: dict[str, Any]
    flown: int
    kept: int
    seconds: float
    files: list[Path]
    best: dict[str, dict[str, Any]]
    report: dict[str, Any]


def _fingerprint(scn: Scenario, code: Sequence[str]) -> str:
    """Of the settings but ``tuning.trials``, rotorlab's version and the compiled code the
    trials fly (``code``, :attr:`rotorlab.experiments.campaign.Plan.code`)."""
    import rotorlab

    data = scn.model_dump(mode="json")
    data["tuning"].pop("trials", None)  # more trials continue the same study
    text = json.dumps(data, sort_keys=True)
    return hashlib.sha256(f"{rotorlab.__version__}\n{' '.join(code)}\n{text}".encode()).hexdigest()


def check_storage(url: str) -> None:
    """Open the Optuna storage at ``url`` once (creating its tables, as Optuna does); a bad
    URL, a missing database driver or a path that cannot be written → :class:`OutputError`
    naming ``--storage``, the URL and the reason (one line)."""
    import optuna

    bare = url.split("?")[0].rstrip("/")
    if bare in ("sqlite:", "sqlite://", "sqlite:///:memory:") or bare.endswith(":memory:"):
        raise OutputError(
            f"--storage: {url!r} is an in-memory database: it keeps nothing, so the tuning "
            "could not continue after a stop; give a file (sqlite:///path/study.db) or a server"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            storage = optuna.storages.RDBStorage(url)
        storage.engine.dispose()
    except ImportError:
        raise OutputError(
            f"--storage: {url!r}: its database driver is not installed (e.g. pip install "
            "psycopg2-binary for postgresql://, PyMySQL for mysql+pymysql://)"
        ) from None
    except Exception as exc:  # sqlalchemy's ArgumentError, OperationalError, NoSuchModuleError
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise OutputError(f"--storage: {url!r}: cannot open it ({why})") from None


def _open(out: Path, scn: Scenario, storage: str | None, code: Sequence[str]) -> str:
    """Create the folder or check it holds this tuning; the storage URL.

    The storage is opened before anything is written: a URL that fails is never saved in
    ``tuning.json``, and a folder this call created is removed again."""
    fp = _fingerprint(scn, code)
    meta = out / "tuning.json"
    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:
        raise OutputError(f"--out: {out} is the current folder or one above it")
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not meta.is_file():
            raise OutputError(f"--out: {out} is not empty and holds no tuning (no tuning.json)")
        try:
            old = json.loads(meta.read_text())
        except (OSError, ValueError) as exc:
            raise OutputError(f"--out: {meta} is not readable ({exc}); give a new folder") from None
        if old.get("fingerprint") != fp:
            raise OutputError(
                f"--out: {out} holds a different tuning ({old.get('name')!r}: other settings, "
                "rotorlab version or compiled code; only tuning.trials may change); give a new "
                "folder"
            )
        url = str(old.get("storage", "")) if storage is None else storage
        local = out / "study.db"
        if storage is None and url.startswith("sqlite:///") and url.endswith("/study.db"):
            if not Path(url.removeprefix("sqlite:///")).is_file() and local.is_file():
                url = f"sqlite:///{local.resolve()}"  # the folder was moved: its own study.db
        check_storage(url)
        return url
    created = [d for d in (out, *out.parents) if not d.exists()]
    out.mkdir(parents=True, exist_ok=True)
    db = out / "study.db"
    url = storage or f"sqlite:///{db.resolve()}"
    try:
        check_storage(url)
    except OutputError:
        if storage is None:
            db.unlink(missing_ok=True)
        for d in created:  # only the folders this call made, deepest first
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
        raise
    write_whole(meta, json.dumps({"name": scn.name, "fingerprint": fp, "storage": url}, indent=2))
    return url


def _check_space(scn: Scenario, spec: TuningSpec, vs: Any) -> None:
    """Refuse, before anything flies, a key of the variant's space the scenario does not
    accept: text or booleans, a path to nothing, a value out of bounds. The keys are applied
    together at their low ends (so ``controller.pid.x.ki`` may create the table ``x`` whose
    ``kp`` is also tuned); a failure names the first key, in the table's order, from which on
    they fail."""
    name = vs.name if vs is not None else "tuned"
    space = spec.space(name)
    base = scn.run_of(scn.cases[0] if scn.cases else None, vs)
    dump = base.model_dump(mode="python")

    def where(key: str) -> str:
        return "parameters" if key in spec.parameters else f"variant_parameters.{name}"

    def fail(key: str, exc: Exception) -> ScenarioError:
        why = str(exc).removeprefix(f"{base.name}: ").removeprefix(f"{key}: ")
        return ScenarioError(f"tuning.{where(key)}.{key}: {why}")

    for key in space:
        now = get_dotted(dump, key)
        if isinstance(now, str | bool):
            raise fail(
                key,
                ScenarioError(
                    f"is {'text' if isinstance(now, str) else 'a boolean'} ({now!r}); only "
                    "numeric keys can be tuned (a choice between kinds is a variant)"
                ),
            )
    try:
        base.with_changes(**{k: r.low for k, r in space.items()}).vehicle.resolve()
    except ScenarioError as whole:
        changes: dict[str, float] = {}
        for key, rng in space.items():
            changes[key] = rng.low
            try:
                base.with_changes(**changes).vehicle.resolve()
            except ScenarioError as exc:
                raise fail(key, exc) from None
        raise fail(next(iter(space)), whole) from None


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
    out = Path(out)
    t0 = time.perf_counter()
    train = plan_campaign(_campaign_view(scn, runs=spec.train_runs, first_run=0))
    url = _open(out, scn, storage, train.code)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    variants = _variants(scn)
    studies = {}
    flown = kept = 0
    bar = None
    if progress:
        from rotorlab.progress import Progress

        bar = Progress(spec.trials * len(variants), unit="trial", desc=f"tune {scn.name}")
    say = notify
    if bar is not None and notify is not None:
        say = bar.write
    client = dask_client(scheduler) if scheduler else None
    payload = train.payload()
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
            cells = _cells_of(train, v)
            done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
            kept += len(done)
            if bar is not None:
                bar.update(len(done))
            while True:
                every = study.get_trials(deepcopy=False)
                running = [t for t in every if t.state == optuna.trial.TrialState.RUNNING]
                if running:  # a generation asked (perhaps partly) before a kill, never told
                    g = running[0].number // spec.batch
                elif len(every) < spec.trials:
                    if max_generations is not None and generations >= max_generations:
                        break
                    g = len(every) // spec.batch
                else:
                    break
                end = min((g + 1) * spec.batch, spec.trials)
                asked = [_resume_trial(study, t, spec, dists, v) for t in running]
                for number in range(len(every), end):  # the generation's missing asks
                    study.sampler = _sampler(spec, number, v)
                    t = study.ask(dists)
                    asked.append((t, dict(t.params)))
                results = _evaluate(
                    train, cells, [p for _n, p in asked], client, payload, scheduler or "", say
                )
                for i, (trial, _params) in enumerate(asked):
                    parts = (
                        np.concatenate([r[k][i] for r in results])
                        for k in ("metric", "ok", "effort", "saturation")
                    )
                    tr = objective(spec, *parts)
                    trial.set_user_attr(
                        "train",
                        {
                            "metric_stat": tr.metric_stat,
                            "failure_rate": tr.failure_rate,
                            "runs": tr.runs,
                        },
                    )
                    study.tell(trial, tr.value)
                    flown += 1
                    if bar is not None:
                        bar.update(1)
                generations += 1
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    complete = all(
        sum(t.state == optuna.trial.TrialState.COMPLETE for t in s.trials) >= spec.trials
        for s in studies.values()
    )
    if not studies:
        raise ScenarioError("tuning: no variant has a parameter to tune")
    best: dict[str, dict[str, Any]] = {}
    files: list[Path] = []
    report: dict[str, Any] = {}
    if complete:
        best = {v: dict(studies[v].best_params) if v in studies else {} for v in variants}
        files, report = write_outputs(
            scn, out, studies, best, train, plots=plots, notify=notify, scheduler=scheduler
        )
    return TuneOutcome(out, studies, flown, kept, time.perf_counter() - t0, files, best, report)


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


__all__ = ["ALL_FAILED", "TEST_FIRST_RUN", "TuneOutcome", "objective", "run_tuning"]
