"""Scenario files (TOML), validated at load.

A scenario names the vehicle, plant, integrator, rates, initial state, reference, controller
and its gains, disturbances, limits, duration, seed and batch. Every table refuses unknown
keys, NaN and infinities; every physical value has its bound; rates must be integer divisors
of the physics rate. Errors are :class:`ScenarioError` with one readable line naming the
field, e.g. ``rates.inner_hz: physics_hz / inner_hz = 2.5 is not an integer``.

See ``docs/scenarios.md`` for every key, with units and defaults.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Annotated, Any, Literal, Self

import tomli_w
from pydantic import (
    BeforeValidator,
    Field,
    SerializeAsAny,
    ValidationError,
    field_validator,
    model_validator,
)

from rotorlab._io import read_toml
from rotorlab.blocks import REGISTRIES, BlockError, BlockSpec, validate_spec
from rotorlab.experiments import builtin_blocks  # noqa: F401  (registers the built-in blocks)
from rotorlab.experiments.dispersion import DottedKeyError, set_dotted_any
from rotorlab.experiments.scenario_tables import (
    DEFAULT_CAMPAIGN_METRICS as DEFAULT_CAMPAIGN_METRICS,
)
from rotorlab.experiments.scenario_tables import (
    PAIR_SEPARATOR,
    BatchSpec,
    CampaignSpec,
    ChangeSet,
    ReportSpec,
    TuningSpec,
)
from rotorlab.experiments.scenario_tables import Perturbation as Perturbation
from rotorlab.experiments.scenario_tables import TuneParameter as TuneParameter
from rotorlab.interactions import FormationSpec, InteractionsSpec
from rotorlab.vehicles.model import (
    StrictModel,
    Vehicle,
    VehicleError,
    format_validation_error,
    load_vehicle,
)

SCENARIO_DIR = Path(__file__).parent / "scenarios"

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
NonNegVec3 = tuple[NonNeg, NonNeg, NonNeg]

RATE_TOL = 1e-9
"""Relative tolerance when checking that a rate ratio is an integer (decimal round-off)."""


MAX_WORLD_VEHICLES = 256
"""The most vehicles one world holds (its pairs are O(M²) per step)."""
WORLD_SHARED = frozenset(
    {"vehicles", "interactions", "world", "duration_s", "rates", "seed", "batch", "cases",
     "variants", "campaign", "tuning", "report", "name", "description", "limits", "plant"}
)  # fmt: skip
"""Top-level keys a world's vehicles share (a ``[[vehicles]]`` entry may not set them)."""


class ScenarioError(ValueError):
    """A scenario was refused; the message names the field and the bound."""


