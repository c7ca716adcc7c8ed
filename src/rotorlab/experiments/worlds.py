"""Several vehicles in one world: a scenario with ``[[vehicles]]`` (or interactions on) is
built vehicle by vehicle, its rows interleaved into worlds, and flown by the world driver
(``run_worlds`` of the loop template) with :mod:`rotorlab.interactions`.

Vehicle m of a world flies the scenario with its entry's changes and its own seed (vehicle 0
the scenario's seed, vehicle m ≥ 1 a seed drawn from it, :func:`vehicle_seed`); world b of a
batch is run b of every vehicle's streams (run 0 nominal, runs ≥ 1 perturbed copies, each
vehicle perturbed by its own streams). Row ``b M + m`` of the batch records is world b's
vehicle m. Every vehicle of a world flies one compiled loop, so their blocks must be of the
same kinds and sizes (their parameters may differ: another vehicle preset, gains, reference).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from rotorlab import interactions as ia
from rotorlab.experiments.assemble import Setup, build
from rotorlab.experiments.drive import RunLogs, probe_user_blocks
from rotorlab.experiments.results import to_result
from rotorlab.experiments.scenario import Scenario, ScenarioError
from rotorlab.references import FOLLOW_PERIOD_S
from rotorlab.sim.engine import Bindings, compile_engine
from rotorlab.sim.records import Clock, Limits, Params, State
from rotorlab.sim.result import SimulationResult, versions
from rotorlab.status import Status

FloatArray = NDArray[np.float64]

VEHICLE_KEY = 6
"""The spawn-key slot of the per-vehicle seeds (the runner uses 0-3, dispersions 4, the
environments' waypoints 5)."""


def vehicle_seed(seed: int, m: int) -> int:
    """Vehicle m's seed in a world flown with ``seed`` (vehicle 0: ``seed`` itself, so a
    one-vehicle world flies today's run)."""
    if m == 0:
        return int(seed)
    word = np.random.SeedSequence(int(seed), spawn_key=(VEHICLE_KEY, m)).generate_state(
        1, np.uint64
    )[0]
    return int(word >> np.uint64(1))  # < 2**63, a valid scenario seed


def vehicle_scenarios(scn: Scenario) -> list[tuple[str, Scenario]]:
    """Each vehicle's own scenario (name, scenario): the entry's changes and its seed; a
    follower's reference becomes the one its leader moves (a constant at its place at the
    start, then a ramp that carries the leader's velocity, :func:`rotorlab.references.
    follow_write`)."""
    if not scn.vehicles:
        f = scn.formation
        for key, value in (("leader", f.leader), ("neighbours", f.neighbours or None)):
            if value is not None:
                raise ScenarioError(
                    f"formation.{key}: {value!r}: a vehicle follows others only in a world of "
                    "several ([[vehicles]])"
                )
        return [("vehicle", scn)]
    out = []
    for m, entry in enumerate(scn.vehicles):
        try:
            one = scn.with_changes(vehicles=[], seed=vehicle_seed(scn.seed, m), **entry.set)
        except ScenarioError as exc:
            raise ScenarioError(f"vehicles.{entry.name}: {exc}") from None
        out.append((entry.name, one))
    leaders = _leaders(out)
    for j, (lead, ns) in enumerate(zip(leaders, _neighbours(out, leaders), strict=True)):
        name, one = out[j]
        if ns:
            places = [out[n][1].initial.p_W_m for n in ns]
            slots = [out[n][1].formation.slot_m for n in ns]
            p0 = consensus_place(places, slots, one.formation.slot_m)
            yaw_deg = one.initial.rpy_deg[2]
        elif lead >= 0:
            ld = out[lead][1].initial
            p0 = leader_place(ld.p_W_m, math.radians(ld.rpy_deg[2]), one.formation.offset_m)
            yaw_deg = ld.rpy_deg[2]
        else:
            continue
        held = [
            {"kind": "constant", "xyz_m": p0.tolist(), "yaw_deg": yaw_deg},
            {"kind": "ramp", "period_s": FOLLOW_PERIOD_S, "xyz_m": [0.0, 0.0, 0.0]},
        ]
        try:
            out[j] = (name, one.with_changes(reference=held))
        except ScenarioError as exc:
            raise ScenarioError(f"vehicles.{name}: {exc}") from None
    return out


def leader_place(p_L: Any, yaw_L: Any, offset: Any) -> FloatArray:
    """A follower's place: p_L + R_z(ψ_L) offset, for positions (…, 3) and yaws (…) — the
    formula the world's kernel flies (:func:`rotorlab.interactions.follow`)."""
    p, yaw, off = np.asarray(p_L, float), np.asarray(yaw_L, float), np.asarray(offset, float)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack(
        [
            p[..., 0] + c * off[0] - s * off[1],
            p[..., 1] + s * off[0] + c * off[1],
            p[..., 2] + off[2],
        ],
        axis=-1,
    )


def consensus_place(places: Any, slots: Any, slot: Any) -> FloatArray:
    """A consensus member's place: mean_n (p_n − slot_n) + slot, for the neighbours'
    positions (n, …, 3) — the formula of :func:`rotorlab.interactions.agree`."""
    shifted = [
        np.asarray(p, float) - np.asarray(q, float) for p, q in zip(places, slots, strict=True)
    ]
    return np.mean(shifted, axis=0) + np.asarray(slot, float)


def _neighbours(pairs: list[tuple[str, Scenario]], leaders: list[int]) -> list[list[int]]:
    """Each vehicle's consensus neighbours (indices; empty: none); refused: a leader and
    neighbours both, an unknown neighbour, itself, too many, a repeated one."""
    index = {name: j for j, (name, _) in enumerate(pairs)}
    out = []
    for (name, one), lead in zip(pairs, leaders, strict=True):
        ns = list(one.formation.neighbours)
        if ns and lead >= 0:
            raise ScenarioError(
                f"vehicles.{name}: formation: a leader or neighbours (consensus), not both"
            )
        if len(ns) > ia.MAX_NEIGHBOURS or len(set(ns)) != len(ns):
            raise ScenarioError(
                f"vehicles.{name}: formation.neighbours: at most {ia.MAX_NEIGHBOURS}, each once"
            )
        for n in ns:
            if n not in index:
                raise ScenarioError(
                    f"vehicles.{name}: formation.neighbours: {n!r} is not a vehicle of this "
                    f"world ({', '.join(index)})"
                )
            if n == name:
                raise ScenarioError(f"vehicles.{name}: formation.neighbours: not itself")
        out.append([index[n] for n in ns])
    return out


def _leaders(pairs: list[tuple[str, Scenario]]) -> list[int]:
    """Each vehicle's leader's index (−1: none); refused: an unknown leader, a vehicle that
    follows itself, a cycle of leaders (one line naming them)."""
    index = {name: j for j, (name, _) in enumerate(pairs)}
    leaders = []
    for name, one in pairs:
        lead = one.formation.leader
        if lead is None:
            leaders.append(-1)
            continue
        if lead not in index:
            raise ScenarioError(
                f"vehicles.{name}: formation.leader {lead!r} is not a vehicle of this world "
                f"({', '.join(index)})"
            )
        if lead == name:
            raise ScenarioError(
                f"vehicles.{name}: formation.leader: a vehicle cannot follow itself"
            )
        leaders.append(index[lead])
    for j in range(len(leaders)):  # a chain of leaders must end at a vehicle that leads
        seen = [j]
        while leaders[seen[-1]] >= 0:
            nxt = leaders[seen[-1]]
            if nxt in seen:
                cycle = " → ".join(pairs[i][0] for i in [*seen[seen.index(nxt) :], nxt])
                raise ScenarioError(f"vehicles: formation.leader: a cycle of leaders ({cycle})")
            seen.append(nxt)
    return leaders


@dataclass
class WorldSetup:
    """A batch of worlds ready to fly: every vehicle's :class:`Setup` (batch = worlds) and
    the interleaved records the world driver takes."""

    scenario: Scenario
    names: tuple[str, ...]
    setups: tuple[Setup, ...]
    params: Params
    state0: State
    bindings: Bindings
    clock: Clock
    limits: Limits
    hover: FloatArray
    wp: FloatArray
    ip: FloatArray
    worlds: int
    warnings: tuple[str, ...] = ()
    """What of the world cannot act (e.g. the jet's wind on vehicles without drag)."""
    every: int = 1
    """Physics steps between two evaluations of the interactions (``rate_hz``)."""

    @property
    def m(self) -> int:
        """Vehicles per world."""
        return len(self.names)

    @property
    def rows(self) -> int:
        return self.worlds * self.m


def _interleave(records: list[Any]) -> Any:
    """Records of M vehicles (each with B rows) as one of B M rows, world by world. A field
    whose length differs between vehicles (e.g. references of 1 and 2 components) is padded
    with zeros to the longest: the blocks read their records' layout from their heads (a
    reference's extra components are zero-amplitude constants, adding nothing)."""
    kind = type(records[0])
    fields = []
    for parts in zip(*records, strict=True):
        width = max(x.shape[-1] for x in parts) if parts[0].ndim > 1 else None
        if width is not None and any(x.shape[-1] != width for x in parts):
            parts = tuple(
                np.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, width - x.shape[-1])]) for x in parts
            )
        a = np.stack(parts, axis=1)  # (B, M, …)
        fields.append(np.ascontiguousarray(a.reshape((-1, *a.shape[2:]))))
    return kind(*fields)


