"""Tuning's parts: the campaign view a study flies, the objective, the samplers, resumed
trials, the storage and search-space checks (:mod:`rotorlab.experiments.tuning` runs the
studies; :mod:`.tuning_report` writes what they found)."""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rotorlab._io import write_whole
from rotorlab.experiments.dispersion import get_dotted
from rotorlab.experiments.output import OutputError
from rotorlab.experiments.scenario import (
    CampaignSpec,
    Scenario,
    ScenarioError,
    TuningSpec,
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
    from rotorlab.experiments.metrics import evaluate_totals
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
    totals = s.totals(logs)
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
    from rotorlab._version import __version__

    data = scn.model_dump(mode="json")
    data["tuning"].pop("trials", None)  # more trials continue the same study
    text = json.dumps(data, sort_keys=True)
    return hashlib.sha256(f"{__version__}\n{' '.join(code)}\n{text}".encode()).hexdigest()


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