class VehicleSpec(StrictModel):
    """``[vehicle]``: a preset or a file, plus overrides of any vehicle field."""

    preset: str | None = None
    file: str | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _split(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        known = {"preset", "file"}
        fields = set(Vehicle.model_fields)
        out: dict[str, Any] = {k: v for k, v in data.items() if k in known}
        given = data.get("overrides") or {}
        if not isinstance(given, dict):
            raise ValueError(f"overrides: must be a table of vehicle fields, got {given!r}")
        over = dict(given)
        for k, v in data.items():
            if k in known or k == "overrides":
                continue
            if k not in fields:
                raise ValueError(f"unknown key {k!r} (vehicle fields: {', '.join(sorted(fields))})")
            over[k] = v
        out["overrides"] = over
        return out

    @model_validator(mode="after")
    def _one_source(self) -> Self:
        if self.preset is not None and self.file is not None:
            raise ValueError("give either preset or file, not both")
        return self

    def resolve(self, base_dir: Path | None = None) -> Vehicle:
        """The validated vehicle this table describes."""
        try:
            if self.preset is not None:
                base = load_vehicle(self.preset).model_dump()
            elif self.file is not None:
                path = Path(self.file)
                if base_dir is not None and not path.is_absolute():
                    path = base_dir / path
                base = load_vehicle(path).model_dump()
            else:
                base = {}
        except VehicleError as exc:
            raise ScenarioError(f"vehicle: {exc}") from None
        base.update(self.overrides)
        try:
            return Vehicle.model_validate(base)
        except ValidationError as exc:
            raise ScenarioError(format_validation_error(exc, "vehicle")) from None


class PlantSpec(StrictModel):
    """``[plant]``: which equations of motion (a registered plant kind) and which integrator."""

    model: str = "rigid-body"
    """A registered plant (``rotorlab list``; built in: rigid-body, euler, malkow, aboudonia)."""

    @field_validator("model")
    @classmethod
    def _known_plant(cls, v: str) -> str:
        try:
            REGISTRIES["plant"].get(v)
        except BlockError as exc:
            raise ValueError(str(exc).removeprefix("plant: ")) from None
        return v

    integrator: Literal["rk4", "euler", "dop853"] = "rk4"
    """rk4 (default) or euler: fixed-step kernels; dop853: the adaptive reference path
    (``scipy.integrate.solve_ivp``, rtol = atol = 1e-12 per physics step), Python driver only."""


class Rates(StrictModel):
    """``[rates]`` [Hz]. inner, outer and log rates must divide the physics rate."""

    physics_hz: Pos = 1000.0
    """The integrator's fixed step is 1 / physics_hz."""
    inner_hz: Pos = 500.0
    """The controller's inner (attitude/rate) loop and the actuator commands."""
    outer_hz: Pos = 200.0
    """The controller's outer (position) loop; the reference is sampled at this rate."""
    log_hz: Pos = 100.0
    """The time histories of a single run (a batch uses ``batch.log_hz``)."""
    metrics_hz: Pos | None = None
    """Where the run metrics are accumulated inside the loop (default: outer_hz, the rate the
    controller samples the reference; up to physics_hz, measured ~17 % slower there).
    Independent of the log rate, so a batch's run 0 has the metrics of the single run."""

    @model_validator(mode="after")
    def _integer_ratios(self) -> Self:
        for name in ("inner_hz", "outer_hz", "log_hz", "metrics_hz"):
            rate = getattr(self, name)
            if rate is None:
                continue
            ratio = self.physics_hz / rate
            if ratio < 1.0 - RATE_TOL:
                raise ValueError(
                    f"{name} = {rate:g} Hz is faster than physics_hz = {self.physics_hz:g} Hz"
                )
            if abs(ratio - round(ratio)) > RATE_TOL * ratio:
                raise ValueError(
                    f"{name}: physics_hz / {name} = {self.physics_hz:g} / {rate:g} = {ratio:.6g} "
                    "is not an integer; every rate must divide the physics rate"
                )
        return self

    def ratio(self, name: str) -> int:
        """Physics steps per tick of the named rate (``metrics_hz`` unset: that of outer_hz)."""
        rate = getattr(self, name)
        return round(self.physics_hz / (self.outer_hz if rate is None else rate))


class InitialState(StrictModel):
    """``[initial]``: the state at t = 0."""

    p_W_m: Vec3 = (0.0, 0.0, 0.0)
    """Position p_W [m] (z up)."""
    v_W_m_s: Vec3 = (0.0, 0.0, 0.0)
    """Velocity v_W [m/s]."""
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    """Attitude as z-y'-x'' Euler angles (roll, pitch, yaw) [deg]; or give ``q_WB``."""
    q_WB: tuple[Finite, Finite, Finite, Finite] | None = None
    """Attitude as a unit quaternion [w, x, y, z] (scalar first); replaces ``rpy_deg``."""
    w_B_deg_s: Vec3 = (0.0, 0.0, 0.0)
    """Body rates ω_B [deg/s]."""
    rotor_speeds_rad_s: tuple[NonNeg, ...] | None = None
    """Initial rotor speeds Ω_i [rad/s] (rotor-speed motors); default: hover."""
    thrusts_N: tuple[NonNeg, ...] | None = None
    """Initial rotor thrusts [N] (any motor model); default: hover."""

    @model_validator(mode="after")
    def _one_attitude(self) -> Self:
        if self.q_WB is not None:
            if any(self.rpy_deg):
                raise ValueError("give rpy_deg or q_WB, not both")
            norm = sum(v * v for v in self.q_WB) ** 0.5
            if abs(norm - 1.0) > 1e-6:
                raise ValueError(f"q_WB: must be a unit quaternion [w, x, y, z], norm {norm:.6g}")
        if self.rotor_speeds_rad_s is not None and self.thrusts_N is not None:
            raise ValueError("give rotor_speeds_rad_s or thrusts_N, not both")
        return self


def _family_table(family: str, default_kind: str) -> Any:
    def check(v: Any) -> BlockSpec:
        return validate_spec(family, v, default_kind)

    return BeforeValidator(check)


def _family_entry(family: str) -> Any:
    def check(v: Any) -> BlockSpec:
        if isinstance(v, BlockSpec):
            return v
        if not isinstance(v, dict) or "kind" not in v:
            raise ValueError("each entry needs a kind (rotorlab list shows the kinds there are)")
        return validate_spec(family, v, "")

    return BeforeValidator(check)


BLOCK_TABLES: dict[str, tuple[str, str, str]] = {
    "plant": ("plant", "model", "rigid-body"),
    "actuator": ("vehicle", "motor_model", "thrust"),
    "reference": ("reference", "kind", "constant"),
    "sensing": ("sensors", "kind", "mocap-gyro"),
    "disturbance": ("disturbance", "kind", "wind"),
    "fault": ("faults", "kind", "effectiveness"),
    "controller": ("controller", "kind", "cascaded-pid"),
}
"""Each block family's scenario table, the key that names its kind there, and the default
kind, in build order (the controller last: it reads the reference at t = 0 and the
measurement layout). ``[[reference]]`` and ``[[faults]]`` are lists built into one block
(:meth:`rotorlab.blocks.Registry.build_list`); ``[disturbance]`` is one table or a list
(``[[disturbance]]``) of blocks whose outputs add; the actuator's kind is the vehicle's
``motor_model``."""


def _table_or_list(v: Any) -> Any:
    """``[disturbance]`` (one table) or ``[[disturbance]]`` (a list of tables, each with its
    ``kind``), validated here so an error names the entry, not pydantic's union branches."""
    if isinstance(v, list | tuple):
        if not v:
            raise ValueError("an empty list; give at least one [[disturbance]] table")
        out = []
        for k, e in enumerate(v):
            try:
                out.append(
                    e if isinstance(e, BlockSpec) else validate_spec("disturbance", e, "wind")
                )
            except ValidationError as exc:
                raise ValueError(format_validation_error(exc, str(k))) from None
            except ValueError as exc:
                raise ValueError(f"{k}: {exc}") from None
        return tuple(out)
    return validate_spec("disturbance", v, "wind")


ControllerTable = Annotated[SerializeAsAny[BlockSpec], _family_table("controller", "cascaded-pid")]
DisturbanceTable = Annotated[
    SerializeAsAny[BlockSpec] | tuple[SerializeAsAny[BlockSpec], ...],
    BeforeValidator(_table_or_list),
]
SensingTable = Annotated[SerializeAsAny[BlockSpec], _family_table("sensing", "mocap-gyro")]
ReferenceEntry = Annotated[SerializeAsAny[BlockSpec], _family_entry("reference")]
FaultEntry = Annotated[SerializeAsAny[BlockSpec], _family_entry("fault")]
FAMILY_TABLES = {"controller": "controller", "disturbance": "disturbance", "sensors": "sensing"}
"""Scenario tables whose ``kind`` selects a registered block (family of each)."""


class Limits(StrictModel):
    """``[limits]``: when a run counts as diverged (fly-away)."""

    max_distance_m: Pos = 1000.0
    """Fly-away: stop (``diverged``) when ‖p_W‖ passes this [m]."""
    max_body_rate_deg_s: Pos = 36000.0
    """Stop (``diverged``) when ‖ω_B‖ passes this [deg/s]."""
    tumble_tilt_deg: Annotated[float, Field(gt=0, le=180, allow_inf_nan=False)] = 90.0
    """Stop (``tumbled``) when the tilt (angle between body z and world z) passes this [deg];
    180 disables the check. (Formerly ``max_tilt_deg``, the name of the
    controllers' command clip; the old name is still read, with a warning.)"""

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data: Any) -> Any:
        """The former name ``max_tilt_deg`` is read as ``tumble_tilt_deg``, with a warning."""
        if isinstance(data, dict) and "max_tilt_deg" in data:
            if "tumble_tilt_deg" in data:
                raise ValueError("max_tilt_deg: renamed tumble_tilt_deg; give only tumble_tilt_deg")
            import warnings

            warnings.warn(
                "limits.max_tilt_deg is renamed limits.tumble_tilt_deg (the stop criterion; "
                "max_tilt_deg stays the controllers' command clip); read as tumble_tilt_deg",
                FutureWarning,
                stacklevel=2,
            )
            data = {**data, "tumble_tilt_deg": data["max_tilt_deg"]}
            del data["max_tilt_deg"]
        return data


