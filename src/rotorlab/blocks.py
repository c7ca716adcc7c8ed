"""Block registries: every block of the loop registers here once, from its own module.

A *block* is one piece of the closed loop — a plant, an actuator (motor) model, a
controller, a reference, a disturbance, a fault model or a sensing/estimation block. Each
block family has one :class:`Registry`. A block registers a *builder* under its kind name,
with the validated spec model of the scenario table it reads::

    from rotorlab.blocks import Block, LogVar, controllers

    class MySpec(BlockSpec):          # the [controller] table (kind + its own keys)
        gain: float = 1.0

    @controllers.register("my-ctrl", spec=MySpec, description="…")
    def build(spec: MySpec, ctx: BuildContext) -> Block:
        return Block(kernels={"outer": outer, "inner": inner}, params=..., state0=...)

Rules a builder follows (checked by :meth:`Registry.build`):

1. ``kernels`` has exactly the family's slots (:data:`SLOTS`); each is a top-level
   ``@rotorlab._jit.kernel`` function of an importable module (so it compiles into the loop)
   or, for the Python driver only, any callable with the same signature.
2. ``params`` is the block's 1-D float64 parameter record, ``state0`` its 1-D initial state;
   nothing outside the block reads their offsets.
3. ``logs`` names the *leading* state entries the engine logs (controllers), or the
   per-rotor output the actuator's ``output`` kernel writes (actuators), with units.
4. ``postprocess`` (optional) turns the finished logs into extra result variables
   (e.g. the feedback-linearising controller's true disturbance).
5. ``resolved`` is what the block writes back into the resolved ``scenario.toml`` (every
   gain explicit), ``dispersible`` the parameters a campaign may disperse.

A user's package registers its blocks the same way, in a module named by a Python entry point
(``[project.entry-points."rotorlab.blocks"] mine = "mypkg.blocks"``), or a scenario names the
module directly: ``kind = "mypkg.blocks:my-ctrl"`` imports ``mypkg.blocks`` and selects the
kind ``my-ctrl`` it registered.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from rotorlab.conventions import MEASUREMENT, N_DIST, N_REF
from rotorlab.vehicles.model import StrictModel, Vehicle

FloatArray = NDArray[np.float64]

ENTRY_POINT_GROUP = "rotorlab.blocks"

SLOTS: dict[str, tuple[str, ...]] = {
    "plant": ("deriv", "project", "check", "output"),
    "actuator": ("thrust", "deriv", "limit", "output"),
    "controller": ("outer", "inner"),
    "reference": ("ref",),
    "disturbance": ("dist",),
    "fault": ("fault",),
    "sensing": ("sense",),
}
"""The kernel slots of each family (signatures in :mod:`rotorlab.sim.engine`)."""


class BlockError(ValueError):
    """A block cannot be found or built (the message names the family, kind and reason)."""


class BlockSpec(StrictModel):
    """Base of a block's scenario table: ``kind`` plus the block's own keys."""

    kind: str
    """The registered kind (``rotorlab list``), or ``"package.module:kind"``."""

    inner_at_physics_rate: ClassVar[bool] = False
    """Controllers: True when the inner loop should run at every physics step unless the
    scenario gives ``rates.inner_hz`` (an open-loop table of commands)."""

    def check_rates(self, physics_hz: float) -> None:
        """Refuse (``ValueError`` naming the key) settings this block cannot run at the
        physics rate ``physics_hz`` [Hz] (e.g. a sensor rate that does not divide it). The
        scenario calls it for every block table; the default accepts every rate."""


@dataclass(frozen=True)
class LogVar:
    """A logged variable of a block: name, unit, one-line meaning."""

    name: str
    unit: str
    description: str = ""


@dataclass(frozen=True)
class Dispersible:
    """A parameter a campaign may disperse: name, unit, bounds, per rotor or not."""

    name: str
    unit: str
    lower: float
    upper: float
    per_rotor: bool = False
    description: str = ""
    joint: bool = False
    """One draw for the whole value (e.g. the inertia matrix scaled as one), not one per
    component."""
    default: Any = None
    """The nominal value where the scenario has none (e.g. a zero centre-of-mass offset)."""
    apply: Callable[[dict[str, Any], Any], None] | None = None
    """How a drawn value enters the scenario mapping (default: set at ``name``)."""
    bounds_doc: str = ""
    """The bounds as the docs state them, where they depend on the vehicle (e.g. ``1 … N``)."""


class Rates(Protocol):
    """The scenario's ``[rates]`` as a builder reads them (all in Hz; each an integer divisor
    of ``physics_hz``)."""

    physics_hz: float
    inner_hz: float
    outer_hz: float
    log_hz: float

    def ratio(self, name: str) -> int:
        """Physics steps per tick of the rate ``name`` (e.g. ``"inner_hz"``)."""
        ...


@dataclass(frozen=True)
class BuildContext:
    """Everything a builder may read besides its own spec — and the key under which a
    campaign reuses a built block (:meth:`key`): a builder reads nothing else, so two runs
    whose specs and contexts are equal get the same block (dispersed wind, sensors or initial
    states do not rebuild a controller).

    The fields grow along the build order (plant, actuator, reference, sensing, disturbance,
    fault, controller): ``measurement`` is the plant's when the sensing block is built, and
    the plant's and the sensing block's when the controller is; ``reference_at_0`` is set
    before the controller is built.
    """

    vehicle: Vehicle
    """The nominal, validated vehicle the block is designed for (a campaign's dispersed run
    flies another; a real controller keeps its nominal model)."""
    rates: Rates
    """The scenario's ``[rates]``."""
    seed: int = 0
    """The scenario's seed (a block's own randomness must come from it)."""
    duration_s: float = math.inf
    """The run's length [s]: an event at or after it never acts (warn)."""
    plant: str = ""
    """The plant's registered kind (``plant.model``): e.g. a controller that needs body rates
    refuses a plant that reports Euler rates."""
    faults: tuple[BlockSpec, ...] = ()
    """The ``[[faults]]`` entries (validated specs): a controller re-allocates around those
    with ``known_to_controller = true``."""
    reference_at_0: tuple[float, ...] | None = None
    """The reference vector r (18, :data:`rotorlab.conventions.REFERENCE`) at t = 0, from the
    reference block's own kernel (set before the controller is built)."""
    measurement: tuple[str, ...] = MEASUREMENT
    """Names of the entries of the measurement the controller reads (``y_ctrl``): the plant's
    12 (:data:`rotorlab.conventions.MEASUREMENT`), then any the sensing block adds. A kernel
    reads an added entry at the index its builder looked up here (``measurement.index``)."""

    def key(self) -> tuple[Any, ...]:
        """A hashable value equal for equal contexts (the vehicle by identity: a campaign
        builds every run's blocks on one nominal vehicle object)."""
        rates = self.rates
        rate_key = rates.model_dump_json() if hasattr(rates, "model_dump_json") else repr(rates)
        return (
            id(self.vehicle),
            rate_key,
            self.seed,
            self.duration_s,
            self.plant,
            tuple(f.model_dump_json() for f in self.faults),
            self.reference_at_0,
            self.measurement,
        )


