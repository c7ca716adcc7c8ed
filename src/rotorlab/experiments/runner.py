"""Turn a :class:`Scenario` into blocks, run them in the engine, and wrap the logs in a result.

Every block comes from its family's registry (:mod:`rotorlab.blocks`): the runner asks each
registry to build the kind the scenario names and hands the records to the engine; it never
reads a block's array offsets. One loop template serves both drivers:

* ``engine="compiled"`` (default): the generated loop, its one entry point run over the
  batch's rows by numba's thread count of threads; large batches run in chunks so a
  progress bar can move;
* ``engine="python"``: the same template's ``run_vehicle`` run as Python, with the same
  compiled kernels, and any block given as a Python object (a controller written as an
  :class:`rotorlab.control.AbstractController`) or the adaptive DOP853 step bound in. On the
  built-in blocks it reproduces the compiled driver's numbers exactly (tested).

Batches: run 0 is the nominal scenario, runs b ≥ 1 are perturbed copies (``batch.perturb``).
Randomness: every run b draws its perturbations from
``SeedSequence(seed, spawn_key=(b, PERTURB_KEY))``, its disturbance stream from
``(b, STREAM_KEY)``, the wind filters' start from ``(b, WIND_START_KEY)`` and the sensors'
stream from ``(b, SENSOR_KEY)``, so run b is the same whatever the batch size, its position in
the batch, the thread count or the driver.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from rotorlab.actuators.allocation import hover_thrusts
from rotorlab.blocks import (
    REGISTRIES,
    Block,
    BlockError,
    BuildContext,
    KernelSum,
    PostContext,
    reference_samples,
    sum_disturbances,
)
from rotorlab.control.base import AbstractController, KernelController
from rotorlab.conventions import MEASUREMENT
from rotorlab.experiments.metrics import (
    METRICS,
    RUN_METRICS,
    Signals,
    Totals,
    evaluate_totals,
)
from rotorlab.experiments.scenario import BLOCK_TABLES, Scenario, ScenarioError, resolved_dict
from rotorlab.sim import accumulate
from rotorlab.sim.engine import BINDING_NAMES, Bindings, Engine, compile_engine
from rotorlab.sim.integrators import solve_reference
from rotorlab.sim.records import Clock, Limits, Logs, Params, State
from rotorlab.sim.result import SimulationResult, versions
from rotorlab.status import Status
from rotorlab.vehicles.kernel import pack_vehicle
from rotorlab.vehicles.model import MASS_MIN_KG, Vehicle

FloatArray = NDArray[np.float64]

PERTURB_KEY = 0
STREAM_KEY = 1
WIND_START_KEY = 2
SENSOR_KEY = 3
RNG_WORDS = 4
CHUNK = 2000
"""Runs per compiled call in a large batch (for the progress bar; numbers do not depend on it)."""
MAX_LOG_BYTES = 4 * 1024**3
"""Refuse a run whose logs would exceed this many bytes in memory."""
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
        return (
            *(self.blocks["plant"].measurement or MEASUREMENT),
            *self.blocks["sensing"].measurement,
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
        if family == "controller":
            r0 = reference_samples(
                blocks["reference"].kernels["ref"], blocks["reference"].params, np.zeros(1)
            )[0]
            plant_meas = blocks["plant"].measurement or MEASUREMENT
            ctx = replace(
                ctx,
                reference_at_0=tuple(float(v) for v in r0),
                measurement=(*plant_meas, *blocks["sensing"].measurement),
            )
        if family == "disturbance":
            blocks[family] = sum_disturbances(tuple(one(family, d, ctx) for d in scn.disturbances))
        elif family in ("plant", "actuator"):
            blocks[family] = one(
                family,
                None if isinstance(spec, str) else spec,
                ctx,
                kind=spec if isinstance(spec, str) else spec.model,
            )
        else:
            blocks[family] = one(family, spec, ctx)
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


def _streams(
    seed: int, size: int, key: int, first: int = 0, members: int = 1
) -> NDArray[np.uint64]:
    """The random streams of runs ``first`` … (RNG_WORDS words each); with several members
    (summed disturbances) member 0's are the single block's, member m ≥ 1's its own."""

    def words(b: int, m: int) -> Any:
        spawn = (b, key) if m == 0 else (b, key, m)
        return np.random.SeedSequence(seed, spawn_key=spawn).generate_state(RNG_WORDS, np.uint64)

    return np.stack(
        [np.concatenate([words(b, m) for m in range(members)]) for b in range(first, first + size)]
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
    init = scn.initial
    pert = scn.batch.perturb
    actuator_start = _actuator_start(scn, vehicle, act, hover.thrusts_N)
    assert plant.make_state is not None
    vp = np.empty((size, len(pack_vehicle(vehicle))))
    xf0 = np.empty((size, nxf))
    ds0 = np.empty((size, len(blocks["disturbance"].state0)))
    dist = blocks["disturbance"]
    for b in range(size):
        # run 0 is the nominal scenario; runs b >= 1 are perturbed copies (batch.perturb)
        run = first + b
        rng = np.random.default_rng(np.random.SeedSequence(scn.seed, spawn_key=(run, PERTURB_KEY)))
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
        vp[b] = pack_vehicle(vb)
        xf0[b, :nx] = plant.make_state(p, v, rpy, w, q)
        xf0[b, nx:] = actuator_start
        if dist.init_state is not None:
            start = np.random.default_rng(
                np.random.SeedSequence(scn.seed, spawn_key=(run, WIND_START_KEY))
            )
            ds0[b] = dist.init_state(start)
        else:
            ds0[b] = dist.state0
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
        measurement_ctrl=len(plant.measurement or MEASUREMENT) + len(blocks["sensing"].measurement),
    )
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
            min_tilt_cos=-2.0
            if scn.limits.tumble_tilt_deg >= 180.0
            else math.cos(math.radians(scn.limits.tumble_tilt_deg)),
            ground_z=-math.inf if scn.world.ground_z_m is None else scn.world.ground_z_m,
            hover=np.asarray(hover.thrusts_N, dtype=float),
        ),
    )


