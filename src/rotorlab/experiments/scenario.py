"""Scenario files (TOML), validated at load.

A scenario names the vehicle, plant, integrator, rates, initial state, reference, controller
and its gains, disturbances, limits, duration, seed and batch. Every table refuses unknown
keys, NaN and infinities; every physical value has its bound; rates must be integer divisors
of the physics rate. Errors are :class:`ScenarioError` with one readable line naming the
field, e.g. ``rates.inner_hz: physics_hz / inner_hz = 2.5 is not an integer``.

See ``docs/scenarios.md`` for every key, with units and defaults.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, Self

import tomli_w
from pydantic import Field, ValidationError, field_validator, model_validator

from rotorlab._io import read_toml
from rotorlab.control.cascaded_pid import CascadedPIDGains
from rotorlab.control.decoupled_pid import DecoupledPIDSpec
from rotorlab.control.feedback_linearization import FeedbackLinearizationSpec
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
        over = dict(data.get("overrides", {}))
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
    """``[plant]``: which equations of motion and which integrator."""

    model: Literal["rigid-body", "euler", "malkow", "aboudonia"] = "rigid-body"
    integrator: Literal["rk4", "euler", "dop853"] = "rk4"
    """rk4 (default) or euler: fixed-step kernels; dop853: the adaptive reference path
    (``scipy.integrate.solve_ivp``, rtol = atol = 1e-12 per physics step), Python driver only."""


class Rates(StrictModel):
    """``[rates]`` [Hz]. inner, outer and log rates must divide the physics rate."""

    physics_hz: Pos = 1000.0
    inner_hz: Pos = 500.0
    outer_hz: Pos = 200.0
    log_hz: Pos = 100.0

    @model_validator(mode="after")
    def _integer_ratios(self) -> Self:
        for name in ("inner_hz", "outer_hz", "log_hz"):
            rate = getattr(self, name)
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
        return round(self.physics_hz / getattr(self, name))


class InitialState(StrictModel):
    """``[initial]``: the state at t = 0."""

    p_W_m: Vec3 = (0.0, 0.0, 0.0)
    v_W_m_s: Vec3 = (0.0, 0.0, 0.0)
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    w_B_deg_s: Vec3 = (0.0, 0.0, 0.0)


class ReferenceComponent(StrictModel):
    """One ``[[reference]]`` component (summed with the others)."""

    kind: Literal["constant", "step", "sine", "sawtooth", "ramp"]
    period_s: Pos = 1.0
    delay_s: NonNeg = 0.0
    xyz_m: Vec3 = (0.0, 0.0, 0.0)
    yaw_deg: Finite = 0.0


class LQRSpec(StrictModel):
    """``[controller.lqr]``: LQR weights (diagonals, in the model's state/input order)."""

    preset: Literal["template-full", "crazyflie-outer"] | None = None
    q: tuple[NonNeg, ...] | None = None
    r: tuple[Pos, ...] | None = None
    design: Literal["continuous", "discrete"] | None = None
    """discrete: ZOH model at the loop rate (inner_hz for lqr-full, outer_hz for lqr-outer),
    then discrete Riccati; continuous: CARE. Default: the preset's, else discrete."""

    @model_validator(mode="after")
    def _weights_given(self) -> Self:
        if self.preset is None and (self.q is None or self.r is None):
            raise ValueError("give q and r (diagonal weights) or a preset")
        return self


class ControllerSpec(StrictModel):
    """``[controller]``: kind, gains (cascaded PID and the inner loop of lqr-outer), LQR,
    feedback linearisation (S3)."""

    kind: Literal[
        "cascaded-pid", "lqr-full", "lqr-outer", "feedback-linearization", "lpid", "nlpid"
    ] = "cascaded-pid"
    gains: CascadedPIDGains = Field(default_factory=CascadedPIDGains)
    lqr: LQRSpec | None = None
    fl: FeedbackLinearizationSpec = Field(default_factory=FeedbackLinearizationSpec)
    """``[controller.fl]``, for kind = feedback-linearization (S3 eq. 27–72)."""
    pid: DecoupledPIDSpec = Field(default_factory=DecoupledPIDSpec)
    """``[controller.pid]``, for kind = lpid / nlpid (S0's decoupled PIDs)."""

    @model_validator(mode="after")
    def _lqr_needs_weights(self) -> Self:
        if self.kind.startswith("lqr") and self.lqr is None:
            raise ValueError(
                f"kind = {self.kind!r} needs a [controller.lqr] table (q, r or preset)"
            )
        return self


class GustSpec(StrictModel):
    """One ``[[disturbance.gusts]]``: 1−cos change of the mean wind from v1 to v2 (S3 eq. 13)."""

    t1_s: NonNeg
    t2_s: NonNeg
    v1_m_s: Vec3
    v2_m_s: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if not self.t2_s > self.t1_s:
            raise ValueError(f"t2_s = {self.t2_s:g} must be > t1_s = {self.t1_s:g}")
        return self


class DrydenSpec(StrictModel):
    """``[disturbance.dryden]``: MIL-F-8785C low-altitude turbulence (S3 eq. 14–16)."""

    w20_m_s: NonNeg
    """Wind speed at 20 ft (6 m) [m/s]."""
    altitude_m: Annotated[float, Field(gt=0, le=1000, allow_inf_nan=False)]
    airspeed_m_s: Annotated[float, Field(ge=0.5, le=200, allow_inf_nan=False)] = 1.0
    """V of S3 eq. (14): airspeed relative to the mean wind, held over the run (≥ 0.5 m/s)."""
    form: Literal["standard", "paper"] = "standard"
    """standard: h in feet inside the formulas (MIL-F-8785C); paper: S3's metres as printed."""


class DisturbanceSpec(StrictModel):
    """``[disturbance]``: wind (constant, gusts, Dryden), external force and torque."""

    wind_W_m_s: Vec3 = (0.0, 0.0, 0.0)
    force_W_N: Vec3 = (0.0, 0.0, 0.0)
    torque_B_N_m: Vec3 = (0.0, 0.0, 0.0)
    gusts: tuple[GustSpec, ...] = ()
    dryden: DrydenSpec | None = None

    @model_validator(mode="after")
    def _gusts_in_sequence(self) -> Self:
        for k in range(1, len(self.gusts)):
            if self.gusts[k].t1_s < self.gusts[k - 1].t2_s:
                raise ValueError(
                    f"gusts.{k}: starts at t1_s = {self.gusts[k].t1_s:g} s before gust {k - 1} "
                    f"ends (t2_s = {self.gusts[k - 1].t2_s:g} s); gusts follow each other"
                )
        return self


class FaultSpec(StrictModel):
    """One ``[[faults]]`` event on a rotor (numbered from 1)."""

    rotor: Annotated[int, Field(ge=1)]
    t_s: NonNeg
    kind: Literal["effectiveness", "stuck", "lost"]
    effectiveness: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] | None = None
    """λ of S3 eq. (17), for kind = effectiveness."""
    thrust_N: NonNeg | None = None
    """The thrust a stuck rotor keeps delivering, for kind = stuck."""
    known_to_controller: bool = False
    """True: from t_s the controller allocates on the faulty model (re-allocation)."""

    @model_validator(mode="after")
    def _value_given(self) -> Self:
        if self.known_to_controller and self.kind == "stuck":
            raise ValueError(
                "known_to_controller: re-allocation around a stuck rotor is not supported; "
                "use kind = 'lost' or 'effectiveness', or leave the fault unknown"
            )
        if self.kind == "effectiveness" and self.effectiveness is None:
            raise ValueError("kind = 'effectiveness' needs effectiveness (λ in [0, 1])")
        if self.kind == "stuck" and self.thrust_N is None:
            raise ValueError("kind = 'stuck' needs thrust_N")
        return self