@dataclass(frozen=True)
class PostContext:
    """What a block's ``postprocess`` reads, for the R logged runs and T log samples:
    ``time`` (T,) [s], ``y_ctrl`` (R, T, M) the measurement the controller read (layout
    ``measurement``), ``controller_state`` (R, T, k) the controller's logged state entries,
    ``actuator_output`` (R, T, N or 0) the actuator's logged output, ``x`` (R, T, n) the engine
    state, and the nominal ``vehicle``."""

    time: FloatArray
    y_ctrl: FloatArray
    controller_state: FloatArray
    actuator_output: FloatArray
    x: FloatArray
    vehicle: Vehicle
    measurement: tuple[str, ...] = MEASUREMENT


@dataclass(frozen=True)
class Command:
    """What a controller that takes an outside command (``Block.command``) declares: where in
    its state the command goes, and what each entry means. Every entry is normalised to
    [−1, 1]; the block turns it into its units (``meaning``)."""

    slot: tuple[int, int]
    """[start, stop) of the command's entries in the controller's state ``cs``."""
    names: tuple[str, ...]
    """One name per entry (e.g. ``f_total``, ``w_B_x``)."""
    meaning: tuple[str, ...]
    """One line per entry: what −1, 0 and +1 mean, with units."""
    level: str
    """The level the command acts at (e.g. ``ctbr``)."""

    @property
    def size(self) -> int:
        return self.slot[1] - self.slot[0]


