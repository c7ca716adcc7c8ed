"""Template of the compiled closed loop (do not import blocks here by hand).

:func:`rotorlab.sim.engine.compile_engine` copies this file, replaces the BINDINGS section
with imports of the chosen block kernels, writes the copy into the engine cache folder and
imports it. The blocks are then module globals, so numba calls them directly and can inline
them (passing kernels as arguments was measured 3× slower: the calls became indirect).
As it stands the file is valid Python bound to the default blocks, so it can be read, run
and stepped through (``NUMBA_DISABLE_JIT=1``) like any module.

See :mod:`rotorlab.sim.engine` for the block interfaces and the tick order.
"""

# ruff: noqa: I001  (import sorting would move lines across the BINDINGS markers)
from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import borrow, helper, kernel, loop, scratch, window
from rotorlab.conventions import MEASUREMENT, N_DIST, N_MEAS
from rotorlab.references import REF_SIZE
from rotorlab.sim.accumulate import accumulate
from rotorlab.sim.records import Clock, Limits, LoopState, Logs, Params, State
from rotorlab.status import (
    CONTROLLER_BAD_STATUS,
    CRASHED,
    DIVERGED,
    KERNEL_STATUS_MAX,
    NAN_COMMAND,
    NAN_STATE,
    PLANT_BAD_STATUS,
    TUMBLED,
)

# --- BINDINGS (replaced by rotorlab.sim.engine.compile_engine) ---
from rotorlab.actuators.faults import apply_faults as fault_fn
from rotorlab.actuators.motors import deriv as act_deriv
from rotorlab.actuators.motors import limit as act_limit
from rotorlab.actuators.motors import no_output as act_output
from rotorlab.actuators.motors import thrust as act_thrust
from rotorlab.control.cascaded_pid import inner as ctrl_inner
from rotorlab.control.cascaded_pid import outer as ctrl_outer
from rotorlab.environment.wind import wind_disturbance as dist_fn
from rotorlab.plants.rigid_body import check as plant_check
from rotorlab.plants.rigid_body import deriv as plant_deriv
from rotorlab.plants.rigid_body import output as plant_output
from rotorlab.plants.rigid_body import project as plant_project
from rotorlab.references import reference as ref_fn
from rotorlab.sensors import sense as sense_fn
from rotorlab.sim.worlds import no_interaction as interact_fn

INTEGRATOR = 0  # 0: RK4, 1: explicit Euler
EFFECTIVENESS = 1  # 1: a fault block may set λ < 1 (0 compiles the product out)
N_ROTORS = 0  # the rotor count N compiled in (0: from the arrays at run time)
N_STATES = 0  # the engine-state length compiled in (0: from the arrays at run time)
N_PLANT = 0  # the plant-state count nx compiled in (0: from the clock at run time)
N_Y = N_MEAS  # entries of the plant's output y (the 12 of MEASUREMENT, then its own)
N_YC = N_MEAS  # entries of what the controller reads (y's, then the sensing block's own)
INTERACT = 0  # 1: the world's interactions (loop state iw) add to d at every physics step
LOG_D = 0  # 1: d is logged at log ticks (air moves, or a world); 0 compiles it out
SENSE_SPEEDS = 0  # 1: the sensing block reads the rotor speeds (after y's entries)
PV_STATE = 0  # 1: the plant's state starts with p_W, v_W, which its output copies
# --- END BINDINGS ---

