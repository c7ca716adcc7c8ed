"""Motor blocks: a first-order thrust lag (S2), or rotor-speed motors (S0, S3).

Thrust lag (``thrust`` / ``deriv``):

State: the delivered thrust of each rotor, ``a = xf[nx:nx+N]`` [N] (the engine state after
the plant's ``nx`` states; kernels index it in place instead of slicing, see
``rotorlab._jit.kernel``). For rotor i with τ_i > 0::

    ȧ_i = (cmd_i − a_i) / τ_i,      f_i = a_i

and with τ_i = 0 the thrust follows the command at once (f_i = cmd_i, ȧ_i = 0): S2's model,
in which the thrusts are the inputs.

Every motor block owns the physical limits: its ``limit`` kernel clips whatever a controller
sends to each rotor's [f_min, f_max] before the motors see it (and reports how many rotors
it clipped, which counts towards the saturation time), so the lagged thrust stays within the
limits whatever the controller.

Rotor-speed motors (``speed_thrust`` / ``speed_deriv``, vehicle ``motor_model = "rotor-speed"``):
state Ω_i [rad/s]; the thrust command is converted to Ω_cmd = √(f_cmd/b) clipped to the
speed limits (the "conversions" S0 leaves empty), Ω̇ = (Ω_cmd − Ω)/τ; f_i = bΩ_i², drag torque
c_i f_i (= ±dΩ², c_i = ±d/b), and the rotors' angular momentum H = J_r Σ sign(c_i) Ω_i goes to
the plant for the gyroscopic torque. The reaction torque of rotor acceleration (J_r Ω̇) is
neglected, as in S0 and S3.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import helper, kernel
from rotorlab.blocks import Block, BuildContext, Dispersible, LogVar, actuators
from rotorlab.conventions import rotor_input_size
from rotorlab.vehicles.kernel import (
    R_C,
    R_FMAX,
    R_FMIN,
    R_TAU,
    R_WMAX,
    R_WMIN,
    VP_AERO,
    VP_B,
    VP_JR,
    VP_JRDOT,
    VP_ROTORS,
    VP_TMAP,
)

FloatArray = NDArray[np.float64]


@kernel
def limit(cmd: FloatArray, vp: FloatArray, out: FloatArray) -> int:
    """``out`` = ``cmd`` clipped to each rotor's [f_min, f_max]; returns how many were clipped."""
    n = cmd.shape[0]
    lo = VP_ROTORS + R_FMIN * n
    hi = VP_ROTORS + R_FMAX * n
    count = 0
    for i in range(n):
        v = cmd[i]
        if v > vp[hi + i]:
            v = vp[hi + i]
            count += 1
        elif v < vp[lo + i]:
            v = vp[lo + i]
            count += 1
        out[i] = v
    return count


@kernel
def no_output(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, out: FloatArray) -> None:
    """Thrust models log no output of their own (their state is the thrust, logged as such)."""


@helper
def thrust_speeds(f: FloatArray, n: int, vp: FloatArray) -> None:
    """The rest of the plant's input (:data:`rotorlab.conventions.ROTOR_INPUT_EXTRA`) for a
    model without rotor-speed dynamics: Ω_i = √(f_i / b) for a vehicle with rotor
    aerodynamics (their only reader; 0 for a rotor that pulls), else 0 — the square roots in
    every stage of every step would cost the loops that never read them; no gyroscopic
    momentum and no rotor acceleration (H = Ḣ = 0)."""
    if f.shape[0] < 2 * n + 2:
        return
    b = vp[VP_B]
    aero = vp[VP_AERO] + vp[VP_AERO + 1] + vp[VP_AERO + 2] + vp[VP_AERO + 3] > 0.0
    for i in range(n):
        f[n + i] = math.sqrt(f[i] / b) if aero and b > 0.0 and f[i] > 0.0 else 0.0
    f[2 * n] = 0.0
    f[2 * n + 1] = 0.0