class World(StrictModel):
    """``[world]``: the environment's fixed geometry."""

    ground_z_m: Finite | None = None
    """A ground plane at z = ground_z_m [m]: a run stops (``crashed``) when p_z goes below it.
    Unset: no ground."""


class Scenario(StrictModel):
    """A complete, validated scenario (see ``docs/scenarios.md``)."""

    name: str = "custom"
    """Shown in outputs and reports."""
    description: str = ""
    """Free text (the first line shows in `rotorlab list`)."""
    duration_s: Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False)]
    """Simulated time [s]: a whole number of physics steps."""
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    """The root of every random stream of the run (same scenario + seed → same numbers)."""
    vehicle: VehicleSpec
    """`[vehicle]`: a preset or file plus overrides (fields below)."""
    plant: PlantSpec = Field(default_factory=PlantSpec)
    """`[plant]`: the equations of motion and the integrator."""
    rates: Rates = Field(default_factory=Rates)
    """`[rates]`: physics, controller, log and metric rates."""
    initial: InitialState = Field(default_factory=InitialState)
    """`[initial]`: the state at t = 0."""
    reference: tuple[ReferenceEntry, ...] = ()
    """`[[reference]]`: parts summed into the position/yaw reference, each with its ``kind``
    (constant, step, sine, sawtooth, ramp), or one entry of a reference kind of your own."""
    controller: ControllerTable = Field(
        default_factory=lambda: validate_spec("controller", None, "cascaded-pid")
    )
    """``[controller]``: ``kind`` (a registered controller) and that kind's own tables."""
    disturbance: DisturbanceTable = Field(
        default_factory=lambda: validate_spec("disturbance", None, "wind")
    )
    """``[disturbance]``: ``kind`` (default wind) and that kind's own keys; or a list
    ``[[disturbance]]`` of such tables whose outputs add (e.g. the Dryden wind and a push)."""
    faults: tuple[FaultEntry, ...] = ()
    """`[[faults]]`: scheduled rotor faults, each with its ``kind`` (effectiveness, stuck,
    lost, or a fault kind of your own)."""
    sensors: SensingTable = Field(
        default_factory=lambda: validate_spec("sensing", None, "mocap-gyro")
    )
    """`[sensors]`: ``kind`` (default mocap-gyro: measurement noise and the estimator, off by
    default) and that kind's own keys."""
    limits: Limits = Field(default_factory=Limits)
    """`[limits]`: when a run stops as diverged or tumbled."""
    world: World = Field(default_factory=World)
    """`[world]`: an optional ground plane."""
    vehicles: tuple[ChangeSet, ...] = ()
    """`[[vehicles]]`: several vehicles in one world, flown in lockstep (``docs/worlds.md``):
    each entry a ``name`` and a ``set`` of dotted changes to this scenario that make that
    vehicle's own (its ``vehicle``, ``initial``, ``reference``, ``controller``, …); empty:
    one vehicle, the scenario itself."""
    formation: FormationSpec = Field(default_factory=FormationSpec)
    """`[formation]`: in a world, fly at an offset from another vehicle (``leader``, set per
    vehicle in ``[[vehicles]]``; ``docs/worlds.md``)."""
    interactions: InteractionsSpec = Field(default_factory=InteractionsSpec)
    """`[interactions]`: ground contact, collisions between vehicles, downwash (each off by
    default; ``docs/worlds.md``)."""
    batch: BatchSpec = Field(default_factory=BatchSpec)
    """`[batch]`: perturbed copies, their log rate and how many to keep."""
    cases: tuple[ChangeSet, ...] = ()
    """A comparison's cases (e.g. trajectories); each is run with every variant."""
    variants: tuple[ChangeSet, ...] = ()
    """A comparison's variants (e.g. controllers); ``rotorlab run`` then writes comparison.*."""
    report: ReportSpec = Field(default_factory=ReportSpec)
    """`[report]`: how a comparison is summarised."""
    tuning: TuningSpec | None = None
    """`[tuning]`: tune gains with Optuna (`rotorlab tune`)."""
    campaign: CampaignSpec | None = None
    """`[campaign]`: fly every case × variant many times with dispersions (a campaign)."""
    design_vehicle: VehicleSpec | None = None
    """`[design_vehicle]`: the vehicle the blocks (controller, estimator) are designed for,
    when it differs from the one that flies (`[vehicle]`). A campaign's dispersed run sets it
    to the nominal vehicle: a real controller keeps its nominal model. Unset: `[vehicle]`."""
    run_index: Annotated[int, Field(ge=0, lt=2**31)] = 0
    """This run's index in its campaign: selects its random streams (wind, sensors,
    perturbations). 0 for a plain scenario; a campaign's worst-run scenario sets it so the
    run replays exactly."""

    @model_validator(mode="before")
    @classmethod
    def _open_loop_rates(cls, data: Any) -> Any:
        """A controller whose spec says ``inner_at_physics_rate`` (open loop: the table applies
        at every physics step) gets ``rates.inner_hz`` = the physics rate unless it is given."""
        if isinstance(data, dict):
            ctrl = data.get("controller")
            kind = ctrl.get("kind") if isinstance(ctrl, dict) else getattr(ctrl, "kind", None)
            rates = data.get("rates", {})
            try:
                spec = REGISTRIES["controller"].get(kind).spec if isinstance(kind, str) else None
            except BlockError:
                spec = None  # an unknown kind: refused with its message by the field's check
            at_physics = bool(getattr(spec, "inner_at_physics_rate", False))
            if at_physics and isinstance(rates, dict) and "inner_hz" not in rates:
                physics = rates.get("physics_hz", Rates.model_fields["physics_hz"].default)
                data = {**data, "rates": {**rates, "inner_hz": physics}}
        return data

    @model_validator(mode="after")
    def _one_known_fault_time(self) -> Self:
        times = {
            float(getattr(f, "t_s", 0.0))
            for f in self.faults
            if getattr(f, "known_to_controller", False)
        }
        if len(times) > 1:
            raise ValueError(
                "faults: the controller re-allocates once; every fault with "
                f"known_to_controller = true must share one t_s (got {sorted(times)})"
            )
        return self

    @model_validator(mode="after")
    def _steps_integer(self) -> Self:
        steps = self.duration_s * self.rates.physics_hz
        if abs(steps - round(steps)) > 1e-6 * max(steps, 1.0):
            raise ValueError(
                f"duration_s = {self.duration_s:g} s is not a whole number of physics steps "
                f"at physics_hz = {self.rates.physics_hz:g} Hz"
            )
        for spec in self.block_specs():
            spec.check_rates(self.rates.physics_hz)  # e.g. enabled sensors' rates
        if self.batch.size > 1:
            ratio = self.rates.physics_hz / self.batch.log_hz
            if abs(ratio - round(ratio)) > RATE_TOL * ratio or ratio < 1.0 - RATE_TOL:
                raise ValueError(
                    f"batch.log_hz: physics_hz / log_hz = {ratio:.6g} is not an integer ≥ 1"
                )
        return self

    @model_validator(mode="after")
    def _start_within_limits(self) -> Self:
        ground = self.world.ground_z_m
        if ground is not None and self.initial.p_W_m[2] < ground:
            raise ValueError(
                f"initial.p_W_m: z = {self.initial.p_W_m[2]:g} m starts below "
                f"world.ground_z_m = {ground:g} m"
            )
        if self.initial.q_WB is not None:
            _w, x, y, _z = self.initial.q_WB
            cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # R_WB[2, 2]
        else:
            roll, pitch = (math.radians(a) for a in self.initial.rpy_deg[:2])
            cos_tilt = math.cos(roll) * math.cos(pitch)
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))
        if tilt > self.limits.tumble_tilt_deg + 1e-9:
            raise ValueError(
                f"initial: the start tilt {tilt:.4g}° exceeds limits.tumble_tilt_deg = "
                f"{self.limits.tumble_tilt_deg:g}° (raise the bound to start there)"
            )
        return self

    @model_validator(mode="after")
    def _vehicles_valid(self) -> Self:
        names = [v.name for v in self.vehicles]
        if len(set(names)) != len(names):
            raise ValueError(f"vehicles: names must be unique, got {names}")
        if len(names) > MAX_WORLD_VEHICLES:
            raise ValueError(
                f"vehicles: at most {MAX_WORLD_VEHICLES} vehicles in one world, got {len(names)}"
            )
        for v in self.vehicles:
            for key in v.set:
                top = str(key).split(".")[0]
                if top in WORLD_SHARED:
                    raise ValueError(
                        f"vehicles.{v.name}.set: {key!r} is the world's, shared by every "
                        f"vehicle ({', '.join(sorted(WORLD_SHARED))}); set it on the scenario"
                    )
        return self

    @property
    def is_world(self) -> bool:
        """Several vehicles (``[[vehicles]]``) or interactions on: flown by the world driver."""
        return bool(self.vehicles) or self.interactions.active

    @model_validator(mode="after")
    def _comparison_runs_valid(self) -> Self:
        for what, sets in (("cases", self.cases), ("variants", self.variants)):
            names = [c.name for c in sets]
            if len(set(names)) != len(names):
                raise ValueError(f"{what}: names must be unique, got {names}")
            folded = [n.casefold() for n in names]  # one folder on a case-blind file system
            if len(set(folded)) != len(folded):
                twins = sorted({n for n in names if folded.count(n.casefold()) > 1})
                raise ValueError(
                    f"{what}: names must differ in more than upper/lower case (they name "
                    f"folders, and some file systems ignore case): {', '.join(twins)}"
                )
        for case, variant in self.comparison_runs() if self.is_comparison else []:
            label = "/".join(c.name for c in (case, variant) if c is not None)
            try:
                self.run_of(case, variant)
            except ScenarioError as exc:
                raise ValueError(f"run {label}: {exc}") from None
        for k, (t0, _t1) in enumerate(self.report.windows_s):
            if t0 >= self.duration_s:
                raise ValueError(
                    f"report.windows_s.{k}: starts at {t0:g} s, after duration_s = "
                    f"{self.duration_s:g} s"
                )
        return self

    @property
    def disturbances(self) -> tuple[BlockSpec, ...]:
        """The disturbance tables (one, or the ``[[disturbance]]`` list)."""
        d = self.disturbance
        return d if isinstance(d, tuple) else (d,)

    def block_specs(self) -> tuple[BlockSpec, ...]:
        """Every block table of the scenario that is a :class:`BlockSpec`."""
        return (self.controller, self.sensors, *self.disturbances, *self.reference, *self.faults)

    @property
    def is_comparison(self) -> bool:
        return bool(self.cases or self.variants)

    def comparison_runs(self) -> list[tuple[ChangeSet | None, ChangeSet | None]]:
        """Every (case, variant) pair, cases outer; None where a list is empty."""
        cases: list[ChangeSet | None] = list(self.cases) or [None]
        variants: list[ChangeSet | None] = list(self.variants) or [None]
        return [(c, v) for c in cases for v in variants]

    def run_of(self, case: ChangeSet | None, variant: ChangeSet | None) -> Scenario:
        """The plain scenario of one comparison run (changes of the case, then the variant)."""
        data = self.model_dump(mode="python")
        for key in ("cases", "variants", "report", "campaign", "tuning"):
            data.pop(key)
        label = "/".join(c.name for c in (case, variant) if c is not None)
        data["name"] = f"{self.name}/{label}" if label else self.name
        base = scenario_from_dict(data, origin=data["name"])
        changes: dict[str, Any] = {}
        for c in (case, variant):
            if c is not None:
                changes.update(c.set)
        return base.with_changes(**changes) if changes else base

    @property
    def n_steps(self) -> int:
        return round(self.duration_s * self.rates.physics_hz)

    def with_changes(self, **changes: Any) -> Scenario:
        """A validated copy with top-level or dotted changes, e.g. ``{"batch.size": 100}``.

        Changing a block's kind (``"controller.kind" = "lqr-outer"``) keeps the settings the
        new kind shares with the old one (e.g. ``gains`` from cascaded-pid to lqr-outer) and
        drops the keys only the old kind reads; keys this change set gives are kept (and
        refused if the new kind does not read them).
        """
        data = self.model_dump(mode="python")
        for table, family in FAMILY_TABLES.items():
            new_kind = changes.get(f"{table}.kind")
            if new_kind is not None and isinstance(data.get(table), dict):
                data[table] = switch_kind(family, table, data[table], new_kind)
        for key, value in changes.items():
            parts = str(key).split(".")
            if len(parts) > 2 and parts[0] in ("vehicle", "design_vehicle"):
                self._spread_vehicle_field(data, parts[0], parts[1])
            try:  # a copy: a later dotted key must not change the caller's table
                set_dotted(data, key, copy.deepcopy(value))
            except DottedKeyError as exc:
                raise ScenarioError(f"{self.name}: {exc}") from None
        return scenario_from_dict(data, origin=self.name)

    def _spread_vehicle_field(self, data: dict[str, Any], table: str, field: str) -> None:
        """Before ``vehicle.<field>.<i>`` is set, put the whole value of ``field`` in the
        table (from the preset or file, a scalar spread to one entry per rotor), so one
        rotor's entry can change and the others keep their values."""
        spec = getattr(self, table)
        if spec is None or field not in Vehicle.model_fields:
            return
        cur = data[table].get(field, data[table].get("overrides", {}).get(field))
        if isinstance(cur, list | tuple):
            data[table][field] = list(cur)
            return
        value = getattr(spec.resolve(), field)
        if isinstance(value, tuple):
            data[table][field] = [list(v) if isinstance(v, tuple) else v for v in value]
        elif value is not None:  # a number or text: set_dotted refuses the entry, naming it
            data[table][field] = value