def build_world(
    scn: Scenario,
    *,
    batch: int | None = None,
    designs: list[Any] | None = None,
    log_hz: float | None = None,
) -> WorldSetup:
    """Build every vehicle of ``scn`` for ``batch`` worlds (default ``batch.size``); refuse
    what one world cannot fly (one line naming the vehicles and the cause). ``designs``
    (dispersed worlds): each vehicle's nominal :class:`~rotorlab.vehicles.Vehicle`, which its
    blocks are designed for while the dispersed one flies; ``log_hz`` overrides the log rate."""
    worlds = scn.batch.size if batch is None else batch
    if worlds < 1:
        raise ScenarioError(f"batch.size: must be ≥ 1, got {worlds}")
    pairs = vehicle_scenarios(scn)
    if designs is not None:
        pairs = [
            (name, one.with_changes(design_vehicle=v.model_dump(mode="json")))
            for (name, one), v in zip(pairs, designs, strict=True)
        ]
    setups = []
    for name, one in pairs:
        try:
            setups.append(build(one, batch=worlds, log_hz=log_hz))
        except ScenarioError as exc:
            raise ScenarioError(f"vehicles.{name}: {exc}" if scn.vehicles else str(exc)) from None
    first = setups[0]
    for (name, _), s in zip(pairs[1:], setups[1:], strict=True):
        if s.bindings.key() != first.bindings.key() or s.params.vp.shape != first.params.vp.shape:
            raise ScenarioError(
                f"vehicles.{name}: every vehicle of a world flies one compiled loop, and this "
                f"one's blocks differ from {pairs[0][0]!r}'s (kinds, rotor count, plant or "
                "sensing); give the vehicles the same kinds (their values may differ)"
            )
        if s.clock != first.clock:
            raise ScenarioError(f"vehicles.{name}: its rates or duration differ from the world's")
    _check_starts(scn, pairs, setups)
    contact = scn.interactions.contact.enabled
    limits = first.limits._replace(ground_z=-math.inf) if contact else first.limits
    ip_one = [ia.vehicle_params(scn.interactions, s.vehicle) for s in setups]
    leaders = _leaders(pairs)
    for j, (lead, ns) in enumerate(zip(leaders, _neighbours(pairs, leaders), strict=True)):
        f = pairs[j][1].formation
        ip_one[j][ia.I_LEADER] = lead
        ip_one[j][ia.I_OFF : ia.I_OFF + 3] = f.offset_m
        ip_one[j][ia.I_FOLLOW_ROW] = 0  # the held constant is the reference's first row
        ip_one[j][ia.I_SLOT : ia.I_SLOT + 3] = f.slot_m
        ip_one[j][ia.I_YAW] = math.radians(pairs[j][1].initial.rpy_deg[2])
        ip_one[j][ia.I_N_NEIGH] = len(ns)
        ip_one[j][ia.I_NEIGH : ia.I_NEIGH + len(ns)] = ns
    ip = np.tile(np.stack(ip_one), (worlds, 1))
    hover_one = [np.asarray(s.limits.hover, dtype=float) for s in setups]
    hover = np.tile(np.stack(hover_one), (worlds, 1))
    every = 1
    rate = scn.interactions.rate_hz
    if rate is not None:
        ratio = scn.rates.physics_hz / rate
        every = round(ratio)
        if abs(ratio - every) > 1e-9 * ratio or every < 1 or first.clock.r_outer % every:
            raise ScenarioError(
                f"interactions.rate_hz: {rate:g} Hz must divide the physics rate "
                f"({scn.rates.physics_hz:g} Hz) and be a whole multiple of the outer rate "
                f"({scn.rates.outer_hz:g} Hz)"
            )
    said = []
    if scn.interactions.downwash.model == "jet":
        for (name, _), st in zip(pairs, setups, strict=True):
            acts = st.blocks["plant"].wind_acts
            if acts is not None and not acts(st.vehicle):
                said.append(
                    f"interactions.downwash: the jet is a wind and {name!r} has no drag to feel "
                    "it (vehicle.drag_areas_m2 and drag_coefficients, or body_drag_N_s2_m2)"
                )
    return WorldSetup(
        every=every,
        warnings=tuple(said),
        scenario=scn,
        names=tuple(n for n, _ in pairs),
        setups=tuple(setups),
        params=_interleave([s.params for s in setups]),
        state0=_interleave([s.state0 for s in setups]),
        bindings=dataclasses.replace(first.bindings, interact=ia.interact),
        clock=first.clock,
        limits=limits,
        hover=hover,
        wp=ia.world_params(scn.interactions, scn.world.ground_z_m, first.clock.r_outer),
        ip=ip,
        worlds=worlds,
    )