@dataclass(frozen=True)
class Block:
    """A built block: kernels, parameter record, initial state, logs, post-processing, and
    the typed facts the engine reads of some families (each says which family sets it)."""

    kernels: Mapping[str, Any]
    """``{slot: kernel}``, exactly the family's :data:`SLOTS`."""
    params: FloatArray = field(default_factory=lambda: np.zeros(1))
    """The block's 1-D float64 parameter record (``vp`` of plants and actuators is the packed
    vehicle instead; their ``params`` is unused)."""
    state0: FloatArray = field(default_factory=lambda: np.zeros(1))
    """The block's 1-D float64 initial state (controllers, disturbances, sensing)."""
    logs: tuple[LogVar, ...] = ()
    """Controllers: names and units of the leading state entries logged; actuators: the
    per-rotor output the ``output`` kernel writes (at most one)."""
    resolved: Mapping[str, Any] | None = None
    """What the block writes back into the resolved ``scenario.toml`` (every gain explicit)."""
    dispersible: tuple[Dispersible, ...] = ()
    """The parameters a campaign may disperse."""
    postprocess: Callable[[PostContext], Mapping[str, Any]] | None = None
    """Extra result variables from the finished logs: ``{name: (dims, values, attrs)}``."""
    state_names: tuple[str, ...] = ()
    """Plants and actuators: the names of their entries of the engine state, in order."""
    init_state: Callable[[np.random.Generator], FloatArray] | None = None
    """A per-run random initial state (e.g. a stationary wind filter), from the run's stream."""
    make_state: Callable[..., FloatArray] | None = None
    """Plants: the state from (p_W [m], v_W [m/s], rpy [rad], w_B [rad/s], q_WB or None);
    actuators: their state from (thrusts [N] (N,), vehicle)."""
    specialise: Callable[[FloatArray], Mapping[str, Any]] | None = None
    """Plants: kernels to bind in place of some of ``kernels`` for runs whose packed vehicle
    parameters are the rows of the argument (runs × n), e.g. a derivative compiled without
    drag code when no run has drag. The same equations for those runs (the last bits may
    differ); decided by the runs' own vehicles, so a run's numbers do not depend on the batch
    or chunk it flies in (a campaign chunk whose runs differ flies them as separate batches).
    Give kernels of the plant's own module: a campaign's fingerprint hashes the files of its
    nominal runs' loops, which then cover every variant."""
    measurement: tuple[str, ...] = ()
    """Plants: the names of the entries their ``output`` writes (default: the 12 of
    :data:`rotorlab.conventions.MEASUREMENT`, which every plant must give first, in order);
    sensing: names of the entries it adds after the plant's (e.g. ``("baro_z",)``), which its
    ``sense`` kernel writes into ``y_ctrl``."""
    pv_state: bool = False
    """Plants: whether their state starts with p_W (3) and v_W (3) and their ``output`` copies
    those six entries into y[0:6] unchanged (a world's vehicle paused between ticks then gives
    the interactions its position and velocity without the full output; tested per plant)."""
    q_WB_slice: tuple[int, int] | None = None
    """Plants: where in the state the attitude quaternion [w, x, y, z] is (the result's
    ``q_WB`` is taken from it; else from the measured Euler angles)."""
    wind_acts: Callable[[Vehicle], bool] | None = None
    """Plants: whether wind (moving air) reaches the given vehicle through this plant's drag
    terms; None: always. A run warns of wind that cannot act."""
    moving_air: bool = False
    """Disturbances: whether the block sets a wind velocity (d[0:3])."""
    sense_ticks: tuple[int, int] | None = None
    """Sensing: the two sensing rates as physics steps per tick (e.g. motion capture, gyro);
    None: the inner rate."""
    effectiveness: bool = True
    """Faults: whether the block may set a rotor's effectiveness λ < 1 (False compiles the
    product out of the loop)."""
    rotor_speeds: bool = False
    """Actuators: whether the rotors fly rotor speeds with f = b Ω² (the metrics then report
    the peak rotor speed √(f/b), with the flying vehicle's b)."""
    speed_output: bool = False
    """Actuators: whether their ``output`` kernel writes each rotor's speed Ω_i [rad/s] (N
    entries) — what a sensing block that reads rotor speeds measures."""
    reads_speeds: bool = False
    """Sensing: whether it reads the rotors' speeds. The loop then writes the actuator's
    ``output`` (Ω_i [rad/s], N entries; the actuator must declare ``speed_output``) after the
    plant's entries of the true output before every sensing call: the kernel's ``y_true`` has
    len(plant measurement) + N entries, the plant's measurement being
    :attr:`BuildContext.measurement` when the sensing block is built."""
    command: Command | None = None
    """Controllers: the command an outside agent sends (the ``external`` kind; the steppable
    world writes it into the controller's state), or None: the controller takes none."""
    info: Mapping[str, Any] = field(default_factory=dict)
    """Anything else the block reports (e.g. an LQR design) — never read by the engine."""
    warnings: tuple[str, ...] = ()
    """Settings that cannot act in this run (e.g. an event after its end): the result's
    ``warnings`` and ``metrics.json`` repeat them."""


