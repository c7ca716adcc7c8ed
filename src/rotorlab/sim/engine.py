"""The closed-loop engine: one compiled loop for one vehicle, mapped over a batch.

Blocks are single-vehicle kernels passed in as compiled functions (numba specialises the
loop on them, so a user's own kernel compiles into the loop like a built-in one):

==================  ===========================================================
block               kernel signature
==================  ===========================================================
plant               ``deriv(t, x, f, d, vp, xdot)``, ``project(x)``,
                    ``check(x, vp) -> int``, ``output(x, y)``
actuators (motors)  ``thrust(a, cmd, vp, f)``, ``deriv(a, cmd, vp, adot)``
integrator          ``step(plant_deriv, thrust, act_deriv, t, h, xf, cmd, d, vp, nx, ws)``
controller          ``outer(t, y, r, cs, cp) -> int`` (status, 0 = ok),
                    ``inner(t, y, cs, cp, cmd) -> int`` (number of clipped rotors)
reference           ``ref(t, rp, r)``
disturbance         ``dist(t, xf, ds, dp, rng, d)``
==================  ===========================================================

Timing (all rates are integer divisors of the physics rate; the Python layer refuses any
other choice): at physics step k (t = k h), in this order,

1. if k is an outer or inner tick: y = output(x), fly-away check;
2. outer tick: r = ref(t), outer(...) (its outputs are held until the next outer tick);
3. inner tick: cmd = inner(...) (zero-order hold until the next inner tick); a NaN command
   stops the run; clipped rotors add one inner period to the saturation time;
4. log tick: the state, measurement, command and delivered thrust at t are stored;
5. d = dist(t, ...) (held over the step), one integrator step, plant projection, NaN check,
   plant check (e.g. the Euler model's singularity).

Every vehicle's run depends only on its own rows of the inputs, so a result does not depend on
batch size, batch position or thread count.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel, parallel_kernel
from rotorlab.status import DIVERGED, NAN_COMMAND, NAN_STATE

FloatArray = NDArray[np.float64]


@kernel
def run_vehicle(
    plant_deriv: Any,
    plant_project: Any,
    plant_check: Any,
    plant_output: Any,
    act_thrust: Any,
    act_deriv: Any,
    integrator: Any,
    ctrl_outer: Any,
    ctrl_inner: Any,
    ref_fn: Any,
    dist_fn: Any,
    vp: FloatArray,
    cp: FloatArray,
    rp: FloatArray,
    dp: FloatArray,
    xf: FloatArray,
    cs: FloatArray,
    ds: FloatArray,
    rng: NDArray[np.uint64],
    nx: int,
    h: float,
    n_steps: int,
    r_inner: int,
    r_outer: int,
    r_log: int,
    max_distance: float,
    max_rate: float,
    log_x: FloatArray,
    log_y: FloatArray,
    log_cmd: FloatArray,
    log_f: FloatArray,
    log_sat: FloatArray,
    out_stats: FloatArray,
) -> int:
    """Run one vehicle in place; returns the status code.

    ``out_stats`` (3) receives [time of stop or end [s], saturation time [s], steps done].
    """
    n_rotor = log_cmd.shape[1]
    nxf = xf.shape[0]
    y = np.zeros(12)
    r = np.zeros(12)
    d = np.zeros(9)
    cmd = np.zeros(n_rotor)
    fbuf = np.zeros(n_rotor)
    ws = np.zeros((6, max(nxf, n_rotor)))
    dt_inner = h * r_inner
    sat_time = 0.0
    last_clip = 0.0
    status = 0
    k = 0
    for k in range(n_steps + 1):
        t = k * h
        outer_tick = k % r_outer == 0
        inner_tick = k % r_inner == 0
        log_tick = k % r_log == 0
        if outer_tick or inner_tick or log_tick:
            plant_output(xf, y)
            dist2 = y[0] * y[0] + y[1] * y[1] + y[2] * y[2]
            rate2 = y[9] * y[9] + y[10] * y[10] + y[11] * y[11]
            if dist2 > max_distance * max_distance or rate2 > max_rate * max_rate:
                status = DIVERGED
                break
        if outer_tick:
            ref_fn(t, rp, r)
            st = ctrl_outer(t, y, r, cs, cp)
            if st != 0:
                status = st
                break
        if inner_tick:
            nclip = ctrl_inner(t, y, cs, cp, cmd)
            bad = False
            for i in range(n_rotor):
                if not math.isfinite(cmd[i]):
                    bad = True
            if bad:
                status = NAN_COMMAND
                break
            last_clip = float(nclip)
            if nclip > 0:
                sat_time += dt_inner
        if log_tick:
            j = k // r_log
            for i in range(nxf):
                log_x[j, i] = xf[i]
            for i in range(12):
                log_y[j, i] = y[i]
            act_thrust(xf, nx, cmd, vp, fbuf)
            for i in range(n_rotor):
                log_cmd[j, i] = cmd[i]
                log_f[j, i] = fbuf[i]
            log_sat[j] = last_clip
        if k == n_steps:
            break
        dist_fn(t, xf, ds, dp, rng, d)
        integrator(plant_deriv, act_thrust, act_deriv, t, h, xf, cmd, d, vp, nx, ws)
        plant_project(xf)
        finite = True
        for i in range(nxf):
            if not math.isfinite(xf[i]):
                finite = False
        if not finite:
            status = NAN_STATE
            k += 1
            break
        st = plant_check(xf, vp)
        if st != 0:
            status = st
            k += 1
            break
    out_stats[0] = k * h
    out_stats[1] = sat_time
    out_stats[2] = k
    return status


@parallel_kernel
def run_batch(
    plant_deriv: Any,
    plant_project: Any,
    plant_check: Any,
    plant_output: Any,
    act_thrust: Any,
    act_deriv: Any,
    integrator: Any,
    ctrl_outer: Any,
    ctrl_inner: Any,
    ref_fn: Any,
    dist_fn: Any,
    vp: FloatArray,
    cp: FloatArray,
    rp: FloatArray,
    dp: FloatArray,
    xf: FloatArray,
    cs: FloatArray,
    ds: FloatArray,
    rng: NDArray[np.uint64],
    nx: int,
    h: float,
    n_steps: int,
    r_inner: int,
    r_outer: int,
    r_log: int,
    max_distance: float,
    max_rate: float,
    log_x: FloatArray,
    log_y: FloatArray,
    log_cmd: FloatArray,
    log_f: FloatArray,
    log_sat: FloatArray,
    out_stats: FloatArray,
    status: NDArray[np.int64],
) -> None:
    """``run_vehicle`` for every row b of the batch arrays, in parallel (``prange``)."""
    for b in numba.prange(xf.shape[0]):
        status[b] = run_vehicle(
            plant_deriv, plant_project, plant_check, plant_output, act_thrust, act_deriv,
            integrator, ctrl_outer, ctrl_inner, ref_fn, dist_fn,
            vp[b], cp[b], rp, dp[b], xf[b], cs[b], ds[b], rng[b],
            nx, h, n_steps, r_inner, r_outer, r_log, max_distance, max_rate,
            log_x[b], log_y[b], log_cmd[b], log_f[b], log_sat[b], out_stats[b],
        )  # fmt: skip