def _check_starts(scn: Scenario, pairs: list[tuple[str, Scenario]], setups: list[Setup]) -> None:
    """Refuse vehicles whose nominal starts overlap (their collision spheres)."""
    spec = scn.interactions.collisions
    starts = [np.asarray(one.initial.p_W_m, dtype=float) for _, one in pairs]
    radii = [
        spec.radius_m if spec.radius_m is not None else ia.collision_radius(s.vehicle)
        for s in setups
    ]
    for a, b in itertools.combinations(range(len(pairs)), 2):
        d = float(np.linalg.norm(starts[a] - starts[b]))
        if d < radii[a] + radii[b]:
            raise ScenarioError(
                f"vehicles: {pairs[a][0]!r} and {pairs[b][0]!r} start {d:.3g} m apart, inside "
                f"each other (their spheres' radii {radii[a]:.3g} + {radii[b]:.3g} m)"
            )


def run_world(
    ws: WorldSetup, *, notify: Callable[[str], None] | None = None, python: bool = False
) -> tuple[RunLogs, FloatArray]:
    """Fly every world whole; the vehicles' raw logs (rows as the records) and the worlds'
    records (:data:`rotorlab.interactions.RECORD_NAMES`, then a contact flag per vehicle).
    ``python``: through the Python driver (the loop template as Python, the same kernels)."""
    first = ws.setups[0]
    if ws.scenario.plant.integrator == "dop853":
        raise ScenarioError("plant.integrator: a world flies rk4 or euler (dop853 is Python's)")
    engine = compile_engine(ws.bindings)
    for s in ws.setups:
        probe_user_blocks(s)
    out = RunLogs.empty(first, ws.rows)
    if notify is not None and engine.module.run_worlds.signatures == []:
        notify("compiling the world's loop (first run of these blocks; ~30-60 s, then cached)...")
    state = State._make(a.copy() for a in ws.state0)
    wr = ia.world_record(ws.m, ws.worlds)
    params = ws.params._replace(rp=ws.params.rp.copy())  # followers' references move
    engine.run_worlds(
        params,
        state,
        ws.clock,
        ws.limits,
        out.logs,
        out.status,
        ws.wp,
        ws.ip,
        wr,
        ws.hover,
        ws.m,
        every=ws.every,
        python=python,
    )
    out.xf_final[:] = state.xf
    return out, wr


