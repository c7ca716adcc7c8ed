"""Fixed-step integrators and the adaptive reference path.

The fixed-step integrators live in the loop template (:mod:`rotorlab.sim._loop_template`,
one ``step`` kernel whose stages are a loop around one right-hand-side call) so that they call
the bound plant directly; a compiled loop module exposes it as
``step(t, h, xf, cmd, eff, d, vp, nx, k1, k2, k3, k4, xt, fbuf)`` (one vehicle, one step of
size h, in place).

``xf`` is the engine state (plant states then actuator states), ``cmd`` the per-rotor command
held over the step (zero-order hold), ``eff`` the rotors' effectiveness, ``d`` the disturbance
held over the step; k1…k4, xt and fbuf are workspaces. The plant's ``project`` (quaternion
renormalisation) is applied by the engine after the step, not inside the stages.

* ``"rk4"`` — classical 4th-order Runge–Kutta (the default).
* ``"euler"`` — explicit Euler (1st order), for teaching and convergence tests.
* :func:`solve_reference` — ``scipy.integrate.solve_ivp`` (DOP853, tight tolerances) over one
  held interval, the accuracy reference of the tests and of docs/performance.md P4.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

FloatArray = NDArray[np.float64]


ORDER = {"rk4": 4, "euler": 1}
"""Order of accuracy of each fixed-step integrator."""


def solve_reference(
    engine: ModuleType,
    t0: float,
    t1: float,
    xf: FloatArray,
    cmd: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
    *,
    eff: FloatArray | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> FloatArray:
    """Integrate the engine state over [t0, t1] with DOP853 (adaptive), inputs held.

    ``engine`` is a compiled loop module (``Engine.module`` of
    :func:`rotorlab.sim.engine.compile_engine`); its ``derivative`` kernel is the right-hand
    side. No projection is applied inside; the caller projects at interval ends like the engine.
    ``eff``: rotor effectiveness (default 1).
    """

    lam = np.ones(cmd.shape[0]) if eff is None else eff

    def f(t: float, x: FloatArray) -> FloatArray:
        return np.asarray(engine.derivative(t, x, cmd, lam, d, vp, nx))

    sol = solve_ivp(f, (t0, t1), np.array(xf, dtype=float), method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover - DOP853 on smooth RHS
        raise RuntimeError(f"reference integration failed: {sol.message}")
    return np.asarray(sol.y[:, -1], dtype=float)