@dataclass
class RunLogs:
    """Raw log records of a batch (the drivers fill them)."""

    logs: Logs
    status: NDArray[np.int64]
    xf_final: FloatArray

    @property
    def logged(self) -> int:
        """How many runs (the first ones) have time histories; the others have metrics,
        status and final state only."""
        return int(self.logs.x.shape[0])

    @classmethod
    def empty(
        cls, s: Setup, size: int, *, logged: int | None = None, n_log: int | None = None
    ) -> RunLogs:
        """Buffers for ``size`` runs, the first ``logged`` (default all) with ``n_log`` (default
        the setup's) log rows. Refused when the logs would exceed :data:`MAX_LOG_BYTES`."""
        nxf = s.state0.xf.shape[1]
        n = s.n_rotors
        nl = s.n_log if n_log is None else n_log
        k = size if logged is None else logged
        n_act = n if s.blocks["actuator"].logs else 0
        n_y, n_yc = s.bindings.measurement, s.bindings.measurement_ctrl
        per_sample = nxf + n_y + n_yc + 2 * n + 1 + len(s.controller.logs) + n_act
        log_bytes = k * nl * per_sample * 8
        if log_bytes > MAX_LOG_BYTES:
            single = s.batch == 1
            raise ScenarioError(
                f"{'rates' if single else 'batch'}.log_hz: the logs of {k} run(s) would take "
                f"{log_bytes / 1024**3:.1f} GiB (bound {MAX_LOG_BYTES / 1024**3:.0f} GiB); "
                + (
                    "lower rates.log_hz or duration_s"
                    if single
                    else "lower batch.log_hz, batch.save_runs or duration_s"
                )
            )
        return cls(
            logs=Logs(
                x=np.full((k, nl, nxf), np.nan),
                y=np.full((k, nl, n_y), np.nan),
                yc=np.full((k, nl, n_yc), np.nan),
                cmd=np.full((k, nl, n), np.nan),
                f=np.full((k, nl, n), np.nan),
                sat=np.full((k, nl), np.nan),
                cs=np.full((k, nl, len(s.controller.logs)), np.nan),
                act=np.full((k, nl, n_act), np.nan),
                stats=np.zeros((size, 3)),
                acc=accumulate.empty(size),
            ),
            status=np.zeros(size, dtype=np.int64),
            xf_final=np.zeros((size, nxf)),
        )