def _rows(raw: RunLogs, m: int, j: int) -> RunLogs:
    """Vehicle j's rows of every world."""
    return RunLogs(
        type(raw.logs)(*(a[j::m] for a in raw.logs)), raw.status[j::m], raw.xf_final[j::m]
    )


@dataclass(frozen=True)
class WorldResult:
    """What a world run returns: the vehicles' results, one dataset with a ``vehicle``
    dimension (per-vehicle variables and metrics, and the world's own), and the worlds'
    records."""

    dataset: xr.Dataset
    vehicles: tuple[SimulationResult, ...]
    names: tuple[str, ...]
    scenario: dict[str, Any]
    seed: int
    world_warnings: tuple[str, ...] = ()

    @property
    def statuses(self) -> tuple[tuple[Status, ...], ...]:
        """(worlds × vehicles) the statuses."""
        return tuple(zip(*(v.statuses for v in self.vehicles), strict=True))

    @property
    def ok(self) -> bool:
        return all(v.ok for v in self.vehicles)

    @property
    def status(self) -> Status:
        for v in self.vehicles:
            if not v.ok:
                return v.status
        return Status.COMPLETE

    @property
    def message(self) -> str:
        n = len(self.vehicles[0].statuses)
        bad = [
            (b, j)
            for b in range(n)
            for j, v in enumerate(self.vehicles)
            if v.statuses[b] != Status.COMPLETE
        ]
        if not bad:
            return f"complete: {n} world(s) of {len(self.names)} vehicles reached the final time"
        b, j = bad[0]
        msg = self.vehicles[j].messages[b]
        return (
            f"{len(bad)} of {n * len(self.names)} vehicles stopped early; first: world {b}, "
            f"vehicle {self.names[j]!r}: {msg}"
        )

    @property
    def warnings(self) -> tuple[str, ...]:
        seen: list[str] = list(self.world_warnings)
        for name, v in zip(self.names, self.vehicles, strict=True):
            seen += [f"{name}: {w}" for w in v.warnings]
        return tuple(dict.fromkeys(seen))

    def to_netcdf(self, path: Any) -> Any:
        """Write the dataset (vehicles × worlds) with the scenario, seed and versions."""
        import json

        from rotorlab._io import write_whole

        ds = self.dataset.copy()
        ds.attrs = dict(ds.attrs)
        ds.attrs["scenario_json"] = json.dumps(self.scenario)
        ds.attrs["seed"] = int(self.seed)
        ds.attrs["versions_json"] = json.dumps(versions())
        ds.attrs["warnings_json"] = json.dumps(list(self.warnings))
        msgs = np.array([list(v.messages) for v in self.vehicles], dtype=object)
        ds["status_message"] = (("vehicle", "run"), msgs)
        return write_whole(path, ds.to_netcdf(engine="h5netcdf"))


