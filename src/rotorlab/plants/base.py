"""What every plant shares: the :class:`PlantModel` bundle, how it becomes a block, and the
parameters every plant lets a campaign disperse. Each plant module defines its model and
registers it (:func:`register_plant`)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.blocks import Block, BuildContext, Dispersible, plants
from rotorlab.math.rotations import euler_from_quat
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
    measurement: tuple[str, ...] = ()
    """The names of the entries ``output`` writes when it writes more than the 12 of
    :data:`rotorlab.conventions.MEASUREMENT` (those first; empty: just the 12)."""
    q_WB_slice: tuple[int, int] | None = None
    """Where the state holds the attitude quaternion (:attr:`rotorlab.blocks.Block.q_WB_slice`)."""
    pv_state: bool = False
    """The state starts with p_W, v_W and ``output`` copies them (:attr:`Block.pv_state`)."""

    @property
    def n_states(self) -> int:
        return len(self.state_names)


def angles_of(rpy: Any, q_WB: Any) -> NDArray[np.float64]:
    """Euler angles z-y'-x'' of the attitude given as angles or as a quaternion [w, x, y, z]."""
    if q_WB is None:
        return np.asarray(rpy, dtype=float)
    q = np.asarray(q_WB, dtype=float)
    return np.asarray(euler_from_quat(q / np.linalg.norm(q)), dtype=float)


def _shift_com(data: dict[str, Any], offset: Any) -> None:
    """A centre-of-mass offset (dx, dy) [m] in the body frame moves every rotor arm by
    (−dx, −dy) about the new centre of mass (the inertia about it is left unchanged, a
    second-order effect — stated in docs/campaigns.md)."""
    veh = data["vehicle"]
    veh["rotor_x_m"] = [x - offset[0] for x in veh["rotor_x_m"]]
    veh["rotor_y_m"] = [y - offset[1] for y in veh["rotor_y_m"]]


VEHICLE_DISPERSIBLE = (
    Dispersible("vehicle.mass_kg", "kg", MASS_MIN_KG, MASS_MAX_KG, description="mass m"),
    Dispersible(
        "vehicle.inertia_kg_m2",
        "kg m²",
        -1e3,
        1e3,
        joint=True,
        description="inertia J (one draw scales the whole matrix)",
    ),
    Dispersible(
        "vehicle.com_offset_m",
        "m",
        -1.0,
        1.0,
        default=(0.0, 0.0),
        apply=_shift_com,
        description="centre-of-mass offset (dx, dy) in the body frame",
    ),
    Dispersible("vehicle.body_drag_N_s2_m2", "N s²/m²", 0.0, 1e3, description="body drag"),
    Dispersible("initial.p_W_m", "m", -1e5, 1e5, description="initial position"),
    Dispersible("initial.v_W_m_s", "m/s", -1e3, 1e3, description="initial velocity"),
    Dispersible("initial.rpy_deg", "deg", -180.0, 180.0, description="initial roll, pitch, yaw"),
    Dispersible("initial.w_B_deg_s", "deg/s", -1e4, 1e4, description="initial body rates"),
)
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
        wind_acts=model.wind_acts,
        q_WB_slice=model.q_WB_slice,
        pv_state=model.pv_state,
        measurement=model.measurement,
        info={"description": model.description},
    )


def register_plant(model: PlantModel) -> PlantModel:
    """Register ``model`` as the plant kind ``model.name``, from the plant's own module: the
    registry names the calling module as the kind's origin (in messages, ``rotorlab list``
    and the docs' table of blocks)."""

    def _build(spec: object, ctx: BuildContext) -> Block:
        return plant_block(model)

    caller = sys._getframe(1).f_globals.get("__name__", "")  # the module that registers it
    _build.__module__ = caller or __name__
    plants.register(model.name, description=model.description)(_build)
    return model
