"""A campaign's plan: its cells (case × variant), the runs and their draws, the chunks' result
record and what ``campaign.json`` says (:mod:`rotorlab.experiments.campaign` flies it)."""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.experiments.dispersion import Dispersion, check_dispersions, set_dotted_any
from rotorlab.experiments.metrics import METRICS
from rotorlab.experiments.scenario import (
    CampaignSpec,
    ChangeSet,
    Scenario,
    ScenarioError,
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
    world_designs: list[Any] | None = None
    """A cell of worlds: each vehicle's nominal vehicle, its blocks' design (on first use)."""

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
        self,
        cell: int,
        run: int,
        changes: dict[str, Any] | None = None,
        *,
        seed: int | None = None,
    ) -> tuple[Scenario, dict[str, Any]]:
        """The plain scenario of run ``run`` of ``cell`` — the draws applied, ``run_index``
        set (re-runnable on its own with the same numbers) — and the values drawn (the
        nominal ones for stream 0). ``changes`` (dotted keys, e.g. a tuning trial's gains)
        are applied to the nominal before the draws. ``seed`` (the steppable world's
        vehicles): the draws and the scenario of the same campaign with that seed."""
        c = self.cells[cell]
        data = copy.deepcopy(c.nominal)
        if seed is not None:
            data["seed"] = int(seed)
        for key, value in (changes or {}).items():
            try:
                set_dotted_any(data, key, value)
            except ValueError as exc:
                raise ScenarioError(f"{c.key}: {exc}") from None
        values = self.draws(cell, run, seed=seed)
        idx = self.run_index(run)
        if idx > 0:
            for d in c.dispersions:
                apply_draw(data, d, values[d.key])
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

    def draws(self, cell: int, run: int, *, seed: int | None = None) -> dict[str, Any]:
        """The values the dispersions give run ``run`` (the nominal for stream 0) of this
        campaign, or of the same campaign with ``seed``."""
        c = self.cells[cell]
        from rotorlab.experiments.dispersion import get_dotted

        run = self.run_index(run)
        if run == 0:
            return {
                d.key: _plain(
                    d.nominal
                    if getattr(d, "vehicle", None) is not None
                    else get_dotted(c.nominal, d.key)
                    if get_dotted(c.nominal, d.key) is not None
                    else d.decl.default
                )
                for d in c.dispersions
            }
        seed = self.scenario.seed if seed is None else int(seed)
        return {d.key: d.draw(seed, run) for d in c.dispersions}

    def payload(self) -> dict[str, Any]:
        """What a worker needs to rebuild this plan (:func:`plan_from_payload`)."""
        return {"scenario": self.scenario.model_dump(mode="json"), "fingerprint": self.fingerprint}


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def apply_draw(data: dict[str, Any], d: Any, value: Any) -> None:
    """Apply dispersion ``d``'s ``value`` to a scenario dict: the scenario's own key, or — a
    world's per-vehicle key ``vehicles.<name>.<key>`` — that vehicle's ``set`` entry for the
    key (through a copy of the vehicle's nominal scenario when the declaration applies
    itself: it is dispersed as a whole)."""
    target = getattr(d, "vehicle", None)
    if target is None:
        if d.decl.apply is not None:
            d.decl.apply(data, value)
        else:
            set_dotted_any(data, d.key, value)
        return
    index, inner, own = target
    entry = data["vehicles"][index]
    entry.setdefault("set", {})
    if d.decl.apply is None:
        entry["set"][inner] = value
        return
    from rotorlab.experiments.dispersion import get_dotted

    tmp = copy.deepcopy(own)
    d.decl.apply(tmp, value)
    entry["set"][d.decl.name] = get_dotted(tmp, d.decl.name)