def world_result(ws: WorldSetup, raw: RunLogs, wr: FloatArray) -> WorldResult:
    """The vehicles' results and one dataset over (vehicle, run): per-vehicle variables and
    metrics as :func:`rotorlab.experiments.results.to_result` makes them, the world records
    (``world_*``) and, over time, the smallest distance between two vehicles."""
    results = tuple(to_result(s, _rows(raw, ws.m, j)) for j, s in enumerate(ws.setups))
    parts = [r.dataset for r in results]
    shared = [k for k, v in parts[0].data_vars.items() if "run" in v.dims or "time" in v.dims]
    ds = xr.concat([p[shared] for p in parts], dim="vehicle", coords="minimal", compat="override")
    ds = ds.assign_coords(vehicle=("vehicle", list(ws.names)))
    ds.attrs = dict(parts[0].attrs)
    leaders = ws.ip[: ws.m, ia.I_LEADER].astype(int)
    n_neigh = ws.ip[: ws.m, ia.I_N_NEIGH].astype(int)
    if (leaders >= 0).any() or (n_neigh > 0).any():  # its place by the others' measurements
        ref = ds["p_ref_W"].values.copy()
        yc = ds["y_ctrl"].values[:, 0]  # (vehicle, time, measurement): world 0's
        pos = yc[..., ia.Y_X : ia.Y_X + 3]
        slots = ws.ip[: ws.m, ia.I_SLOT : ia.I_SLOT + 3]
        for j, (lead, count) in enumerate(zip(leaders, n_neigh, strict=True)):
            if count > 0:
                ns = ws.ip[j, ia.I_NEIGH : ia.I_NEIGH + count].astype(int)
                ref[j] = consensus_place(pos[ns], slots[ns], slots[j])
            elif lead >= 0:
                off = ws.ip[j, ia.I_OFF : ia.I_OFF + 3]
                ref[j] = leader_place(pos[lead], yc[lead, :, ia.Y_YAW], off)
        ds["p_ref_W"] = (ds["p_ref_W"].dims, ref, dict(ds["p_ref_W"].attrs))
        ds.attrs["p_ref_W_followers"] = (
            "a follower's (a consensus member's) p_ref_W is its place by its leader's (its "
            "neighbours') logged measurement (world 0, at the log rate); its metrics use the "
            "reference it flew (updated at the outer rate)"
        )
    ds["leader"] = (("vehicle",), leaders, {"long_name": "the vehicle it follows (−1: none)"})
    ds["consensus"] = (
        ("vehicle",),
        ws.ip[: ws.m, ia.I_N_NEIGH] > 0,
        {"long_name": "whether it flies a consensus place (its neighbours' mean)"},
    )
    ds.attrs["vehicles"] = len(ws.names)
    ds["rotor_x_m"] = (("vehicle", "rotor"), np.stack([s.vehicle.rotor_x_m for s in ws.setups]))
    ds["rotor_y_m"] = (("vehicle", "rotor"), np.stack([s.vehicle.rotor_y_m for s in ws.setups]))
    for k, (name, unit, meaning) in enumerate(ia.RECORD_NAMES):
        ds[f"world_{name}"] = (("run",), wr[:, k], {"units": unit, "long_name": meaning})
    p = ds["p_W"].values  # (vehicle, run_logged, time, axis)
    if ws.m > 1:
        gaps = [
            np.linalg.norm(p[a] - p[b], axis=-1) for a, b in itertools.combinations(range(ws.m), 2)
        ]
        ds["separation_min_W"] = (
            ("run_logged", "time"),
            np.min(np.stack(gaps), axis=0),
            {"units": "m", "long_name": "the smallest distance between two vehicles' centres"},
        )
    return WorldResult(
        dataset=ds,
        vehicles=results,
        names=ws.names,
        scenario=ws.scenario.model_dump(mode="json", exclude_none=True),
        seed=ws.scenario.seed,
        world_warnings=ws.warnings,
    )