def switch_kind(family: str, table: str, data: dict[str, Any], new_kind: Any) -> dict[str, Any]:
    """A block table moved to another kind: the keys the new kind's spec also has are kept
    (e.g. ``gains`` from cascaded-pid to lqr-outer), the others dropped. The one rule of a
    variant's ``"controller.kind"`` and of a child file (``extends``) that sets another
    ``kind``."""
    if not isinstance(new_kind, str) or new_kind == data.get("kind"):
        return data
    try:
        entry = REGISTRIES[family].get(new_kind)
    except BlockError as exc:
        raise ScenarioError(f"{table}.kind: {exc}") from None
    fields = set((entry.spec or BlockSpec).model_fields)
    return {k: v for k, v in data.items() if k in fields}


def pair_key(case: ChangeSet | None, variant: ChangeSet | None) -> str:
    """The folder/row key of one case × variant: ``<case>--<variant>`` (``run`` if neither)."""
    return PAIR_SEPARATOR.join(c.name for c in (case, variant) if c is not None) or "run"


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """``data["a"]["b"] = value`` for ``key = "a.b"``: the rules of
    :func:`rotorlab.experiments.dispersion.set_dotted_any` (tables created where missing or
    unset, list entries by index from 0, an index past the end refused)."""
    set_dotted_any(data, key, value)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, tuple | list):
        return [_jsonable(v) for v in obj]
    return obj