FloatArray = NDArray[np.float64]
# entries of f compiled in: thrusts, speeds, H, Ḣ (rotorlab.conventions.ROTOR_INPUT_EXTRA)
N_F = 2 * N_ROTORS + 2 if N_ROTORS > 0 else 0
# y's entries: the plant's, then the rotor speeds where the sensing block reads them
N_YS = N_Y if not SENSE_SPEEDS else (N_Y + N_ROTORS if N_ROTORS > 0 else 0)
N_SPD = N_ROTORS if SENSE_SPEEDS else 1  # the actuator's output for the sensing (unused: 1)
# the measurement entries the loop reads, by name (numba folds module integers: the machine
# code is that of literal indices)
Y_X, Y_Y, Y_Z = (MEASUREMENT.index(n) for n in ("p_W_x", "p_W_y", "p_W_z"))
Y_ROLL, Y_PITCH = MEASUREMENT.index("roll"), MEASUREMENT.index("pitch")
Y_WX, Y_WY, Y_WZ = (MEASUREMENT.index(n) for n in ("w_B_x", "w_B_y", "w_B_z"))
# the loop state's fixed entries (rotorlab.sim.records.LoopState), by name
LS_K, LS_J, LS_STATUS, LS_PHASE = LoopState.K, LoopState.J, LoopState.STATUS, LoopState.PHASE
LS_DONE, LS_SAT, LS_CLIP, LS_HEAD = LoopState.DONE, LoopState.SAT, LoopState.CLIP, LoopState.HEAD
LS_N_OUTER, LS_N_INNER, LS_N_LOG = LoopState.N_OUTER, LoopState.N_INNER, LoopState.N_LOG
LS_N_SA, LS_N_SB, LS_N_METRIC = LoopState.N_SA, LoopState.N_SB, LoopState.N_METRIC


@helper
def rhs(
    t: float,
    xf: FloatArray,
    cmd: FloatArray,
    eff: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
    fbuf: FloatArray,
    out: FloatArray,
) -> None:
    """Derivative of the engine state: the plant driven by the delivered thrust, plus motors.

    The delivered thrust is the actuator's times the rotor's effectiveness λ_i (S3 eq. 17: a
    damaged rotor spins as commanded and delivers λ b Ω²; the fault block sets λ).
    """
    act_thrust(xf, nx, cmd, vp, fbuf)
    if EFFECTIVENESS:  # a compile-time constant: measured, the product in the hot path
        for i in range(cmd.shape[0]):  # halved the loop's speed when no rotor is damaged
            fbuf[i] *= eff[i]
    plant_deriv(t, xf, fbuf, d, vp, out)
    act_deriv(xf, nx, cmd, vp, out)


@kernel
def step(
    t: float,
    h: float,
    xf: FloatArray,
    cmd: FloatArray,
    eff: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
    k1: FloatArray,
    k2: FloatArray,
    k3: FloatArray,
    k4: FloatArray,
    xt: FloatArray,
    fbuf: FloatArray,
) -> None:
    """One step of the bound integrator in place: classical RK4 (``INTEGRATOR = 0``) or
    explicit Euler (1); k1, k2, xt (len(xf)) and fbuf (2 N + 2) are workspaces (k3, k4 unused).

    The stages are one loop around one ``rhs`` call: the loop's compile time grows with the
    number of places a kernel is inlined (numba copies its IR to every call site); with this
    and a single reference call site the first compile of ``beuchat-step`` went from 27 s to
    11 s, at the same speed (measured). k3 and k4 stay in the signature (the Python driver's
    adaptive step takes the same arguments). k1 holds the stage's derivative, k2 the
    weighted sum k1 + 2 k2 + 2 k3 + k4, added in that order (the same rounding as the sum
    written out). Workspaces are separate arrays, not rows of one: slicing in the hot loop
    costs two atomic reference-count operations per slice (measured ~2× on the whole loop).
    """
    n = xt.shape[0]  # the loop's workspace: of constant length when N_STATES is compiled in
    for i in range(n):
        xt[i] = xf[i]
    n_stages = 4 if INTEGRATOR == 0 else 1
    for stage in range(n_stages):
        ts = t
        if stage == 1 or stage == 2:
            ts = t + 0.5 * h
        elif stage == 3:
            ts = t + h
        rhs(ts, xt, cmd, eff, d, vp, nx, fbuf, k1)
        if INTEGRATOR != 0:
            for i in range(n):
                xf[i] += h * k1[i]
        elif stage == 0:  # one fused loop per stage (measured ~4 % faster than two)
            c = 0.5 * h
            for i in range(n):
                k2[i] = k1[i]
                xt[i] = xf[i] + c * k1[i]
        elif stage < 3:
            c = h if stage == 2 else 0.5 * h
            for i in range(n):
                k2[i] += 2.0 * k1[i]
                xt[i] = xf[i] + c * k1[i]
        else:
            h6 = h / 6.0
            for i in range(n):
                xf[i] += h6 * (k2[i] + k1[i])