def _vehicle_dispersions(
    sub: Scenario, specs: dict[str, Any], declared: list[Any], n_rotors: int
) -> list[Any]:
    """A world's per-vehicle dispersions (``vehicles.<name>.<key>``), validated against that
    vehicle's own nominal scenario; each draws from its own stream (its full key)."""
    from rotorlab.experiments.dispersion import Dispersion, check_dispersions
    from rotorlab.experiments.worlds import vehicle_scenarios

    if not specs:
        return []
    if not sub.vehicles:
        raise ScenarioError(
            f"campaign.dispersions.{next(iter(specs))}: per-vehicle keys need [[vehicles]]"
        )
    names = [v.name for v in sub.vehicles]
    ones = dict(vehicle_scenarios(sub))
    out = []
    for key, spec in specs.items():
        _, name, inner = key.split(".", 2)
        if name not in names:
            raise ScenarioError(
                f"campaign.dispersions.{key}: {name!r} is not a vehicle of this world "
                f"({', '.join(names)})"
            )
        one = ones[name]
        own = one.model_dump(mode="json")
        own["vehicle"] = one.vehicle.resolve().model_dump(mode="json")
        try:
            (d,) = check_dispersions({inner: spec}, declared, own, n_rotors)
        except ValueError as exc:
            msg = str(exc).replace(f"campaign.dispersions.{inner}", f"campaign.dispersions.{key}")
            raise ScenarioError(msg) from None
        full = Dispersion(key, d.spec, d.decl, d.nominal, n_rotors)
        full.vehicle = (names.index(name), inner, own)  # type: ignore[attr-defined]
        out.append(full)
    return out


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
        per_vehicle = {
            k: v
            for k, v in spec.dispersions.items()
            if k.startswith("vehicles.") and k.count(".") >= 2
        }
        base = {k: v for k, v in spec.dispersions.items() if k not in per_vehicle}
        try:
            disp = check_dispersions(base, declared, nominal, design.vehicle.n_rotors)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        disp += _vehicle_dispersions(sub, per_vehicle, declared, design.vehicle.n_rotors)
        disp.sort(key=lambda d: list(spec.dispersions).index(d.key))  # the table's order
        cells.append(Cell(k, case, variant, sub, nominal, disp, design))
    text = json.dumps(scn.model_dump(mode="json"), sort_keys=True)
    from rotorlab._version import __version__

    # the compiled code too: an edit of numeric code (even one that changes only last bits)
    # gives stored chunks another fingerprint, so a resume never mixes their numbers
    def loop_of(c: Cell) -> Any:  # a world's cells fly the world's loop (its interactions)
        if c.scenario.is_world:
            from rotorlab.experiments.worlds import build_world

            return build_world(c.scenario, batch=1).bindings
        return build(c.scenario, batch=1, design=c.design).bindings

    code = tuple(sorted({code_digest(loop_of(c)) for c in cells}))
    fp = hashlib.sha256(f"{__version__}\n{' '.join(code)}\n{text}".encode()).hexdigest()
    plan = Plan(scn, spec, cells, fp, code)
    for c in cells:  # a dispersion that can break a run is refused before anything flies
        for d in c.dispersions:
            for value in d.extremes():
                data = copy.deepcopy(c.nominal)
                apply_draw(data, d, value)
                try:
                    checked = scenario_from_dict(data, origin=c.key)
                    checked.vehicle.resolve()
                    if getattr(d, "vehicle", None) is not None:  # that vehicle's own scenario
                        from rotorlab.experiments.worlds import vehicle_scenarios

                        dict(vehicle_scenarios(checked))[d.key.split(".")[1]].vehicle.resolve()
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
    world: dict[str, FloatArray] = field(default_factory=dict)
    """A campaign of worlds: each run's world records (``runs.csv`` columns ``world:<name>``,
    :data:`rotorlab.interactions.RECORD_NAMES`)."""
    vehicles: dict[str, dict[str, NDArray[Any]]] = field(default_factory=dict)
    """A campaign of worlds: per vehicle (by name), each run's status (``"status"``, a
    :class:`Status` code) and each metric of :data:`TOTAL_METRICS` (``runs.csv`` columns
    ``vehicle:<name>:<metric>``)."""

    @property
    def failures(self) -> int:
        return int(np.sum(self.status != int(Status.COMPLETE)))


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
