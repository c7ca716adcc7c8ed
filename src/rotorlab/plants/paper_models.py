"""The two paper models, literal, as plants: Malkow S0 eq. (11) and Aboudonia S3 eq. (5), (7), (2).

Both take the engine's per-rotor thrusts ``f[0:N]`` and H = J_r Σ sign(c_i) Ω_i (``f[2N]``) from a
rotor-speed motor block (0 from a thrust model) and form the documents' inputs with the vehicle
layout:
``[f_t, τx, τy, τz] = M_layout f`` (S0 eq. 2 / S3 eq. 18 — the presets reproduce both matrices).

**Malkow S0 eq. (11)** — state ``[x, ẋ, y, ẏ, z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇]`` (S0 eq. 8):
ẍ = u_z/m (cφ sθ cψ + sφ sψ), ÿ = u_z/m (cφ sθ sψ − sφ cψ), z̈ = u_z/m cφ cθ − g,
φ̈ = ψ̇θ̇ (I_y − I_z)/I_x + θ̇ (J_r/I_x) Ω_r + u_φ/I_x,
θ̈ = φ̇ψ̇ (I_z − I_x)/I_y − φ̇ (J_r/I_y) Ω_r + u_θ/I_y,
ψ̈ = φ̇θ̇ (I_x − I_y)/I_z + u_ψ/I_z, with J_r Ω_r = H (``f[2N]``).
*Errata:* (11) prints the ż row twice (dropped); S0 identifies Euler rates with body rates
("movement in φ and θ is small"), so the measured body rates are (φ̇, θ̇, ψ̇) here; the
diagonal of J is used (S0: I = diag). Frames are rotorlab's (z up, ZYX), so the model agrees
with the rigid body near hover. External force/torque of ``d`` are added; S0 has no drag.

**Aboudonia S3** — state ``[x, y, z, ẋ, ẏ, ż, φ, θ, ψ, p, q, r]``:
eq. (5) ẍ = −sθ U1/m + d_x/m, ÿ = sφ cθ U1/m + d_y/m, z̈ = cφ cθ U1/m − g + d_z/m;
eq. (7) ṗ = ((I_y − I_z) q r − I_p q ω_T + U2)/I_x, q̇ = ((I_z − I_x) p r + I_p p ω_T + U3)/I_y,
ṙ = ((I_x − I_y) p q + U4)/I_z, with I_p ω_T = H (``f[2N]``);
eq. (2) φ̇ = (cψ p − sψ q)/cθ, θ̇ = sψ p + cψ q, ψ̇ = −cψ tθ p + sψ tθ q + r (its XYZ sequence);
drag d_j of eq. (9)–(11) with S3's own R (eq. 1) and R̄ = |R| element-wise, velocities
relative to the wind ``d[0:3]``; ``d[3:6]`` added as external force.
*Conventions:* S3's equations (1), (2), (5) mix conventions (docs/sources.md); to first order at
hover its x and y axes point opposite to rotorlab's for the same torques (ẍ = −gθ where
rotorlab has ẍ = +gβ, with θ̈ = τ_y/I_y in both) — a world frame turned 180° about z. The
literal plant is for S3's own controller (which inverts the same model); its measurement
vector reports S3's states as they are ([x, y, z], [ẋ, ẏ, ż], [φ, θ, ψ], [p, q, r]).
The physically consistent variant is the rigid body with the ``aboudonia`` preset.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel
from rotorlab.math.rotations import clear_angle, cos_below
from rotorlab.plants.base import PlantModel, angles_of, register_plant
from rotorlab.plants.rigid_body import body_wrench, rotor_momentum, s3_drag_acts
from rotorlab.status import EULER_SINGULAR
from rotorlab.vehicles.kernel import VP_AREA, VP_CD, VP_G, VP_J, VP_MASS, VP_RHO

FloatArray = NDArray[np.float64]

MALKOW_STATES = (
    "x",
    "x_dot",
    "y",
    "y_dot",
    "z",
    "z_dot",
    "phi",
    "phi_dot",
    "theta",
    "theta_dot",
    "psi",
    "psi_dot",
)
ABOUDONIA_STATES = (
    "x",
    "y",
    "z",
    "x_dot",
    "y_dot",
    "z_dot",
    "phi",
    "theta",
    "psi",
    "p",
    "q",
    "r",
)
COS_THETA_STOP = 0.02
THETA_CLEAR = clear_angle(COS_THETA_STOP)  # below it no cosine is needed (cos_below)


@kernel
def malkow_deriv(
    t: float, x: FloatArray, f: FloatArray, d: FloatArray, vp: FloatArray, xdot: FloatArray
) -> None:
    """S0 eq. (11) (module docstring)."""
    m, g = vp[VP_MASS], vp[VP_G]
    Ix, Iy, Iz = vp[VP_J], vp[VP_J + 4], vp[VP_J + 8]
    uz, ux, uy, upsi = body_wrench(f, vp)
    jr_omega_r, _ = rotor_momentum(f)  # the rotors' momentum (after thrusts and speeds)
    ph, phd = x[6], x[7]
    th, thd = x[8], x[9]
    ps, psd = x[10], x[11]
    cph, sph = math.cos(ph), math.sin(ph)
    cth, sth = math.cos(th), math.sin(th)
    cps, sps = math.cos(ps), math.sin(ps)
    xdot[0] = x[1]
    xdot[1] = uz / m * (cph * sth * cps + sph * sps) + d[3] / m
    xdot[2] = x[3]
    xdot[3] = uz / m * (cph * sth * sps - sph * cps) + d[4] / m
    xdot[4] = x[5]
    xdot[5] = uz / m * (cph * cth) - g + d[5] / m
    xdot[6] = phd
    xdot[7] = psd * thd * (Iy - Iz) / Ix + thd * jr_omega_r / Ix + (ux + d[6]) / Ix
    xdot[8] = thd
    xdot[9] = phd * psd * (Iz - Ix) / Iy - phd * jr_omega_r / Iy + (uy + d[7]) / Iy
    xdot[10] = psd
    xdot[11] = phd * thd * (Ix - Iy) / Iz + (upsi + d[8]) / Iz


@kernel
def malkow_project(x: FloatArray) -> None:
    return


@kernel
def malkow_check(x: FloatArray, vp: FloatArray) -> int:
    return 0


@kernel
def malkow_output(x: FloatArray, y: FloatArray) -> None:
    """y = [p, v, (φ, θ, ψ), (φ̇, θ̇, ψ̇)] — S0 identifies Euler rates with body rates."""
    for i in range(3):
        y[i] = x[2 * i]
        y[3 + i] = x[2 * i + 1]
        y[6 + i] = x[6 + 2 * i]
        y[9 + i] = x[7 + 2 * i]


@kernel
def aboudonia_deriv(
    t: float, x: FloatArray, f: FloatArray, d: FloatArray, vp: FloatArray, xdot: FloatArray
) -> None:
    """S3 eq. (5), (7), (2) with the drag of eq. (9)–(11) (module docstring)."""
    m, g = vp[VP_MASS], vp[VP_G]
    Ix, Iy, Iz = vp[VP_J], vp[VP_J + 4], vp[VP_J + 8]
    U1, U2, U3, U4 = body_wrench(f, vp)
    ip_omega_t, _ = rotor_momentum(f)  # the rotors' momentum (after thrusts and speeds)
    ph, th, ps = x[6], x[7], x[8]
    p, q, r = x[9], x[10], x[11]
    cph, sph = math.cos(ph), math.sin(ph)
    cth, sth = math.cos(th), math.sin(th)
    cps, sps = math.cos(ps), math.sin(ps)
    # S3 eq. (1), and R̄ = |R| of eq. (11): projected areas A_i = R̄ A_b (eq. 10)
    r00, r01, r02 = cth * cps, cth * sps, -sth
    r10, r11, r12 = sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth
    r20, r21, r22 = cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth
    au, av, aw = vp[VP_AREA], vp[VP_AREA + 1], vp[VP_AREA + 2]
    Ax = abs(r00) * au + abs(r01) * av + abs(r02) * aw
    Ay = abs(r10) * au + abs(r11) * av + abs(r12) * aw
    Az = abs(r20) * au + abs(r21) * av + abs(r22) * aw
    k = -0.5 * vp[VP_RHO]
    vx, vy, vz = x[3] - d[0], x[4] - d[1], x[5] - d[2]
    dx = k * vp[VP_CD] * Ax * vx * abs(vx) + d[3]
    dy = k * vp[VP_CD + 1] * Ay * vy * abs(vy) + d[4]
    dz = k * vp[VP_CD + 2] * Az * vz * abs(vz) + d[5]
    xdot[0] = x[3]
    xdot[1] = x[4]
    xdot[2] = x[5]
    xdot[3] = -sth * U1 / m + dx / m
    xdot[4] = sph * cth * U1 / m + dy / m
    xdot[5] = cph * cth * U1 / m - g + dz / m
    # S3 eq. (2), its XYZ sequence
    xdot[6] = (cps * p - sps * q) / cth
    xdot[7] = sps * p + cps * q
    xdot[8] = -cps * (sth / cth) * p + sps * (sth / cth) * q + r
    # S3 eq. (7)
    xdot[9] = ((Iy - Iz) * q * r - q * ip_omega_t + U2 + d[6]) / Ix
    xdot[10] = ((Iz - Ix) * p * r + p * ip_omega_t + U3 + d[7]) / Iy
    xdot[11] = ((Ix - Iy) * p * q + U4 + d[8]) / Iz


@kernel
def aboudonia_project(x: FloatArray) -> None:
    return


@kernel
def aboudonia_check(x: FloatArray, vp: FloatArray) -> int:
    """S3 eq. (2) divides by cos θ: stop with EULER_SINGULAR when cos θ < 0.02."""
    if cos_below(x[7], COS_THETA_STOP, THETA_CLEAR):
        return EULER_SINGULAR
    return 0


@kernel
def aboudonia_output(x: FloatArray, y: FloatArray) -> None:
    """S3's states as they are (see the convention note in the module docstring)."""
    for i in range(12):
        y[i] = x[i]


