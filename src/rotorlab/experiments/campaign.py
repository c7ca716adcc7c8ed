"""Campaigns: every case × variant (a *cell*) flown many times with dispersions, stored chunk
by chunk, summarised with confidence intervals.

A campaign is a scenario file with a ``[campaign]`` table (:class:`CampaignSpec`): its
``[[cases]]`` and ``[[variants]]`` span the cells; each cell flies ``campaign.runs`` runs —
run 0 the nominal scenario, runs 1… with the ``[campaign.dispersions]`` drawn
(:mod:`rotorlab.experiments.dispersion`). Run i of every cell uses the same draws and the
same wind, sensor and fault streams (its ``run_index`` selects them): variants are compared
on identical conditions, run by run.

Work is split into *chunks* (a cell's runs [lo, hi)), each flown as one compiled batch. A
chunk is a pure function of the campaign file and (cell, lo, hi) (:func:`run_chunk`), so its
numbers do not depend on the chunk size, the order, the process or the machine; the embedded
default runs the chunks here, ``scheduler=ADDR`` on a ``dask.distributed`` cluster.

The folder (``--out``)::

    campaign.json         what is being run (fingerprint, cells, dispersions, versions)
    scenario.toml         the campaign file as resolved
    chunks/<cell>-<lo>.csv  per-run rows of each finished chunk (written whole, then renamed)
    logs.zarr             decimated logs (cell, run, time): position error, position
    runs.csv              every run: cell, case, variant, run, status, metrics, drawn values
    statistics.csv/.json  per cell and metric: n, mean, std, median, p5, p95, max, CIs,
                          failure rate; paired differences against the baseline
    report.md + *.png     the answer, the dispersions, the figures
    worst/<cell>/         the worst run of each cell, re-run with full logs (scenario.toml,
                          log.nc, metrics.json): ``rotorlab run worst/<cell>/scenario.toml``

A killed campaign is resumed with ``--resume``: finished chunks are kept, the others flown;
the results equal an uninterrupted run's bit for bit. A non-empty folder is refused without
``--resume``, and with it unless it holds the same campaign.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.experiments.campaign_plan import (
    FINAL_FILES,
    TOTAL_METRICS,
    Cell,
    ChunkResult,
    Plan,
    describe_plan,
    plan_campaign,
)
from rotorlab.experiments.campaign_store import Store
from rotorlab.experiments.metrics import evaluate_totals
from rotorlab.experiments.scenario import (
    Scenario,
    ScenarioError,
    scenario_from_dict,
)

FloatArray = NDArray[np.float64]


def _stack(setups: Sequence[Any]) -> Any:
    """One batch Setup from single-run setups of one loop structure and clock (refused
    otherwise); its bindings are the first run's."""
    first = setups[0]
    key = first.structure
    for s in setups[1:]:
        if s.structure != key or s.clock != first.clock:
            raise ScenarioError(
                f"campaign: run {s.scenario.run_index}'s dispersions change the loop's blocks "
                "or clock (e.g. a fault list that becomes empty); disperse values, not "
                "structure"
            )
    from dataclasses import replace

    params = type(first.params)(*(np.concatenate(a) for a in zip(*(s.params for s in setups))))
    state0 = type(first.state0)(*(np.concatenate(a) for a in zip(*(s.state0 for s in setups))))
    return replace(first, params=params, state0=state0)


def fly_setups(
    setups: Sequence[Any], *, notify: Callable[[str], None] | None = None
) -> tuple[Any, Any]:
    """Fly single-run setups (one loop structure, one clock) as compiled batches, in order:
    (the stacked Setup, its RunLogs). Runs whose plant kernels differ (a specialisation by
    their own vehicles: with and without drag) fly as one batch per kernel set, so every
    run's numbers are those of the run alone, whatever chunk it is in."""
    from rotorlab.experiments.runner import RunLogs, run_compiled

    s = _stack(setups)
    groups: dict[Any, list[int]] = {}
    for i, su in enumerate(setups):
        groups.setdefault(su.bindings.key(), []).append(i)
    if len(groups) == 1:
        return s, run_compiled(s, notify=notify, chunk=len(setups))
    parts = []
    for idx in groups.values():
        part = _stack([setups[i] for i in idx])
        parts.append(run_compiled(part, notify=notify, chunk=len(idx)))
    back = np.argsort(np.concatenate([np.asarray(idx) for idx in groups.values()]))

    def merged(arrays: list[np.ndarray]) -> np.ndarray:
        return np.concatenate(arrays)[back]

    logs = type(parts[0].logs)(*(merged(list(a)) for a in zip(*(p.logs for p in parts))))
    status = merged([p.status for p in parts])
    return s, RunLogs(logs=logs, status=status, xf_final=merged([p.xf_final for p in parts]))