@kernel
def derivative(
    t: float,
    xf: FloatArray,
    cmd: FloatArray,
    eff: FloatArray,
    d: FloatArray,
    vp: FloatArray,
    nx: int,
) -> FloatArray:
    """The engine-state derivative (for the adaptive reference path and tests)."""
    out = np.zeros(xf.shape[0])
    fbuf = np.zeros(2 * cmd.shape[0] + 2)
    rhs(t, xf, cmd, eff, d, vp, nx, fbuf, out)
    return out


@helper
def known_status(st: float, bad: int) -> int:
    """A kernel's non-zero status as the loop records it: the code itself when it is one of
    1 … KERNEL_STATUS_MAX (an integer, or a float holding one), else ``bad`` (the block's
    BAD_STATUS): a status of 0.5 once stopped the run yet read as complete, one of 99 failed
    only after the flight, naming no block."""
    if st >= 1 and st <= KERNEL_STATUS_MAX and st == math.floor(st):
        return int(st)
    return bad


@helper
def ls_offsets(n_rotor: int) -> tuple[int, int, int, int, int, int, int]:
    """Where the loop state's parts start (:class:`rotorlab.sim.records.LoopState`'s layout,
    after its head): cmd, cmd_applied, λ (N each), y, y_ctrl, r, iw."""
    o_cmd = LS_HEAD
    o_app = o_cmd + n_rotor
    o_eff = o_app + n_rotor
    o_y = o_eff + n_rotor
    o_yc = o_y + N_Y
    o_r = o_yc + N_YC
    return o_cmd, o_app, o_eff, o_y, o_yc, o_r, o_r + REF_SIZE


