"""Turn a :class:`Scenario` into blocks and the engine's records: a :class:`Setup`.

Every block comes from its family's registry (:mod:`rotorlab.blocks`), family by family in
the order of :data:`rotorlab.experiments.scenario.BLOCK_TABLES` (:func:`build_blocks`); the
records hand them to the engine without reading any block's array offsets.

Batches: run 0 is the nominal scenario, runs b ≥ 1 are perturbed copies (``batch.perturb``).
Randomness: every run b draws its perturbations from
``SeedSequence(seed, spawn_key=(b, PERTURB_KEY))``, its disturbance stream from
``(b, STREAM_KEY)`` (member m ≥ 1 of summed disturbances from ``(b, STREAM_KEY, m)``), the
wind filters' start from ``(b, WIND_START_KEY)`` and the sensors' stream from
``(b, SENSOR_KEY)``, so run b is the same whatever the batch size, its position in the batch,
the thread count or the driver.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from rotorlab.analysis.trim import hover_thrusts
from rotorlab.blocks import (
    REGISTRIES,
    Block,
    BlockError,
    BuildContext,
    KernelSum,
    reference_samples,
    sum_disturbances,
)
from rotorlab.conventions import MEASUREMENT, REFERENCE
from rotorlab.experiments.metrics import Totals
from rotorlab.experiments.scenario import BLOCK_TABLES, Scenario, ScenarioError
from rotorlab.math.rotations import clear_angle
from rotorlab.sim.engine import Bindings
from rotorlab.sim.records import Clock, Limits, Logs, LoopState, Params, State
from rotorlab.vehicles.kernel import pack_vehicle
from rotorlab.vehicles.model import MASS_MIN_KG, Vehicle

FloatArray = NDArray[np.float64]

PERTURB_KEY = 0
STREAM_KEY = 1
WIND_START_KEY = 2
SENSOR_KEY = 3
RNG_WORDS = 4
FAMILIES = ("plant", "actuator", "reference", "controller", "disturbance", "fault", "sensing")


@dataclass
class Setup:
    """Everything the drivers need, built once from a scenario."""

    scenario: Scenario
    vehicle: Vehicle
    blocks: dict[str, Block]
    bindings: Bindings
    params: Params
    state0: State
    clock: Clock
    limits: Limits

    @functools.cached_property
    def packed(self) -> FloatArray:
        """The flying (nominal) vehicle's packed record (runs without a mass or inertia
        perturbation fly it), packed once for the steppable world's resets."""
        return pack_vehicle(self.vehicle)

    @functools.cached_property
    def loop_layout(self) -> LoopState:
        """The loop state's layout (:func:`loop_state`), once for the resets."""
        return loop_state(self.n_rotors, self.blocks)

    @functools.cached_property
    def actuator_start(self) -> FloatArray:
        """The actuator state at t = 0 (:func:`_actuator_start`), once for the resets."""
        return _actuator_start(self.scenario, self.vehicle, self.blocks["actuator"], self.hover_N)

    @property
    def hover_N(self) -> FloatArray:
        """The nominal vehicle's hover thrusts [N] (the effort metric's zero)."""
        return self.limits.hover

    @property
    def batch(self) -> int:
        return int(self.state0.xf.shape[0])

    @property
    def n_rotors(self) -> int:
        return self.vehicle.n_rotors

    @property
    def n_log(self) -> int:
        return self.clock.n_steps // self.clock.r_log + 1

    @property
    def controller(self) -> Block:
        return self.blocks["controller"]

    def reference(self, t: FloatArray, run: int = 0) -> FloatArray:
        """Run ``run``'s reference vectors r at times ``t`` (T,) [s] → (T, 18), from the
        reference block's own kernel."""
        return reference_samples(self.blocks["reference"].kernels["ref"], self.params.rp[run], t)

    @property
    def measurement(self) -> tuple[str, ...]:
        """Names of the entries of the measurement the controller reads (``y_ctrl``): the
        plant's, then those the sensing block adds."""
        return measurement_layout(self.blocks)

    def totals(self, logs: Logs) -> Totals:
        """The metric accumulators of flown ``logs`` with what turns them into metrics (the
        metric period [s], stop and saturation times, the rotor-speed coefficient)."""
        return Totals(
            acc=logs.acc,
            dt=self.clock.h * self.clock.r_metric,
            stop_time=logs.stats[:, 0],
            saturation_time=logs.stats[:, 1],
            rotor_b=self.speed_b,
        )

    @property
    def speed_b(self) -> float | None:
        """b [N s²] of the flying vehicle where its actuator flies rotor speeds (the metrics
        report the peak rotor speed √(f/b)), else None."""
        return self.vehicle.rotor_b_N_s2 if self.blocks["actuator"].rotor_speeds else None

    @property
    def structure(self) -> tuple[Any, ...]:
        """The key of the loop before the plant's specialisation (:attr:`Block.specialise`):
        runs with the same structure may still fly different kernels (with or without drag)."""
        return self.bindings.replace("plant", **self.blocks["plant"].kernels).key()


