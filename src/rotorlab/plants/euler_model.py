"""Beuchat's Euler-angle model of an N-rotor vehicle, S2 eq. (2.15a–c).

State (12): ``x = [p_W(3), ṗ_W(3), ψ = (γ roll, β pitch, α yaw)(3), ψ̇(3)]`` (S2 eq. A.1).
Input: per-rotor thrusts ``f`` (N); disturbance ``d`` (9) as for every plant.

* p̈ = (1/m) (R_IB(ψ) [f_thrust + f_drag]_B + F_ext) − g e_z       — S2 eq. (2.15a) with (2.5)
* ω = T(ψ) ψ̇                                                       — S2 eq. (2.10), (2.11)
* ω̇ = J⁻¹ (τ_B − ω × Jω)                                           — S2 eq. (2.15c), full J
* ψ̈ = T⁻¹(ψ) (ω̇ − Ṫ(ψ, ψ̇) ψ̇)                                        — S2 eq. (2.15b), (A.6)

The body drag term of S2 eq. (2.4) is optional through the vehicle's ``body_drag_N_s2_m2``
(sign-preserving form, see :mod:`rotorlab.plants.rigid_body`).

Singularity: det T = cos β. :func:`check` stops the run with status ``EULER_SINGULAR`` when
``cos β < COS_BETA_STOP``: the state is then within 1.15° of pitch ±90° or has crossed it,
where T⁻¹ (S2 eq. 2.13) blows up and the model produces garbage. A step crosses the band
undetected only if |β̇| h > 2·0.02 rad (40 rad/s at 1 kHz).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab import conventions
from rotorlab._jit import kernel
from rotorlab.math.rotations import clear_angle, cos_below, t_inv_matrix
from rotorlab.plants.base import PlantModel, angles_of, register_plant
from rotorlab.plants.rigid_body import body_drag_acts, rigid_body_accel
from rotorlab.status import EULER_SINGULAR

FloatArray = NDArray[np.float64]

N_STATES = 12
COS_BETA_STOP = 0.02
"""Stop when cos β falls below this (|β| within 1.15° of 90°, or beyond it)."""
BETA_CLEAR = clear_angle(COS_BETA_STOP)  # below it no cosine is needed (cos_below)


@kernel
def deriv(
    t: float, x: FloatArray, f: FloatArray, d: FloatArray, vp: FloatArray, xdot: FloatArray
) -> None:
    """ẋ of S2 eq. (2.15a–c). Reads x[0:12], writes xdot[0:12]."""
    g_, b_, a_ = x[6], x[7], x[8]
    gd, bd, ad = x[9], x[10], x[11]
    sg, cg = math.sin(g_), math.cos(g_)
    sb, cb = math.sin(b_), math.cos(b_)
    sa, ca = math.sin(a_), math.cos(a_)
    # R_IB(ψ), S2 eq. (2.3)/(A.3), row-major
    R = (
        ca * cb,
        -sa * cg + ca * sb * sg,
        sa * sg + ca * sb * cg,
        sa * cb,
        ca * cg + sa * sb * sg,
        -ca * sg + sa * sb * cg,
        -sb,
        cb * sg,
        cb * cg,
    )
    # ω = T(ψ) ψ̇, S2 eq. (2.11)
    wx = gd - sb * ad
    wy = cg * bd + sg * cb * ad
    wz = -sg * bd + cg * cb * ad
    ax, ay, az, wdx, wdy, wdz = rigid_body_accel(R, x[3], x[4], x[5], wx, wy, wz, f, d, vp, True)
    xdot[0] = x[3]
    xdot[1] = x[4]
    xdot[2] = x[5]
    xdot[3] = ax
    xdot[4] = ay
    xdot[5] = az
    # Ṫ(ψ, ψ̇) ψ̇, S2 eq. (A.6)
    td0 = -bd * cb * ad
    td1 = -gd * sg * bd + (gd * cg * cb - bd * sg * sb) * ad
    td2 = -gd * cg * bd + (-gd * sg * cb - bd * cg * sb) * ad
    r0 = wdx - td0
    r1 = wdy - td1
    r2 = wdz - td2
    # ψ̈ = T⁻¹(ψ) (ω̇ − Ṫ ψ̇), S2 eq. (2.13), (2.15b)
    tb = sb / cb
    xdot[6] = gd
    xdot[7] = bd
    xdot[8] = ad
    xdot[9] = r0 + sg * tb * r1 + cg * tb * r2
    xdot[10] = cg * r1 - sg * r2
    xdot[11] = (sg * r1 + cg * r2) / cb


@kernel
def project(x: FloatArray) -> None:
    """Euler states need no projection."""
    return


@kernel
def check(x: FloatArray, vp: FloatArray) -> int:
    """``EULER_SINGULAR`` when cos β < ``COS_BETA_STOP`` (gimbal lock reached or crossed)."""
    if cos_below(x[7], COS_BETA_STOP, BETA_CLEAR):
        return EULER_SINGULAR
    return 0


@kernel
def output(x: FloatArray, y: FloatArray) -> None:
    """y = [p, ṗ, ψ, ω = T(ψ) ψ̇]."""
    for i in range(9):
        y[i] = x[i]
    sg, cg = math.sin(x[6]), math.cos(x[6])
    sb, cb = math.sin(x[7]), math.cos(x[7])
    y[9] = x[9] - sb * x[11]
    y[10] = cg * x[10] + sg * cb * x[11]
    y[11] = -sg * x[10] + cg * cb * x[11]


# ------------------------------------------------------------------ registration
def _euler_state(p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None) -> NDArray[np.float64]:
    rpy = angles_of(rpy, q_WB)
    x = np.zeros(N_STATES)
    x[0:3] = p_W
    x[3:6] = v_W
    x[6:9] = rpy
    x[9:12] = t_inv_matrix(np.asarray(rpy, dtype=float)) @ np.asarray(w_B, dtype=float)
    return x


EULER = register_plant(
    PlantModel(
        name="euler",
        state_names=conventions.EULER_STATES,
        deriv=deriv,
        project=project,
        check=check,
        output=output,
        make_state=_euler_state,
        wind_acts=body_drag_acts,
        pv_state=True,
        description="Beuchat S2 eq. (2.15): Euler angles z-y'-x'', stops at pitch ±90°",
    )
)