@dataclass(frozen=True)
class Entry:
    """A registered kind."""

    family: str
    kind: str
    builder: Callable[[Any, BuildContext], Block]
    spec: type[BlockSpec] | None
    description: str
    module: str


class Registry:
    """The registry of one block family."""

    def __init__(self, family: str) -> None:
        if family not in SLOTS:
            raise ValueError(f"unknown block family {family!r}")
        self.family = family
        self._entries: dict[str, Entry] = {}

    def register(
        self,
        kind: str,
        *,
        spec: type[BlockSpec] | None = None,
        description: str = "",
        replace: bool = False,
    ) -> Callable[[Callable[[Any, BuildContext], Block]], Callable[[Any, BuildContext], Block]]:
        """Decorator: register ``builder`` under ``kind`` (once; ``replace`` to override).

        ``kind``: the name a scenario selects (non-empty, no ``:``); ``spec``: the
        :class:`BlockSpec` subclass that validates the block's table (its fields carry their
        units in their names, e.g. ``kp_N_m_rad``; None: a table with only ``kind``);
        ``description``: one line for ``rotorlab list`` and the docs. The builder is
        ``builder(spec, ctx: BuildContext) -> Block`` (for the list families ``reference``
        and ``fault``, ``spec`` is the tuple of the list's entries of its kinds). Registering
        a kind another module registered is refused unless ``replace``."""
        if not kind or ":" in kind:
            raise BlockError(f"{self.family}: kind {kind!r} must be non-empty and have no ':'")

        def deco(
            builder: Callable[[Any, BuildContext], Block],
        ) -> Callable[[Any, BuildContext], Block]:
            old = self._entries.get(kind)
            module = getattr(builder, "__module__", "?")
            if old is not None and not replace and old.module != module:
                raise BlockError(
                    f"{self.family}: kind {kind!r} is already registered by {old.module}"
                )
            self._entries[kind] = Entry(self.family, kind, builder, spec, description, module)
            return builder

        return deco

    def kinds(self) -> tuple[str, ...]:
        """The registered kind names (built-ins and loaded plug-ins)."""
        _load_plugins()
        return tuple(self._entries)

    def entries(self) -> tuple[Entry, ...]:
        _load_plugins()
        return tuple(self._entries.values())

    def get(self, kind: str) -> Entry:
        """The entry of ``kind``; ``"pkg.module:name"`` imports ``pkg.module`` first."""
        if ":" in kind:
            module, _, name = kind.partition(":")
            try:
                importlib.import_module(module)
            except ImportError as exc:
                raise BlockError(f"{self.family}: cannot import {module!r} ({exc})") from None
            if name not in self._entries:
                raise BlockError(
                    f"{self.family}: module {module!r} registers no {self.family} kind "
                    f"{name!r} (registered: {', '.join(self._entries)})"
                )
            return self._entries[name]
        if kind not in self._entries:
            _load_plugins()
        if kind not in self._entries:
            raise BlockError(
                f"unknown {self.family} kind {kind!r}; choose one of "
                f"{', '.join(self._entries)} (or 'package.module:kind' for your own)"
            )
        return self._entries[kind]

    def build(self, spec: Any, ctx: BuildContext, *, kind: str | None = None) -> Block:
        """Build the block ``spec`` selects (its ``kind``, or ``kind`` given) and check it
        against the family's rules (:func:`check_block`: the slots of :data:`SLOTS`, 1-D
        float64 ``params`` and ``state0``, a controller's logs within its state, a plant's
        measurement starting with the 12 entries of ``MEASUREMENT``). A builder's
        ``ValueError`` passes through (the runner makes it one line); a builder returning
        anything but a :class:`Block` is a :class:`BlockError`."""
        name = kind if kind is not None else spec.kind
        entry = self.get(name)
        block = entry.builder(spec, ctx)
        self._check_built(name, entry, block)
        return block

    def build_list(
        self, specs: tuple[BlockSpec, ...], ctx: BuildContext, default_kind: str
    ) -> tuple[Block, str]:
        """The one block of a list table (``[[reference]]``, ``[[faults]]``) and its kind label.

        Entries whose kinds share one builder are built together by it (the built-in reference
        parts are summed by one kernel; the scheduled fault types share one): ``builder(specs,
        ctx)`` with the tuple of specs. Kinds of different builders cannot be combined in one
        list (a user's reference kind is the whole reference). No entry: the builder of
        ``default_kind`` with an empty tuple (no reference: zero; no fault: none).
        """
        kinds = [s.kind for s in specs] or [default_kind]
        entries = [self.get(k) for k in kinds]
        builders = {id(e.builder): e for e in entries}
        if len(builders) > 1:
            a, b = list(builders.values())[:2]
            raise BlockError(
                f"{self.family}: kinds {a.kind!r} ({a.module}) and {b.kind!r} ({b.module}) "
                "are built by different blocks and cannot be combined in one list; give only "
                "entries of one block's kinds"
            )
        label = ", ".join(dict.fromkeys(kinds)) if specs else "none"
        block = entries[0].builder(tuple(specs), ctx)
        self._check_built(label, entries[0], block)
        return block, label

    def _check_built(self, name: str, entry: Entry, block: Any) -> None:
        if not isinstance(block, Block):
            raise BlockError(
                f"{self.family} {name!r}: its builder {entry.module}."
                f"{getattr(entry.builder, '__qualname__', '?')} returned "
                f"{type(block).__name__}, not a rotorlab.blocks.Block"
            )
        check_block(self.family, name, block)


