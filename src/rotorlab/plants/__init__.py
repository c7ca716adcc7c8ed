"""Plants: equations of motion as kernels, ``xdot = f(t, x, u, d, p)``.

Each plant is a :class:`PlantModel` bundle of four kernels with fixed signatures:

* ``deriv(t, x, f, d, vp, xdot)`` — state derivative; ``f`` (N + 1) the per-rotor thrusts [N]
  then the rotors' angular momentum [N m s] (0 from a thrust model; the rotor count is
  ``f.shape[0] − 1``), ``d`` the disturbance vector (9), ``vp`` the packed vehicle
  (:mod:`rotorlab.vehicles.kernel`).
* ``project(x)`` — in-place projection after an integrator step (quaternion renormalisation).
* ``check(x, vp) -> int`` — 0, or a :mod:`rotorlab.status` code that stops the run.
* ``output(x, y)`` — the 12-entry measurement vector every controller reads.

Built in: ``rigid-body`` (quaternion, the truth plant), ``euler`` (Beuchat S2 eq. 2.15), and
the literal paper models ``malkow`` (S0 eq. 11) and ``aboudonia`` (S3 eq. 5, 7, 2).
To add your own, copy ``docs/templates/plant_template.py``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab import conventions
from rotorlab.blocks import Block, BuildContext, Dispersible, plants
from rotorlab.math.rotations import euler_from_quat, quat_from_euler, t_inv_matrix
from rotorlab.plants import euler_model, paper_models, rigid_body
from rotorlab.vehicles.model import MASS_MAX_KG, MASS_MIN_KG


@dataclass(frozen=True)
class PlantModel:
    """A plant: its kernels, state names and how to build a state from physical values."""

    name: str
    state_names: tuple[str, ...]
    deriv: Any
    project: Any
    check: Any
    output: Any
    make_state: Callable[..., NDArray[np.float64]]
    description: str = ""
    wind_acts: Callable[[Any], bool] | None = None
    """Whether wind (the disturbance's air velocity) reaches the given vehicle through this
    plant's drag terms; None: always (a plant that does not say). Used to warn of wind that
    cannot act."""
    specialise: Callable[[NDArray[np.float64]], Mapping[str, Any]] | None = None
    """Kernels to bind in place of some of the above for runs whose packed vehicle
    parameters are the given rows (:attr:`rotorlab.blocks.Block.specialise`)."""

    @property
    def n_states(self) -> int:
        return len(self.state_names)


def _rigid_state(p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None) -> NDArray[np.float64]:
    x = np.zeros(rigid_body.N_STATES)
    x[0:3] = p_W
    x[3:6] = v_W
    if q_WB is not None:
        q = np.asarray(q_WB, dtype=float)
        x[6:10] = q / np.linalg.norm(q)
    else:
        x[6:10] = quat_from_euler(np.asarray(rpy, dtype=float))
    x[10:13] = w_B
    return x


def _angles(rpy: Any, q_WB: Any) -> NDArray[np.float64]:
    """Euler angles z-y'-x'' of the attitude given as angles or as a quaternion [w, x, y, z]."""
    if q_WB is None:
        return np.asarray(rpy, dtype=float)
    q = np.asarray(q_WB, dtype=float)
    return np.asarray(euler_from_quat(q / np.linalg.norm(q)), dtype=float)


def _euler_state(p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None) -> NDArray[np.float64]:
    rpy = _angles(rpy, q_WB)
    x = np.zeros(euler_model.N_STATES)
    x[0:3] = p_W
    x[3:6] = v_W
    x[6:9] = rpy
    x[9:12] = t_inv_matrix(np.asarray(rpy, dtype=float)) @ np.asarray(w_B, dtype=float)
    return x


def _body_drag(v: Any) -> bool:
    return any(c > 0.0 for c in v.body_drag_N_s2_m2)


def _s3_drag(v: Any) -> bool:
    return any(a * c > 0.0 for a, c in zip(v.drag_areas_m2, v.drag_coefficients))


def _rigid_drag(v: Any) -> bool:
    return _body_drag(v) or _s3_drag(v)


def _no_drag(v: Any) -> bool:
    return False  # S0's model has no aerodynamic drag


RIGID_BODY = PlantModel(
    name="rigid-body",
    state_names=conventions.RIGID_BODY_STATES,
    deriv=rigid_body.deriv,
    project=rigid_body.project,
    check=rigid_body.check,
    output=rigid_body.output,
    make_state=_rigid_state,
    wind_acts=_rigid_drag,
    specialise=rigid_body.specialise,
    description="quaternion rigid body with full inertia (the truth plant)",
)
EULER = PlantModel(
    name="euler",
    state_names=conventions.EULER_STATES,
    deriv=euler_model.deriv,
    project=euler_model.project,
    check=euler_model.check,
    output=euler_model.output,
    make_state=_euler_state,
    wind_acts=_body_drag,
    description="Beuchat S2 eq. (2.15): Euler angles z-y'-x'', stops at pitch ±90°",
)


def _malkow_state(p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None) -> NDArray[np.float64]:
    rpy = _angles(rpy, q_WB)
    x = np.zeros(12)
    x[0::2][:3] = p_W
    x[1::2][:3] = v_W
    x[6:12:2] = rpy
    x[7:12:2] = w_B  # S0: Euler rates identified with body rates
    return x


def _aboudonia_state(
    p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None
) -> NDArray[np.float64]:
    rpy = _angles(rpy, q_WB)
    x = np.zeros(12)
    x[0:3], x[3:6], x[6:9], x[9:12] = p_W, v_W, rpy, w_B
    return x


MALKOW = PlantModel(
    name="malkow",
    state_names=paper_models.MALKOW_STATES,
    deriv=paper_models.malkow_deriv,
    project=paper_models.malkow_project,
    check=paper_models.malkow_check,
    output=paper_models.malkow_output,
    make_state=_malkow_state,
    wind_acts=_no_drag,
    description="Malkow S0 eq. (11), literal (Euler rates = body rates, diagonal J)",
)
ABOUDONIA = PlantModel(
    name="aboudonia",
    state_names=paper_models.ABOUDONIA_STATES,
    deriv=paper_models.aboudonia_deriv,
    project=paper_models.aboudonia_project,
    check=paper_models.aboudonia_check,
    output=paper_models.aboudonia_output,
    make_state=_aboudonia_state,
    wind_acts=_s3_drag,
    description="Aboudonia S3 eq. (5), (7), (2), literal (its own XYZ/mirror conventions)",
)

PLANTS: dict[str, PlantModel] = {p.name: p for p in (RIGID_BODY, EULER, MALKOW, ABOUDONIA)}


def _shift_com(data: dict[str, Any], offset: Any) -> None:
    """A centre-of-mass offset (dx, dy) [m] in the body frame moves every rotor arm by
    (−dx, −dy) about the new centre of mass (the inertia about it is left unchanged, a
    second-order effect — stated in docs/campaigns.md)."""
    veh = data["vehicle"]
    veh["rotor_x_m"] = [x - offset[0] for x in veh["rotor_x_m"]]
    veh["rotor_y_m"] = [y - offset[1] for y in veh["rotor_y_m"]]


VEHICLE_DISPERSIBLE = (
    Dispersible("vehicle.mass_kg", "kg", MASS_MIN_KG, MASS_MAX_KG, description="mass m"),
    Dispersible("vehicle.inertia_kg_m2", "kg m²", -1e3, 1e3, joint=True,
                description="inertia J (one draw scales the whole matrix)"),
    Dispersible("vehicle.com_offset_m", "m", -1.0, 1.0, default=(0.0, 0.0), apply=_shift_com,
                description="centre-of-mass offset (dx, dy) in the body frame"),
    Dispersible("vehicle.body_drag_N_s2_m2", "N s²/m²", 0.0, 1e3, description="body drag"),
    Dispersible("initial.p_W_m", "m", -1e5, 1e5, description="initial position"),
    Dispersible("initial.v_W_m_s", "m/s", -1e3, 1e3, description="initial velocity"),
    Dispersible("initial.rpy_deg", "deg", -180.0, 180.0, description="initial roll, pitch, yaw"),
    Dispersible("initial.w_B_deg_s", "deg/s", -1e4, 1e4, description="initial body rates"),
)  # fmt: skip
"""What every plant lets a campaign disperse: the rigid body's parameters and its start."""


def plant_block(model: PlantModel) -> Block:
    """A :class:`PlantModel` as a plant block (how a user's plant module registers too)."""
    return Block(
        kernels={
            "deriv": model.deriv,
            "project": model.project,
            "check": model.check,
            "output": model.output,
        },
        state_names=model.state_names,
        make_state=model.make_state,
        specialise=model.specialise,
        dispersible=VEHICLE_DISPERSIBLE,
        info={
            "description": model.description,
            "wind_acts": model.wind_acts,
            **({"q_WB_state": (6, 10)} if model.name == "rigid-body" else {}),
        },
    )


def _register(model: PlantModel) -> None:
    @plants.register(model.name, description=model.description)
    def _build(spec: object, ctx: BuildContext) -> Block:
        return plant_block(model)


for _model in PLANTS.values():
    _register(_model)


def get_plant(name: str) -> PlantModel:
    """The plant registered under ``name``."""
    try:
        return PLANTS[name]
    except KeyError:
        raise ValueError(
            f"unknown plant model {name!r}; choose one of {', '.join(PLANTS)}"
        ) from None


__all__ = [
    "ABOUDONIA",
    "EULER",
    "MALKOW",
    "PLANTS",
    "RIGID_BODY",
    "PlantModel",
    "get_plant",
    "plant_block",
]