def plant_input(thrusts: FloatArray, vp: FloatArray) -> FloatArray:
    """The plant's input ``f`` (2 N + 2) for the delivered ``thrusts`` of a model without
    rotor-speed dynamics (:func:`thrust_speeds`): for trims, linearisations and tests."""
    t = np.asarray(thrusts, dtype=float)
    n = t.shape[0]
    f = np.zeros(rotor_input_size(n))
    f[:n] = t
    thrust_speeds(f, n, np.asarray(vp, dtype=float))
    return f


@kernel
def thrust(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, f: FloatArray) -> None:
    """Delivered thrust: the lag state xf[nx + i] where τ > 0, the command where τ = 0."""
    n = cmd.shape[0]
    base = VP_ROTORS + R_TAU * n
    for i in range(n):
        if vp[base + i] > 0.0:
            f[i] = xf[nx + i]
        else:
            f[i] = cmd[i]
    thrust_speeds(f, n, vp)


@kernel
def deriv(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, xdot: FloatArray) -> None:
    """ȧ = (cmd − a)/τ where τ > 0, else 0; a = xf[nx:], written to xdot[nx:]."""
    n = cmd.shape[0]
    base = VP_ROTORS + R_TAU * n
    for i in range(n):
        tau = vp[base + i]
        if tau > 0.0:
            xdot[nx + i] = (cmd[i] - xf[nx + i]) / tau
        else:
            xdot[nx + i] = 0.0


# ------------------------------------------------------------------ rotor-speed motors
@helper
def _speed_command(cmd_i: float, b: float, wmin: float, wmax: float) -> float:
    """Ω_cmd = √(f_cmd / b) clipped to [Ω_min, Ω_max] (inverse of S0 eq. 2 per rotor)."""
    w = math.sqrt(cmd_i / b) if cmd_i > 0.0 else 0.0
    if w < wmin:
        return wmin
    if w > wmax:
        return wmax
    return w


@helper
def rotor_speed(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, i: int) -> float:
    """Ω_i [rad/s]: the motor state where τ_i > 0, else the clipped commanded speed."""
    n = cmd.shape[0]
    if vp[VP_ROTORS + R_TAU * n + i] > 0.0:
        return xf[nx + i]
    lo = VP_ROTORS + R_WMIN * n
    hi = VP_ROTORS + R_WMAX * n
    return _speed_command(cmd[i], vp[VP_B], vp[lo + i], vp[hi + i])


@kernel
def speed_thrust(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, f: FloatArray) -> None:
    """f_i = b Ω_i² (S0 eq. 2, S3 eq. 8), the speeds Ω_i, H = J_r Σ sign(c_i) Ω_i (S0 eq. 7)
    and Ḣ = J_r Σ sign(c_i) Ω̇_i with the motor's own Ω̇_i = (Ω_cmd,i − Ω_i)/τ_i (0 for a
    rotor without lag: its speed jumps, no acceleration is modelled; 0 unless the vehicle
    asks for the reaction, ``rotor_acceleration_torque``, its only reader)."""
    n = cmd.shape[0]
    b = vp[VP_B]
    c0 = VP_ROTORS + R_C * n
    tau0 = VP_ROTORS + R_TAU * n
    lo = VP_ROTORS + R_WMIN * n
    hi = VP_ROTORS + R_WMAX * n
    H = 0.0
    Hd = 0.0
    full = f.shape[0] >= 2 * n + 2
    react = vp[VP_JRDOT] != 0.0
    for i in range(n):
        w = rotor_speed(xf, nx, cmd, vp, i)
        f[i] = b * w * w
        s = 1.0 if vp[c0 + i] > 0.0 else -1.0
        H += s * w
        if full:
            f[n + i] = w
            tau = vp[tau0 + i]
            if tau > 0.0 and react:  # only where the plant reads it (a square root each)
                Hd += s * (_speed_command(cmd[i], b, vp[lo + i], vp[hi + i]) - w) / tau
    if full:
        f[2 * n] = vp[VP_JR] * H
        f[2 * n + 1] = vp[VP_JR] * Hd