def check_block(family: str, kind: str, block: Block) -> None:
    """Refuse a built block that breaks the rules of the module docstring."""
    want = set(SLOTS[family])
    got = set(block.kernels)
    if got != want:
        raise BlockError(
            f"{family} {kind!r}: kernels must be exactly {sorted(want)}, got {sorted(got)}"
        )
    for name, arr in (("params", block.params), ("state0", block.state0)):
        a = np.asarray(arr)
        if a.ndim != 1 or a.dtype != np.float64:
            raise BlockError(f"{family} {kind!r}: {name} must be a 1-D float64 array")
    if family == "controller" and len(block.logs) > np.asarray(block.state0).shape[0]:
        raise BlockError(
            f"controller {kind!r}: {len(block.logs)} logged entries but a state of "
            f"{np.asarray(block.state0).shape[0]}"
        )
    meas = block.measurement
    if family == "plant" and meas and tuple(meas[: len(MEASUREMENT)]) != MEASUREMENT:
        raise BlockError(
            f"plant {kind!r}: its measurement must start with the 12 entries "
            f"{', '.join(MEASUREMENT)} (in that order), got {', '.join(meas)}"
        )
    if family == "sensing":
        clash = sorted(set(meas) & set(MEASUREMENT))
        if clash or len(set(meas)) != len(meas):
            raise BlockError(
                f"sensing {kind!r}: the entries it adds must be new, distinct names "
                f"(got {', '.join(meas)}; {', '.join(clash) or 'a repeated name'} clashes)"
            )


