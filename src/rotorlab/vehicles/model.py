"""Validated, frozen N-rotor vehicle parameters.

A :class:`Vehicle` holds what the documents call the vehicle: mass, full 3×3 inertia, and N
rotors as columns (body position, torque-to-thrust ratio with the spin sign, thrust limits),
plus optional rotor-speed constants (thrust coefficient b, drag-torque coefficient d, rotor
inertia) and the motor time constant used by later blocks. Derived quantities (``M_layout``,
the inverse inertia, the hover thrust) are computed, never stored.

Rotor layout → ``M_layout = [1 … 1; y_i; −x_i; c_i]`` (Beuchat S2 eq. 2.17).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Annotated, Any, Literal, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from rotorlab._io import read_toml
from rotorlab.conventions import GRAVITY_M_S2

FloatArray = NDArray[np.float64]

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]

_INERTIA_SYM_RTOL = 1e-9
"""Relative tolerance of the symmetry check of J (round-off of hand-typed tables)."""
_TRIANGLE_RTOL = 1e-9
_C_RTOL = 1e-6
"""Relative tolerance of |c_i| = d/b (presets print c to 6+ significant digits)."""


MASS_MIN_KG, MASS_MAX_KG = 1e-6, 1e4
"""The bounds of a vehicle's mass [kg], the same in a vehicle file and in a campaign's
dispersion of ``vehicle.mass_kg`` (a milligram to ten tonnes)."""


class InertiaWarning(UserWarning):
    """A vehicle's inertia breaks the triangle inequality and was accepted (inertia_check)."""


"""Principal moments must satisfy I_a + I_b ≥ I_c up to this relative round-off."""


