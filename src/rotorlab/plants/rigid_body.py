"""The truth plant: a rigid body with a quaternion attitude.

State (13): ``x = [p_W(3), v_W(3), q_WB(4) = (w, x, y, z), w_B(3)]``.
Input ``f`` (2 N + 2, :data:`rotorlab.conventions.ROTOR_INPUT_EXTRA`): per-rotor thrusts
``f[0:N]`` along +z_B, the rotor speeds Ω_i, then the rotors' angular momentum
H = J_r Σ sign(c_i) Ω_i [N m s] from a rotor-speed motor block (gyroscopic torque
``[w_y H, −w_x H, 0]``, S0 eq. 6–7; 0 from a thrust model) and its rate Ḣ; disturbance ``d``
(9): wind_W, F_ext_W, tau_ext_B (see :mod:`rotorlab.conventions`). N is read from ``f``'s
length, not from the vehicle vector, so that a loop compiled for a rotor count has
constant-length rotor loops (measured −11 % on the RK4 step).

Equations (Beuchat S2 §2.4, written without Euler angles):

* ṗ_W = v_W
* m v̇_W = R_WB (f_thrust_B + f_drag_B) + F_ext_W − m g e_z   — S2 eq. (2.5)
* q̇_WB = ½ q_WB ⊗ [0, w_B]                                   — quaternion kinematics
* J ẇ_B = τ_B − w_B × (J w_B) + tau_ext_B                     — S2 eq. (2.8), full J
* τ_B = [Σ f_i y_i, −Σ f_i x_i, Σ c_i f_i]                    — S2 eq. (2.16b–d)

Body drag, S2 eq. (2.4): ``f_drag_B = −c_d ⊙ v_B |v_B|`` with ``v_B = R_WBᵀ (v_W − wind_W)``;
and the inertial-axis drag of S3 eq. (9)–(11) with projected areas (both optional, 0 = off).
*Deviation:* S2 prints ``−c_d ṗ_B²``, which loses the sign of the velocity; we use
``v|v|`` so drag always opposes the motion through the air.

Quaternion renormalisation policy: the plant's :func:`project` normalises q after every
integrator step (not inside the stages). RK4 keeps ‖q‖ within O(h⁵) of 1 per step, so the
projection is a round-off-level correction that does not change the order of accuracy
(tested in ``tests/test_integrators.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab import conventions
from rotorlab._jit import helper, kernel
from rotorlab.math.rotations import euler_from_quat_scalars, quat_from_euler
from rotorlab.plants.base import PlantModel, register_plant
from rotorlab.vehicles.kernel import (
    VP_AERO,
    VP_AREA,
    VP_CD,
    VP_DRAG,
    VP_G,
    VP_J,
    VP_JINV,
    VP_JRDOT,
    VP_MASS,
    VP_PARA,
    VP_RHO,
    VP_ROTORS,
)

FloatArray = NDArray[np.float64]

N_STATES = 13


@helper
def rotor_count(f: FloatArray) -> int:
    """N from the actuator's input ``f`` (2 N + 2: :data:`rotorlab.conventions.
    ROTOR_INPUT_EXTRA`; a compile-time constant in a loop compiled for N rotors)."""
    return (f.shape[0] - 2) // 2


@helper
def rotor_momentum(f: FloatArray) -> tuple[float, float]:
    """(H, Ḣ): the rotors' angular momentum J_r Σ sign(c_i) Ω_i [N m s] and its rate [N m]
    from the actuator's input ``f``."""
    n = rotor_count(f)
    return f[2 * n], f[2 * n + 1]


@helper
def body_wrench(f: FloatArray, vp: FloatArray) -> tuple[float, float, float, float]:
    """(Σf, τx, τy, τz) with τ_B = M_layout[1:] f — S2 eq. (2.16); f[0:N] are the thrusts
    (:data:`rotorlab.conventions.ROTOR_INPUT_EXTRA`: then the speeds, H and Ḣ)."""
    n = rotor_count(f)
    ft = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for i in range(n):
        fi = f[i]
        ft += fi
        tx += fi * vp[VP_ROTORS + n + i]  # y_i
        ty -= fi * vp[VP_ROTORS + i]  # -x_i
        tz += fi * vp[VP_ROTORS + 2 * n + i]  # c_i
    return ft, tx, ty, tz


@helper
def rotor_aero_wrench(
    vbx: float,
    vby: float,
    vbz: float,
    wx: float,
    wy: float,
    wz: float,
    f: FloatArray,
    vp: FloatArray,
) -> tuple[float, float, float, float, float, float]:
    """The rotor aerodynamics' force and moment in the body frame, RotorPy's lumped model
    (Folk et al., "RotorPy", 2023, §III-B; ``rotorpy/vehicles/multirotor.py``,
    ``compute_body_wrench``), and the rotors' acceleration reaction.

    With v_B the air-relative velocity in the body frame and each hub at r_i = (x_i, y_i, 0),
    its local airspeed v_i = v_B + ω × r_i; with Ω_i the rotor speed (the actuator's input):

    * translational lift ΔT_i = k_h (v_i,x² + v_i,y²) along z_B (added to the rotor's thrust);
    * rotor drag and induced inflow H_i = −Ω_i diag(k_d, k_d, k_z) v_i at the hub;
    * flapping moment M_i = −k_flap Ω_i (v_i × e₃);
    * parasitic drag D = −|v_B| diag(c_D) v_B at the centre of mass;
    * the force Σ (ΔT_i e₃ + H_i) + D, the moment Σ (r_i × (ΔT_i e₃ + H_i) + M_i);
    * the rotors' acceleration reaction Ḣ e₃ (Ḣ = J_r Σ sign(c_i) Ω̇_i, from the motor) when
      the vehicle asks for it: d/dt of the rotors' momentum −H e₃ acts back on the body.
    """
    n = rotor_count(f)
    kd, kz, kh, kflap = vp[VP_AERO], vp[VP_AERO + 1], vp[VP_AERO + 2], vp[VP_AERO + 3]
    fx = fy = fz = 0.0
    mx = my = mz = 0.0
    for i in range(n):
        xi = vp[VP_ROTORS + i]
        yi = vp[VP_ROTORS + n + i]
        w = f[n + i]
        # ω × r_i with r_i = (x_i, y_i, 0)
        vix = vbx - wz * yi
        viy = vby + wz * xi
        viz = vbz + wx * yi - wy * xi
        lift = kh * (vix * vix + viy * viy)
        hx = -w * kd * vix
        hy = -w * kd * viy
        hz = -w * kz * viz + lift
        fx += hx
        fy += hy
        fz += hz
        # r_i × (H_i + ΔT_i e₃), and the flapping moment −k_flap Ω (v_i × e₃)
        # = −k_flap Ω (v_i,y, −v_i,x, 0)
        mx += yi * hz - kflap * w * viy
        my += -xi * hz + kflap * w * vix
        mz += xi * hy - yi * hx
    cx, cy, cz = vp[VP_PARA], vp[VP_PARA + 1], vp[VP_PARA + 2]
    speed = math.sqrt(vbx * vbx + vby * vby + vbz * vbz)
    fx -= speed * cx * vbx
    fy -= speed * cy * vby
    fz -= speed * cz * vbz
    if vp[VP_JRDOT] != 0.0:
        _, hdot = rotor_momentum(f)
        mz += hdot
    return fx, fy, fz, mx, my, mz


@helper
def rigid_body_accel(
    R: tuple[float, float, float, float, float, float, float, float, float],
    vx: float,
    vy: float,
    vz: float,
    wx: float,
    wy: float,
    wz: float,
    f: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    drag: bool,
    aero: bool = False,
) -> tuple[float, float, float, float, float, float]:
    """Translational (S2 eq. 2.5) and rotational (S2 eq. 2.8) accelerations.

    ``R`` is R_WB as a row-major 9-tuple, (vx, vy, vz) = v_W, (wx, wy, wz) = w_B. Returns
    (a_W, ẇ_B) as a 6-tuple. Shared by the quaternion plant and the Euler-angle plant.
    ``drag`` (a constant at every call site): False leaves both drag models out of the
    compiled code, for vehicles without drag (:func:`specialise`); True computes them where the
    vehicle's coefficients are non-zero. ``aero`` (also a constant): the rotor aerodynamics and
    the rotors' acceleration reaction (:func:`rotor_aero_wrench`) — compiled only into
    :func:`deriv_aero`, so the loops without them keep their machine code and numbers.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    m = vp[VP_MASS]
    g = vp[VP_G]
    ft, tx, ty, tz = body_wrench(f, vp)
    # air-relative velocity in the body frame, drag of S2 eq. (2.4) (sign-preserving, see doc);
    # R_WB f_B with f_B = [f_drag,x, f_drag,y, Σf + f_drag,z]
    vrx = vx - d[0]
    vry = vy - d[1]
    vrz = vz - d[2]
    cdx, cdy, cdz = vp[VP_DRAG], vp[VP_DRAG + 1], vp[VP_DRAG + 2]
    mx_b = my_b = mz_b = 0.0  # the rotor aerodynamics' moment (body frame)
    if aero:  # rotor aerodynamics with both drags: deriv_aero only
        vbx = r00 * vrx + r10 * vry + r20 * vrz
        vby = r01 * vrx + r11 * vry + r21 * vrz
        vbz = r02 * vrx + r12 * vry + r22 * vrz
        ax_b, ay_b, az_b, mx_b, my_b, mz_b = rotor_aero_wrench(vbx, vby, vbz, wx, wy, wz, f, vp)
        fbx = -cdx * vbx * abs(vbx) + ax_b
        fby = -cdy * vby * abs(vby) + ay_b
        fbz = ft - cdz * vbz * abs(vbz) + az_b
        fwx = r00 * fbx + r01 * fby + r02 * fbz
        fwy = r10 * fbx + r11 * fby + r12 * fbz
        fwz = r20 * fbx + r21 * fby + r22 * fbz
    elif drag and (cdx != 0.0 or cdy != 0.0 or cdz != 0.0):
        vbx = r00 * vrx + r10 * vry + r20 * vrz
        vby = r01 * vrx + r11 * vry + r21 * vrz
        vbz = r02 * vrx + r12 * vry + r22 * vrz
        fbx = -cdx * vbx * abs(vbx)
        fby = -cdy * vby * abs(vby)
        fbz = ft - cdz * vbz * abs(vbz)
        fwx = r00 * fbx + r01 * fby + r02 * fbz
        fwy = r10 * fbx + r11 * fby + r12 * fbz
        fwz = r20 * fbx + r21 * fby + r22 * fbz
    else:  # no body drag (measured: the zero terms cost a tenth of the loop): the same
        fwx = r02 * ft  # numbers, since adding the zero drag terms changes no rounding
        fwy = r12 * ft
        fwz = r22 * ft
    # inertial-axis drag of S3 eq. (9)–(11): d_j = −½ ρ C_dj A_j (v_j − v_wj)|v_j − v_wj| with
    # A_j = Σ_k |R_WB[j, k]| A_k, the body faces projected onto the planes ⟂ inertial axes.
    # Deviation: S3 prints R̄ as the element-wise |·| of the transpose (its mirrored
    # conventions); the projection of body face k onto the plane ⟂ x_j is |x_j · b_k|.
    au, av, aw = vp[VP_AREA], vp[VP_AREA + 1], vp[VP_AREA + 2]
    dwx = 0.0
    dwy = 0.0
    dwz = 0.0
    if (drag or aero) and au + av + aw > 0.0:  # skipped without S3 drag (areas are ≥ 0)
        half_rho = 0.5 * vp[VP_RHO]
        ax_ = abs(r00) * au + abs(r01) * av + abs(r02) * aw
        ay_ = abs(r10) * au + abs(r11) * av + abs(r12) * aw
        az_ = abs(r20) * au + abs(r21) * av + abs(r22) * aw
        dwx = -half_rho * vp[VP_CD] * ax_ * vrx * abs(vrx)
        dwy = -half_rho * vp[VP_CD + 1] * ay_ * vry * abs(vry)
        dwz = -half_rho * vp[VP_CD + 2] * az_ * vrz * abs(vrz)
    ax = (fwx + d[3] + dwx) / m
    ay = (fwy + d[4] + dwy) / m
    az = (fwz + d[5] + dwz) / m - g
    # Euler's equation with the full J: J ẇ = τ − w × (J w) (S2 eq. 2.8)
    j = VP_J
    hx = vp[j] * wx + vp[j + 1] * wy + vp[j + 2] * wz
    hy = vp[j + 3] * wx + vp[j + 4] * wy + vp[j + 5] * wz
    hz = vp[j + 6] * wx + vp[j + 7] * wy + vp[j + 8] * wz
    # rotor gyroscopic torque (S0 eq. 6–7, S3 eq. 6–7): −w × h_r with the rotors' angular
    # momentum h_r = −H e_z, H = J_r Σ sign(c_i) Ω_i (a rotor with c_i > 0 spins clockwise
    # seen from above, its spin vector along −z_B), given by the motor block (f[2N])
    H, _ = rotor_momentum(f)
    rx = tx + d[6] - (wy * hz - wz * hy) + wy * H
    ry = ty + d[7] - (wz * hx - wx * hz) - wx * H
    rz = tz + d[8] - (wx * hy - wy * hx)
    if aero:
        rx += mx_b
        ry += my_b
        rz += mz_b
    ji = VP_JINV
    return (
        ax,
        ay,
        az,
        vp[ji] * rx + vp[ji + 1] * ry + vp[ji + 2] * rz,
        vp[ji + 3] * rx + vp[ji + 4] * ry + vp[ji + 5] * rz,
        vp[ji + 6] * rx + vp[ji + 7] * ry + vp[ji + 8] * rz,
    )


@helper
def quat_rotmat_tuple(
    qw: float, qx: float, qy: float, qz: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """R_WB of a unit quaternion as a row-major 9-tuple."""
    return (
        1.0 - 2.0 * (qy * qy + qz * qz),
        2.0 * (qx * qy - qw * qz),
        2.0 * (qx * qz + qw * qy),
        2.0 * (qx * qy + qw * qz),
        1.0 - 2.0 * (qx * qx + qz * qz),
        2.0 * (qy * qz - qw * qx),
        2.0 * (qx * qz - qw * qy),
        2.0 * (qy * qz + qw * qx),
        1.0 - 2.0 * (qx * qx + qy * qy),
    )


@helper
def _deriv(
    x: FloatArray,
    f: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    xdot: FloatArray,
    drag: bool,
    aero: bool = False,
) -> None:
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    R = quat_rotmat_tuple(qw, qx, qy, qz)
    ax, ay, az, wdx, wdy, wdz = rigid_body_accel(
        R, x[3], x[4], x[5], wx, wy, wz, f, d, vp, drag, aero
    )
    xdot[0] = x[3]
    xdot[1] = x[4]
    xdot[2] = x[5]
    xdot[3] = ax
    xdot[4] = ay
    xdot[5] = az
    # q̇ = ½ q ⊗ [0, w]
    xdot[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    xdot[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    xdot[8] = 0.5 * (qw * wy - qx * wz + qz * wx)
    xdot[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    xdot[10] = wdx
    xdot[11] = wdy
    xdot[12] = wdz


@kernel
def deriv(
    t: float, x: FloatArray, f: FloatArray, d: FloatArray, vp: FloatArray, xdot: FloatArray
) -> None:
    """ẋ = f(t, x, u, d, p) of the quaternion rigid body (see module docstring).

    Reads x[0:13] and writes xdot[0:13]; entries beyond belong to other blocks.
    """
    _deriv(x, f, d, vp, xdot, True)


@kernel
def deriv_no_drag(
    t: float, x: FloatArray, f: FloatArray, d: FloatArray, vp: FloatArray, xdot: FloatArray
) -> None:
    """:func:`deriv` compiled without the drag models, for vehicles with no drag (all c_d and
    areas 0; :func:`specialise` binds it). The same equations: the drag terms are zero there.
    Measured +13 % on the closed loop of ``beuchat-step`` (interleaved A/B, 40 rounds): the
    skipped branches still cost registers and instruction scheduling in every RK4 stage. The
    last bits can differ from :func:`deriv`'s (LLVM fuses the thrust's multiply with the
    following add once no branch separates them)."""
    _deriv(x, f, d, vp, xdot, False)


@kernel
def deriv_aero(
    t: float, x: FloatArray, f: FloatArray, d: FloatArray, vp: FloatArray, xdot: FloatArray
) -> None:
    """:func:`deriv` with the rotor aerodynamics and the rotors' acceleration reaction
    (:func:`rotor_aero_wrench`), bound by :func:`specialise` for vehicles that set any of
    them (every other vehicle flies the loop it flew before, bit for bit)."""
    _deriv(x, f, d, vp, xdot, True, True)


def specialise(vp: FloatArray) -> dict[str, object]:
    """The kernels to bind for runs with packed vehicle parameters ``vp`` (runs × n, or one
    run): :func:`deriv_aero` when a run has rotor aerodynamics, parasitic drag or the rotors'
    acceleration reaction; :func:`deriv_no_drag` when no run has drag (body drag c_d and S3
    drag areas all 0); else none (:func:`deriv` stays). Decided by the runs' own vehicles, so
    a run's kernels (and numbers) do not depend on the batch or campaign chunk it flies in."""
    v = np.atleast_2d(np.asarray(vp, dtype=float))
    if np.any(v[:, VP_AERO : VP_JRDOT + 1] != 0.0):
        return {"deriv": deriv_aero}
    if np.all(v[:, VP_DRAG : VP_DRAG + 3] == 0.0) and np.all(v[:, VP_AREA : VP_AREA + 3] == 0.0):
        return {"deriv": deriv_no_drag}
    return {}


@kernel
def project(x: FloatArray) -> None:
    """Renormalise q_WB after an integrator step (the documented policy)."""
    n = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    x[6] /= n
    x[7] /= n
    x[8] /= n
    x[9] /= n


@kernel
def check(x: FloatArray, vp: FloatArray) -> int:
    """The quaternion plant has no singular attitude: always 0 (ok)."""
    return 0


@kernel
def output(x: FloatArray, y: FloatArray) -> None:
    """Measurement y = [p_W, v_W, (roll, pitch, yaw), w_B] from the state."""
    for i in range(6):
        y[i] = x[i]
    roll, pitch, yaw, _ = euler_from_quat_scalars(x[6], x[7], x[8], x[9])
    y[6] = roll
    y[7] = pitch
    y[8] = yaw
    y[9] = x[10]
    y[10] = x[11]
    y[11] = x[12]


# ------------------------------------------------------------------ registration
def _rigid_state(p_W: Any, v_W: Any, rpy: Any, w_B: Any, q_WB: Any = None) -> NDArray[np.float64]:
    x = np.zeros(N_STATES)
    x[0:3] = p_W
    x[3:6] = v_W
    if q_WB is not None:
        q = np.asarray(q_WB, dtype=float)
        x[6:10] = q / np.linalg.norm(q)
    else:
        x[6:10] = quat_from_euler(np.asarray(rpy, dtype=float))
    x[10:13] = w_B
    return x


def body_drag_acts(v: Any) -> bool:
    """Whether wind reaches vehicle ``v`` through S2's body drag."""
    return any(c > 0.0 for c in v.body_drag_N_s2_m2)


def s3_drag_acts(v: Any) -> bool:
    """Whether wind reaches vehicle ``v`` through S3's inertial-axis drag."""
    return any(a * c > 0.0 for a, c in zip(v.drag_areas_m2, v.drag_coefficients))


def _rigid_drag(v: Any) -> bool:
    return body_drag_acts(v) or s3_drag_acts(v)


RIGID_BODY = register_plant(
    PlantModel(
        name="rigid-body",
        state_names=conventions.RIGID_BODY_STATES,
        deriv=deriv,
        project=project,
        check=check,
        output=output,
        make_state=_rigid_state,
        wind_acts=_rigid_drag,
        specialise=specialise,
        q_WB_slice=(6, 10),
        pv_state=True,
        description="quaternion rigid body with full inertia (the truth plant)",
    )
)
