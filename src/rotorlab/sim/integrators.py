"""Fixed-step integrators as kernels, and the adaptive reference path.

Kernel signature (one vehicle, one step of size h, in place)::

    step(plant_deriv, act_thrust, act_deriv, t, h, xf, cmd, d, vp, nx, ws)

``xf`` is the engine state (plant states then actuator states), ``cmd`` the per-rotor command
held over the step (zero-order hold), ``d`` the disturbance held over the step, ``ws`` a (6,
max(len(xf), N)) workspace (rows taken once per step; no slicing inside the stages). The plant's ``project`` (quaternion renormalisation) is applied by the
engine after the step, not inside the stages.

* :func:`rk4_step` — classical 4th-order Runge–Kutta (the default).
* :func:`euler_step` — explicit Euler (1st order), for teaching and convergence tests.
* :func:`solve_reference` — ``scipy.integrate.solve_ivp`` (DOP853, tight tolerances) over one
  held interval, the accuracy reference of the tests and of PERFORMANCE.md P4.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from rotorlab._jit import helper, kernel

FloatArray = NDArray[np.float64]


@helper
def rhs(
    plant_deriv: Any,
    act_thrust: Any,
    act_deriv: Any,
    t: float,
    xf: FloatArray,
    cmd: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
    fbuf: FloatArray,
    out: FloatArray,
) -> None:
    """Derivative of the engine state: plant driven by the delivered thrust, plus motors."""
    act_thrust(xf, nx, cmd, vp, fbuf)
    plant_deriv(t, xf, fbuf, d, vp, out)
    act_deriv(xf, nx, cmd, vp, out)


@kernel
def rk4_step(
    plant_deriv: Any,
    act_thrust: Any,
    act_deriv: Any,
    t: float,
    h: float,
    xf: FloatArray,
    cmd: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
    ws: FloatArray,
) -> None:
    """Classical RK4 step in place. ``ws`` (6, n) holds k1…k4, the stage state and thrusts."""
    n = xf.shape[0]
    k1, k2, k3, k4, xt = ws[0], ws[1], ws[2], ws[3], ws[4]
    fbuf = ws[5, : cmd.shape[0]]
    rhs(plant_deriv, act_thrust, act_deriv, t, xf, cmd, d, vp, nx, fbuf, k1)
    for i in range(n):
        xt[i] = xf[i] + 0.5 * h * k1[i]
    rhs(plant_deriv, act_thrust, act_deriv, t + 0.5 * h, xt, cmd, d, vp, nx, fbuf, k2)
    for i in range(n):
        xt[i] = xf[i] + 0.5 * h * k2[i]
    rhs(plant_deriv, act_thrust, act_deriv, t + 0.5 * h, xt, cmd, d, vp, nx, fbuf, k3)
    for i in range(n):
        xt[i] = xf[i] + h * k3[i]
    rhs(plant_deriv, act_thrust, act_deriv, t + h, xt, cmd, d, vp, nx, fbuf, k4)
    h6 = h / 6.0
    for i in range(n):
        xf[i] += h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@kernel
def euler_step(
    plant_deriv: Any,
    act_thrust: Any,
    act_deriv: Any,
    t: float,
    h: float,
    xf: FloatArray,
    cmd: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
    ws: FloatArray,
) -> None:
    """Explicit Euler step in place."""
    k1, fbuf = ws[0], ws[5, : cmd.shape[0]]
    rhs(plant_deriv, act_thrust, act_deriv, t, xf, cmd, d, vp, nx, fbuf, k1)
    for i in range(xf.shape[0]):
        xf[i] += h * k1[i]


INTEGRATORS = {"rk4": rk4_step, "euler": euler_step}
ORDER = {"rk4": 4, "euler": 1}


def get_integrator(name: str) -> Any:
    """The fixed-step integrator kernel called ``name``."""
    try:
        return INTEGRATORS[name]
    except KeyError:
        raise ValueError(
            f"unknown integrator {name!r}; choose one of {', '.join(INTEGRATORS)}"
        ) from None


def solve_reference(
    plant_deriv: Any,
    act_thrust: Any,
    act_deriv: Any,
    t0: float,
    t1: float,
    xf: FloatArray,
    cmd: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
    *,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> FloatArray:
    """Integrate the engine state over [t0, t1] with DOP853 (adaptive), inputs held.

    No projection is applied inside; the caller projects at interval ends like the engine.
    """
    fbuf = np.empty(cmd.shape[0])

    def f(t: float, x: FloatArray) -> FloatArray:
        out = np.empty_like(x)
        rhs(plant_deriv, act_thrust, act_deriv, t, x, cmd, d, vp, nx, fbuf, out)
        return out

    sol = solve_ivp(f, (t0, t1), np.array(xf, dtype=float), method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover - DOP853 on smooth RHS
        raise RuntimeError(f"reference integration failed: {sol.message}")
    return np.asarray(sol.y[:, -1], dtype=float)