@dataclass(frozen=True)
class KernelSum:
    """Several kernels of one slot whose outputs add: the loop calls each on its own share of
    the parameter record and state (``params[k]:params[k+1]``, ``states[k]:states[k+1]``) and
    on its own random stream (4 words each), and sums what they write. Made by
    :func:`sum_disturbances`; the engine generates the sum (:mod:`rotorlab.sim.engine`)."""

    kernels: tuple[Any, ...]
    params: tuple[int, ...]
    """Offsets of each kernel's parameters in the joint record (len(kernels) + 1 entries)."""
    states: tuple[int, ...]
    """Offsets of each kernel's state in the joint state (len(kernels) + 1 entries); the
    joint state ends with the sum's work vector (N_DIST entries) after the last offset."""


def sum_disturbances(blocks: tuple[Block, ...]) -> Block:
    """One disturbance block whose output d is the sum of those of ``blocks`` (one block:
    itself, so a single disturbance costs nothing). Each keeps its own parameters, state,
    random stream and initial state; ``moving_air``, the warnings, the dispersible
    parameters and the post-processing of all are kept."""
    if len(blocks) == 1:
        return blocks[0]
    p_off = np.cumsum([0, *(len(b.params) for b in blocks)])
    s_off = np.cumsum([0, *(len(b.state0) for b in blocks)])
    work = np.zeros(N_DIST)

    def state0(b: Block, rng: np.random.Generator | None) -> FloatArray:
        if rng is not None and b.init_state is not None:
            return np.asarray(b.init_state(rng), dtype=float)
        return np.asarray(b.state0, dtype=float)

    def init_state(rng: np.random.Generator) -> FloatArray:
        """The first member draws from the run's generator itself (its start is the same as
        when it flies alone), member k ≥ 1 from child k − 1 of the generator's seed."""
        seq = rng.bit_generator.seed_seq
        assert isinstance(seq, np.random.SeedSequence)
        kids = [rng, *(np.random.default_rng(c) for c in seq.spawn(len(blocks) - 1))]
        return np.concatenate([*(state0(b, r) for b, r in zip(blocks, kids)), work])

    posts = [b.postprocess for b in blocks if b.postprocess is not None]

    def post(ctx: PostContext) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for fn in posts:
            out.update(fn(ctx))
        return out

    return Block(
        kernels={
            "dist": KernelSum(
                tuple(b.kernels["dist"] for b in blocks),
                tuple(int(v) for v in p_off),
                tuple(int(v) for v in s_off),
            )
        },
        params=np.concatenate([np.asarray(b.params, dtype=float) for b in blocks]),
        state0=np.concatenate([*(state0(b, None) for b in blocks), work]),
        init_state=init_state,
        dispersible=tuple(d for b in blocks for d in b.dispersible),
        postprocess=post if posts else None,
        moving_air=any(b.moving_air for b in blocks),
        warnings=tuple(w for b in blocks for w in b.warnings),
        info={"members": len(blocks)},
    )