@kernel
def speed_deriv(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, xdot: FloatArray) -> None:
    """Ω̇_i = (Ω_cmd,i − Ω_i)/τ_i with Ω_cmd = clip(√(f_cmd/b)) (first-order motor lag)."""
    n = cmd.shape[0]
    b = vp[VP_B]
    tau0 = VP_ROTORS + R_TAU * n
    lo = VP_ROTORS + R_WMIN * n
    hi = VP_ROTORS + R_WMAX * n
    for i in range(n):
        tau = vp[tau0 + i]
        if tau > 0.0:
            w_cmd = _speed_command(cmd[i], b, vp[lo + i], vp[hi + i])
            xdot[nx + i] = (w_cmd - xf[nx + i]) / tau
        else:
            xdot[nx + i] = 0.0


@kernel
def speed_output(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, out: FloatArray) -> None:
    """The real rotor speed Ω_i [rad/s] (logged as ``rotor_speed``)."""
    for i in range(cmd.shape[0]):
        out[i] = rotor_speed(xf, nx, cmd, vp, i)


# ---------------------------------------------------------- integer-command motors
@helper
def quantise_thrust(f_cmd: float, vp: FloatArray) -> float:
    """Thrust of the nearest integer motor command of F = c0 + c1 cmd + c2 cmd² (clipped)."""
    c0, c1, c2, cmax = vp[VP_TMAP], vp[VP_TMAP + 1], vp[VP_TMAP + 2], vp[VP_TMAP + 3]
    rhs_ = f_cmd - c0
    if c2 > 0.0:
        disc = c1 * c1 + 4.0 * c2 * rhs_
        cmd = (-c1 + math.sqrt(disc)) / (2.0 * c2) if disc > 0.0 else 0.0
    else:
        cmd = rhs_ / c1
    cmd = math.floor(cmd + 0.5)
    if cmd < 0.0:
        cmd = 0.0
    elif cmd > cmax:
        cmd = cmax
    return c0 + c1 * cmd + c2 * cmd * cmd


@kernel
def command_thrust(xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, f: FloatArray) -> None:
    """Thrust lag on the quantised command (``motor_model = "thrust-command"``)."""
    n = cmd.shape[0]
    base = VP_ROTORS + R_TAU * n
    for i in range(n):
        if vp[base + i] > 0.0:
            f[i] = xf[nx + i]
        else:
            f[i] = quantise_thrust(cmd[i], vp)
    thrust_speeds(f, n, vp)


@kernel
def command_deriv(
    xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, xdot: FloatArray
) -> None:
    """ȧ = (F(round(F⁻¹(cmd))) − a)/τ where τ > 0, else 0."""
    n = cmd.shape[0]
    base = VP_ROTORS + R_TAU * n
    for i in range(n):
        tau = vp[base + i]
        if tau > 0.0:
            xdot[nx + i] = (quantise_thrust(cmd[i], vp) - xf[nx + i]) / tau
        else:
            xdot[nx + i] = 0.0


@helper
def _speeds_of(out: FloatArray, vp: FloatArray) -> None:
    """Thrusts in ``out`` to the rotor speeds Ω = √(f/b) that give them (0 where f ≤ 0)."""
    b = vp[VP_B]
    for i in range(out.shape[0]):
        out[i] = math.sqrt(out[i] / b) if out[i] > 0.0 and b > 0.0 else 0.0


@kernel
def thrust_speed_output(
    xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, out: FloatArray
) -> None:
    """The thrust lag's rotor speeds Ω_i = √(f_i/b) [rad/s] (for a sensor; not logged)."""
    thrust(xf, nx, cmd, vp, out)
    _speeds_of(out, vp)


@kernel
def command_speed_output(
    xf: FloatArray, nx: int, cmd: FloatArray, vp: FloatArray, out: FloatArray
) -> None:
    """The command map's rotor speeds Ω_i = √(f_i/b) [rad/s] (for a sensor; not logged)."""
    command_thrust(xf, nx, cmd, vp, out)
    _speeds_of(out, vp)