def _slice(rec: Any, lo: int, hi: int, copy: bool = False) -> Any:
    return type(rec)(*((a[lo:hi].copy() if copy else a[lo:hi]) for a in rec))


def _chunks(lo: int, hi: int, chunk: int) -> list[tuple[int, int]]:
    """[lo, hi) in chunks of ``chunk`` runs (every chunk runs the loop's one entry point)."""
    return [(a, min(a + chunk, hi)) for a in range(lo, hi, chunk)]


PROBE_TICKS = 3
"""The user-block probe flies until every rate's tick came this many times (or the run ends)."""
_PROBED: set[tuple[Any, ...]] = set()


def _is_rotorlab(fn: Any) -> bool:
    module = getattr(getattr(fn, "py_func", fn), "__module__", "") or ""
    return module == "rotorlab" or module.startswith("rotorlab.")


class _ProbeFailure(Exception):
    pass


def probe_user_blocks(s: Setup) -> None:
    """Fly the first ticks of run 0 with every kernel that is not rotorlab's own run as
    Python (its ``py_func``), where numpy checks every index: a kernel that reads or writes
    past the end of its ``state0``, ``params`` or another array — which compiled code does
    silently — is refused with a :class:`ScenarioError` naming the block, the kernel and the
    sizes, before the compiled loop flies. Once per process for each loop and set of block
    array sizes; the compiled loop then runs unchecked at full speed. The probe's cost is
    that of a few ticks in Python (~10-100 ms); it covers the first ``PROBE_TICKS`` ticks of
    every rate, not events later in the run."""
    user = [
        (f, slot, name)
        for f, slot, name in BINDING_NAMES
        if not _is_rotorlab(s.bindings.kernel(f, slot))
    ]
    if not user:
        return
    shapes = tuple(a.shape[1:] for rec in (s.params, s.state0) for a in rec)
    key = (s.bindings.key(), shapes)
    if key in _PROBED:
        return
    kinds = block_kinds(s.scenario, s.vehicle)
    sizes = {
        "controller": (s.params.cp, s.state0.cs),
        "disturbance": (s.params.dp, s.state0.ds),
        "sensing": (s.params.ep, s.state0.es),
        "reference": (s.params.rp, None),
        "fault": (s.params.fp, None),
        "plant": (s.params.vp, s.state0.xf),
        "actuator": (s.params.vp, s.state0.xf),
    }

    def guarded(family: str, slot: str, fn: Any) -> Any:
        py = getattr(fn, "py_func", fn)

        def call(*args: Any) -> Any:
            try:
                return py(*args)
            except Exception as exc:
                par, st = sizes[family]
                have = f"params has {par.shape[1]} entries" + (
                    f", its state {st.shape[1]}" if st is not None else ""
                )
                raise _ProbeFailure(
                    f"{family} {kinds[family]!r}: kernel {slot} ({py.__module__}."
                    f"{py.__qualname__}) failed in its first-call probe: "
                    f"{type(exc).__name__}: {exc} ({have}; a kernel must stay within the "
                    "sizes its block declares)"
                ) from None

        return call

    c = s.clock
    every = max(c.r_outer, c.r_inner, c.r_log, c.r_metric, min(c.r_sa, c.r_sb))
    clock = c._replace(n_steps=min(c.n_steps, PROBE_TICKS * every))
    logs = RunLogs.empty(s, 1)
    engine = compile_engine(s.bindings)
    overrides = {name: guarded(f, slot, s.bindings.kernel(f, slot)) for f, slot, name in user}
    try:
        engine.run_python(
            _slice(s.params, 0, 1, copy=True),
            _slice(s.state0, 0, 1, copy=True),
            clock,
            s.limits,
            logs.logs,
            logs.status,
            overrides=overrides,
        )
    except _ProbeFailure as exc:
        raise ScenarioError(str(exc)) from None
    _PROBED.add(key)