def _perturbed_vehicle(v: Vehicle, rng: np.random.Generator, scn: Scenario) -> Vehicle:
    pert = scn.batch.perturb
    if pert.mass_rel == 0.0 and pert.inertia_rel == 0.0:
        return v
    m = v.mass_kg * (1.0 + pert.mass_rel * rng.standard_normal())
    J = v.J * (1.0 + pert.inertia_rel * rng.standard_normal())
    m = max(m, 1e-6 * v.mass_kg, MASS_MIN_KG)
    return v.replace(mass_kg=m, inertia_kg_m2=J.tolist())


def _context(scn: Scenario, vehicle: Vehicle) -> BuildContext:
    """What every builder reads besides its own table (grown before the controller)."""
    return BuildContext(
        vehicle=vehicle,
        rates=scn.rates,
        seed=scn.seed,
        duration_s=scn.duration_s,
        plant=scn.plant.model,
        faults=tuple(scn.faults),
    )


def _tables(scn: Scenario, vehicle: Vehicle) -> dict[str, Any]:
    """Each family's spec in ``scn`` (:data:`BLOCK_TABLES`): a table, a tuple of list
    entries, or the actuator's kind (the vehicle's ``motor_model``)."""
    out: dict[str, Any] = {}
    for family, (table, _key, _default) in BLOCK_TABLES.items():
        out[family] = vehicle.motor_model if table == "vehicle" else getattr(scn, table)
    return out


def block_kinds(scn: Scenario, vehicle: Vehicle) -> dict[str, str]:
    """The registered kind of each family's block in ``scn`` (what :func:`build_blocks`
    builds, and what messages name); a list's kinds joined by ", " ("none" when empty)."""
    out = {}
    for family, spec in _tables(scn, vehicle).items():
        key = BLOCK_TABLES[family][1]
        if isinstance(spec, str):
            out[family] = spec
        elif isinstance(spec, tuple):
            out[family] = ", ".join(dict.fromkeys(str(e.kind) for e in spec)) or "none"
        else:
            out[family] = str(getattr(spec, key, "?"))
    return out


def measurement_layout(blocks: dict[str, Block]) -> tuple[str, ...]:
    """The names of what the controller reads (``y_ctrl``): the plant's entries (the 12 of
    MEASUREMENT when it declares none), then those the sensing block adds."""
    return (*(blocks["plant"].measurement or MEASUREMENT), *blocks["sensing"].measurement)


def loop_state(n_rotors: int, blocks: dict[str, Block]) -> LoopState:
    """The layout of the loop's state between calls for these blocks."""
    n_y = len(blocks["plant"].measurement or MEASUREMENT)
    return LoopState(n_rotors, n_y, len(measurement_layout(blocks)), len(REFERENCE))