def run_chunk(
    plan: Plan, cell: int, lo: int, hi: int, *, notify: Callable[[str], None] | None = None
) -> ChunkResult:
    """Fly runs [lo, hi) of ``cell`` as one compiled batch."""
    from rotorlab.experiments.runner import build, setup_warnings

    t0 = time.perf_counter()
    c = plan.cells[cell]
    if c.scenario.is_world:
        return _world_chunk(plan, cell, lo, hi, t0, notify)
    if c.design is None:
        from rotorlab.experiments.runner import Design

        c.design = Design.of(c.scenario)
    runs = [plan.run(cell, i) for i in range(lo, hi)]
    setups = [build(scn, batch=1, design=c.design, log_hz=plan.spec.log_hz) for scn, _ in runs]
    s, raw = fly_setups(setups, notify=notify)
    logs = raw.logs
    totals = s.totals(logs)
    mets = evaluate_totals(totals, TOTAL_METRICS)
    t = np.arange(s.n_log, dtype=np.float64) * (s.clock.h * s.clock.r_log)
    ref = s.reference(t)
    err = logs.y[:, :, 0:3] - ref[None, :, 0:3]
    warnings = sorted({w for su in setups for w in setup_warnings(su)})
    return ChunkResult(
        cell=cell,
        lo=lo,
        hi=hi,
        status=raw.status.copy(),
        stop_time=logs.stats[:, 0].copy(),
        saturation_time=logs.stats[:, 1].copy(),
        metrics=mets,
        draws=[values for _, values in runs],
        position_error=np.linalg.norm(err, axis=-1).astype(np.float32),
        p_W=logs.y[:, :, 0:3].astype(np.float32),
        warnings=warnings,
        seconds=time.perf_counter() - t0,
    )


def _world_chunk(
    plan: Plan, cell: int, lo: int, hi: int, t0: float, notify: Callable[[str], None] | None
) -> ChunkResult:
    """Runs [lo, hi) of a cell of worlds, one world each: its metrics the means over its
    vehicles (each vehicle's in-loop metrics, kept per vehicle in ``vehicles``), its status
    the first vehicle's that stopped (its stop time the earliest, its saturation time the
    longest), its logged error and path those of its first vehicle, its world records in
    ``world``. Each vehicle's blocks keep its
    own nominal model."""
    from rotorlab import interactions as ia
    from rotorlab.experiments.worlds import build_world, run_world

    c = plan.cells[cell]
    if c.world_designs is None:
        c.world_designs = [s.vehicle for s in build_world(c.scenario, batch=1).setups]
    designs = c.world_designs
    status, stop, sat, draws, err, path = [], [], [], [], [], []
    mets: dict[str, list[float]] = {k: [] for k in TOTAL_METRICS}
    world: dict[str, list[float]] = {name: [] for name, _u, _m in ia.RECORD_NAMES}
    names: tuple[str, ...] = ()
    vehicles: dict[str, dict[str, list[float]]] = {}
    warnings: set[str] = set()
    for i in range(lo, hi):
        scn, values = plan.run(cell, i)
        ws = build_world(scn, batch=1, designs=designs, log_hz=plan.spec.log_hz)
        raw, wr = run_world(ws, notify=notify)
        per = []
        for j, su in enumerate(ws.setups):
            rows = slice(j, j + 1)
            logs = type(raw.logs)(*(a[rows] for a in raw.logs))
            per.append(evaluate_totals(su.totals(logs), TOTAL_METRICS))
        if not vehicles:
            names = ws.names
            vehicles = {n: {k: [] for k in ("status", *TOTAL_METRICS)} for n in names}
        for j, n in enumerate(names):
            vehicles[n]["status"].append(int(raw.status[j]))
            for k in TOTAL_METRICS:
                vehicles[n][k].append(float(per[j][k][0]))
        for k in TOTAL_METRICS:
            vals = np.array([float(v[k][0]) for v in per])
            mets[k].append(float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan)
        bad = [int(x) for x in raw.status if x != 0]
        status.append(bad[0] if bad else 0)
        stopped = raw.logs.stats[raw.status != 0, 0]
        stop.append(float(stopped.min()) if stopped.size else float(raw.logs.stats[0, 0]))
        sat.append(float(raw.logs.stats[:, 1].max()))
        for q, (name, _u, _m) in enumerate(ia.RECORD_NAMES):
            world[name].append(float(wr[0, q]))
        s0 = ws.setups[0]
        t = np.arange(s0.n_log, dtype=np.float64) * (s0.clock.h * s0.clock.r_log)
        ref = s0.reference(t)
        err.append(np.linalg.norm(raw.logs.y[0, :, 0:3] - ref[:, 0:3], axis=-1))
        path.append(raw.logs.y[0, :, 0:3])
        draws.append(values)
        warnings.update(ws.warnings)
    return ChunkResult(
        cell=cell,
        lo=lo,
        hi=hi,
        status=np.array(status, dtype=np.int64),
        stop_time=np.array(stop),
        saturation_time=np.array(sat),
        metrics={k: np.array(v) for k, v in mets.items()},
        draws=draws,
        position_error=np.array(err).astype(np.float32),
        p_W=np.array(path).astype(np.float32),
        warnings=sorted(warnings),
        seconds=time.perf_counter() - t0,
        world={k: np.array(v) for k, v in world.items()},
        vehicles={
            n: {
                k: np.array(v, dtype=np.int64 if k == "status" else np.float64)
                for k, v in d.items()
            }
            for n, d in vehicles.items()
        },
    )