SAG_AFTER_S = 1.0
"""The height sag is measured from this time on (the start's transient left out) [s]."""
STEADY_FROM = 0.75
"""The steady metrics (height error z − z_ref, extra thrust Σf − m g) are means over the
run's last quarter (from this fraction of its duration), medians over a batch's worlds."""


def world_summary(res: WorldResult) -> dict[str, Any]:
    """``metrics.json`` of a world run: status and message, each vehicle's summary
    (:func:`rotorlab.experiments.metrics.summary`: its metrics, medians over the worlds of a
    batch) with its worst height sag (how far below its reference it went after
    :data:`SAG_AFTER_S`, over the worlds), and the worlds' records (world 0's for one world;
    the minimum separation's smallest and median over a batch, collisions summed)."""
    from rotorlab.experiments.metrics import summary

    ds = res.dataset
    t = ds["time"].values
    late = t >= SAG_AFTER_S
    vehicles: dict[str, Any] = {}
    tail = t >= STEADY_FROM * t[-1]
    for j, (name, v) in enumerate(zip(res.names, res.vehicles, strict=True)):
        one = summary(v)
        dz = ds["p_ref_W"].values[j, :, 2] - ds["p_W"].values[j, :, :, 2]  # (run_logged, time)
        sag = np.nanmax(dz[:, late]) if late.any() and np.isfinite(dz[:, late]).any() else None
        one["metrics"]["worst_height_sag_m"] = None if sag is None else float(sag)
        weight = res.vehicles[j].scenario["vehicle"]["mass_kg"] * res.vehicles[j].scenario[
            "vehicle"
        ].get("gravity_m_s2", 9.81)
        err = -dz[:, tail]
        thrust = ds["thrust"].values[j][:, tail].sum(axis=-1) - weight
        ok = bool(np.isfinite(err).all() and np.isfinite(thrust).all())
        mets = one["metrics"]
        mets["steady_height_error_m"] = float(np.median(err.mean(axis=1))) if ok else None
        mets["steady_extra_thrust_N"] = float(np.median(thrust.mean(axis=1))) if ok else None
        mets["steady_extra_thrust_pct"] = (
            100.0 * mets["steady_extra_thrust_N"] / weight if ok else None
        )
        vehicles[name] = one
    world: dict[str, Any] = {}
    sep = ds["world_min_separation_m"].values
    world["min_separation_m"] = float(np.min(sep))
    world["min_separation_median_m"] = float(np.median(sep))
    b = int(np.argmin(sep))
    world["min_separation_time_s"] = float(ds["world_min_separation_time_s"].values[b])
    pair = [ds[f"world_min_separation_{k}"].values[b] for k in ("a", "b")]
    world["min_separation_pair"] = [res.names[int(i)] if i >= 0 else None for i in pair]
    world["collisions"] = int(np.sum(ds["world_collisions"].values))
    first = ds["world_first_collision_time_s"].values
    if np.isfinite(first).any():
        w = int(np.nanargmin(first))
        world["first_collision_time_s"] = float(first[w])
        world["first_collision_pair"] = [
            res.names[int(ds[f"world_first_collision_{k}"].values[w])] for k in ("a", "b")
        ]
        world["first_collision_world"] = w
    leaders = ds["leader"].values if "leader" in ds else np.full(len(res.names), -1)
    agreeing = ds["consensus"].values if "consensus" in ds else np.zeros(len(res.names), bool)
    followers = [
        res.names[j] for j in range(len(res.names)) if leaders[j] >= 0 or bool(agreeing[j])
    ]
    if followers:
        errs = [vehicles[n]["metrics"].get("rmse_position_m") for n in followers]
        finite = [e for e in errs if e is not None and math.isfinite(e)]
        world["formation_rmse_m"] = float(np.mean(finite)) if finite else None
        world["formation_followers"] = followers
    sags = [v["metrics"]["worst_height_sag_m"] for v in vehicles.values()]
    finite = [x for x in sags if x is not None]
    world["worst_height_sag_m"] = max(finite) if finite else None
    return {
        "status": res.status.name.lower(),
        "message": res.message,
        "seed": res.seed,
        "worlds": int(ds.sizes["run"]),
        "warnings": list(res.warnings),
        "world": world,
        "vehicles": vehicles,
    }