def _entry_warnings(block: Block, table: str, m: int) -> Block:
    """A list entry's block whose warnings name ``table.m.…`` (a builder knows its table, not
    its place in the list)."""
    said = tuple(
        w.replace(f"{table}.", f"{table}.{m}.", 1) if w.startswith(f"{table}.") else w
        for w in block.warnings
    )
    return dataclasses.replace(block, warnings=said) if said != block.warnings else block


def build_blocks(
    scn: Scenario, vehicle: Vehicle, cache: dict[Any, Block] | None = None
) -> dict[str, Block]:
    """Every block of ``scn``, built on the nominal ``vehicle``, family by family in the
    order of :data:`BLOCK_TABLES` (one loop: a family's table is one table, a list built into
    one block, or — disturbances — tables whose outputs add).

    ``cache`` (campaigns): a block already built from an equal table and an equal
    :class:`BuildContext` is reused; the context is everything a builder can read, so the
    cache key and a builder's inputs are the same.
    """
    ctx = _context(scn, vehicle)
    dump: dict[str, Any] | None = None
    blocks: dict[str, Block] = {}

    def one(family: str, spec: Any, c: BuildContext, kind: str | None = None) -> Block:
        nonlocal dump
        registry = REGISTRIES[family]

        def make() -> Block:
            try:
                if isinstance(spec, tuple) and family != "disturbance":
                    return registry.build_list(spec, c, BLOCK_TABLES[family][2])[0]
                return registry.build(spec, c, kind=kind)
            except (ValueError, BlockError) as exc:
                where = "vehicle.motor_model: " if family == "actuator" else ""
                raise ScenarioError(f"{where}{exc}") from None

        if cache is None:
            return make()
        table = (
            spec.model_dump_json()
            if hasattr(spec, "model_dump_json")
            else repr([e.model_dump_json() for e in spec])
            if isinstance(spec, tuple)
            else repr(spec)
        )
        key = (family, kind, table, c.key())
        if key not in cache:
            cache[key] = make()
        return cache[key]

    for family, spec in _tables(scn, vehicle).items():
        if family == "sensing":  # the plant's entries: where rotor speeds would follow
            ctx = replace(ctx, measurement=blocks["plant"].measurement or MEASUREMENT)
        if family == "controller":
            r0 = reference_samples(
                blocks["reference"].kernels["ref"], blocks["reference"].params, np.zeros(1)
            )[0]
            ctx = replace(
                ctx,
                reference_at_0=tuple(float(v) for v in r0),
                measurement=measurement_layout(blocks),
            )
        if family == "disturbance":
            members = tuple(one(family, d, ctx) for d in scn.disturbances)
            if isinstance(scn.disturbance, tuple):  # a list: its warnings name the entry
                members = tuple(_entry_warnings(b, "disturbance", m) for m, b in enumerate(members))
            blocks[family] = sum_disturbances(members)
        elif family in ("plant", "actuator"):
            blocks[family] = one(
                family,
                None if isinstance(spec, str) else spec,
                ctx,
                kind=spec if isinstance(spec, str) else spec.model,
            )
        else:
            blocks[family] = one(family, spec, ctx)
    if blocks["sensing"].reads_speeds and not blocks["actuator"].speed_output:
        raise ScenarioError(
            f"sensors: {scn.sensors.kind!r} measures rotor speeds, but the actuator "
            f"{vehicle.motor_model!r} gives none (a thrust model needs vehicle.rotor_b_N_s2 "
            "for Ω = √(f/b))"
        )
    return blocks