_PLANS: dict[str, Plan] = {}


def plan_from_payload(payload: dict[str, Any]) -> Plan:
    """The plan of :meth:`Plan.payload`, rebuilt once per process (what a Dask worker runs)
    and checked against the client's fingerprint."""
    fp = payload["fingerprint"]
    plan = _PLANS.get(fp)
    if plan is None:
        scn = scenario_from_dict(payload["scenario"], origin="campaign payload")
        plan = plan_campaign(scn)
        if plan.fingerprint != fp:
            raise RuntimeError(
                "this worker's rotorlab builds a different campaign from the same file "
                "(install the client's rotorlab version on every worker)"
            )
        _PLANS[fp] = plan
    return plan


def chunk_task(payload: dict[str, Any], cell: int, lo: int, hi: int) -> ChunkResult:
    """A chunk from a self-contained payload (what a Dask worker runs)."""
    return run_chunk(plan_from_payload(payload), cell, lo, hi)


def dask_client(address: str) -> Any:
    """A ``dask.distributed`` client of the scheduler at ``address`` (one-line errors)."""
    try:
        from distributed import Client
    except ImportError:
        raise ScenarioError(
            "--scheduler needs dask.distributed: pip install 'rotorlab[dask]'"
        ) from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise ScenarioError(f"--scheduler: cannot reach {address} ({exc})") from None


DASK_POLL_S = 15.0
"""How often a Dask wait with nothing finished asks the scheduler how many workers it has."""
DASK_SAY_EVERY_S = 60.0
"""How often it says so while the scheduler has no worker (the first time within a minute)."""