def scenario_from_dict(data: dict[str, Any], origin: str = "scenario") -> Scenario:
    """Validate a mapping as a :class:`Scenario`; errors name the field."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"{origin}: {format_validation_error(exc)}") from None


def list_builtin() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


BUILTIN_PREFIX = "builtin:"


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """Where a scenario argument points (one rule, no guessing):

    * ``builtin:NAME`` — the built-in scenario NAME;
    * a bare name (no ``/``, no ``.toml``), e.g. ``beuchat-step`` — the built-in of that name,
      even when a file or folder of that name exists here (write ``./NAME`` for that);
    * anything else (``./x``, ``dir/x.toml``, ``x.toml``) — that file.
    """
    text = str(name_or_path)
    if isinstance(name_or_path, Path):
        return name_or_path
    bare = text.removeprefix(BUILTIN_PREFIX)
    if text.startswith(BUILTIN_PREFIX) or ("/" not in text and not text.endswith(".toml")):
        builtin = SCENARIO_DIR / f"{bare}.toml"
        if not builtin.is_file():
            hint = f" (for the file or folder here, write ./{bare})" if Path(bare).exists() else ""
            raise ScenarioError(
                f"no built-in scenario named {bare!r}{hint}; built-in: {', '.join(list_builtin())}"
            )
        return builtin
    return Path(text)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario (``builtin:NAME`` or a bare name) or a user's TOML file."""
    path = resolve_scenario_path(name_or_path)
    if path.is_dir():
        raise ScenarioError(f"{path} is a folder, not a scenario file (give a .toml file)")
    return scenario_from_dict(_read_with_base(path), origin=str(path))


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``: tables merge key by key, anything else is replaced."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