def _actuator_start(scn: Scenario, vehicle: Vehicle, act: Block, hover: FloatArray) -> FloatArray:
    """The actuator state at t = 0: hover, or ``[initial]`` rotor speeds or thrusts."""
    init = scn.initial
    n = vehicle.n_rotors
    for name, given in (
        ("rotor_speeds_rad_s", init.rotor_speeds_rad_s),
        ("thrusts_N", init.thrusts_N),
    ):
        if given is not None and len(given) != n:
            raise ScenarioError(f"initial.{name}: {len(given)} values, the vehicle has {n} rotors")
    assert act.make_state is not None
    if init.rotor_speeds_rad_s is not None:
        # through f = b Ω² into the actuator's own state (a rotor-speed motor takes √(f/b) back,
        # equal to round-off)
        speeds = np.asarray(init.rotor_speeds_rad_s, dtype=float)
        if vehicle.rotor_b_N_s2 is None:
            raise ScenarioError(
                "initial.rotor_speeds_rad_s: needs vehicle.rotor_b_N_s2 (f = b Ω²); give thrusts_N"
            )
        return act.make_state(vehicle.rotor_b_N_s2 * speeds**2, vehicle)
    if init.thrusts_N is not None:
        return act.make_state(np.asarray(init.thrusts_N, dtype=float), vehicle)
    return act.make_state(hover, vehicle)


def _stream(seed: int, run: int, key: int, member: int = 0) -> NDArray[np.uint64]:
    """Run ``run``'s stream of ``key`` (RNG_WORDS words); member m ≥ 1 of summed
    disturbances has its own (member 0's is the single block's)."""
    spawn = (run, key) if member == 0 else (run, key, member)
    words = np.random.SeedSequence(seed, spawn_key=spawn).generate_state(RNG_WORDS, np.uint64)
    return np.asarray(words, dtype=np.uint64)


def _streams(
    seed: int, size: int, key: int, first: int = 0, members: int = 1
) -> NDArray[np.uint64]:
    """The random streams of runs ``first`` … (:func:`_stream`, every member's one after
    the other)."""
    return np.stack(
        [
            np.concatenate([_stream(seed, b, key, m) for m in range(members)])
            for b in range(first, first + size)
        ]
    ).astype(np.uint64)


def _members(block: Block) -> int:
    """How many kernels a disturbance block sums (1 unless :class:`KernelSum`)."""
    fn = block.kernels["dist"]
    return len(fn.kernels) if isinstance(fn, KernelSum) else 1


@dataclass
class Design:
    """What a campaign's runs share: the nominal vehicle the blocks are designed for, its
    hover, and the blocks built so far (reused where their inputs are equal)."""

    vehicle: Vehicle
    hover: Any
    cache: dict[Any, Block]

    @classmethod
    def of(cls, scn: Scenario) -> Design:
        spec = scn.vehicle if scn.design_vehicle is None else scn.design_vehicle
        vehicle = spec.resolve()
        return cls(vehicle, _hover(vehicle), {})


def _hover(vehicle: Vehicle) -> Any:
    try:
        return hover_thrusts(vehicle)
    except ValueError as exc:
        raise ScenarioError(f"vehicle: {exc}") from None