class KalmanSpec(StrictModel):
    """``[sensors.kalman]``: process noise of S2's per-axis point-mass filters."""

    accel_noise_m_s2: Pos = 5.0
    """White-acceleration standard deviation of the position filters [m/s²]."""
    angular_accel_noise_rad_s2: Pos = 50.0
    """White angular-acceleration standard deviation of the Euler-angle filters [rad/s²]."""


class SensorSpec(StrictModel):
    """``[sensors]``: motion capture + gyro with S2's noise levels, and the estimator."""

    enabled: bool = False
    mocap_hz: Pos = 200.0
    gyro_hz: Pos = 500.0
    position_noise_m: NonNegVec3 = (0.005, 0.005, 0.010)
    angle_noise_deg: NonNegVec3 = (0.1, 0.1, 0.2)
    gyro_noise_deg_s: NonNegVec3 = (1.0, 1.0, 1.0)
    use_estimate: bool = True
    """True: the controller reads the Kalman estimate (and the gyro); False: the truth."""
    estimator: Literal["per-axis", "hover-kf"] = "per-axis"
    """per-axis: S2's point-mass filters; hover-kf: full linear KF on the hover model."""
    mocap_delay_s: NonNeg = 0.0
    """Motion-capture delay [s], a whole number of mocap periods (< 32 of them)."""
    gyro_delay_s: NonNeg = 0.0
    """Gyro delay [s], a whole number of gyro periods (< 32 of them)."""
    kalman: KalmanSpec = Field(default_factory=KalmanSpec)

    def delay_samples(self, name: str) -> int:
        rate = self.mocap_hz if name == "mocap" else self.gyro_hz
        delay = self.mocap_delay_s if name == "mocap" else self.gyro_delay_s
        return round(delay * rate)

    @model_validator(mode="after")
    def _whole_delays(self) -> Self:
        for name, rate, delay in (("mocap", self.mocap_hz, self.mocap_delay_s),
                                  ("gyro", self.gyro_hz, self.gyro_delay_s)):  # fmt: skip
            samples = delay * rate
            if abs(samples - round(samples)) > 1e-6 or round(samples) > 31:
                raise ValueError(
                    f"{name}_delay_s = {delay:g} s must be a whole number (0…31) of "
                    f"{name} periods (1/{rate:g} s)"
                )
        return self