VEHICLE_SOURCES = ("preset", "file")
"""A vehicle table's source: a child (``extends``) that names one replaces the parent's other."""


def _extend(parent: dict[str, Any], child: dict[str, Any], where: str) -> dict[str, Any]:
    """``child`` (a file with ``extends``) over ``parent``, by the rules of docs/scenarios.md:

    * tables merge key by key, arrays and values are replaced;
    * a child's ``[vehicle] file`` replaces the parent's ``preset`` and vice versa (also
      ``[design_vehicle]``);
    * a child's ``kind`` in ``[controller]`` / ``[disturbance]`` that differs from the parent's
      drops the parent's keys the new kind does not read (as a variant's ``set`` does);
    * ``unset = ["dotted.key", ...]`` removes parent keys before the child's tables apply;
    * the child is a scenario of its own: without a ``name`` it is named after its file, and
      the parent's ``description`` and ``report.title`` are not inherited (its description
      says what it extends)."""
    base = copy.deepcopy(parent)
    unset = child.pop("unset", [])
    if not isinstance(unset, list) or not all(isinstance(k, str) for k in unset):
        raise ScenarioError(f"{where}: unset: must be a list of dotted keys, got {unset!r}")
    for key in unset:
        *head, last = key.split(".")
        cur: Any = base
        for part in head:
            cur = cur.get(part) if isinstance(cur, dict) else None
        if not isinstance(cur, dict) or last not in cur:
            raise ScenarioError(f"{where}: unset: {key!r} is not a key of the scenario extended")
        del cur[last]
    for table in ("vehicle", "design_vehicle"):
        over, under = child.get(table), base.get(table)
        if isinstance(over, dict) and isinstance(under, dict) and set(over) & {*VEHICLE_SOURCES}:
            for src in VEHICLE_SOURCES:  # the child's source replaces the parent's
                under.pop(src, None)
    for table, family in FAMILY_TABLES.items():
        over, under = child.get(table), base.get(table)
        if isinstance(over, dict) and isinstance(under, dict) and "kind" in over:
            base[table] = switch_kind(family, table, under, over["kind"])
    name = base.get("name", "")
    for key in ("name", "description"):
        base.pop(key, None)
    if isinstance(base.get("report"), dict):
        base["report"].pop("title", None)
    out = _merge(base, child)
    out.setdefault("name", Path(where).stem)
    out.setdefault("description", f"Extends {name or 'its parent'}.")
    return out