def run_start(
    scn: Scenario,
    vehicle: Vehicle,
    blocks: dict[str, Block],
    actuator_start: FloatArray,
    run: int,
    seed: int | None = None,
    packed: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Run ``run``'s vehicle record, engine state and disturbance state at t = 0 (``seed``:
    the scenario's unless given): run 0 is the nominal scenario, runs ≥ 1 perturbed copies
    (``batch.perturb``) with the disturbance's stationary start drawn from the run's stream.
    What :func:`build` fills a batch's rows with, and the steppable world a reset row."""
    seed = scn.seed if seed is None else seed
    init = scn.initial
    pert = scn.batch.perturb
    plant, act, dist = blocks["plant"], blocks["actuator"], blocks["disturbance"]
    nx = len(plant.state_names)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, PERTURB_KEY)))
    gain = 0.0 if run == 0 else 1.0
    p = np.array(init.p_W_m) + gain * np.array(pert.p_W_m) * rng.standard_normal(3)
    v = np.array(init.v_W_m_s) + gain * np.array(pert.v_W_m_s) * rng.standard_normal(3)
    rpy = np.radians(
        np.array(init.rpy_deg) + gain * np.array(pert.rpy_deg) * rng.standard_normal(3)
    )
    w = np.radians(
        np.array(init.w_B_deg_s) + gain * np.array(pert.w_B_deg_s) * rng.standard_normal(3)
    )
    q = None
    if init.q_WB is not None:
        q = np.asarray(init.q_WB, dtype=float)
        if gain and any(pert.rpy_deg):  # perturb about the given attitude
            dq = Rotation.from_euler("ZYX", rpy[::-1]).as_quat(scalar_first=True)
            rot = Rotation.from_quat(q, scalar_first=True)
            q = (rot * Rotation.from_quat(dq, scalar_first=True)).as_quat(scalar_first=True)
    vb = vehicle if run == 0 else _perturbed_vehicle(vehicle, rng, scn)
    assert plant.make_state is not None
    xf = np.empty(nx + len(act.state_names))
    xf[:nx] = plant.make_state(p, v, rpy, w, q)
    xf[nx:] = actuator_start
    if dist.init_state is not None:
        start = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, WIND_START_KEY)))
        ds = np.asarray(dist.init_state(start), dtype=float)
    else:
        ds = np.asarray(dist.state0, dtype=float)
    vp = packed.copy() if vb is vehicle and packed is not None else pack_vehicle(vb)
    return vp, xf, ds