class StrictModel(BaseModel):
    """Frozen pydantic base: unknown keys are refused, floats must be finite."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        allow_inf_nan=False,
        strict=False,
        use_attribute_docstrings=True,  # a field's docstring is its description (docs)
    )

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_for_numbers(cls, v: Any, info: ValidationInfo) -> Any:
        """true/false where a number is expected is refused (pydantic would read 1.0/0.0)."""
        if info.field_name is None or not _has_bool(v):
            return v
        ann = str(cls.model_fields[info.field_name].annotation)
        if "bool" not in ann and "Any" not in ann:
            raise ValueError("expected a number, got a boolean (true/false)")
        return v


def _has_bool(v: Any) -> bool:
    if isinstance(v, bool):
        return True
    return isinstance(v, list | tuple) and any(_has_bool(x) for x in v)


def _broadcast(name: str, value: Any, n: int) -> tuple[float, ...]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return tuple(float(value) for _ in range(n))
    if not isinstance(value, list | tuple) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise ValueError(
            f"{name}: must be a number or a list of {n} numbers (one per rotor), got {value!r}"
        )
    vals = tuple(float(v) for v in value)
    if len(vals) != n:
        raise ValueError(f"{name} has {len(vals)} entries, expected {n} (one per rotor)")
    return vals


class Vehicle(StrictModel):
    """An N-rotor vehicle (N ≥ 4), all values SI.

    Parameters
    ----------
    name : str
        Identifier (preset name or the user's own).
    mass_kg : float
        Total mass m [kg], > 0.
    inertia_kg_m2 : 3×3 nested sequence
        Full inertia J about the centre of gravity in body axes [kg m²]; symmetric positive
        definite, principal moments satisfying the triangle inequality.
    rotor_x_m, rotor_y_m : sequence of float, length N
        Rotor positions (x_i, y_i) in the body frame [m].
    rotor_c_m : sequence of float, length N
        Torque-to-thrust ratios c_i [m]; the sign is the spin (S2 §2.2, τ_i = c_i f_i).
    thrust_min_N, thrust_max_N : float or sequence, length N
        Per-rotor thrust limits [N], min < max; min ≥ 0 for a real rotor. A negative
        minimum (a rotor that pulls: reversible rotors, an idealisation such as Lee et al.
        2010's thrust f ∈ ℝ) only with ``motor_model = "thrust"``.
    motor_tau_s : float or sequence
        First-order motor (thrust) time constant [s]; 0 means the thrust follows the command
        instantly (S2's model, which has no motor dynamics).
    rotor_b_N_s2, rotor_d_N_m_s2 : float, optional
        Rotor-speed constants f = bΩ², τ = dΩ² (S0 eq. 2, S3 eq. 8); later issues use them.
    rotor_inertia_kg_m2 : float, optional
        Rotor inertia J_r (S0) / I_p (S3) for the gyroscopic terms.
    rotor_radius_m : float, optional
        Propeller radius r_p [m]: the downwash models and the default collision sphere of
        several vehicles in one world (``[interactions]``) read it.
    thrust_map_N : 3 floats, optional
        Command-to-thrust polynomial F = c0 + c1 cmd + c2 cmd² [N] of an integer motor
        command 0…``thrust_map_cmd_max`` (the Crazyflie's, docs/sources.md), for
        ``motor_model = "thrust-command"``.
    motor_model : str
        The actuator kind (a registered one, ``rotorlab list``; the actuator's builder checks
        the fields it needs). Built in:
        ``thrust``: first-order lag on thrust (S2, no rotor speeds); ``rotor-speed``: motors
        with a first-order lag on the rotor speed Ω, f = bΩ², speed limits, and gyroscopic
        torque from J_r (S0 eq. 2, 6–7; S3 eq. 6–8). Needs ``rotor_b_N_s2``.
        ``thrust-command``: the thrust lag, with each command first turned into the nearest
        integer motor command of ``thrust_map_N`` (clipped to 0…cmd_max) and back — the
        quantisation of the Crazyflie's motor interface.
    omega_min_rad_s, omega_max_rad_s : float or sequence, optional
        Rotor-speed limits [rad/s]; default √(f_min/b), √(f_max/b).
    gravity_m_s2 : float
        Gravity g [m/s²] (S2, S3 use 9.81).
    body_drag_N_s2_m2 : 3 floats
        Body drag coefficients c_d,(x,y,z) of S2 eq. (2.4) [N s²/m²], ≥ 0; 0 = no drag.
    drag_areas_m2 : 3 floats
        Projected areas (A_u, A_v, A_w) on the planes perpendicular to the body axes [m²] for
        the inertial-axis drag of S3 eq. (9)–(11); 0 = no such drag.
    drag_coefficients : 3 floats
        (C_dx, C_dy, C_dz) of S3 eq. (9) along the inertial axes (dimensionless).
    air_density_kg_m3 : float
        ρ of S3 eq. (9) [kg/m³].
    """

    name: str = "custom"
    """Identifier (preset name or the user's own)."""
    description: str = ""
    """Free text."""
    source: str = ""
    """Where the values come from (document and table)."""
    mass_kg: Annotated[float, Field(ge=MASS_MIN_KG, le=MASS_MAX_KG, allow_inf_nan=False)]
    inertia_kg_m2: tuple[
        tuple[FiniteFloat, FiniteFloat, FiniteFloat],
        tuple[FiniteFloat, FiniteFloat, FiniteFloat],
        tuple[FiniteFloat, FiniteFloat, FiniteFloat],
    ]
    rotor_x_m: tuple[FiniteFloat, ...]
    rotor_y_m: tuple[FiniteFloat, ...]
    rotor_c_m: tuple[FiniteFloat, ...]
    thrust_min_N: tuple[FiniteFloat, ...] = Field(
        json_schema_extra={"doc_default": "`0.0` for every rotor", "doc_type": "number or list"}
    )
    thrust_max_N: tuple[PositiveFloat, ...] = Field(
        json_schema_extra={"doc_type": "number or list (one per rotor)"}
    )
    motor_tau_s: tuple[NonNegFloat, ...] = Field(
        json_schema_extra={"doc_default": "`0.0` for every rotor", "doc_type": "number or list"}
    )
    rotor_b_N_s2: PositiveFloat | None = None
    rotor_d_N_m_s2: PositiveFloat | None = None
    rotor_inertia_kg_m2: PositiveFloat | None = None
    rotor_radius_m: PositiveFloat | None = None
    motor_model: Annotated[str, Field(min_length=1)] = "thrust"
    thrust_map_N: tuple[FiniteFloat, FiniteFloat, FiniteFloat] | None = None
    thrust_map_cmd_max: PositiveFloat = 65535.0
    """Largest integer motor command of thrust_map_N (the Crazyflie's 65535)."""
    omega_min_rad_s: tuple[NonNegFloat, ...] | None = None
    omega_max_rad_s: tuple[PositiveFloat, ...] | None = None
    gravity_m_s2: PositiveFloat = GRAVITY_M_S2
    body_drag_N_s2_m2: tuple[NonNegFloat, NonNegFloat, NonNegFloat] = (0.0, 0.0, 0.0)
    drag_areas_m2: tuple[NonNegFloat, NonNegFloat, NonNegFloat] = (0.0, 0.0, 0.0)
    drag_coefficients: tuple[NonNegFloat, NonNegFloat, NonNegFloat] = (0.0, 0.0, 0.0)
    air_density_kg_m3: PositiveFloat = 1.2
    rotor_drag_kg_rad: NonNegFloat = 0.0
    """k_d: each rotor's drag (H-force) in its plane, −Ω_i k_d v_i,xy [N per (rad/s · m/s)]
    (RotorPy's lumped rotor aerodynamics; 0: off)."""
    induced_inflow_kg_rad: NonNegFloat = 0.0
    """k_z: the induced-inflow force along each rotor's axis, −Ω_i k_z v_i,z [N per
    (rad/s · m/s)]."""
    translational_lift_kg_m: NonNegFloat = 0.0
    """k_h: the translational lift, k_h (v_i,x² + v_i,y²) added to each rotor's thrust
    [N/(m/s)²]."""
    flapping_kg_m_rad: NonNegFloat = 0.0
    """k_flap: the blade-flapping moment −k_flap Ω_i (v_i × e₃) at each hub [N m per
    (rad/s · m/s)]."""
    parasitic_drag_kg_m: tuple[NonNegFloat, NonNegFloat, NonNegFloat] = (0.0, 0.0, 0.0)
    """c_D (body x, y, z): the frame's drag −|v_B| diag(c_D) v_B at the centre of mass
    [N/(m/s)²] (RotorPy's form; S2's per-axis body drag is ``body_drag_N_s2_m2``)."""
    rotor_acceleration_torque: bool = False
    """On: the reaction of each rotor's acceleration about its axis, J_r Σ sign(c_i) Ω̇_i
    along z_B (needs ``rotor_inertia_kg_m2`` and the rotor-speed motor with a lag)."""
    inertia_check: Literal["strict", "warn"] = "strict"
    """strict: refuse an inertia whose principal moments break the triangle inequality;
    warn: accept it with an :class:`InertiaWarning` (for published vehicles that break it
    slightly) and record the violation in the result (``inertia_violation``)."""

    @model_validator(mode="before")
    @classmethod
    def _broadcast_scalars(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "rotor_x_m" not in data:
            return data
        xs = data["rotor_x_m"]
        if isinstance(xs, int | float):
            raise ValueError("rotor_x_m must be a list with one entry per rotor")
        lens = {
            k: len(data[k])
            for k in ("rotor_x_m", "rotor_y_m", "rotor_c_m")
            if isinstance(data.get(k), list | tuple)
        }
        if len(set(lens.values())) > 1:  # the layout lists disagree: name the odd one out
            counts = sorted(lens.values(), key=list(lens.values()).count)
            odd = [k for k, v in lens.items() if v == counts[0]]
            rest = ", ".join(f"{k} {v}" for k, v in lens.items() if k not in odd)
            raise ValueError(
                f"{' and '.join(odd)} ha{'s' if len(odd) == 1 else 've'} {counts[0]} entries, "
                f"but {rest} (one entry per rotor in each)"
            )
        n = len(xs)
        out = dict(data)
        for key, default in (("thrust_min_N", 0.0), ("motor_tau_s", 0.0)):
            out[key] = _broadcast(key, out.get(key, default), n)
        if "thrust_max_N" in out:
            out["thrust_max_N"] = _broadcast("thrust_max_N", out["thrust_max_N"], n)
        for key in ("omega_min_rad_s", "omega_max_rad_s"):
            if out.get(key) is not None:
                out[key] = _broadcast(key, out[key], n)
        return out

    @field_validator("rotor_x_m")
    @classmethod
    def _at_least_four(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) < 4:
            raise ValueError(
                f"a vehicle needs at least 4 rotors to control thrust and three torques "
                f"independently; got {len(v)}"
            )
        return v

    @model_validator(mode="after")
    def _check_physics(self) -> Self:
        n = len(self.rotor_x_m)
        for key in ("rotor_y_m", "rotor_c_m", "thrust_min_N", "thrust_max_N", "motor_tau_s"):
            if len(getattr(self, key)) != n:
                raise ValueError(
                    f"{key} has {len(getattr(self, key))} entries, expected {n} (one per rotor)"
                )
        if min(self.thrust_min_N) < 0.0 and (
            self.motor_model != "thrust" or self.thrust_map_N is not None
        ):
            raise ValueError(
                f"thrust_min_N = {min(self.thrust_min_N):g} N: a rotor that pulls (reversible "
                "rotors, an idealisation such as Lee et al. 2010's f ∈ ℝ) needs motor_model = "
                "'thrust' without a thrust_map_N"
            )
        for i, (lo, hi) in enumerate(zip(self.thrust_min_N, self.thrust_max_N)):
            if not lo < hi:
                raise ValueError(
                    f"rotor {i + 1}: thrust_min_N = {lo} must be < thrust_max_N = {hi}"
                )
        if self.thrust_map_N is not None:
            _c0, c1, c2 = self.thrust_map_N
            if c1 <= 0.0 or c2 < 0.0:
                raise ValueError("thrust_map_N: needs c1 > 0 and c2 ≥ 0 (a rising map)")
        wmin, wmax = self.rotor_speed_limits_rad_s
        for i in range(n):
            if not wmin[i] < wmax[i]:
                raise ValueError(
                    f"rotor {i + 1}: omega_min_rad_s = {wmin[i]:g} must be < omega_max_rad_s "
                    f"= {wmax[i]:g}"
                )
        J = np.array(self.inertia_kg_m2, dtype=float)
        scale = float(np.max(np.abs(J)))
        if not np.allclose(J, J.T, rtol=0.0, atol=_INERTIA_SYM_RTOL * scale):
            raise ValueError("inertia_kg_m2 must be symmetric (J = Jᵀ)")
        eig = np.linalg.eigvalsh(J)
        if eig[0] <= 0.0:
            raise ValueError(
                f"inertia_kg_m2 must be positive definite; smallest eigenvalue {eig[0]:.3g}"
            )
        violation = self.inertia_violation
        if violation and self.inertia_check == "strict":
            raise ValueError(
                f"inertia_kg_m2 violates the triangle inequality of principal moments: "
                f"{violation} (set inertia_check = 'warn' to fly a published vehicle that "
                "breaks it slightly)"
            )
        if violation:
            warnings.warn(f"{self.name}: {violation}", InertiaWarning, stacklevel=2)
        if self.rotor_d_N_m_s2 is not None:
            if self.rotor_b_N_s2 is None:
                raise ValueError("rotor_d_N_m_s2 needs rotor_b_N_s2 (c_i = ±d/b)")
            c = self.rotor_d_N_m_s2 / self.rotor_b_N_s2
            for i, ci in enumerate(self.rotor_c_m):
                if abs(abs(ci) - c) > _C_RTOL * c:
                    raise ValueError(
                        f"rotor {i + 1}: rotor_c_m = {ci:.6g} disagrees with rotor_d_N_m_s2 / "
                        f"rotor_b_N_s2 "
                        f"= {c:.6g} m (|c_i| = d/b, the sign gives the spin); give consistent "
                        "values or leave rotor_d_N_m_s2 out"
                    )
        if self.rotor_aero and self.rotor_b_N_s2 is None:
            raise ValueError(
                "rotor aerodynamics (rotor_drag_kg_rad, induced_inflow_kg_rad, "
                "translational_lift_kg_m, flapping_kg_m_rad) need rotor_b_N_s2: the rotor "
                "speeds Ω_i = √(f_i / b)"
            )
        if self.rotor_acceleration_torque and (
            self.rotor_inertia_kg_m2 is None or self.motor_model != "rotor-speed"
        ):
            raise ValueError(
                "rotor_acceleration_torque: needs rotor_inertia_kg_m2 and motor_model = "
                "'rotor-speed' (the motor's Ω̇)"
            )
        rank = int(np.linalg.matrix_rank(self.M_layout))
        if rank < 4:
            raise ValueError(
                f"rotor layout gives an allocation matrix M_layout of rank {rank} < 4: "
                "thrust and the three torques cannot be set independently"
            )
        return self

    # ------------------------------------------------------------------ derived quantities
    @property
    def inertia_violation(self) -> str:
        """How the principal moments break I1 + I2 ≥ I3 ("" if they do not)."""
        i1, i2, i3 = np.linalg.eigvalsh(np.array(self.inertia_kg_m2, dtype=float))
        if i1 + i2 < i3 * (1.0 - _TRIANGLE_RTOL):
            return (
                f"I1 + I2 = {i1 + i2:.4g} < I3 = {i3:.4g} kg m² "
                f"(by {100.0 * (i3 - i1 - i2) / i3:.2g} %)"
            )
        return ""

    @property
    def rotor_aero(self) -> bool:
        """Whether any of the rotor-aerodynamic coefficients is non-zero."""
        return (
            self.rotor_drag_kg_rad > 0.0
            or self.induced_inflow_kg_rad > 0.0
            or self.translational_lift_kg_m > 0.0
            or self.flapping_kg_m_rad > 0.0
        )

    @property
    def n_rotors(self) -> int:
        """Number of rotors N."""
        return len(self.rotor_x_m)

    @property
    def J(self) -> FloatArray:
        """Inertia matrix J [kg m²], (3, 3)."""
        return np.array(self.inertia_kg_m2, dtype=float)

    @property
    def J_inv(self) -> FloatArray:
        """J⁻¹ [1/(kg m²)], (3, 3)."""
        return np.asarray(np.linalg.inv(self.J), dtype=np.float64)

    @property
    def M_layout(self) -> FloatArray:
        """Actuator map (4, N): rows [1…1; y_i; −x_i; c_i] — S2 eq. (2.17)."""
        n = len(self.rotor_x_m)
        return np.vstack(
            [
                np.ones(n),
                np.asarray(self.rotor_y_m, dtype=float),
                -np.asarray(self.rotor_x_m, dtype=float),
                np.asarray(self.rotor_c_m, dtype=float),
            ]
        )

    @property
    def rotor_speed_limits_rad_s(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(Ω_min, Ω_max) per rotor: given, else √(f_min/b), √(f_max/b) (0, 1 without b)."""
        n = len(self.rotor_x_m)
        b = self.rotor_b_N_s2
        if self.omega_min_rad_s is not None:
            wmin = self.omega_min_rad_s
        else:
            wmin = tuple(math.sqrt(max(f, 0.0) / b) if b else 0.0 for f in self.thrust_min_N)
        if self.omega_max_rad_s is not None:
            wmax = self.omega_max_rad_s
        else:
            wmax = tuple(math.sqrt(f / b) if b else 1.0 for f in self.thrust_max_N)
        for name, vals in (("omega_min_rad_s", wmin), ("omega_max_rad_s", wmax)):
            if len(vals) != n:
                raise ValueError(f"{name} has {len(vals)} entries, expected {n} (one per rotor)")
        return tuple(wmin), tuple(wmax)

    @property
    def weight_N(self) -> float:
        """m g [N]."""
        return self.mass_kg * self.gravity_m_s2

    @property
    def has_motor_lag(self) -> bool:
        """True when any rotor has a motor time constant > 0."""
        return any(t > 0.0 for t in self.motor_tau_s)

    def replace(self, **changes: Any) -> Vehicle:
        """A validated copy with ``changes`` applied (the original stays untouched)."""
        data = self.model_dump()
        data.update(changes)
        return Vehicle.model_validate(data)

    def to_toml_dict(self) -> dict[str, Any]:
        """Plain mapping for TOML output (None values dropped)."""
        d = self.model_dump()
        return {k: _listify(v) for k, v in d.items() if v is not None}


def _listify(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return [_listify(x) for x in v]
    return v


PRESET_DIR = Path(__file__).parent / "presets"


def list_presets() -> list[str]:
    """Names of the vehicle presets shipped as data files."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def _from_mapping(data: dict[str, Any], origin: str) -> Vehicle:
    try:
        return Vehicle.model_validate(data)
    except ValidationError as exc:
        raise VehicleError(f"{origin}: {format_validation_error(exc)}") from None


class VehicleError(ValueError):
    """A vehicle definition was refused; the message names the field and the bound."""


def format_validation_error(exc: ValidationError, prefix: str = "") -> str:
    """One readable line per problem: ``field.path: message``."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"] if p != "__root__")
        loc = f"{prefix}.{loc}" if prefix and loc else (prefix or loc)
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        parts.append(f"{loc}: {msg}" if loc else msg)
    return "; ".join(parts)


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load a preset by name (``rotorlab list``) or a user's vehicle TOML file."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return _from_mapping(read_toml(path, VehicleError), str(path))
    preset = PRESET_DIR / f"{name_or_path}.toml"
    if not preset.exists():
        raise VehicleError(
            f"unknown vehicle preset {str(name_or_path)!r}; presets: {', '.join(list_presets())}"
        )
    return _from_mapping(read_toml(preset, VehicleError), f"preset {name_or_path}")


def vehicle_from_dict(data: dict[str, Any], origin: str = "vehicle") -> Vehicle:
    """Validate a mapping (e.g. an inline ``[vehicle]`` table) as a :class:`Vehicle`."""
    return _from_mapping(data, origin)


def regular_layout(
    n: int, arm_m: float, c_m: float, *, first_angle_rad: float = math.pi / 4
) -> tuple[list[float], list[float], list[float]]:
    """Rotor positions on a circle with alternating spin, for X-configurations.

    Rotor k sits at angle ``first_angle + 2πk/n`` (counter-clockwise from +x_B) and
    c_k = (−1)^k · c_m. Returns (x, y, c) lists.
    """
    angles = [first_angle_rad + 2.0 * math.pi * k / n for k in range(n)]
    x = [arm_m * math.cos(a) for a in angles]
    y = [arm_m * math.sin(a) for a in angles]
    c = [c_m * (-1.0) ** k for k in range(n)]
    return x, y, c
