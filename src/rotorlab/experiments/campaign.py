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

import copy
import hashlib
import json
import math
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab._io import WriteError, os_reason, write_whole
from rotorlab.experiments.dispersion import Dispersion, check_dispersions, set_dotted_any
from rotorlab.experiments.metrics import METRICS, Totals, evaluate_totals
from rotorlab.experiments.output import OutputError, csv_column, json_safe
from rotorlab.experiments.scenario import (
    CampaignSpec,
    ChangeSet,
    Scenario,
    ScenarioError,
    dumps_toml,
    pair_key,
    scenario_from_dict,
)
from rotorlab.status import Status

FloatArray = NDArray[np.float64]

TOTAL_METRICS = tuple(m.name for m in METRICS.values() if m.from_totals is not None)
"""Every metric a campaign records per run (those with an in-loop form)."""
FINAL_FILES = ("runs.csv", "statistics.csv", "statistics.json", "paired.csv", "report.md")


# --------------------------------------------------------------------------- the plan
@dataclass
class Cell:
    """One case × variant of the campaign."""

    index: int
    case: ChangeSet | None
    variant: ChangeSet | None
    scenario: Scenario
    nominal: dict[str, Any]
    """The cell's scenario as a mapping, vehicle inline (what dispersions change)."""
    dispersions: list[Dispersion]
    design: Any = None
    """The runner's :class:`~rotorlab.experiments.runner.Design` (built on first use)."""

    @property
    def key(self) -> str:
        return pair_key(self.case, self.variant)

    @property
    def case_name(self) -> str:
        return self.case.name if self.case is not None else "all"

    @property
    def variant_name(self) -> str:
        return self.variant.name if self.variant is not None else "run"