COMPILED_EVALUATE_ABOVE = 14_000_000
"""Samples × parameter entries above which :func:`reference_samples` calls the compiled
kernel: 20,000 built-in parts (7 entries each) logged at 2,000 samples took 17 s as Python,
0.9 s compiled (with its first load; measured); below it, Python costs less than loading
the compiled copy."""


def reference_samples(kernel: Any, rp: FloatArray, t: FloatArray) -> FloatArray:
    """A reference block's vectors r at times ``t`` (T,) [s] → (T, N_REF), from its own
    ``ref`` kernel and parameter record ``rp`` (what the loop evaluates; the runner, the
    campaigns and the controllers' builders all read the reference through this).

    Run as Python (the kernel's ``py_func``): compiling a kernel on its own for this call
    costs ~0.6 s (the loop inlines its own copy), and at a few thousand log samples the
    Python calls take milliseconds. The numbers are the kernel's up to the fused multiply-adds
    of compiled code (``rotorlab._jit.FASTMATH``: last-bit differences)."""
    flat = np.ascontiguousarray(np.asarray(rp, dtype=float).ravel())
    times = np.asarray(t, dtype=float)
    fn = getattr(kernel, "py_func", kernel)  # plain Python under NUMBA_DISABLE_JIT
    if len(times) * flat.size > COMPILED_EVALUATE_ABOVE and hasattr(kernel, "py_func"):
        fn = kernel  # many samples × parts: the compiled kernel (0.6 s to load once)
    out = np.zeros((len(times), N_REF))
    for i, ti in enumerate(times):
        fn(float(ti), flat, out[i])
    return out


plants = Registry("plant")
actuators = Registry("actuator")
controllers = Registry("controller")
references = Registry("reference")
disturbances = Registry("disturbance")
faults = Registry("fault")
sensing = Registry("sensing")

REGISTRIES: dict[str, Registry] = {
    r.family: r for r in (plants, actuators, controllers, references, disturbances, faults, sensing)
}

_PLUGINS_LOADED = False


def _load_plugins() -> None:
    """Import every module named by a ``rotorlab.blocks`` entry point (once)."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED = True
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            importlib.import_module(ep.value.partition(":")[0])
        except ImportError as exc:
            raise BlockError(
                f"entry point {ep.name!r} ({ENTRY_POINT_GROUP}): cannot import {ep.value!r} ({exc})"
            ) from None


def validate_spec(family: str, data: Any, default_kind: str, key: str = "kind") -> BlockSpec:
    """Validate a scenario table ``{kind, …}`` with the spec model its kind registered."""
    if isinstance(data, BlockSpec):
        return data
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValueError(f"must be a table, got {type(data).__name__}")
    kind = data.get(key, default_kind)
    if not isinstance(kind, str):
        raise ValueError(f"{key}: must be a string, got {kind!r}")
    try:
        entry = REGISTRIES[family].get(kind)
    except BlockError as exc:
        raise ValueError(str(exc).removeprefix(f"{family}: ")) from None
    spec = entry.spec or BlockSpec
    return spec.model_validate({**data, key: kind})


__all__ = [
    "REGISTRIES",
    "SLOTS",
    "Block",
    "BlockError",
    "BlockSpec",
    "BuildContext",
    "Command",
    "Dispersible",
    "Entry",
    "LogVar",
    "Registry",
    "actuators",
    "controllers",
    "disturbances",
    "faults",
    "plants",
    "references",
    "sensing",
]