@kernel
def run_vehicle(
    p: Params,
    s: State,
    c: Clock,
    lim: Limits,
    lg: Logs,
    ticks: int,
    full: bool = True,
    in_place: bool = False,
) -> int:
    """Run one vehicle in place (records of :mod:`rotorlab.sim.records`); returns the status.

    ``lg.stats`` (3) receives [time of stop or end [s], saturation time [s], steps done];
    ``lg.cs`` (n_log, k) the first k controller-state entries (k may be 0), ``lg.act``
    (n_log, N or 0) the actuator block's output (e.g. rotor speeds), ``lg.acc`` the metric
    accumulators (:mod:`rotorlab.sim.accumulate`).

    Inlined into ``run_rows`` (``@kernel``), its one compiled caller: compiled as a function
    of its own, LLVM optimised its machine code twice (alone, then again linked into
    ``run_rows``); inlined, the first compile of ``beuchat-step`` took 17 % less (measured),
    at the same speed. The Python driver runs its Python function.

    ``ticks`` (``c.ticks`` for a batch, 1 for the vehicles of a world) ≥ 0 pauses the run
    that many physics steps after where it stands, after measuring there (``full`` False: a
    pause between ticks that only the world's interactions read — with ``PV_STATE`` the true
    output's p_W, v_W alone, copied from the state, the rest of y as last measured); the loop
    state ``s.ls`` (:class:`rotorlab.sim.records.LoopState`) holds what the loop keeps between
    ticks, so the next call resumes exactly there (−1: to the end).
    A run already stopped or finished returns its status at once. ``in_place`` (a world's
    vehicle, which resumes at every physics step): the measurement y and the three rotor
    records (cmd, cmd_applied, λ) are worked on where the loop state keeps them, not copied
    to the stack and back at every call (measured +5 % on a 16-vehicle world, the same bits;
    the batch keeps its stack copies, whose freedom from aliasing LLVM uses over a whole
    run). Not with measured rotor speeds (``SENSE_SPEEDS``: y is longer than its record).

    One function, in the tick order of :mod:`rotorlab.sim.engine` (1 measure and check,
    2 outer, 3 inner, 4 log, 5 disturbance and step): split into four inlined helpers
    (measure, command, log sample, advance) it flew the same bits 6-10 % slower
    (``benchmarks/ab_loop.py beuchat-step``, 60 interleaved rounds: 0.936 and 0.900 of this
    loop's speed), so the tick body stays here, its steps marked by the comments below.
    """
    # unpack the records once: taking an array out of a tuple inside the loop costs two
    # atomic reference-count operations per access (measured: the loop ran at half speed)
    vp, cp, rp, dp, fp, ep = p.vp, p.cp, p.rp, p.dp, p.fp, p.ep
    xf_run, cs, ds, es, rng_d, rng_s, ls = s.xf, s.cs, s.ds, s.es, s.rng_d, s.rng_s, s.ls
    h, n_steps = c.h, c.n_steps
    nx = N_PLANT if N_PLANT > 0 else c.nx  # constant: the actuator states' offsets fold
    r_inner, r_outer, r_log, r_sa, r_sb = c.r_inner, c.r_outer, c.r_log, c.r_sa, c.r_sb
    r_metric = c.r_metric
    max_distance, max_rate = lim.max_distance, lim.max_rate
    min_tilt_cos, ground_z, hover = lim.min_tilt_cos, lim.ground_z, lim.hover
    log_x, log_y, log_yc, log_cmd, log_f = lg.x, lg.y, lg.yc, lg.cmd, lg.f
    log_sat, log_cs, log_act, stats, acc = lg.sat, lg.cs, lg.act, lg.stats, lg.acc
    log_d = lg.d
    # a run stopped or ended earlier stays so (the steppable world calls again until reset)
    if ls[LS_DONE] != 0.0 or ls[LS_STATUS] != 0.0:
        return int(ls[LS_STATUS])
    # a compile-time N gives the per-rotor arrays a constant size, and the kernels' rotor
    # loops constant trip counts (Bindings.rotors; measured −29 % on the RK4 step)
    n_rotor = N_ROTORS if N_ROTORS > 0 else log_cmd.shape[1]
    nxf = N_STATES if N_STATES > 0 else xf_run.shape[0]  # constant: unrolled stage loops
    # the engine state is flown in its own row (borrowed, no reference count): a heap copy
    # per call cost a world's vehicles, which resume at every step, an allocation each
    # (measured +10 % for a 16-vehicle world without it, the batch unchanged: ab_loop 0.998,
    # same bits); a copy on the stack, like the arrays below, was 10 % slower
    xf = xf_run
    # the loop's work arrays, on its stack where their sizes are compile-time constants
    # (rotorlab._jit.scratch): LLVM then knows that a store to one changes no other array
    # and keeps values in registers through the inlined kernels (measured +5 % on the loop)
    o_cmd, o_app, o_eff, o_y, o_yc, o_r, o_iw = ls_offsets(n_rotor)
    # a world's vehicle, resumed at every step, measures and commands where its loop state
    # holds y and the rotor records (docstring; a compile-time constant at each call site);
    # y_ctrl stays a stack copy: on the heap, LLVM fused the controller's arithmetic
    # differently and a one-vehicle world left the batch's bits
    in_ls = in_place and not SENSE_SPEEDS
    if in_ls:
        y = window(ls, o_y, N_Y)
        cmd = window(ls, o_cmd, n_rotor)
        cmd_applied = window(ls, o_app, n_rotor)
        eff = window(ls, o_eff, n_rotor)
    else:
        y = scratch(N_YS, N_Y + SENSE_SPEEDS * n_rotor)
        cmd = scratch(N_ROTORS, n_rotor)  # the controller's demand
        cmd_applied = scratch(N_ROTORS, n_rotor)  # what the rotors are asked for, after faults
        eff = scratch(N_ROTORS, n_rotor)  # rotor effectiveness λ (fault block)
    yc = scratch(N_YC, N_YC)  # what the controller reads (truth or estimate, sensing block)
    spd = scratch(N_SPD, n_rotor if SENSE_SPEEDS else 1)
    r = scratch(REF_SIZE, REF_SIZE)  # the reference at this step's outer or metric tick
    d = scratch(N_DIST, N_DIST)
    cmd_lim = scratch(N_ROTORS, n_rotor)  # within the actuators' limits
    fbuf = scratch(N_F, 2 * n_rotor + 2)  # thrusts, speeds, momentum and its rate (motor)
    k1 = scratch(N_STATES, nxf)
    k2 = scratch(N_STATES, nxf)
    k3 = scratch(N_STATES, nxf)
    k4 = scratch(N_STATES, nxf)
    xt = scratch(N_STATES, nxf)
    fstage = scratch(N_F, 2 * n_rotor + 2)
    dt_inner = h * r_inner
    tilt_clear = lim.tilt_clear  # |γ| + |β| below it: no cosine needed (an acos, made once)
    # the loop state (rotorlab.sim.records.LoopState): a fresh run, or one resumed where an
    # earlier call paused it (everything the loop holds from one tick to the next)
    k0 = int(ls[LS_K])
    measured = ls[LS_PHASE] != 0.0  # step k0's measurement is taken: the controller is next
    if k0 == 0 and not measured:
        sat_time = 0.0
        last_clip = 0.0
        j = 0  # the next log row
        for i in range(n_rotor):
            eff[i] = 1.0
        st0 = plant_check(xf, vp)  # a start at a singular state stops with the plant's status
        if st0 != 0:
            stats[0] = 0.0
            stats[1] = 0.0
            stats[2] = 0
            status = known_status(st0, PLANT_BAD_STATUS)
            ls[LS_STATUS] = status
            return status
    else:
        sat_time = ls[LS_SAT]
        last_clip = ls[LS_CLIP]
        j = int(ls[LS_J])
        if not in_ls:
            for i in range(n_rotor):
                cmd[i] = ls[o_cmd + i]
                cmd_applied[i] = ls[o_app + i]
                eff[i] = ls[o_eff + i]
            for i in range(N_Y):
                y[i] = ls[o_y + i]
        for i in range(N_YC):
            yc[i] = ls[o_yc + i]
    # where this call pauses: after measuring step k_pause (never, for a whole run)
    k_pause = n_steps + 1 if ticks < 0 else k0 + ticks
    # the ticks come from one counter per rate (n_x = k mod r_x, j = k // r_log): five integer
    # divisions per step by rates known only at run time were measured at 3-4 % of the loop;
    # the counters are kept in the loop state (k0 mod r_x at every call of a world's vehicle,
    # which resumes at every step, was 1.2 % of a 16-vehicle world) and advance after the
    # step, so a pause, which breaks before it, stores those of the step it resumes at
    n_outer = int(ls[LS_N_OUTER])
    n_inner = int(ls[LS_N_INNER])
    n_log = int(ls[LS_N_LOG])
    n_sa = int(ls[LS_N_SA])
    n_sb = int(ls[LS_N_SB])
    n_metric = int(ls[LS_N_METRIC])
    status = 0
    paused = False
    k = k0
    for k in range(k0, n_steps + 1):
        t = k * h
        outer_tick = n_outer == 0
        inner_tick = n_inner == 0
        log_tick = n_log == 0
        sense_tick = n_sa == 0 or n_sb == 0
        metric_tick = n_metric == 0
        any_tick = outer_tick or inner_tick or log_tick or sense_tick or metric_tick
        if measured:  # resumed after this step's measurement (taken by the previous call)
            measured = False
        elif any_tick:  # 1. measure
            plant_output(xf, y)
            dist2 = y[Y_X] * y[Y_X] + y[Y_Y] * y[Y_Y] + y[Y_Z] * y[Y_Z]
            rate2 = y[Y_WX] * y[Y_WX] + y[Y_WY] * y[Y_WY] + y[Y_WZ] * y[Y_WZ]
            if dist2 > max_distance * max_distance or rate2 > max_rate * max_rate:
                status = DIVERGED
                break
            if y[Y_Z] < ground_z:
                status = CRASHED
                break
            # cos γ cos β ≥ cos(|γ| + |β|) (for |γ| + |β| ≤ π): below tilt_clear no cosine is
            # needed (two per tick were measured at ~5 % of the loop); the margin covers rounding
            if abs(y[Y_ROLL]) + abs(y[Y_PITCH]) >= tilt_clear:
                if math.cos(y[Y_ROLL]) * math.cos(y[Y_PITCH]) < min_tilt_cos:
                    status = TUMBLED
                    break
            if SENSE_SPEEDS:  # what a rotor-speed sensor reads: after the plant's entries
                act_output(xf, nx, cmd_applied, vp, spd)
                for i in range(n_rotor):
                    y[N_Y + i] = spd[i]
            sense_fn(k, y, cmd_applied, es, ep, rng_s, yc)
        paused = k == k_pause  # a pause: what the world observes is what was measured here
        if paused and not any_tick:  # the true output at the pause, for the world
            if PV_STATE and not full:  # only the interactions read it: p_W, v_W suffice
                for i in range(6):
                    y[i] = xf[i]
            else:
                plant_output(xf, y)
        # 2. outer tick (the reference also at metric ticks and at a pause the caller
        # observes, not at one only the interactions read; one call site: each inlined copy
        # costs compile time)
        if outer_tick or metric_tick or (paused and full):
            ref_fn(t, rp, r)
        if paused:
            break
        if outer_tick:
            st = ctrl_outer(t, yc, r, cs, cp)
            if st != 0:
                status = known_status(st, CONTROLLER_BAD_STATUS)
                break
        if inner_tick:  # 3. inner tick: command, actuator limits, faults
            nclip = ctrl_inner(t, yc, cs, cp, cmd)
            bad = False
            for i in range(n_rotor):
                if not math.isfinite(cmd[i]):
                    bad = True
            if bad:
                status = NAN_COMMAND
                break
            nlim = act_limit(cmd, vp, cmd_lim)  # the actuators' physical limits
            fault_fn(t, cmd_lim, fp, cmd_applied, eff)
            last_clip = float(max(nclip, nlim))
            if last_clip > 0.0:
                sat_time += dt_inner
        if metric_tick:  # sampled where the log samples: after this step's inner tick
            accumulate(t, y, r, cmd, hover, last_clip, acc)
        if log_tick:  # 4. log tick
            for i in range(nxf):
                log_x[j, i] = xf[i]
            for i in range(N_Y):
                log_y[j, i] = y[i]
            for i in range(N_YC):
                log_yc[j, i] = yc[i]
            act_thrust(xf, nx, cmd_applied, vp, fbuf)
            for i in range(n_rotor):
                log_cmd[j, i] = cmd[i]
                log_f[j, i] = fbuf[i] * eff[i]
            if log_act.shape[1] > 0:
                act_output(xf, nx, cmd_applied, vp, log_act[j])
            log_sat[j] = last_clip
            for i in range(log_cs.shape[1]):
                log_cs[j, i] = cs[i]
            j += 1
        if k == n_steps:
            ls[LS_DONE] = 1.0
            break
        dist_fn(t, xf, ds, dp, rng_d, d)  # 5. disturbance, one step, projection, checks
        if INTERACT:  # the world's share, from the other vehicles and the ground
            for i in range(N_DIST):
                d[i] += ls[o_iw + i]
        if LOG_D and log_tick:  # the disturbance of the step from this log sample (row j − 1)
            for i in range(N_DIST):
                log_d[j - 1, i] = d[i]
        step(t, h, xf, cmd_applied, eff, d, vp, nx, k1, k2, k3, k4, xt, fstage)
        plant_project(xf)
        n_outer = 0 if n_outer + 1 == r_outer else n_outer + 1
        n_inner = 0 if n_inner + 1 == r_inner else n_inner + 1
        n_log = 0 if n_log + 1 == r_log else n_log + 1
        n_sa = 0 if n_sa + 1 == r_sa else n_sa + 1
        n_sb = 0 if n_sb + 1 == r_sb else n_sb + 1
        n_metric = 0 if n_metric + 1 == r_metric else n_metric + 1
        finite = True
        for i in range(nxf):
            if not math.isfinite(xf[i]):
                finite = False
        if not finite:
            status = NAN_STATE
            k += 1
            break
        stp = plant_check(xf, vp)
        if stp != 0:
            status = known_status(stp, PLANT_BAD_STATUS)
            k += 1
            break
    stats[0] = k * h
    stats[1] = sat_time
    stats[2] = k
    # the loop state, for a later call (rotorlab.sim.records.LoopState)
    ls[LS_K] = k
    ls[LS_J] = j
    ls[LS_STATUS] = status
    ls[LS_PHASE] = 1.0 if paused else 0.0
    ls[LS_SAT] = sat_time
    ls[LS_CLIP] = last_clip
    ls[LS_N_OUTER] = n_outer
    ls[LS_N_INNER] = n_inner
    ls[LS_N_LOG] = n_log
    ls[LS_N_SA] = n_sa
    ls[LS_N_SB] = n_sb
    ls[LS_N_METRIC] = n_metric
    if not in_ls:
        for i in range(n_rotor):
            ls[o_cmd + i] = cmd[i]
            ls[o_app + i] = cmd_applied[i]
            ls[o_eff + i] = eff[i]
        for i in range(N_Y):
            ls[o_y + i] = y[i]
    for i in range(N_YC):
        ls[o_yc + i] = yc[i]
    if paused and full:  # the reference at the pause's time, for the world's observation
        for i in range(REF_SIZE):
            ls[o_r + i] = r[i]
    return status