def run_compiled(
    s: Setup,
    *,
    progress: Callable[[int], None] | None = None,
    chunk: int = CHUNK,
    notify: Callable[[str], None] | None = None,
    keep: int | None = None,
) -> RunLogs:
    """Run every vehicle of the setup through the compiled engine.

    ``keep``: how many runs (the first) keep their time histories (default all); the others
    are flown with a log of one row (t = 0) in a buffer reused chunk by chunk, so a batch's
    memory does not grow with its size beyond its metrics. Their numbers are the same: the
    log rate changes no result (tested). ``notify`` receives one line before a compilation
    (the first run of a block combination) and one with its measured time after.
    """
    if s.scenario.plant.integrator == "dop853":
        raise ScenarioError(
            "plant.integrator: dop853 is the adaptive reference path of the Python driver; "
            "use engine='python' (CLI --engine python) or rk4/euler"
        )
    logged = s.batch if keep is None else max(0, min(keep, s.batch))
    out = RunLogs.empty(s, s.batch, logged=logged)
    engine = compile_engine(s.bindings)
    probe_user_blocks(s)  # a user's kernel that indexes past its arrays: refused here
    if notify is not None and engine.needs_compile():
        notify(
            "compiling the closed loop for these blocks (first run only; ~10-30 s, then cached)..."
        )
        t0 = time.perf_counter()
        # one run of zero steps compiles the loop's one entry point
        probe = RunLogs.empty(s, 1)
        engine.run(
            _slice(s.params, 0, 1),
            _slice(s.state0, 0, 1, copy=True),
            s.clock._replace(n_steps=0),
            s.limits,
            probe.logs,
            probe.status,
        )
        notify(f"compiled in {time.perf_counter() - t0:.1f} s")
    tail = _chunks(logged, s.batch, chunk)  # runs flown with a one-row log in ``scratch``
    if tail:
        scratch = RunLogs.empty(s, 0, logged=max(b - a for a, b in tail), n_log=1)
        unlogged = s.clock._replace(r_log=s.clock.n_steps + 1)  # one log tick, at t = 0
    for lo, hi in _chunks(0, logged, chunk) + tail:
        state = _slice(s.state0, lo, hi, copy=True)
        if hi <= logged:
            clock, logs = s.clock, _slice(out.logs, lo, hi)
        else:
            part = _slice(scratch.logs, 0, hi - lo)
            clock = unlogged
            logs = part._replace(stats=out.logs.stats[lo:hi], acc=out.logs.acc[lo:hi])
        engine.run(_slice(s.params, lo, hi), state, clock, s.limits, logs, out.status[lo:hi])
        out.xf_final[lo:hi] = state.xf
        if progress is not None:
            progress(hi - lo)
    return out


def _object_controller(obj: AbstractController) -> dict[str, Any]:
    """Template bindings that call a controller written as a Python object."""

    def ctrl_outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
        return int(obj.outer(t, y, r))

    def ctrl_inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
        return int(obj.inner(t, y, cmd))

    return {"ctrl_outer": ctrl_outer, "ctrl_inner": ctrl_inner}


def run_python(
    s: Setup,
    controller: AbstractController | None = None,
    *,
    progress: Callable[[int], None] | None = None,
) -> RunLogs:
    """The Python driver: the loop template's ``run_vehicle`` as Python, same kernels."""
    out = RunLogs.empty(s, s.batch)
    engine: Engine = compile_engine(s.bindings)
    overrides: dict[str, Any] = {}
    if s.scenario.plant.integrator == "dop853":
        module = engine.module

        def step(
            t: float,
            h: float,
            xf: FloatArray,
            cmd: FloatArray,
            eff: FloatArray,
            d: FloatArray,
            vp: FloatArray,
            nx: int,
            *work: FloatArray,
        ) -> None:
            xf[:] = solve_reference(module, t, t + h, xf, cmd, d, vp, nx, eff=eff)

        overrides["step"] = step
    per_run = None
    if controller is not None and not isinstance(controller, KernelController):
        obj = controller

        def per_run(b: int) -> dict[str, Any]:
            obj.reset()
            return _object_controller(obj)

    state = _slice(s.state0, 0, s.batch, copy=True)
    engine.run_python(
        s.params,
        state,
        s.clock,
        s.limits,
        out.logs,
        out.status,
        overrides=overrides,
        per_run=per_run,
        progress=progress,
    )
    out.xf_final[:] = state.xf
    return out