def dask_results(
    client: Any,
    futures: Sequence[Any],
    address: str,
    notify: Callable[[str], None] | None,
    what: str = "chunk",
) -> Any:
    """Yield ``(index, result)`` of ``futures`` as they finish. While none finishes, the
    scheduler is asked for its workers every :data:`DASK_POLL_S` s; with none connected (all
    died, or none started) ``notify`` hears so at once and every :data:`DASK_SAY_EVERY_S` s
    after, instead of a silent wait forever (the work resumes when a worker connects)."""
    from distributed import wait

    index = {id(f): i for i, f in enumerate(futures)}
    pending = set(futures)
    last_said = -math.inf
    while pending:
        try:
            done, pending = wait(pending, timeout=DASK_POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:  # distributed's is the builtin's
            done = set()
        for fut in done:
            yield index[id(fut)], fut.result()
            fut.release()
        if done:
            continue
        try:
            workers = len(client.scheduler_info().get("workers", {}))
        except Exception:  # the scheduler itself is gone: the client raises on the results
            workers = -1
        now = time.monotonic()
        if workers <= 0 and now - last_said >= DASK_SAY_EVERY_S and notify is not None:
            last_said = now
            who = "no worker is connected to" if workers == 0 else "cannot reach"
            notify(
                f"waiting: {who} the Dask scheduler {address} ({len(pending)} {what}"
                f"{'' if len(pending) == 1 else 's'} left); start workers (dask worker "
                f"{address}), or Ctrl-C (finished work is kept)"
            )


# --------------------------------------------------------------------------- running
@dataclass
class Outcome:
    """What :func:`run_campaign` did."""

    plan: Plan
    out: Path
    flown_chunks: int
    kept_chunks: int
    seconds: float
    files: list[Path]
    warnings: list[str]


def run_campaign(
    scn: Scenario,
    out: Path,
    *,
    runs: int | None = None,
    resume: bool = False,
    scheduler: str | None = None,
    progress: bool = False,
    notify: Callable[[str], None] | None = None,
    plots: Any = None,
    max_chunks: int | None = None,
) -> Outcome:
    """Fly (or finish) a campaign into ``out`` and write its statistics and report.

    ``scheduler``: a ``dask.distributed`` scheduler address (``tcp://HOST:PORT``); the chunks
    run on its workers, the results are written here. ``plots``: the figure module
    (:mod:`rotorlab.viz.campaign_plots`) or None for no figures. ``max_chunks`` stops after
    flying that many chunks (tests of resuming), leaving the campaign unfinished.
    """
    t0 = time.perf_counter()
    plan = plan_campaign(scn, runs=runs)
    store = Store(Path(out), plan)
    store.open(resume=resume)
    done = store.done()
    todo = [ch for ch in plan.chunks() if (ch[0], ch[1]) not in done]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    total = len(plan.cells) * plan.runs
    kept_runs = sum(hi - lo for c, lo, hi in plan.chunks() if (c, lo) in done)
    bar = None
    if progress:
        from rotorlab.progress import Progress

        bar = Progress(total, initial=kept_runs, unit="run", desc=plan.scenario.name)
    failed = 0
    warnings: set[str] = set()

    def take(res: ChunkResult) -> None:
        nonlocal failed
        store.write_chunk(res)
        failed += res.failures
        warnings.update(res.warnings)
        if bar is not None:
            bar.update(res.hi - res.lo)
            bar.set_postfix_str(f"failed {failed}")

    say = notify
    if bar is not None and notify is not None:
        shown = bar

        def say(msg: str) -> None:
            shown.write(msg, file=sys.stderr)

    try:
        if scheduler is None:
            for cell, lo, hi in todo:
                take(run_chunk(plan, cell, lo, hi, notify=say))
        else:
            _run_dask(plan, todo, scheduler, take, notify=say)
    finally:
        if bar is not None:
            bar.close()
    files: list[Path] = []
    if len(store.done()) == len(plan.chunks()):
        files = finish(plan, store, plots=plots, notify=say)
    return Outcome(
        plan, Path(out), len(todo), len(done), time.perf_counter() - t0, files, sorted(warnings)
    )


def _run_dask(
    plan: Plan,
    todo: Sequence[tuple[int, int, int]],
    address: str,
    take: Callable[[ChunkResult], None],
    notify: Callable[[str], None] | None = None,
) -> None:
    client = dask_client(address)
    payload = plan.payload()
    try:
        futures = [
            client.submit(
                chunk_task,
                payload,
                cell,
                lo,
                hi,
                pure=False,
                retries=3,
                key=f"rotorlab-{plan.fingerprint[:10]}-{cell}-{lo}",
            )
            for cell, lo, hi in todo
        ]
        for _i, res in dask_results(client, futures, address, notify):
            take(res)
    finally:
        client.close()


# --------------------------------------------------------------------------- results
def finish(
    plan: Plan, store: Store, *, plots: Any = None, notify: Callable[[str], None] | None = None
) -> list[Path]:
    """All chunks are in: runs.csv, statistics, paired differences, worst runs, report."""
    from rotorlab.experiments.campaign_report import write_results
    from rotorlab.experiments.runner import build, setup_warnings

    warnings = sorted(
        {f"{c.key}: {w}" for c in plan.cells for w in setup_warnings(build(c.scenario))}
    )
    return write_results(plan, store, plots=plots, notify=notify, warnings=warnings)


__all__ = [
    "FINAL_FILES",
    "TOTAL_METRICS",
    "Cell",
    "ChunkResult",
    "Outcome",
    "Plan",
    "Store",
    "chunk_task",
    "describe_plan",
    "plan_campaign",
    "run_campaign",
    "run_chunk",
]