def build(
    scn: Scenario,
    *,
    batch: int | None = None,
    design: Design | None = None,
    log_hz: float | None = None,
) -> Setup:
    """Validate the combination and build the blocks and records for ``batch`` runs.

    Run b of the batch is run ``scn.run_index + b`` of its streams (a campaign builds each run
    alone with its own ``run_index``). ``design`` (campaigns): the blocks are built on the
    design's nominal vehicle and the physics on this scenario's (dispersed) vehicle, as a
    real controller keeps its nominal model. ``log_hz`` overrides the log rate.
    """
    vehicle = scn.vehicle.resolve()
    rates = scn.rates
    size = scn.batch.size if batch is None else batch
    if size < 1:
        raise ScenarioError(f"batch.size: must be ≥ 1, got {size}")
    if design is None:
        designed = vehicle if scn.design_vehicle is None else scn.design_vehicle.resolve()
        hover = _hover(designed)
        blocks = build_blocks(scn, designed)
    else:
        hover = design.hover
        blocks = build_blocks(scn, design.vehicle, design.cache)
    first = scn.run_index
    plant, act, ctrl = blocks["plant"], blocks["actuator"], blocks["controller"]
    if log_hz is None:
        log_hz = rates.log_hz if size == 1 else scn.batch.log_hz
    r_log = round(rates.physics_hz / log_hz)
    n_steps = scn.n_steps
    nx = len(plant.state_names)
    nxf = nx + len(act.state_names)
    actuator_start = _actuator_start(scn, vehicle, act, hover.thrusts_N)
    assert plant.make_state is not None
    vp = np.empty((size, len(pack_vehicle(vehicle))))
    xf0 = np.empty((size, nxf))
    ds0 = np.empty((size, len(blocks["disturbance"].state0)))
    dist = blocks["disturbance"]
    for b in range(size):
        vp[b], xf0[b], ds0[b] = run_start(scn, vehicle, blocks, actuator_start, first + b)
    r_sa, r_sb = blocks["sensing"].sense_ticks or (rates.ratio("inner_hz"),) * 2

    def tile(a: FloatArray) -> FloatArray:
        return np.tile(np.asarray(a, dtype=float), (size, 1))

    params = Params(
        vp=vp,
        cp=tile(ctrl.params),
        rp=tile(blocks["reference"].params),
        dp=tile(dist.params),
        fp=tile(blocks["fault"].params),
        ep=tile(blocks["sensing"].params),
    )
    state0 = State(
        xf=xf0,
        cs=tile(ctrl.state0),
        ds=ds0,
        es=tile(blocks["sensing"].state0),
        rng_d=_streams(scn.seed, size, STREAM_KEY, first, members=_members(dist)),
        rng_s=_streams(scn.seed, size, SENSOR_KEY, first),
        ls=loop_state(vehicle.n_rotors, blocks).zeros(size),
    )
    integrator = "rk4" if scn.plant.integrator == "dop853" else scn.plant.integrator
    kernels = {f: dict(blocks[f].kernels) for f in FAMILIES}
    if plant.specialise is not None:  # e.g. the rigid body without drag code (no run has drag)
        kernels["plant"].update(plant.specialise(vp))
    bindings = Bindings(
        kernels,
        integrator,
        effectiveness=blocks["fault"].effectiveness,
        rotors=vehicle.n_rotors,
        states=int(xf0.shape[1]),
        plant_states=nx,
        measurement=len(plant.measurement or MEASUREMENT),
        measurement_ctrl=len(measurement_layout(blocks)),
        log_disturbance=blocks["disturbance"].moving_air,
        sense_speeds=blocks["sensing"].reads_speeds,
        pv_state=plant.pv_state,
    )
    tilt = scn.limits.tumble_tilt_deg
    min_tilt_cos = -2.0 if tilt >= 180.0 else math.cos(math.radians(tilt))
    return Setup(
        scenario=scn,
        vehicle=vehicle,
        blocks=blocks,
        bindings=bindings,
        params=params,
        state0=state0,
        clock=Clock(
            h=1.0 / rates.physics_hz,
            n_steps=n_steps,
            nx=nx,
            r_inner=rates.ratio("inner_hz"),
            r_outer=rates.ratio("outer_hz"),
            r_log=r_log,
            r_sa=int(r_sa),
            r_sb=int(r_sb),
            r_metric=rates.ratio("metrics_hz"),
        ),
        limits=Limits(
            max_distance=scn.limits.max_distance_m,
            max_rate=math.radians(scn.limits.max_body_rate_deg_s),
            min_tilt_cos=min_tilt_cos,
            ground_z=-math.inf if scn.world.ground_z_m is None else scn.world.ground_z_m,
            hover=np.asarray(hover.thrusts_N, dtype=float),
            tilt_clear=clear_angle(min_tilt_cos),
        ),
    )


def start_of(s: Setup, run: int, seed: int) -> tuple[Params, State]:
    """Run ``run``'s parameter and state rows at t = 0 (1-D arrays) for the setup's scenario
    flown with ``seed``: exactly the row :func:`build` makes for that run (its perturbation,
    disturbance start, random streams; the blocks' own params and states), without building
    the blocks again. The steppable world resets a vehicle with it."""
    blocks, dist = s.blocks, s.blocks["disturbance"]
    vp, xf, ds = run_start(
        s.scenario, s.vehicle, blocks, s.actuator_start, run, seed=seed, packed=s.packed
    )
    params = Params(
        vp=vp,
        cp=np.asarray(blocks["controller"].params, dtype=float),
        rp=np.asarray(blocks["reference"].params, dtype=float),
        dp=np.asarray(dist.params, dtype=float),
        fp=np.asarray(blocks["fault"].params, dtype=float),
        ep=np.asarray(blocks["sensing"].params, dtype=float),
    )
    state = State(
        xf=xf,
        cs=np.asarray(blocks["controller"].state0, dtype=float),
        ds=ds,
        es=np.asarray(blocks["sensing"].state0, dtype=float),
        rng_d=np.concatenate([_stream(seed, run, STREAM_KEY, m) for m in range(_members(dist))]),
        rng_s=_stream(seed, run, SENSOR_KEY),
        ls=s.loop_layout.zeros(1)[0],
    )
    return params, state