# ------------------------------------------------------------------ registration
def _no_drag(v: Any) -> bool:
    return False  # S0's model has no aerodynamic drag


def _malkow_state(p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None) -> NDArray[np.float64]:
    rpy = angles_of(rpy, q_WB)
    x = np.zeros(12)
    x[0::2][:3] = p_W
    x[1::2][:3] = v_W
    x[6:12:2] = rpy
    x[7:12:2] = w_B  # S0: Euler rates identified with body rates
    return x


def _aboudonia_state(
    p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None
) -> NDArray[np.float64]:
    rpy = angles_of(rpy, q_WB)
    x = np.zeros(12)
    x[0:3], x[3:6], x[6:9], x[9:12] = p_W, v_W, rpy, w_B
    return x


MALKOW = register_plant(
    PlantModel(
        name="malkow",
        state_names=MALKOW_STATES,
        deriv=malkow_deriv,
        project=malkow_project,
        check=malkow_check,
        output=malkow_output,
        make_state=_malkow_state,
        wind_acts=_no_drag,
        description="Malkow S0 eq. (11), literal (Euler rates = body rates, diagonal J)",
    )
)
ABOUDONIA = register_plant(
    PlantModel(
        name="aboudonia",
        state_names=ABOUDONIA_STATES,
        deriv=aboudonia_deriv,
        project=aboudonia_project,
        check=aboudonia_check,
        output=aboudonia_output,
        make_state=_aboudonia_state,
        wind_acts=s3_drag_acts,
        pv_state=True,
        description="Aboudonia S3 eq. (5), (7), (2), literal (its own XYZ/mirror conventions)",
    )
)