class Limits(StrictModel):
    """``[limits]``: when a run counts as diverged (fly-away)."""

    max_distance_m: Pos = 1000.0
    max_body_rate_deg_s: Pos = 36000.0


class Perturbation(StrictModel):
    """``[batch.perturb]``: standard deviations of Gaussian perturbations per run."""

    p_W_m: NonNegVec3 = (0.0, 0.0, 0.0)
    v_W_m_s: NonNegVec3 = (0.0, 0.0, 0.0)
    rpy_deg: NonNegVec3 = (0.0, 0.0, 0.0)
    w_B_deg_s: NonNegVec3 = (0.0, 0.0, 0.0)
    mass_rel: Annotated[float, Field(ge=0, le=0.3, allow_inf_nan=False)] = 0.0
    inertia_rel: Annotated[float, Field(ge=0, le=0.3, allow_inf_nan=False)] = 0.0


class BatchSpec(StrictModel):
    """``[batch]``: how many perturbed copies, how densely to log them, how many to save."""

    size: Annotated[int, Field(ge=1, le=1_000_000)] = 1
    log_hz: Pos = 10.0
    save_runs: Annotated[int, Field(ge=0)] = 10
    perturb: Perturbation = Field(default_factory=Perturbation)


class ChangeSet(StrictModel):
    """One ``[[cases]]`` or ``[[variants]]`` entry: a named set of changes to the scenario.

    ``set`` maps dotted keys to values, e.g. ``"controller.fl.dob" = false`` or a whole
    ``reference`` list; each case × variant is validated like a scenario of its own.
    """

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=60)]
    label: str = ""
    """Legend text (default: the name)."""
    description: str = ""
    set: dict[str, Any] = Field(default_factory=dict)

    @property
    def title(self) -> str:
        return self.label or self.name


class ReportSpec(StrictModel):
    """``[report]``: how a comparison (cases × variants) is summarised."""

    title: str = ""
    windows_s: tuple[tuple[NonNeg, NonNeg], ...] = ()
    """Time windows [t0, t1) [s] of the comparison table; none: the whole run."""
    primary_metric: Literal["rmse_position_m", "iae_m_s", "ise_m2_s", "itae_m_s2"] = (
        "rmse_position_m"
    )
    """The metric the verdict ranks the variants by (per case and window)."""
    assumptions: tuple[str, ...] = ()
    """Every assumption and erratum the reproduction relies on (copied into report.md)."""
    disturbance_plot: bool = False
    """Plot the disturbance observer's estimate next to the true terms (feedback-linearization)."""

    @field_validator("windows_s")
    @classmethod
    def _ordered_windows(
        cls, v: tuple[tuple[float, float], ...]
    ) -> tuple[tuple[float, float], ...]:
        for k, (t0, t1) in enumerate(v):
            if not t1 > t0:
                raise ValueError(f"window {k}: t1 = {t1:g} s must be > t0 = {t0:g} s")
        return v