def write_world(res: WorldResult, out: Any, *, figures: Any = ()) -> list[Any]:
    """Write a world run's files into ``out``: ``scenario.toml``, ``log.nc`` (a ``vehicle``
    dimension), ``metrics.json`` (:func:`world_summary`) and ``metrics.csv`` (a row per
    world and vehicle)."""
    import json
    from pathlib import Path

    from rotorlab._io import write_whole
    from rotorlab.experiments.metrics import RUN_METRICS
    from rotorlab.experiments.output import json_safe
    from rotorlab.experiments.scenario import dumps_toml

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "scenario.toml", out / "log.nc", out / "metrics.json", out / "metrics.csv"]
    write_whole(paths[0], dumps_toml(res.scenario))
    res.to_netcdf(paths[1])
    write_whole(paths[2], json.dumps(json_safe(world_summary(res)), indent=2) + "\n")
    ds = res.dataset
    head = ["world", "vehicle", "status", *RUN_METRICS]
    rows = [",".join(head)]
    for b in range(ds.sizes["run"]):
        for j, name in enumerate(res.names):
            vals = [repr(float(ds[f"metric_{k}"].values[j, b])) for k in RUN_METRICS]
            vals = ["" if v == "nan" else v for v in vals]
            rows.append(",".join([str(b), name, str(res.vehicles[j].statuses[b]), *vals]))
    write_whole(paths[3], "\n".join(rows) + "\n")
    return [*paths, *figures]