def with_kernel_controller(s: Setup, controller: KernelController) -> Setup:
    """The setup with a compiled controller of the user's bound into the loop."""
    block = Block(
        kernels={"outer": controller.outer_kernel, "inner": controller.inner_kernel},
        params=controller.params,
        state0=controller.initial_state,
        resolved={"kind": "user-kernel-controller"},
    )
    blocks = {**s.blocks, "controller": block}
    return replace(
        s,
        blocks=blocks,
        bindings=s.bindings.replace(
            "controller", outer=controller.outer_kernel, inner=controller.inner_kernel
        ),
        params=s.params._replace(cp=np.tile(controller.params, (s.batch, 1))),
        state0=s.state0._replace(cs=np.tile(controller.initial_state, (s.batch, 1))),
    )


def _message(code: int, stop_time: float, duration: float, kinds: dict[str, str]) -> str:
    st = Status(code)
    if st == Status.COMPLETE:
        return f"complete: reached t = {duration:g} s"
    which = {Status.CONTROLLER_BAD_STATUS: "controller", Status.PLANT_BAD_STATUS: "plant"}
    block = f"; {which[st]} {kinds[which[st]]!r}" if st in which else ""
    return f"{st.name.lower()}: {st.describe} (at t = {stop_time:.4g} s{block})"


def _quaternions(s: Setup, x: FloatArray, rpy: FloatArray) -> FloatArray:
    """q_WB [w, x, y, z] per logged sample: from the state where the plant carries it, else
    from the z-y'-x'' angles of the measurement."""
    sl = s.blocks["plant"].q_WB_slice
    if sl is not None:
        return np.asarray(x[..., sl[0] : sl[1]])
    q = np.full((*rpy.shape[:-1], 4), np.nan)
    ok = np.all(np.isfinite(rpy), axis=-1)
    if ok.any():
        q[ok] = Rotation.from_euler("ZYX", rpy[ok][:, ::-1]).as_quat(scalar_first=True)
    return q


