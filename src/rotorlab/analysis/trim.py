"""Hover trim of any vehicle (S2 eq. 4.1; N ≥ 5 by the max-min-margin LP of S2 §4.3.1).

:func:`trim` wraps :func:`rotorlab.actuators.allocation.hover_thrusts` and adds the rotor speeds
Ω_i = √(f_i / b) where the vehicle has a rotor thrust coefficient b (S0 eq. 2, S3 eq. 8).
Why not the pseudo-inverse for N ≥ 5: it is the minimum-norm solution, which for common
layouts puts thrusts at (or near) zero, where a negative adjustment cannot be delivered
(S2 §4.3.1 point 2); the LP keeps every rotor as far as possible from both of its limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.actuators.allocation import TrimError, hover_thrusts
from rotorlab.vehicles.model import Vehicle

__all__ = ["TrimError", "TrimResult", "hover_thrusts", "trim"]


@dataclass(frozen=True)
class TrimResult:
    """Hover trim: thrusts, smallest margin to the limits, rotor speeds (or None)."""

    vehicle: str
    thrusts_N: NDArray[np.float64]
    min_margin_N: float
    residual_N: float
    rotor_speeds_rad_s: NDArray[np.float64] | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "vehicle": self.vehicle,
            "thrusts_N": self.thrusts_N.tolist(),
            "min_margin_N": self.min_margin_N,
            "residual_N": self.residual_N,
            "rotor_speeds_rad_s": None
            if self.rotor_speeds_rad_s is None
            else self.rotor_speeds_rad_s.tolist(),
        }


def trim(vehicle: Vehicle) -> TrimResult:
    """Hover trim of ``vehicle``; raises :class:`TrimError` naming the failing constraint."""
    h = hover_thrusts(vehicle)
    speeds = None
    if vehicle.rotor_b_N_s2 is not None:
        speeds = np.array([math.sqrt(max(f, 0.0) / vehicle.rotor_b_N_s2) for f in h.thrusts_N])
    return TrimResult(
        vehicle=vehicle.name,
        thrusts_N=h.thrusts_N,
        min_margin_N=h.min_margin_N,
        residual_N=h.residual_N,
        rotor_speeds_rad_s=speeds,
    )