class Scenario(StrictModel):
    """A complete, validated scenario (see ``docs/scenarios.md``)."""

    name: str = "custom"
    description: str = ""
    duration_s: Pos
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    vehicle: VehicleSpec
    plant: PlantSpec = Field(default_factory=PlantSpec)
    rates: Rates = Field(default_factory=Rates)
    initial: InitialState = Field(default_factory=InitialState)
    reference: tuple[ReferenceComponent, ...] = ()
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    disturbance: DisturbanceSpec = Field(default_factory=DisturbanceSpec)
    faults: tuple[FaultSpec, ...] = ()
    sensors: SensorSpec = Field(default_factory=SensorSpec)
    limits: Limits = Field(default_factory=Limits)
    batch: BatchSpec = Field(default_factory=BatchSpec)
    cases: tuple[ChangeSet, ...] = ()
    """A comparison's cases (e.g. trajectories); each is run with every variant."""
    variants: tuple[ChangeSet, ...] = ()
    """A comparison's variants (e.g. controllers); ``rotorlab run`` then writes comparison.*."""
    report: ReportSpec = Field(default_factory=ReportSpec)

    @field_validator("duration_s")
    @classmethod
    def _duration(cls, v: float) -> float:
        if v > 1e6:
            raise ValueError(f"duration_s = {v:g} s exceeds the bound 1e6 s")
        return v

    @model_validator(mode="after")
    def _one_known_fault_time(self) -> Self:
        times = {f.t_s for f in self.faults if f.known_to_controller}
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
        for name in ("mocap_hz", "gyro_hz"):
            rate = getattr(self.sensors, name)
            ratio = self.rates.physics_hz / rate
            if ratio < 1.0 - RATE_TOL or abs(ratio - round(ratio)) > RATE_TOL * ratio:
                raise ValueError(
                    f"sensors.{name}: physics_hz / {name} = {self.rates.physics_hz:g} / "
                    f"{rate:g} = {ratio:.6g} is not an integer ≥ 1"
                )
        if self.batch.size > 1:
            ratio = self.rates.physics_hz / self.batch.log_hz
            if abs(ratio - round(ratio)) > RATE_TOL * ratio or ratio < 1.0 - RATE_TOL:
                raise ValueError(
                    f"batch.log_hz: physics_hz / log_hz = {ratio:.6g} is not an integer ≥ 1"
                )
        return self

    @model_validator(mode="after")
    def _comparison_runs_valid(self) -> Self:
        for what, sets in (("cases", self.cases), ("variants", self.variants)):
            names = [c.name for c in sets]
            if len(set(names)) != len(names):
                raise ValueError(f"{what}: names must be unique, got {names}")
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
        for key in ("cases", "variants", "report"):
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
        """A validated copy with top-level or dotted changes, e.g. ``{"batch.size": 100}``."""
        data = self.model_dump(mode="python")
        for key, value in changes.items():
            target = data
            parts = key.split(".")
            for p in parts[:-1]:
                target = target.setdefault(p, {})
            target[parts[-1]] = value
        return scenario_from_dict(data, origin=self.name)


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


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name or a user's TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        builtin = SCENARIO_DIR / f"{name_or_path}.toml"
        if not builtin.exists():
            raise ScenarioError(
                f"no scenario file or built-in scenario named {str(name_or_path)!r}; "
                f"built-in: {', '.join(list_builtin())}"
            )
        path = builtin
    scn = scenario_from_dict(read_toml(path, ScenarioError), origin=str(path))
    if scn.vehicle.file is not None and not Path(scn.vehicle.file).is_absolute():
        spec = scn.vehicle.model_copy(update={"file": str(path.parent / scn.vehicle.file)})
        scn = scn.model_copy(update={"vehicle": spec})
    return scn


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