@dataclass
class Plan:
    """A validated campaign: its cells, chunks and fingerprint."""

    scenario: Scenario
    spec: CampaignSpec
    cells: list[Cell]
    fingerprint: str
    """Of the settings, rotorlab's version and the compiled code the cells fly (``code``)."""
    code: tuple[str, ...] = ()
    """The digests of the loops the cells fly (:func:`rotorlab.sim.engine.code_digest`)."""

    @property
    def runs(self) -> int:
        return self.spec.runs

    @property
    def baseline(self) -> str:
        if self.spec.baseline is not None:
            return self.spec.baseline
        return self.cells[0].variant_name

    @property
    def primary(self) -> str:
        p = self.scenario.report.primary_metric
        return p if p in self.spec.metrics else self.spec.metrics[0]

    def chunks(self) -> list[tuple[int, int, int]]:
        """(cell, lo, hi) of every chunk; a last chunk of one run joins the previous one (once
        needed to avoid a second compiled entry point; kept because the layout names the
        stored chunks, so a campaign stored by an earlier version still resumes)."""
        out = []
        step = self.spec.chunk_runs
        for c in self.cells:
            bounds = [(lo, min(lo + step, self.runs)) for lo in range(0, self.runs, step)]
            if len(bounds) > 1 and bounds[-1][1] - bounds[-1][0] == 1:
                bounds[-2:] = [(bounds[-2][0], bounds[-1][1])]
            out += [(c.index, lo, hi) for lo, hi in bounds]
        return out

    def run_index(self, run: int) -> int:
        """The stream index of the cell's run ``run`` (``campaign.first_run`` + run)."""
        return self.spec.first_run + run

    def run(
        self, cell: int, run: int, changes: dict[str, Any] | None = None
    ) -> tuple[Scenario, dict[str, Any]]:
        """The plain scenario of run ``run`` of ``cell`` — the draws applied, ``run_index``
        set (re-runnable on its own with the same numbers) — and the values drawn (the
        nominal ones for stream 0). ``changes`` (dotted keys, e.g. a tuning trial's gains)
        are applied to the nominal before the draws."""
        c = self.cells[cell]
        data = copy.deepcopy(c.nominal)
        for key, value in (changes or {}).items():
            try:
                set_dotted_any(data, key, value)
            except ValueError as exc:
                raise ScenarioError(f"{c.key}: {exc}") from None
        values = self.draws(cell, run)
        idx = self.run_index(run)
        if idx > 0:
            for d in c.dispersions:
                if d.decl.apply is not None:
                    d.decl.apply(data, values[d.key])
                else:
                    set_dotted_any(data, d.key, values[d.key])
        data["run_index"] = idx
        data["name"] = f"{c.scenario.name}#{idx}"
        try:
            return scenario_from_dict(data, origin=f"campaign run {run} of {c.key}"), values
        except ScenarioError as exc:
            raise ScenarioError(
                f"{exc} (the dispersions made this run invalid; narrow them or truncate)"
            ) from None

    def run_scenario(self, cell: int, run: int, changes: dict[str, Any] | None = None) -> Scenario:
        """The scenario of :meth:`run` alone."""
        return self.run(cell, run, changes)[0]

    def draws(self, cell: int, run: int) -> dict[str, Any]:
        """The values the dispersions give run ``run`` (the nominal for stream 0)."""
        c = self.cells[cell]
        from rotorlab.experiments.dispersion import get_dotted

        run = self.run_index(run)
        if run == 0:
            return {
                d.key: _plain(
                    get_dotted(c.nominal, d.key)
                    if get_dotted(c.nominal, d.key) is not None
                    else d.decl.default
                )
                for d in c.dispersions
            }
        return {d.key: d.draw(self.scenario.seed, run) for d in c.dispersions}

    def payload(self) -> dict[str, Any]:
        """What a worker needs to rebuild this plan (:func:`plan_from_payload`)."""
        return {"scenario": self.scenario.model_dump(mode="json"), "fingerprint": self.fingerprint}


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def plan_campaign(scn: Scenario, *, runs: int | None = None) -> Plan:
    """Validate a campaign scenario: cells, dispersions against the blocks' declarations,
    rates; ``runs`` overrides ``campaign.runs``."""
    from rotorlab.blocks import Dispersible
    from rotorlab.experiments.runner import Design, build, build_blocks
    from rotorlab.sim.engine import code_digest

    if scn.campaign is None:
        raise ScenarioError(f"{scn.name}: no [campaign] table (not a campaign)")
    spec = scn.campaign
    if spec.first_run + spec.runs > 2**31:
        raise ScenarioError("campaign.first_run + campaign.runs: must stay below 2^31")
    if runs is not None:
        if not 1 <= runs <= 1_000_000:
            raise ScenarioError(f"--runs: must be in [1, 1000000], got {runs}")
        spec = spec.model_copy(update={"runs": runs})
        scn = scn.model_copy(update={"campaign": spec})
    # [batch] does not apply: a campaign's runs come from [campaign.dispersions] (a base
    # scenario's batch.perturb would perturb runs 1… a second time)
    scn = scn.model_copy(update={"batch": type(scn.batch)()})
    ratio = scn.rates.physics_hz / spec.log_hz
    if abs(ratio - round(ratio)) > 1e-9 * ratio or ratio < 1 - 1e-9:
        raise ScenarioError(
            f"campaign.log_hz: physics_hz / log_hz = {ratio:.6g} is not an integer ≥ 1"
        )
    variants = [v.name for v in scn.variants]
    if spec.baseline is not None and spec.baseline not in variants:
        raise ScenarioError(
            f"campaign.baseline: {spec.baseline!r} is not a variant ({', '.join(variants)})"
        )
    cells = []
    for k, (case, variant) in enumerate(scn.comparison_runs()):
        sub = scn.run_of(case, variant)
        design = Design.of(sub)
        blocks = build_blocks(sub, design.vehicle, design.cache)
        declared: list[Dispersible] = [d for b in blocks.values() for d in b.dispersible]
        nominal = sub.model_dump(mode="json")
        nominal["vehicle"] = design.vehicle.model_dump(mode="json")
        nominal["design_vehicle"] = design.vehicle.model_dump(mode="json")
        try:
            disp = check_dispersions(spec.dispersions, declared, nominal, design.vehicle.n_rotors)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        cells.append(Cell(k, case, variant, sub, nominal, disp, design))
    text = json.dumps(scn.model_dump(mode="json"), sort_keys=True)
    import rotorlab

    # the compiled code too: an edit of numeric code (even one that changes only last bits)
    # gives stored chunks another fingerprint, so a resume never mixes their numbers
    code = tuple(
        sorted({code_digest(build(c.scenario, batch=1, design=c.design).bindings) for c in cells})
    )
    fp = hashlib.sha256(f"{rotorlab.__version__}\n{' '.join(code)}\n{text}".encode()).hexdigest()
    plan = Plan(scn, spec, cells, fp, code)
    for c in cells:  # a dispersion that can break a run is refused before anything flies
        for d in c.dispersions:
            for value in d.extremes():
                data = copy.deepcopy(c.nominal)
                if d.decl.apply is not None:
                    d.decl.apply(data, value)
                else:
                    set_dotted_any(data, d.key, value)
                try:
                    scenario_from_dict(data, origin=c.key).vehicle.resolve()
                except ScenarioError as exc:
                    raise ScenarioError(
                        f"campaign.dispersions.{d.key}: at the end of its support ({value}) "
                        f"the run is invalid — {exc}; narrow it (a normal is unbounded: use "
                        "truncnormal with low/high)"
                    ) from None
    if spec.runs > 1:
        for k in range(len(cells)):
            plan.run_scenario(k, 1)
    return plan