@loop
def run_rows(
    p: Params,
    s: State,
    c: Clock,
    lim: Limits,
    lg: Logs,
    status: NDArray[np.int64],
    start: int,
    stop: int,
) -> None:
    """``run_vehicle`` for rows ``start`` … ``stop − 1`` of the batch records, in turn.

    The one entry point of the loop: a single run is rows 0 … 0, a batch is split into
    blocks of rows that :meth:`rotorlab.sim.engine.Engine.run` hands to its threads (this
    function releases the GIL). Every run therefore flies the same machine code, alone, in a
    batch, in a chunk or on a Dask worker, and the loop compiles once (a ``prange`` batch
    driver compiled ``run_vehicle`` a second time, measured +4.7 s on the first batch, and
    that second copy could round differently).
    """
    for b in range(start, stop):
        status[b] = row_run(p, s, c, lim, lg, b, c.ticks, True)


@helper
def row_run(
    p: Params,
    s: State,
    c: Clock,
    lim: Limits,
    lg: Logs,
    b: int,
    ticks: int,
    full: bool,
    in_place: bool = False,
) -> int:
    """``run_vehicle`` on row b of the batch records for ``ticks`` steps (its rows borrowed,
    :func:`rotorlab._jit.borrow`: a world makes them for every vehicle at every step)."""
    return run_vehicle(
        Params(
            borrow(p.vp, b),
            borrow(p.cp, b),
            borrow(p.rp, b),
            borrow(p.dp, b),
            borrow(p.fp, b),
            borrow(p.ep, b),
        ),
        State(
            borrow(s.xf, b),
            borrow(s.cs, b),
            borrow(s.ds, b),
            borrow(s.es, b),
            borrow(s.rng_d, b),
            borrow(s.rng_s, b),
            borrow(s.ls, b),
        ),
        c,
        lim,
        Logs(
            borrow(lg.x, b),
            borrow(lg.y, b),
            borrow(lg.yc, b),
            borrow(lg.cmd, b),
            borrow(lg.f, b),
            borrow(lg.sat, b),
            borrow(lg.cs, b),
            borrow(lg.act, b),
            borrow(lg.stats, b),
            borrow(lg.acc, b),
            borrow(lg.d, b),
        ),
        ticks,
        full,
        in_place,
    )


