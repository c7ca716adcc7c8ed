"""The vehicle as a flat float64 parameter vector for kernels.

Kernels receive one row ``vp`` per vehicle (a batch stacks rows, so every vehicle can carry its
own parameters). The layout is fixed here and nowhere else:

=========  ======  ===================================================
offset     length  content
=========  ======  ===================================================
VP_MASS    1       m [kg]
VP_G       1       g [m/s²]
VP_J       9       J row-major [kg m²]
VP_JINV    9       J⁻¹ row-major
VP_DRAG    3       body drag c_d,(x,y,z) of S2 eq. (2.4) [N s²/m²]
VP_N       1       N (number of rotors, as float)
VP_AREA    3       projected areas A_u, A_v, A_w of S3 eq. (10) [m²]
VP_CD      3       C_dx, C_dy, C_dz of S3 eq. (9)
VP_RHO     1       air density ρ [kg/m³]
VP_B       1       rotor thrust coefficient b [N s²] (0 without a rotor-speed model)
VP_JR      1       rotor inertia J_r [kg m²] (0 without)
VP_TMAP    4       command → thrust map F = c0 + c1 cmd + c2 cmd² [N], and cmd_max
VP_AERO    4       rotor aerodynamics k_d, k_z [kg/rad], k_h [kg/m], k_flap [kg m/rad]
VP_PARA    3       parasitic drag c_D (body x, y, z) [N/(m/s)²]
VP_JRDOT   1       1: the rotors' acceleration reaction J_r Ω̇ acts (0: neglected)
VP_ROTORS  8N      x_i, y_i, c_i, f_min, f_max, τ_motor, Ω_min, Ω_max (N each)
=========  ======  ===================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rotorlab.vehicles.model import Vehicle

VP_MASS = 0
VP_G = 1
VP_J = 2
VP_JINV = 11
VP_DRAG = 20
VP_N = 23
VP_AREA = 24
VP_CD = 27
VP_RHO = 30
VP_B = 31
VP_JR = 32
VP_TMAP = 33
VP_AERO = 37
VP_PARA = 41
VP_JRDOT = 44
VP_ROTORS = 45
N_ROTOR_FIELDS = 8
R_X, R_Y, R_C, R_FMIN, R_FMAX, R_TAU, R_WMIN, R_WMAX = range(N_ROTOR_FIELDS)


def vp_size(n_rotors: int) -> int:
    """Length of the parameter vector of an N-rotor vehicle."""
    return VP_ROTORS + N_ROTOR_FIELDS * n_rotors


def rotor_field(field: int, n_rotors: int) -> slice:
    """Slice of one rotor field (``R_X`` … ``R_TAU``) in the parameter vector."""
    start = VP_ROTORS + field * n_rotors
    return slice(start, start + n_rotors)


@dataclass(frozen=True)
class VehicleLayout:
    """Shape facts of a packed vehicle the engine needs (all vehicles of a batch share them)."""

    n_rotors: int

    @property
    def size(self) -> int:
        return vp_size(self.n_rotors)


def pack_vehicle(vehicle: Vehicle) -> NDArray[np.float64]:
    """Pack a validated :class:`Vehicle` into its kernel parameter vector."""
    n = vehicle.n_rotors
    vp = np.zeros(vp_size(n))
    vp[VP_MASS] = vehicle.mass_kg
    vp[VP_G] = vehicle.gravity_m_s2
    vp[VP_J : VP_J + 9] = vehicle.J.ravel()
    vp[VP_JINV : VP_JINV + 9] = vehicle.J_inv.ravel()
    vp[VP_DRAG : VP_DRAG + 3] = vehicle.body_drag_N_s2_m2
    vp[VP_N] = n
    vp[VP_AREA : VP_AREA + 3] = vehicle.drag_areas_m2
    vp[VP_CD : VP_CD + 3] = vehicle.drag_coefficients
    vp[VP_RHO] = vehicle.air_density_kg_m3
    vp[rotor_field(R_X, n)] = vehicle.rotor_x_m
    vp[rotor_field(R_Y, n)] = vehicle.rotor_y_m
    vp[rotor_field(R_C, n)] = vehicle.rotor_c_m
    vp[rotor_field(R_FMIN, n)] = vehicle.thrust_min_N
    vp[rotor_field(R_FMAX, n)] = vehicle.thrust_max_N
    vp[rotor_field(R_TAU, n)] = vehicle.motor_tau_s
    vp[VP_B] = vehicle.rotor_b_N_s2 or 0.0
    vp[VP_JR] = vehicle.rotor_inertia_kg_m2 or 0.0
    if vehicle.thrust_map_N is not None:
        vp[VP_TMAP : VP_TMAP + 3] = vehicle.thrust_map_N
        vp[VP_TMAP + 3] = vehicle.thrust_map_cmd_max
    vp[VP_AERO : VP_AERO + 4] = (
        vehicle.rotor_drag_kg_rad,
        vehicle.induced_inflow_kg_rad,
        vehicle.translational_lift_kg_m,
        vehicle.flapping_kg_m_rad,
    )
    vp[VP_PARA : VP_PARA + 3] = vehicle.parasitic_drag_kg_m
    vp[VP_JRDOT] = 1.0 if vehicle.rotor_acceleration_torque else 0.0
    wmin, wmax = vehicle.rotor_speed_limits_rad_s
    vp[rotor_field(R_WMIN, n)] = wmin
    vp[rotor_field(R_WMAX, n)] = wmax
    return vp
