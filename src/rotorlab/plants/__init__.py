"""Plants: equations of motion as kernels, ``xdot = f(t, x, u, d, p)``.

Each plant is a :class:`PlantModel` bundle of four kernels with fixed signatures:

* ``deriv(t, x, f, d, vp, xdot)`` — state derivative; ``f`` (2 N + 2) the per-rotor thrusts
  [N], the rotor speeds [rad/s], the rotors' angular momentum [N m s] and its rate [N m]
  (:data:`rotorlab.conventions.ROTOR_INPUT_EXTRA`; the rotor count is
  ``(f.shape[0] − 2) // 2``: :func:`rotorlab.plants.rigid_body.rotor_count`), ``d`` the
  disturbance vector (9), ``vp`` the packed vehicle (:mod:`rotorlab.vehicles.kernel`).
* ``project(x)`` — in-place projection after an integrator step (quaternion renormalisation).
* ``check(x, vp) -> int`` — 0, or a :mod:`rotorlab.status` code that stops the run.
* ``output(x, y)`` — the measurement y: the 12 entries of
  :data:`rotorlab.conventions.MEASUREMENT` first (more where the plant declares them in
  :attr:`rotorlab.blocks.Block.measurement`).

Each plant module defines its model and registers it (:func:`register_plant`): ``rigid-body``
(quaternion, the truth plant; :mod:`.rigid_body`), ``euler`` (Beuchat S2 eq. 2.15;
:mod:`.euler_model`), and the literal paper models ``malkow`` (S0 eq. 11) and ``aboudonia``
(S3 eq. 5, 7, 2; :mod:`.paper_models`). To add your own, copy
``docs/templates/plant_template.py``.
"""

from __future__ import annotations

from rotorlab.plants.base import VEHICLE_DISPERSIBLE, PlantModel, plant_block, register_plant
from rotorlab.plants.euler_model import EULER
from rotorlab.plants.paper_models import ABOUDONIA, MALKOW
from rotorlab.plants.rigid_body import RIGID_BODY

PLANTS: dict[str, PlantModel] = {p.name: p for p in (RIGID_BODY, EULER, MALKOW, ABOUDONIA)}
"""The built-in plants by kind (the registry, :data:`rotorlab.blocks.plants`, holds every
registered one)."""


def get_plant(name: str) -> PlantModel:
    """The built-in plant registered under ``name``."""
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
    "VEHICLE_DISPERSIBLE",
    "PlantModel",
    "get_plant",
    "plant_block",
    "register_plant",
]