# ------------------------------------------------------------------------ registrations
MOTOR_DISPERSIBLE = (
    Dispersible(
        "vehicle.motor_tau_s", "s", 0.0, 1.0, per_rotor=True, description="motor time constant"
    ),
    Dispersible(
        "vehicle.thrust_max_N", "N", 1e-6, 1e4, per_rotor=True, description="rotor thrust limit"
    ),
    Dispersible(
        "vehicle.rotor_c_m",
        "m",
        -1.0,
        1.0,
        per_rotor=True,
        description="torque-to-thrust ratio c_i (sign = spin direction)",
    ),
)
SPEED_DISPERSIBLE = (
    *MOTOR_DISPERSIBLE,
    Dispersible("vehicle.rotor_b_N_s2", "N s²", 1e-12, 1.0, description="thrust coefficient b"),
)


def _thrust_state(thrusts_N: FloatArray, vehicle: object) -> FloatArray:
    return np.asarray(thrusts_N, dtype=float).copy()


def _speed_state(thrusts_N: FloatArray, vehicle: object) -> FloatArray:
    b = vehicle.rotor_b_N_s2  # type: ignore[attr-defined]
    return np.sqrt(np.maximum(np.asarray(thrusts_N, dtype=float), 0.0) / b)


def _thrust_lag_block(
    ctx: BuildContext, thrust_k: object, deriv_k: object, speeds_k: object
) -> Block:
    """A motor whose state is the delivered thrust (the thrust lag, with or without a map);
    with the vehicle's b its output is the rotor speeds √(f/b) a sensor would read (its
    logs stay empty: the thrust is logged as such)."""
    speeds = ctx.vehicle.rotor_b_N_s2 is not None
    return Block(
        kernels={
            "thrust": thrust_k,
            "deriv": deriv_k,
            "limit": limit,
            "output": speeds_k if speeds else no_output,
        },
        state_names=tuple(f"thrust_{i}" for i in range(ctx.vehicle.n_rotors)),
        make_state=_thrust_state,
        dispersible=MOTOR_DISPERSIBLE,
        speed_output=speeds,
    )


def _needs(ctx: BuildContext, kind: str, field: str, why: str) -> None:
    if getattr(ctx.vehicle, field) is None:
        raise ValueError(f"{kind!r} needs vehicle.{field} ({why})")


@actuators.register("thrust", description="first-order thrust lag (S2), f = a")
def _build_thrust(spec: object, ctx: BuildContext) -> Block:
    return _thrust_lag_block(ctx, thrust, deriv, thrust_speed_output)


@actuators.register(
    "rotor-speed", description="rotor-speed motors (S0, S3): Ω lag, f = b Ω², gyroscopic H"
)
def _build_speed(spec: object, ctx: BuildContext) -> Block:
    _needs(ctx, "rotor-speed", "rotor_b_N_s2", "f = b Ω²")
    n = ctx.vehicle.n_rotors
    return Block(
        kernels={
            "thrust": speed_thrust,
            "deriv": speed_deriv,
            "limit": limit,
            "output": speed_output,
        },
        state_names=tuple(f"omega_{i}" for i in range(n)),
        logs=(LogVar("rotor_speed", "rad/s", "real rotor speed Ω (motor state)"),),
        make_state=_speed_state,
        dispersible=SPEED_DISPERSIBLE,
        rotor_speeds=True,
        speed_output=True,
    )


@actuators.register(
    "thrust-command", description="Crazyflie integer command map F(cmd), then the thrust lag"
)
def _build_command(spec: object, ctx: BuildContext) -> Block:
    _needs(ctx, "thrust-command", "thrust_map_N", "the map F = c0 + c1 cmd + c2 cmd²")
    return _thrust_lag_block(ctx, command_thrust, command_deriv, command_speed_output)