FILE_KEYS = ("vehicle.file", "design_vehicle.file", "controller.file", "disturbance.file")
"""Keys that name a file: a relative path is read from the folder of the scenario file that
gives it (a parent's from the parent's folder), wherever rotorlab is run from."""


def _anchor_files(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """``data`` with every relative path of :data:`FILE_KEYS` made absolute from ``folder``
    (also in ``[[cases]]`` / ``[[variants]]`` ``set`` tables)."""

    def anchor(value: Any) -> Any:
        if (
            isinstance(value, str)
            and value
            and not Path(value).is_absolute()
            and not value.startswith("builtin:")  # a file shipped with rotorlab
        ):
            return str((folder / value).absolute())
        return value

    for key in FILE_KEYS:
        table, field = key.split(".")
        if isinstance(data.get(table), dict) and field in data[table]:
            data[table][field] = anchor(data[table][field])
    for group in ("cases", "variants"):
        for entry in data.get(group) or []:
            sets = entry.get("set") if isinstance(entry, dict) else None
            if isinstance(sets, dict):
                for key in FILE_KEYS:
                    if key in sets:
                        sets[key] = anchor(sets[key])
    return data


def _read_with_base(path: Path, depth: int = 0) -> dict[str, Any]:
    """A scenario file's mapping; ``extends = "NAME-or-path"`` starts from that scenario and
    merges this file's tables over it (:func:`_extend`)."""
    data = _anchor_files(read_toml(path, ScenarioError), path.parent)
    base = data.pop("extends", None)
    if base is None:
        if "unset" in data:
            raise ScenarioError(f"{path}: unset: only a file with extends can unset keys")
        return data
    if not isinstance(base, str):
        raise ScenarioError(f"{path}: extends: must be a scenario name or path, got {base!r}")
    if depth >= 5:
        raise ScenarioError(f"{path}: extends: more than 5 levels (a loop?)")
    target = resolve_scenario_path(base)
    if not target.is_absolute() and not (
        base.startswith(BUILTIN_PREFIX) or target.parent == SCENARIO_DIR
    ):
        target = path.parent / target
    if not target.is_file():
        raise ScenarioError(f"{path}: extends: no scenario file {target}")
    return _extend(_read_with_base(target, depth + 1), data, str(path))


def resolved_dict(scn: Scenario, vehicle: Vehicle, controller: dict[str, Any]) -> dict[str, Any]:
    """The scenario with the vehicle inline and every gain explicit (re-runnable as is)."""
    data = _jsonable(scn.model_dump(mode="python"))
    data["vehicle"] = _jsonable(vehicle.model_dump(mode="python"))
    data["controller"] = _jsonable(controller)
    data["reference"] = [_jsonable(r.model_dump(mode="python")) for r in scn.reference]
    data["faults"] = [_jsonable(f.model_dump(mode="python")) for f in scn.faults]
    return data


def dumps_toml(data: dict[str, Any]) -> str:
    """TOML text of a scenario mapping (floats written with full precision)."""
    return tomli_w.dumps(data)
