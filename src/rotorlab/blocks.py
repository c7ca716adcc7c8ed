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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.vehicles.model import StrictModel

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


@dataclass(frozen=True)
class BuildContext:
    """What a builder may read besides its own spec.

    ``vehicle`` (the nominal, validated vehicle), ``rates`` (the scenario's ``[rates]``),
    ``seed``, and ``scenario`` (the whole validated scenario, for the few facts that cross
    blocks: the reference at t = 0, faults the controller is told of, the plant model).

    A controller's builder reads only its own table, the vehicle and the scenario's
    ``plant``, ``rates``, ``reference``, ``faults``, ``duration_s`` and ``seed``: a campaign
    builds it once for all runs whose tables these are equal in (dispersed wind, sensors or
    initial states do not rebuild it).
    """

    vehicle: Any
    rates: Any
    seed: int
    scenario: Any = None
    info: Mapping[str, Any] = field(default_factory=dict)
    """Facts earlier blocks produced (``reference_at_0``: the reference vector at t = 0)."""

    @property
    def duration_s(self) -> float:
        """The run's length [s] (inf without a scenario): an event at or after it never acts."""
        return float(getattr(self.scenario, "duration_s", math.inf))


@dataclass(frozen=True)
class Block:
    """A built block: kernels, parameter record, initial state, logs, post-processing."""

    kernels: Mapping[str, Any]
    params: FloatArray = field(default_factory=lambda: np.zeros(1))
    state0: FloatArray = field(default_factory=lambda: np.zeros(1))
    logs: tuple[LogVar, ...] = ()
    resolved: Mapping[str, Any] | None = None
    dispersible: tuple[Dispersible, ...] = ()
    postprocess: Callable[..., Mapping[str, Any]] | None = None
    state_names: tuple[str, ...] = ()
    init_state: Callable[[np.random.Generator], FloatArray] | None = None
    """A per-run random initial state (e.g. a stationary wind filter), from the run's stream."""
    make_state: Callable[..., FloatArray] | None = None
    """Plants: the state from (p_W, v_W, q_WB, w_B)."""
    specialise: Callable[[FloatArray], Mapping[str, Any]] | None = None
    """Plants: kernels to bind in place of some of ``kernels`` for runs whose packed vehicle
    parameters are the rows of the argument (runs × n), e.g. a derivative compiled without
    drag code when no run has drag. The same equations for those runs (the last bits may
    differ); decided by the runs' own vehicles, so a run's numbers do not depend on the batch
    or chunk it flies in (a campaign chunk whose runs differ flies them as separate batches).
    Give kernels of the plant's own module: a campaign's fingerprint hashes the files of its
    nominal runs' loops, which then cover every variant."""
    info: Mapping[str, Any] = field(default_factory=dict)
    """Anything else the block reports (e.g. an LQR design) — not read by the engine."""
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
        """Decorator: register ``builder`` under ``kind`` (once; ``replace`` to override)."""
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
        """Build the block ``spec`` selects and check it against the family's rules."""
        name = kind if kind is not None else spec.kind
        entry = self.get(name)
        block = entry.builder(spec, ctx)
        if not isinstance(block, Block):
            raise BlockError(
                f"{self.family} {name!r}: its builder {entry.module}."
                f"{getattr(entry.builder, '__qualname__', '?')} returned "
                f"{type(block).__name__}, not a rotorlab.blocks.Block"
            )
        check_block(self.family, name, block)
        return block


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
