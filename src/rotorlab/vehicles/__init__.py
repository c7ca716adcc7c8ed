"""Vehicles: validated, frozen parameters (:class:`Vehicle`), presets as TOML data files,
rotor layout → ``M_layout`` (S2 eq. 2.17), and the flat kernel parameter vector
(:mod:`rotorlab.vehicles.kernel`)."""

from rotorlab.vehicles.kernel import VehicleLayout, pack_vehicle
from rotorlab.vehicles.model import (
    Vehicle,
    VehicleError,
    list_presets,
    load_vehicle,
    vehicle_from_dict,
)

__all__ = [
    "Vehicle",
    "VehicleError",
    "VehicleLayout",
    "list_presets",
    "load_vehicle",
    "pack_vehicle",
    "vehicle_from_dict",
]