def to_result(s: Setup, raw: RunLogs, *, keep_runs: int | None = None) -> SimulationResult:
    """Wrap the raw logs into a :class:`SimulationResult` with a labelled Dataset.

    ``keep_runs`` limits how many runs keep their full time histories (batches); the per-run
    summary variables (status, stop time, saturation time, final state, metrics) are kept for
    all. Variable names and units come from the blocks (controller and actuator logs, each
    block's post-processing).
    """
    logs = raw.logs
    size = raw.status.shape[0]
    keep = min(raw.logged, size if keep_runs is None else keep_runs)
    t = np.arange(s.n_log, dtype=np.float64) * (s.clock.h * s.clock.r_log)
    ref = s.reference(t)
    runs = np.arange(size)
    sl = slice(0, keep)
    sig = Signals(
        t=t,
        p=logs.y[:, :, 0:3],
        yaw=logs.y[:, :, 8],
        p_ref=ref[:, 0:3],
        yaw_ref=ref[:, 9],
        cmd=logs.cmd,
        clipped=logs.sat,
        stop_time=logs.stats[:, 0],
        saturation_time=logs.stats[:, 1],
        hover=s.hover_N,
        rotor_b=s.speed_b,
    )
    totals = Totals(
        acc=logs.acc,
        dt=s.clock.h * s.clock.r_metric,
        stop_time=logs.stats[:, 0],
        saturation_time=logs.stats[:, 1],
        rotor_b=sig.rotor_b,
    )
    mets = evaluate_totals(totals, RUN_METRICS)
    metric_vars = {
        f"metric_{k}": (("run",), v, {"units": METRICS[k].unit, "long_name": METRICS[k].meaning})
        for k, v in mets.items()
    }
    plant, act, ctrl = s.blocks["plant"], s.blocks["actuator"], s.controller
    extra_vars: dict[str, Any] = {}
    names = tuple(v.name for v in ctrl.logs)
    if names:
        extra_vars["controller_state"] = (
            ("run_logged", "time", "controller_state_name"),
            logs.cs[sl],
            {"units": "; ".join(f"{v.name} [{v.unit}]" for v in ctrl.logs)},
        )
    for var in act.logs[:1]:
        extra_vars[var.name] = (
            ("run_logged", "time", "rotor"),
            logs.act[sl],
            {"units": var.unit, "long_name": var.description},
        )
    post = PostContext(
        time=t,
        y_ctrl=logs.yc[sl],
        controller_state=logs.cs[sl],
        actuator_output=logs.act[sl],
        x=logs.x[sl],
        vehicle=s.vehicle,
        measurement=s.measurement,
    )
    for family in ("plant", "actuator", "controller", "disturbance", "fault", "sensing"):
        fn = s.blocks[family].postprocess
        if fn is not None:
            extra_vars.update(fn(post))
    ds = xr.Dataset(
        data_vars={
            "p_W": (("run_logged", "time", "axis"), logs.y[sl, :, 0:3], {"units": "m"}),
            "v_W": (("run_logged", "time", "axis"), logs.y[sl, :, 3:6], {"units": "m/s"}),
            "rpy": (("run_logged", "time", "angle"), logs.y[sl, :, 6:9], {"units": "rad"}),
            "q_WB": (
                ("run_logged", "time", "component"),
                _quaternions(s, logs.x[sl], logs.y[sl, :, 6:9]),
                {"units": "1", "long_name": "attitude quaternion, scalar first"},
            ),
            "w_B": (("run_logged", "time", "axis"), logs.y[sl, :, 9:12], {"units": "rad/s"}),
            "x": (
                ("run_logged", "time", "state"),
                logs.x[sl],
                {"units": "SI (see state names)"},
            ),
            "thrust_cmd": (("run_logged", "time", "rotor"), logs.cmd[sl], {"units": "N"}),
            "thrust": (("run_logged", "time", "rotor"), logs.f[sl], {"units": "N"}),
            "clipped_rotors": (("run_logged", "time"), logs.sat[sl], {"units": "count"}),
            "p_ref_W": (("time", "axis"), ref[:, 0:3], {"units": "m"}),
            "v_ref_W": (("time", "axis"), ref[:, 3:6], {"units": "m/s"}),
            "yaw_ref": (("time",), ref[:, 9], {"units": "rad"}),
            "status": (("run",), raw.status, {"units": "code (rotorlab.status.Status)"}),
            "stop_time": (("run",), logs.stats[:, 0], {"units": "s"}),
            "saturation_time": (("run",), logs.stats[:, 1], {"units": "s"}),
            "x_final": (("run", "state"), raw.xf_final, {"units": "SI"}),
            "y_ctrl": (
                ("run_logged", "time", "measurement"),
                logs.yc[sl],
                {"units": "SI (measurement layout); what the controller read: truth or estimate"},
            ),
            **metric_vars,
            **extra_vars,
        },
        coords={
            "time": ("time", t, {"units": "s"}),
            "run": ("run", runs),
            "run_logged": ("run_logged", runs[sl]),
            "axis": ["x", "y", "z"],
            "angle": ["roll", "pitch", "yaw"],
            "component": ["w", "x", "y", "z"],
            "rotor": np.arange(s.n_rotors),
            "measurement": list(s.measurement),
            "state": [*plant.state_names, *act.state_names],
            **({"controller_state_name": list(names)} if names else {}),
        },
        attrs={
            "plant": s.scenario.plant.model,
            "integrator": s.scenario.plant.integrator,
            "physics_hz": 1.0 / s.clock.h,
            "log_hz": 1.0 / (s.clock.h * s.clock.r_log),
            "logged_runs": keep,
            "vehicle": s.vehicle.name,
            "inertia_violation": s.vehicle.inertia_violation,
            **({"rotor_speed_b_N_s2": s.speed_b} if s.speed_b is not None else {}),
        },
    )
    statuses = tuple(Status(int(c)) for c in raw.status)
    kinds = block_kinds(s.scenario, s.vehicle)
    messages = tuple(
        _message(int(c), float(logs.stats[i, 0]), s.scenario.duration_s, kinds)
        for i, c in enumerate(raw.status)
    )
    scenario = resolved_dict(s.scenario, s.vehicle, dict(ctrl.resolved or {"kind": "?"}))
    return SimulationResult(
        dataset=ds,
        scenario=scenario,
        seed=s.scenario.seed,
        versions=versions(),
        statuses=statuses,
        messages=messages,
        warnings=setup_warnings(s),
    )


