"""LQR controllers for the engine (S2 §4.3 with LQR in place of PID; SEED-NOTES designs).

* ``lqr-full`` — the 12-state hover model (S2 eq. 4.8, actuator form) on [f_total, τx, τy, τz]:
  u = u0 − K Δx with Δx = [Δp, Δṗ, ψ − ψ_ref, ψ̇], u0 = [m g, 0, 0, 0], then the thrust
  conversion of S2 Fig. 4.2. Runs entirely at the inner rate (the reference is sampled at
  the outer rate).
* ``lqr-outer`` — the 9-state outer model (S2 eq. 4.10) on [f_total, ω_ref], at the outer
  rate, with the cascaded PID's inner body-rate loop below it (S2 Fig. 4.4).

Both designs are made at yaw 0; the x/y position and velocity errors are rotated into the
body-yaw frame first (S2 §4.3.3: the coupling at other yaw angles "is essentially a rotation
matrix"), so they hold at any heading. ψ̇ is computed from the measured body rates by
T⁻¹(ψ) (S2 eq. 2.13).

Kernel parameter layouts: ``lqr-full``: ``[m, g, K (4×12), allocation record, t_switch,
re-allocation record]``; ``lqr-outer``:
the cascaded PID's ``cp`` followed by ``[K (4×9)]`` at offset ``cascaded_pid.cp_size(N)``.
Both keep the cascaded PID's controller-state layout (``CS_*``), so logging and the inner loop
are shared.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel
from rotorlab.actuators.allocation import (
    allocate,
    allocation_base,
    no_reallocation,
    pack_allocation,
)
from rotorlab.control.cascaded_pid import (
    CP_ALLOC,
    CP_G,
    CP_MASS,
    CP_MAX_RATE_XY,
    CP_MAX_RATE_Z,
    CS_FT,
    CS_U,
    CS_WREF,
    _clip,
    cp_size,
)
from rotorlab.math.rotations import to_yaw_frame, wrap_pi
from rotorlab.vehicles.model import Vehicle

FloatArray = NDArray[np.float64]

LF_M, LF_G, LF_K = 0, 1, 2
LF_ALLOC = LF_K + 48
CS_REF = 18  # 12 entries: the reference sampled at the last outer tick
CS_SIZE = CS_REF + 12


@kernel
def full_outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """Hold the reference for the inner-rate LQR."""
    for i in range(12):
        cs[CS_REF + i] = r[i]
    return 0


@kernel
def full_inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """u = u0 − K Δx on the 12-state hover model, then allocation with clipping."""
    yaw = y[8]
    c, s = math.cos(yaw), math.sin(yaw)
    ex = y[0] - cs[CS_REF]
    ey = y[1] - cs[CS_REF + 1]
    evx = y[3] - cs[CS_REF + 3]
    evy = y[4] - cs[CS_REF + 4]
    # body-yaw-frame errors (the design is at yaw 0)
    dx0, dx1 = to_yaw_frame(c, s, ex, ey)
    dx2 = y[2] - cs[CS_REF + 2]
    dx3, dx4 = to_yaw_frame(c, s, evx, evy)
    dx5 = y[5] - cs[CS_REF + 5]
    dx6 = y[6]
    dx7 = y[7]
    dx8 = wrap_pi(yaw - cs[CS_REF + 9])
    # ψ̇ = T⁻¹(ψ) w (S2 eq. 2.13)
    sg, cg = math.sin(y[6]), math.cos(y[6])
    tb = math.tan(y[7])
    cb = math.cos(y[7])
    wx, wy, wz = y[9], y[10], y[11]
    dx9 = wx + sg * tb * wy + cg * tb * wz
    dx10 = cg * wy - sg * wz
    dx11 = (sg * wy + cg * wz) / cb - cs[CS_REF + 10]
    for i in range(4):
        k = LF_K + 12 * i
        acc = (
            cp[k] * dx0 + cp[k + 1] * dx1 + cp[k + 2] * dx2 + cp[k + 3] * dx3
            + cp[k + 4] * dx4 + cp[k + 5] * dx5 + cp[k + 6] * dx6 + cp[k + 7] * dx7
            + cp[k + 8] * dx8 + cp[k + 9] * dx9 + cp[k + 10] * dx10 + cp[k + 11] * dx11
        )  # fmt: skip
        cs[CS_U + i] = -acc
    cs[CS_U] += cp[LF_M] * cp[LF_G]
    base = allocation_base(t, cp, LF_ALLOC)
    return allocate(cs[CS_U], cs[CS_U + 1], cs[CS_U + 2], cs[CS_U + 3], cp, base, cmd)


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """u = u0 − K Δx on the 9-state outer model: total thrust and body-rate references."""
    n = int(cp[CP_ALLOC])  # the allocation record of the cascaded PID's cp starts with N
    base = CP_ALLOC + 3 + 14 * n  # = cascaded_pid.cp_size(N): two records and the switch time
    yaw = y[8]
    c, s = math.cos(yaw), math.sin(yaw)
    ex = y[0] - r[0]
    ey = y[1] - r[1]
    evx = y[3] - r[3]
    evy = y[4] - r[4]
    dx0, dx1 = to_yaw_frame(c, s, ex, ey)
    dx2 = y[2] - r[2]
    dx3, dx4 = to_yaw_frame(c, s, evx, evy)
    dx5 = y[5] - r[5]
    dx6 = y[6]
    dx7 = y[7]
    dx8 = wrap_pi(yaw - r[9])
    out0 = 0.0
    for i in range(4):
        k = base + 9 * i
        acc = (
            cp[k] * dx0 + cp[k + 1] * dx1 + cp[k + 2] * dx2 + cp[k + 3] * dx3
            + cp[k + 4] * dx4 + cp[k + 5] * dx5 + cp[k + 6] * dx6 + cp[k + 7] * dx7
            + cp[k + 8] * dx8
        )  # fmt: skip
        if i == 0:
            out0 = -acc
        else:
            cs[CS_WREF + i - 1] = _clip(-acc, cp[CP_MAX_RATE_XY] if i < 3 else cp[CP_MAX_RATE_Z])
    cs[CS_FT] = cp[CP_MASS] * cp[CP_G] + out0
    return 0


def pack_full(vehicle: Vehicle, K: FloatArray, realloc: FloatArray | None = None) -> FloatArray:
    """``cp`` of ``lqr-full`` (K is 4×12), allocation record and re-allocation tail."""
    if K.shape != (4, 12):
        raise ValueError(f"lqr-full needs K of shape (4, 12), got {K.shape}")
    tail = realloc if realloc is not None else no_reallocation(vehicle)
    return np.concatenate(
        [[vehicle.mass_kg, vehicle.gravity_m_s2], K.ravel(), pack_allocation(vehicle), tail]
    )


def pack_outer(pid_cp: FloatArray, K: FloatArray, n_rotors: int) -> FloatArray:
    """``cp`` of ``lqr-outer``: the cascaded PID's cp (for the inner loop) and K (4×9)."""
    if K.shape != (4, 9):
        raise ValueError(f"lqr-outer needs K of shape (4, 9), got {K.shape}")
    if pid_cp.shape[0] != cp_size(n_rotors):
        raise ValueError("pid_cp is not a cascaded-PID parameter vector for this vehicle")
    return np.concatenate([pid_cp, K.ravel()])