def world_comparison(
    scn: Scenario,
    out: Any,
    *,
    draw: Callable[[WorldResult, Any], list[Any]] | None = None,
    notify: Any = None,
) -> list[str]:
    """Every case × variant of a world scenario, each a world run into ``out/runs/<key>/``
    (with the figures ``draw(result, folder)`` makes: the caller's, as figures belong to the
    layer above); ``comparison.csv`` / ``comparison.md`` with a row per run: the world's
    metrics and each vehicle's (``<vehicle>.<metric>``). Returns the lines to print."""
    import csv
    import io
    from pathlib import Path

    from rotorlab._io import write_whole
    from rotorlab.experiments.output import json_safe
    from rotorlab.experiments.scenario import pair_key

    out = Path(out)
    rows: list[dict[str, Any]] = []
    for case, variant in scn.comparison_runs():
        sub = scn.run_of(case, variant)
        res = simulate_world(sub, notify=notify)
        d = out / "runs" / pair_key(case, variant)
        write_world(res, d, figures=draw(res, d) if draw is not None else [])
        summ = json_safe(world_summary(res))
        row: dict[str, Any] = {
            "case": case.name if case is not None else "all",
            "variant": variant.name if variant is not None else "run",
            "status": summ["status"],
            "min_separation_m": summ["world"]["min_separation_m"],
            "collisions": summ["world"]["collisions"],
            "worst_height_sag_m": summ["world"]["worst_height_sag_m"],
        }
        for name, v in summ["vehicles"].items():
            for k in WORLD_TABLE:
                row[f"{name}.{k}"] = v["metrics"].get(k)
        rows.append(row)
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=fields)
    writer.writeheader()
    writer.writerows(rows)
    write_whole(out / "comparison.csv", buf.getvalue())
    table = _table(rows, fields)
    title = scn.report.title or scn.name
    write_whole(out / "comparison.md", f"# {title}: comparison of worlds\n\n{table}\n")
    return [
        f"{scn.name}: {len(rows)} world runs",
        "  wrote {out}/: comparison.csv comparison.md runs/",
    ]


def _table(rows: list[dict[str, Any]], fields: list[str]) -> str:
    """A markdown table of ``rows`` over ``fields`` (numbers to 4 significant digits)."""

    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v).replace("|", "\\|")

    head = "| " + " | ".join(fields) + " |"
    rule = "|" + "---|" * len(fields)
    body = ["| " + " | ".join(cell(r.get(k)) for k in fields) + " |" for r in rows]
    return "\n".join([head, rule, *body])


WORLD_TABLE = (
    "rmse_position_m",
    "worst_height_sag_m",
    "steady_height_error_m",
    "steady_extra_thrust_N",
    "steady_extra_thrust_pct",
)
"""Each vehicle's metrics in a world comparison's table."""


def simulate_world(
    scn: Scenario, *, seed: int | None = None, batch: int | None = None, notify: Any = None
) -> WorldResult:
    """Build and fly ``scn``'s world(s) (``batch`` worlds, default ``batch.size``)."""
    if seed is not None:
        scn = scn.with_changes(seed=seed)
    ws = build_world(scn, batch=batch)
    raw, wr = run_world(ws, notify=notify)
    return world_result(ws, raw, wr)


__all__ = [
    "VEHICLE_KEY",
    "WorldResult",
    "WorldSetup",
    "build_world",
    "run_world",
    "simulate_world",
    "vehicle_scenarios",
    "vehicle_seed",
    "world_result",
    "world_summary",
    "write_world",
]