# --------------------------------------------------------------------------- one chunk
@dataclass
class ChunkResult:
    """What a chunk gives back (numbers only; the client writes them)."""

    cell: int
    lo: int
    hi: int
    status: NDArray[np.int64]
    stop_time: FloatArray
    saturation_time: FloatArray
    metrics: dict[str, FloatArray]
    draws: list[dict[str, Any]]
    position_error: NDArray[np.float32]
    p_W: NDArray[np.float32]
    warnings: list[str]
    seconds: float

    @property
    def failures(self) -> int:
        return int(np.sum(self.status != int(Status.COMPLETE)))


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
    if c.design is None:
        from rotorlab.experiments.runner import Design

        c.design = Design.of(c.scenario)
    runs = [plan.run(cell, i) for i in range(lo, hi)]
    setups = [build(scn, batch=1, design=c.design, log_hz=plan.spec.log_hz) for scn, _ in runs]
    s, raw = fly_setups(setups, notify=notify)
    logs = raw.logs
    totals = Totals(
        acc=logs.acc,
        dt=s.clock.h * s.clock.r_metric,
        stop_time=logs.stats[:, 0],
        saturation_time=logs.stats[:, 1],
        rotor_b=s.speed_b,
    )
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


# --------------------------------------------------------------------------- the store
class Store:
    """The campaign folder: chunk rows as CSV files, decimated logs in a Zarr store."""

    def __init__(self, out: Path, plan: Plan) -> None:
        self.out = Path(out)
        self.plan = plan
        self.chunk_dir = self.out / "chunks"
        self.zarr = self.out / "logs.zarr"

    # ---- opening
    def open(self, *, resume: bool) -> None:
        """Create the folder, or check that it holds this campaign (``resume``)."""
        out = self.out
        here = Path.cwd().resolve()
        if out.resolve() == here or out.resolve() in here.parents:
            raise OutputError(f"--out: {out} is the current folder or one above it")
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out: {out} exists and is not a folder")
        meta = out / "campaign.json"
        if out.is_dir() and any(out.iterdir()):
            if not resume:
                raise OutputError(
                    f"--out: {out} is not empty; add --resume to continue the campaign in it, "
                    "or give a new folder (a campaign is never overwritten)"
                )
            if not meta.is_file():
                raise OutputError(f"--out: {out} holds no campaign (no campaign.json)")
            try:
                old = json.loads(meta.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise OutputError(f"--out: {meta} is unreadable ({exc})") from None
            if old.get("fingerprint") != self.plan.fingerprint:
                raise OutputError(
                    f"--out: {out} holds a different campaign ({old.get('name')!r}: other "
                    "settings, rotorlab version or compiled code); --resume continues only the "
                    "same one"
                )
            return
        existed = out.is_dir()
        try:
            out.mkdir(parents=True, exist_ok=True)
            self.chunk_dir.mkdir(exist_ok=True)
            self._create_zarr()
            write_whole(out / "scenario.toml", dumps_toml(_toml_ready(self.plan.scenario)))
            write_whole(meta, json.dumps(json_safe(describe_plan(self.plan)), indent=2) + "\n")
        except (OSError, WriteError) as exc:  # nothing half-made is left (it was empty)
            if existed:
                for entry in out.iterdir():
                    shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
            else:
                shutil.rmtree(out, ignore_errors=True)
            reason = exc.reason if isinstance(exc, WriteError) else os_reason(exc)
            raise OutputError(f"--out: cannot create the campaign in {out}: {reason}") from None

    def _create_zarr(self) -> None:
        import xarray as xr

        plan = self.plan
        n_time = plan.scenario.n_steps // round(plan.scenario.rates.physics_hz / plan.spec.log_hz)
        n_time += 1
        t = np.arange(n_time) / plan.spec.log_hz
        chunks = {"cell": 1, "run": plan.spec.chunk_runs, "time": n_time}
        for k, c in enumerate(plan.cells):
            # lazily: no data is written for a chunk until it is finished (fill value NaN)
            shape = (1, plan.runs, n_time)
            ds = xr.Dataset(
                {
                    "position_error_m": (
                        ("cell", "run", "time"),
                        _lazy_nan(shape, chunks),
                        {"units": "m", "long_name": "‖p_W − p_ref_W‖"},
                    ),
                    "p_W_m": (
                        ("cell", "run", "time", "axis"),
                        _lazy_nan((*shape, 3), {**chunks, "axis": 3}),
                        {"units": "m", "long_name": "position, world frame"},
                    ),
                },
                # integer coordinates (Zarr v3 has no stable string type): cell k is
                # attrs["cells"][k], axis 0/1/2 is x/y/z
                coords={"cell": [k], "run": np.arange(plan.runs), "time": t},
                attrs={
                    "campaign": plan.scenario.name,
                    "time_units": "s",
                    "cells": json.dumps([c.key for c in plan.cells]),
                    "axis": "x, y, z (world frame, z up)",
                },
            )
            enc = {
                v: {
                    "chunks": tuple(chunks.get(str(d), 3) for d in ds[v].dims),
                    "fill_value": np.nan,
                }
                for v in ds.data_vars
            }
            if k == 0:
                ds.to_zarr(self.zarr, mode="w", encoding=enc, compute=False, consolidated=False)
            else:
                ds.to_zarr(self.zarr, append_dim="cell", compute=False, consolidated=False)

    # ---- chunks
    def chunk_path(self, cell: int, lo: int) -> Path:
        return self.chunk_dir / f"{self.plan.cells[cell].key}-{lo:07d}.csv"

    def done(self) -> set[tuple[int, int]]:
        return {(c, lo) for c, lo, _hi in self.plan.chunks() if self.chunk_path(c, lo).is_file()}

    def write_chunk(self, res: ChunkResult) -> None:
        """The chunk's logs into its region of the Zarr store, then its rows (the rows file
        is the chunk's 'done' mark, so a kill between the two only repeats the chunk)."""
        import xarray as xr

        ds = xr.Dataset(
            {
                "position_error_m": (("cell", "run", "time"), res.position_error[None]),
                "p_W_m": (("cell", "run", "time", "axis"), res.p_W[None]),
            }
        )
        path = self.chunk_path(res.cell, res.lo)
        try:
            ds.to_zarr(
                self.zarr,
                region={
                    "cell": slice(res.cell, res.cell + 1),
                    "run": slice(res.lo, res.hi),
                    "time": slice(None),
                    "axis": slice(None),
                },
                consolidated=False,
            )
            write_whole(path, _rows_csv(self.plan, res))
        except (OSError, WriteError) as exc:  # the chunk is not marked done: flown again
            reason = exc.reason if isinstance(exc, WriteError) else os_reason(exc)
            raise OutputError(
                f"--out: could not store chunk {path.name} in {self.out}: {reason}; the "
                "chunks stored so far are kept (free space, then run again with --resume)"
            ) from None

    def rows(self) -> list[dict[str, str]]:
        """Every run's row, in cell then run order (whatever order chunks finished in)."""
        import csv

        rows: list[dict[str, str]] = []
        for c, lo, _hi in self.plan.chunks():
            with self.chunk_path(c, lo).open(newline="") as fh:
                rows += list(csv.DictReader(fh))
        return rows


def _lazy_nan(shape: tuple[int, ...], chunks: dict[str, int]) -> Any:
    import dask.array as da

    return da.full(shape, np.nan, dtype=np.float32, chunks=tuple(chunks.values()))


def _toml_ready(scn: Scenario) -> dict[str, Any]:
    from rotorlab.experiments.scenario import _jsonable

    out: dict[str, Any] = _jsonable(scn.model_dump(mode="json"))
    return out


def _rows_csv(plan: Plan, res: ChunkResult) -> str:
    c = plan.cells[res.cell]
    n = res.hi - res.lo
    cols: dict[str, list[str]] = {
        "cell": [c.key] * n,
        "case": [c.case_name] * n,
        "variant": [c.variant_name] * n,
        "run": [str(i) for i in range(res.lo, res.hi)],
        "run_index": [str(plan.run_index(i)) for i in range(res.lo, res.hi)],
        "status": [Status(int(s)).name.lower() for s in res.status],
        "stop_time_s": csv_column(res.stop_time),
    }
    for name in TOTAL_METRICS:
        if name != "stop_time_s":
            cols[name] = csv_column(res.metrics[name])
    for d in c.dispersions:
        cols[f"draw:{d.key}"] = [_cell_text(r[d.key]) for r in res.draws]
    lines = [",".join(cols), *(",".join(row) for row in zip(*cols.values(), strict=True))]
    return "\n".join(lines) + "\n"


def _cell_text(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return '"' + json.dumps(v).replace('"', '""') + '"'
    return str(v)


def describe_plan(plan: Plan) -> dict[str, Any]:
    """``campaign.json``: what the folder holds."""
    from rotorlab.sim.result import versions

    return {
        "name": plan.scenario.name,
        "fingerprint": plan.fingerprint,
        "runs_per_cell": plan.runs,
        "chunk_runs": plan.spec.chunk_runs,
        "seed": plan.scenario.seed,
        "baseline": plan.baseline,
        "cells": [
            {"key": c.key, "case": c.case_name, "variant": c.variant_name} for c in plan.cells
        ],
        "dispersions": [d.describe() for d in plan.cells[0].dispersions],
        "versions": versions(),
    }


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
    "TOTAL_METRICS",
    "Cell",
    "ChunkResult",
    "Outcome",
    "Plan",
    "Store",
    "chunk_task",
    "plan_campaign",
    "run_campaign",
    "run_chunk",
]