def setup_warnings(s: Setup) -> tuple[str, ...]:
    """What in the scenario cannot act on this vehicle in this run (blocks' own warnings, and
    wind on a plant whose drag terms are all zero for this vehicle)."""
    out: list[str] = []
    for family in FAMILIES:
        out += s.blocks[family].warnings
    acts = s.blocks["plant"].wind_acts
    if s.blocks["disturbance"].moving_air and acts is not None and not acts(s.vehicle):
        out.append(
            f"disturbance: the wind cannot act: plant {s.scenario.plant.model!r} feels wind only "
            "through aerodynamic drag, and this vehicle's drag terms are zero (give "
            "vehicle.body_drag_N_s2_m2, or drag_areas_m2 and drag_coefficients)"
        )
    shares = s.hover_N / np.asarray(s.vehicle.thrust_max_N)  # each rotor's share at hover
    share = float(np.max(shares))
    if share > HOVER_SHARE_WARN:
        rotor = int(np.argmax(shares)) + 1
        out.append(
            f"vehicle: hovering takes {100 * share:.0f} % of rotor {rotor}'s thrust_max_N "
            f"(more than {100 * HOVER_SHARE_WARN:.0f} %): little thrust is left to climb and "
            "to steer, so the controller saturates easily"
        )
    return tuple(out)


HOVER_SHARE_WARN = 0.75
"""A run warns when hovering takes more than this fraction of some rotor's ``thrust_max_N``
(less than 25 % left to climb and to make torques; the presets use 5-49 %)."""


def simulate(
    scenario: Scenario,
    *,
    seed: int | None = None,
    batch: int | None = None,
    engine: Literal["compiled", "python"] = "compiled",
    controller: AbstractController | None = None,
    keep_runs: int | None = None,
    progress: bool = False,
    notify: Callable[[str], None] | None = None,
) -> SimulationResult:
    """Run a scenario and return its :class:`SimulationResult`.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`rotorlab.load_scenario`).
    seed, batch : int, optional
        Override the scenario's seed and batch size.
    engine : {"compiled", "python"}
        The compiled engine, or the Python loop driver (needed for ``controller``).
    controller : AbstractController, optional
        A controller written as a Python object (Python driver only), or a
        :class:`~rotorlab.control.KernelController` of the user's own compiled kernels, which
        both drivers run (the compiled engine binds them into the loop).
    keep_runs : int, optional
        Runs whose full time histories are kept (default: all for a single run, the
        scenario's ``batch.save_runs`` for a batch; 0 = metrics only). Only those runs are
        logged, so memory grows with them, not with the batch size; the result records the
        choice (``attrs["logged_runs"]``, ``attrs["log_hz"]``).
    progress : bool
        Show progress over the runs (:class:`rotorlab.progress.Progress`: a bar on a
        terminal, a line every few seconds on a pipe).
    notify : callable, optional
        Receives a line before a compilation (first run of a block combination) and after.
    """
    if seed is not None:
        scenario = scenario.with_changes(seed=seed)
    if batch is not None:
        scenario = scenario.with_changes(**{"batch.size": batch})
    s = build(scenario)
    if isinstance(controller, KernelController):
        s = with_kernel_controller(s, controller)
        if engine == "compiled":
            controller = None
    elif controller is not None and engine != "python":
        raise ValueError(
            "controller objects run through the Python driver: pass engine='python' "
            "(or give a KernelController of compiled kernels to use the compiled engine)"
        )
    bar = None
    if progress:
        from rotorlab.progress import Progress

        bar = Progress(s.batch, unit="run", desc=scenario.name)
    step = bar.update if bar is not None else None
    say = notify
    if bar is not None and notify is not None:
        shown = bar

        def say(msg: str) -> None:  # above the bar, and in its label while compiling
            shown.write(msg, file=sys.stderr)
            shown.set_description(
                f"{scenario.name} (compiling)" if msg.startswith("compiling") else scenario.name
            )

    if keep_runs is None:
        keep_runs = s.batch if s.batch == 1 else scenario.batch.save_runs
    try:
        if engine == "compiled":
            logs = run_compiled(s, progress=step, notify=say, keep=keep_runs)
        elif engine == "python":
            logs = run_python(s, controller, progress=step)
        else:
            raise ValueError(f"engine must be 'compiled' or 'python', got {engine!r}")
    finally:
        if bar is not None:
            bar.close()
    return to_result(s, logs, keep_runs=keep_runs)


__all__ = ["Setup", "build", "simulate"]