@helper
def world_row(
    p: Params,
    s: State,
    c: Clock,
    lim: Limits,
    hv: FloatArray,
    lg: Logs,
    b: int,
    ticks: int,
    full: bool,
) -> int:
    """:func:`row_run` with the row's own hover thrusts ``hv[b]`` (a world's vehicles may
    differ)."""
    own = Limits(
        lim.max_distance,
        lim.max_rate,
        lim.min_tilt_cos,
        lim.ground_z,
        borrow(hv, b),
        lim.tilt_clear,
    )
    return row_run(p, s, c, own, lg, b, ticks, full, True)


@loop
def run_worlds(
    p: Params,
    s: State,
    c: Clock,
    lim: Limits,
    lg: Logs,
    status: NDArray[np.int64],
    wp: FloatArray,
    ip: FloatArray,
    wr: FloatArray,
    hv: FloatArray,
    m: int,
    every: int,
    start: int,
    stop: int,
) -> None:
    """Worlds ``start`` … ``stop − 1`` of ``m`` vehicles each (world w: rows w m … w m + m − 1
    of the batch records), flown in lockstep: before every physics step the interaction
    kernel reads every flying vehicle's true output at the step's start and writes what each
    one's world adds to its disturbance input (loop state ``iw``) and any stop it causes
    (collided, crashed at touchdown), then every vehicle flies that one step (its own loop,
    paused after measuring) — or ``every`` steps with the interactions held (a slower
    interaction rate, ``[interactions] rate_hz``). The interactions read the outputs and
    write the shares where the vehicles' loop states hold them (views of ``s.ls``: no copy
    per vehicle and step). ``c.ticks`` as for :func:`run_rows`
    (−1: to the end); 0 only measures. ``wp`` the world's interaction parameters, ``ip``
    (rows, ·) each vehicle's, ``wr`` (worlds, ·) each world's record
    (:mod:`rotorlab.interactions`), ``hv`` (rows, N) each vehicle's hover thrusts (the effort
    metric's zero)."""
    n_rotor = N_ROTORS if N_ROTORS > 0 else lg.cmd.shape[2]
    _, _, _, o_y, o_yc, _, o_iw = ls_offsets(n_rotor)
    st = np.zeros(m, dtype=np.int64)
    alive = np.zeros(m, dtype=np.bool_)
    wk = np.zeros((max(1, m * (m - 1) // 2), 3))  # the interactions' work array (the wakes)
    yrow = np.zeros(N_Y)
    lsw = s.ls  # 2-D indexing below: a row view per vehicle and step costs refcounts
    for w in range(start, stop):
        r0 = w * m
        if c.ticks == 0:
            for j in range(m):
                status[r0 + j] = world_row(p, s, c, lim, hv, lg, r0 + j, 0, True)
            continue
        ipw, wrw, rpw = ip[r0 : r0 + m], wr[w], p.rp[r0 : r0 + m]
        # the vehicles' outputs and shares read and written in their loop states (no copies)
        ys = lsw[r0 : r0 + m, o_y : o_y + N_Y]
        ycs = lsw[r0 : r0 + m, o_yc : o_yc + N_YC]
        iw = lsw[r0 : r0 + m, o_iw : o_iw + N_DIST]
        done = 0
        while c.ticks < 0 or done < c.ticks:
            n = every if c.ticks < 0 else min(every, c.ticks - done)
            k = -1
            for j in range(m):
                b = r0 + j
                alive[j] = lsw[b, LS_STATUS] == 0.0 and lsw[b, LS_DONE] == 0.0
                if alive[j]:
                    k = int(lsw[b, LS_K])
                    # paused after measuring, the loop state holds the step's true output
                    # (run_vehicle) and measurement; else (not yet flown) the truth stands in
                    if lsw[b, LS_PHASE] == 0.0:  # not yet flown (the loop restores neither)
                        plant_output(borrow(s.xf, b), yrow)
                        for i in range(N_Y):
                            ys[j, i] = yrow[i]
                        for i in range(N_YC):
                            ycs[j, i] = yrow[i] if i < N_Y else 0.0
            if k < 0:  # every vehicle stopped or finished
                break
            t = k * c.h
            last = c.ticks >= 0 and done + n >= c.ticks  # the pause the caller observes
            interact_fn(t, k, ys, ycs, alive, ipw, wp, iw, st, wrw, rpw, wk)
            for j in range(m):
                if not alive[j]:
                    continue
                b = r0 + j
                if st[j] != 0:  # stopped by its world: the time is the step's start
                    lsw[b, LS_STATUS] = st[j]
                    status[r0 + j] = st[j]
                    lg.stats[r0 + j, 0] = t
                    lg.stats[r0 + j, 2] = k
                    continue
                status[r0 + j] = world_row(p, s, c, lim, hv, lg, r0 + j, n, last)
            done += n  # (the last call of a paused run observes the full output)
