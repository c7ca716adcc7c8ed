"""Turn a :class:`Scenario` into kernel arrays, run it, and wrap the logs in a result.

Two drivers run the same blocks:

* ``engine="compiled"`` (default): :func:`rotorlab.sim.engine.run_batch`, one compiled loop,
  ``prange`` over the batch; large batches run in chunks so a progress bar can move.
* ``engine="python"``: a Python loop with the same tick order that calls the same plant,
  integrator and reference kernels, and a controller given as a Python object
  (:class:`rotorlab.control.AbstractController`). On the built-in blocks it reproduces the
  compiled driver's numbers exactly (tested).

Batches: run 0 is the nominal scenario, runs b ≥ 1 are perturbed copies (``batch.perturb``).
Randomness: every run b draws its perturbations from
``SeedSequence(seed, spawn_key=(b, PERTURB_KEY))`` and its in-loop random stream from
``spawn_key=(b, STREAM_KEY)``, so run b is the same whatever the batch size, its position in
the batch, the thread count or the driver.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from rotorlab.actuators.allocation import hover_thrusts
from rotorlab.actuators.faults import apply_faults, no_faults, pack_faults
from rotorlab.analysis.linearize import hover_model
from rotorlab.analysis.lqr import zoh
from rotorlab.control.base import AbstractController, KernelController
from rotorlab.conventions import MEASUREMENT
from rotorlab.environment.wind import (
    N_WIND_STATES,
    dryden_parameters,
    pack_wind,
    stationary_start,
    wind_disturbance,
    wind_no_turbulence,
)
from rotorlab.estimation import HOVER_KF_H, hover_kf_noise, steady_state_kf
from rotorlab.experiments.controllers import BuiltController, build_controller
from rotorlab.experiments.metrics import compute_metrics
from rotorlab.experiments.scenario import Scenario, ScenarioError, resolved_dict
from rotorlab.plants import PlantModel, get_plant
from rotorlab.references import KINDS, REF_COLS, REF_SIZE, evaluate
from rotorlab.sensors import ES_SIZE, MIN_NOISE_STD, pack_sensing, sense, sense_off
from rotorlab.sim.engine import EngineBlocks, compile_engine
from rotorlab.sim.integrators import solve_reference
from rotorlab.sim.result import SimulationResult, versions
from rotorlab.status import NAN_COMMAND, NAN_STATE, Status
from rotorlab.vehicles.kernel import pack_vehicle
from rotorlab.vehicles.model import Vehicle

FloatArray = NDArray[np.float64]

PERTURB_KEY = 0
STREAM_KEY = 1
WIND_START_KEY = 2
SENSOR_KEY = 3
RNG_WORDS = 4
CHUNK = 2000
"""Runs per compiled call in a large batch (for the progress bar; numbers do not depend on it)."""
MAX_LOG_BYTES = 4 * 1024**3
"""Refuse a run whose logs would exceed this many bytes in memory."""


@dataclass
class Setup:
    """Everything the drivers need, built once from a scenario."""

    scenario: Scenario
    vehicle: Vehicle
    controller: BuiltController
    plant: PlantModel
    blocks: EngineBlocks
    vp: FloatArray
    cp: FloatArray
    rp: FloatArray
    dp: FloatArray
    fp: FloatArray
    xf0: FloatArray
    cs0: FloatArray
    ds0: FloatArray
    rng0: NDArray[np.uint64]
    ep: FloatArray
    es0: FloatArray
    rng_s0: NDArray[np.uint64]
    r_sa: int
    r_sb: int
    nx: int
    h: float
    n_steps: int
    r_inner: int
    r_outer: int
    r_log: int
    max_distance: float
    max_rate: float

    @property
    def batch(self) -> int:
        return int(self.xf0.shape[0])

    @property
    def n_rotors(self) -> int:
        return self.vehicle.n_rotors

    @property
    def n_log(self) -> int:
        return self.n_steps // self.r_log + 1


def reference_rows(scn: Scenario) -> FloatArray:
    """The reference components as kernel rows (n, REF_COLS); a zero constant if none."""
    rows = [
        [KINDS[c.kind], c.period_s, c.delay_s, *c.xyz_m, math.radians(c.yaw_deg)]
        for c in scn.reference
    ]
    if not rows:
        rows = [[KINDS["constant"], 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    rp = np.array(rows, dtype=float)
    assert rp.shape[1] == REF_COLS
    return rp


def _perturbed_vehicle(v: Vehicle, rng: np.random.Generator, scn: Scenario) -> Vehicle:
    pert = scn.batch.perturb
    if pert.mass_rel == 0.0 and pert.inertia_rel == 0.0:
        return v
    m = v.mass_kg * (1.0 + pert.mass_rel * rng.standard_normal())
    J = v.J * (1.0 + pert.inertia_rel * rng.standard_normal())
    return v.replace(mass_kg=max(m, 1e-6 * v.mass_kg), inertia_kg_m2=J.tolist())


def build(scn: Scenario, *, batch: int | None = None) -> Setup:
    """Validate the combination and build the kernel arrays for ``batch`` runs."""
    vehicle = scn.vehicle.resolve()
    plant = get_plant(scn.plant.model)
    rates = scn.rates
    size = scn.batch.size if batch is None else batch
    if size < 1:
        raise ScenarioError(f"batch.size: must be ≥ 1, got {size}")
    try:
        hover = hover_thrusts(vehicle)
    except ValueError as exc:
        raise ScenarioError(f"vehicle: {exc}") from None
    ctrl = build_controller(scn, vehicle)
    log_hz = rates.log_hz if size == 1 else scn.batch.log_hz
    r_log = round(rates.physics_hz / log_hz)
    n_steps = scn.n_steps
    n_log = n_steps // r_log + 1
    nxf = plant.n_states + vehicle.n_rotors
    log_bytes = size * n_log * (nxf + 24 + 2 * vehicle.n_rotors + 1 + len(ctrl.log_names)) * 8
    if log_bytes > MAX_LOG_BYTES:
        raise ScenarioError(
            f"batch.log_hz: the logs would take {log_bytes / 1024**3:.1f} GiB "
            f"(bound {MAX_LOG_BYTES / 1024**3:.0f} GiB); lower batch.log_hz or batch.size"
        )
    init = scn.initial
    pert = scn.batch.perturb
    if vehicle.motor_model == "rotor-speed":
        assert vehicle.rotor_b_N_s2 is not None
        actuator_start = np.sqrt(hover.thrusts_N / vehicle.rotor_b_N_s2)  # hover speeds
    else:
        actuator_start = hover.thrusts_N
    vp = np.empty((size, len(pack_vehicle(vehicle))))
    xf0 = np.empty((size, nxf))
    rng0 = np.empty((size, RNG_WORDS), dtype=np.uint64)
    for b in range(size):
        # run 0 is the nominal scenario; runs b >= 1 are perturbed copies (batch.perturb)
        rng = np.random.default_rng(np.random.SeedSequence(scn.seed, spawn_key=(b, PERTURB_KEY)))
        gain = 0.0 if b == 0 else 1.0
        p = np.array(init.p_W_m) + gain * np.array(pert.p_W_m) * rng.standard_normal(3)
        v = np.array(init.v_W_m_s) + gain * np.array(pert.v_W_m_s) * rng.standard_normal(3)
        rpy = np.radians(
            np.array(init.rpy_deg) + gain * np.array(pert.rpy_deg) * rng.standard_normal(3)
        )
        w = np.radians(
            np.array(init.w_B_deg_s) + gain * np.array(pert.w_B_deg_s) * rng.standard_normal(3)
        )
        vb = vehicle if b == 0 else _perturbed_vehicle(vehicle, rng, scn)
        vp[b] = pack_vehicle(vb)
        xf0[b, : plant.n_states] = plant.make_state(p, v, rpy, w)
        xf0[b, plant.n_states :] = actuator_start
        rng0[b] = np.random.SeedSequence(scn.seed, spawn_key=(b, STREAM_KEY)).generate_state(
            RNG_WORDS, np.uint64
        )
    dist = scn.disturbance
    dryden = None
    if dist.dryden is not None:
        dz = dist.dryden
        dryden = dryden_parameters(dz.w20_m_s, dz.altitude_m, dz.airspeed_m_s, form=dz.form)
    dp1 = pack_wind(
        constant_W=dist.wind_W_m_s, force_W=dist.force_W_N, torque_B=dist.torque_B_N_m,
        gusts=[(g.t1_s, g.t2_s, g.v1_m_s, g.v2_m_s) for g in dist.gusts],
        dryden=dryden, h=1.0 / rates.physics_hz,
    )  # fmt: skip
    ds0 = np.zeros((size, N_WIND_STATES))
    for b in range(size):
        start = np.random.default_rng(
            np.random.SeedSequence(scn.seed, spawn_key=(b, WIND_START_KEY))
        )
        ds0[b] = stationary_start(dp1, start)
    for k, f in enumerate(scn.faults):
        if f.rotor > vehicle.n_rotors:
            raise ScenarioError(
                f"faults.{k}.rotor: {f.rotor} but the vehicle has {vehicle.n_rotors} rotors"
            )
    fp1 = pack_faults(
        [(f.t_s, f.rotor - 1, f.kind,
          (f.effectiveness if f.kind == "effectiveness" else f.thrust_N) or 0.0)
         for f in scn.faults]
    )  # fmt: skip
    sen = scn.sensors
    r_sa = rates.ratio("inner_hz")
    r_sb = rates.ratio("inner_hz")
    if sen.enabled:
        r_sa = round(rates.physics_hz / sen.mocap_hz)
        r_sb = round(rates.physics_hz / sen.gyro_hz)
    full_model = None
    if sen.enabled and sen.estimator == "hover-kf":
        T = r_sa / rates.physics_hz
        lin = hover_model(vehicle, inputs="actuators")
        Ad, Bd = zoh(lin.A, lin.B, T)
        stds = [
            *sen.position_noise_m,
            *(math.radians(v) for v in sen.angle_noise_deg),
            *(math.radians(v) for v in sen.gyro_noise_deg_s),
        ]
        R = np.diag([max(v, MIN_NOISE_STD) ** 2 for v in stds])
        Q = hover_kf_noise(T, sen.kalman.accel_noise_m_s2, sen.kalman.angular_accel_noise_rad_s2)
        K_kf, _ = steady_state_kf(Ad, HOVER_KF_H, Q, R)
        full_model = (Ad, Bd, K_kf, vehicle.M_layout, np.array([vehicle.weight_N, 0, 0, 0.0]))
    try:
        ep1 = pack_sensing(
            n_rotors=vehicle.n_rotors,
            mocap_delay_samples=sen.delay_samples("mocap"),
            gyro_delay_samples=sen.delay_samples("gyro"),
            full_model=full_model,
            enabled=sen.enabled, use_estimate=sen.use_estimate, r_mocap=r_sa, r_gyro=r_sb,
            physics_hz=rates.physics_hz, position_std_m=sen.position_noise_m,
            angle_std_rad=tuple(math.radians(a) for a in sen.angle_noise_deg),  # type: ignore[arg-type]
            gyro_std_rad_s=tuple(math.radians(a) for a in sen.gyro_noise_deg_s),  # type: ignore[arg-type]
            accel_std_m_s2=sen.kalman.accel_noise_m_s2,
            angular_accel_std_rad_s2=sen.kalman.angular_accel_noise_rad_s2,
        )  # fmt: skip
    except ValueError as exc:
        raise ScenarioError(f"sensors: {exc}") from None
    rng_s0 = np.stack([
        np.random.SeedSequence(scn.seed, spawn_key=(b, SENSOR_KEY)).generate_state(
            RNG_WORDS, np.uint64
        )
        for b in range(size)
    ]).astype(np.uint64)  # fmt: skip
    return Setup(
        scenario=scn,
        vehicle=vehicle,
        controller=ctrl,
        plant=plant,
        blocks=EngineBlocks.default(
            plant,
            integrator="rk4" if scn.plant.integrator == "dop853" else scn.plant.integrator,
            ctrl_outer=ctrl.outer,
            ctrl_inner=ctrl.inner,
            motor_model=vehicle.motor_model,
            # the lean kernels where a feature is off (a loop without them is ~2x faster)
            dist_fn=wind_disturbance if dp1[10] != 0.0 else wind_no_turbulence,
            sense_fn=sense if sen.enabled else sense_off,
            fault_fn=apply_faults if scn.faults else no_faults,
        ),
        vp=vp,
        cp=np.tile(ctrl.cp, (size, 1)),
        rp=reference_rows(scn),
        dp=np.tile(dp1, (size, 1)),
        fp=np.tile(fp1, (size, 1)),
        xf0=xf0,
        cs0=np.tile(ctrl.cs0, (size, 1)),
        ds0=ds0,
        rng0=rng0,
        ep=np.tile(ep1, (size, 1)),
        es0=np.zeros((size, ES_SIZE)),
        rng_s0=rng_s0,
        r_sa=r_sa,
        r_sb=r_sb,
        nx=plant.n_states,
        h=1.0 / rates.physics_hz,
        n_steps=n_steps,
        r_inner=rates.ratio("inner_hz"),
        r_outer=rates.ratio("outer_hz"),
        r_log=r_log,
        max_distance=scn.limits.max_distance_m,
        max_rate=math.radians(scn.limits.max_body_rate_deg_s),
    )


@dataclass
class Logs:
    """Raw log arrays of a batch (the drivers fill them)."""

    x: FloatArray
    y: FloatArray
    yc: FloatArray
    cmd: FloatArray
    f: FloatArray
    sat: FloatArray
    stats: FloatArray
    status: NDArray[np.int64]
    xf_final: FloatArray
    cs: FloatArray

    @classmethod
    def empty(cls, s: Setup, size: int) -> Logs:
        nxf = s.xf0.shape[1]
        n = s.n_rotors
        nl = s.n_log
        return cls(
            x=np.full((size, nl, nxf), np.nan),
            y=np.full((size, nl, 12), np.nan),
            yc=np.full((size, nl, 12), np.nan),
            cmd=np.full((size, nl, n), np.nan),
            f=np.full((size, nl, n), np.nan),
            sat=np.full((size, nl), np.nan),
            stats=np.zeros((size, 3)),
            status=np.zeros(size, dtype=np.int64),
            xf_final=np.zeros((size, nxf)),
            cs=np.full((size, nl, len(s.controller.log_names)), np.nan),
        )


def run_compiled(
    s: Setup, *, progress: Callable[[int], None] | None = None, chunk: int = CHUNK
) -> Logs:
    """Run every vehicle of the setup through the compiled engine."""
    if s.scenario.plant.integrator == "dop853":
        raise ScenarioError(
            "plant.integrator: dop853 is the adaptive reference path of the Python driver; "
            "use engine='python' (CLI --engine python) or rk4/euler"
        )
    logs = Logs.empty(s, s.batch)
    engine = compile_engine(s.blocks)
    for lo in range(0, s.batch, chunk):
        hi = min(lo + chunk, s.batch)
        xf = s.xf0[lo:hi].copy()
        if s.batch == 1:  # no thread pool for a single vehicle
            logs.status[0] = engine.run_vehicle(
                s.vp[0], s.cp[0], s.rp, s.dp[0], s.fp[0], xf[0], s.cs0[0].copy(), s.ds0[0].copy(),
                s.rng0[0].copy(), s.ep[0], s.es0[0].copy(), s.rng_s0[0].copy(),
                s.nx, s.h, s.n_steps, s.r_inner, s.r_outer, s.r_log, s.r_sa, s.r_sb,
                s.max_distance, s.max_rate,
                logs.x[0], logs.y[0], logs.yc[0], logs.cmd[0], logs.f[0], logs.sat[0],
                logs.cs[0], logs.stats[0],
            )  # fmt: skip
            logs.xf_final[0] = xf[0]
            if progress is not None:
                progress(1)
            break
        engine.run_batch(
            s.vp[lo:hi], s.cp[lo:hi], s.rp, s.dp[lo:hi], s.fp[lo:hi], xf, s.cs0[lo:hi].copy(),
            s.ds0[lo:hi].copy(), s.rng0[lo:hi].copy(),
            s.ep[lo:hi], s.es0[lo:hi].copy(), s.rng_s0[lo:hi].copy(),
            s.nx, s.h, s.n_steps, s.r_inner, s.r_outer, s.r_log, s.r_sa, s.r_sb,
            s.max_distance, s.max_rate,
            logs.x[lo:hi], logs.y[lo:hi], logs.yc[lo:hi], logs.cmd[lo:hi], logs.f[lo:hi],
            logs.sat[lo:hi], logs.cs[lo:hi], logs.stats[lo:hi], logs.status[lo:hi],
        )  # fmt: skip
        logs.xf_final[lo:hi] = xf
        if progress is not None:
            progress(hi - lo)
    return logs


def run_python(
    s: Setup,
    controller: AbstractController | None = None,
    *,
    progress: Callable[[int], None] | None = None,
) -> Logs:
    """The Python loop driver: same tick order as the compiled engine, any controller object."""
    logs = Logs.empty(s, s.batch)
    p = s.plant
    n = s.n_rotors
    engine = compile_engine(s.blocks)
    dist = s.blocks.dist_fn
    ref_fn = s.blocks.ref_fn
    adaptive = s.scenario.plant.integrator == "dop853"
    if True:
        for b in range(s.batch):
            ctrl = controller or KernelController(
                s.blocks.ctrl_outer, s.blocks.ctrl_inner, s.cp[b], s.cs0[b]
            )
            ctrl.reset()
            xf = s.xf0[b].copy()
            vp, dp, fp = s.vp[b], s.dp[b], s.fp[b]
            fault = s.blocks.fault_fn
            ds, rng = s.ds0[b].copy(), s.rng0[b].copy()
            es, rng_s, ep = s.es0[b].copy(), s.rng_s0[b].copy(), s.ep[b]
            sense = s.blocks.sense_fn
            y, yc, r, d = np.zeros(12), np.zeros(12), np.zeros(REF_SIZE), np.zeros(9)
            n_cs_log = logs.cs.shape[2]
            cmd, cmd_applied, fbuf = np.zeros(n), np.zeros(n), np.zeros(n + 1)
            ws = [np.zeros(xf.shape[0]) for _ in range(5)]
            fstage = np.zeros(n + 1)
            sat_time, last_clip, status, k = 0.0, 0.0, 0, 0
            dt_inner = s.h * s.r_inner
            for k in range(s.n_steps + 1):
                t = k * s.h
                outer_tick = k % s.r_outer == 0
                inner_tick = k % s.r_inner == 0
                log_tick = k % s.r_log == 0
                sense_tick = k % s.r_sa == 0 or k % s.r_sb == 0
                if outer_tick or inner_tick or log_tick or sense_tick:
                    p.output(xf, y)
                    if (
                        y[0] ** 2 + y[1] ** 2 + y[2] ** 2 > s.max_distance**2
                        or y[9] ** 2 + y[10] ** 2 + y[11] ** 2 > s.max_rate**2
                    ):
                        status = int(Status.DIVERGED)
                        break
                    sense(k, y, cmd_applied, es, ep, rng_s, yc)
                if outer_tick:
                    ref_fn(t, s.rp, r)
                    st = ctrl.outer(t, yc, r)
                    if st != 0:
                        status = st
                        break
                if inner_tick:
                    nclip = ctrl.inner(t, yc, cmd)
                    if not np.all(np.isfinite(cmd)):
                        status = NAN_COMMAND
                        break
                    fault(t, cmd, fp, cmd_applied)
                    last_clip = float(nclip)
                    if nclip > 0:
                        sat_time += dt_inner
                if log_tick:
                    j = k // s.r_log
                    logs.x[b, j] = xf
                    logs.y[b, j] = y
                    logs.yc[b, j] = yc
                    s.blocks.act_thrust(xf, s.nx, cmd_applied, vp, fbuf)
                    logs.cmd[b, j] = cmd
                    logs.f[b, j] = fbuf[:n]
                    logs.sat[b, j] = last_clip
                    if n_cs_log and hasattr(ctrl, "cs"):
                        logs.cs[b, j] = ctrl.cs[:n_cs_log]
                if k == s.n_steps:
                    break
                dist(t, xf, ds, dp, rng, d)
                if adaptive:
                    xf[:] = solve_reference(engine, t, t + s.h, xf, cmd_applied, d, vp, s.nx)
                else:
                    engine.step(t, s.h, xf, cmd_applied, d, vp, s.nx, *ws, fstage)
                p.project(xf)
                if not np.all(np.isfinite(xf)):
                    status, k = NAN_STATE, k + 1
                    break
                st = p.check(xf, vp)
                if st != 0:
                    status, k = st, k + 1
                    break
            logs.stats[b] = (k * s.h, sat_time, k)
            logs.status[b] = status
            logs.xf_final[b] = xf
            if progress is not None:
                progress(1)
    return logs


def with_kernel_controller(s: Setup, controller: KernelController) -> Setup:
    """The setup with a compiled controller of the user's bound into the loop."""
    blocks = replace(
        s.blocks, ctrl_outer=controller.outer_kernel, ctrl_inner=controller.inner_kernel
    )
    return replace(
        s,
        blocks=blocks,
        cp=np.tile(controller.params, (s.batch, 1)),
        cs0=np.tile(controller.initial_state, (s.batch, 1)),
    )


def _unit_of(key: str) -> str:
    for suffix, unit in (("_rad", "rad"), ("_m", "m"), ("_s", "s")):
        if key.endswith(suffix):
            return unit
    return "1"


def _message(code: int, stop_time: float, duration: float) -> str:
    st = Status(code)
    if st == Status.COMPLETE:
        return f"complete: reached t = {duration:g} s"
    return f"{st.name.lower()}: {st.describe} (at t = {stop_time:.4g} s)"


def _fl_true_disturbance(s: Setup, t: FloatArray, logs: Logs, keep: int) -> FloatArray:
    """The disturbance S3's observer estimates, d = B_d⁺(ẇ − Aw − Bv) (eq. 58), from the logs,
    laid out like ``controller_state`` so that ``disturbance_true`` sits next to ``dhat_*``."""
    from rotorlab.control import feedback_linearization as fl

    out = np.full((keep, len(t), len(s.controller.log_names)), np.nan)
    psi_o = math.radians(s.controller.resolved["fl"]["psi_o_deg"])
    m, g = s.vehicle.mass_kg, s.vehicle.gravity_m_s2
    for b in range(keep):
        yc, cs = logs.yc[b], logs.cs[b]
        if s.scenario.plant.model != "aboudonia":  # the controller's own view of the state
            yc = np.array(yc)
            for k in range(len(t)):
                if np.all(np.isfinite(yc[k])):
                    fl.s3_view(logs.yc[b, k], np.zeros(18), yc[k], np.zeros(18))
        ok = np.all(np.isfinite(cs), axis=1) & np.all(np.isfinite(yc), axis=1)
        if ok.sum() >= 3:
            out[b, ok, fl.CS_DHAT : fl.CS_DHAT + 11] = fl.true_disturbance(
                t[ok], yc[ok], cs[ok], m, g, psi_o
            )
    return out


def to_result(s: Setup, logs: Logs, *, keep_runs: int | None = None) -> SimulationResult:
    """Wrap the raw logs into a :class:`SimulationResult` with a labelled Dataset.

    ``keep_runs`` limits how many runs keep their full time histories (batches); the per-run
    summary variables (status, stop time, saturation time, final state) are kept for all.
    """
    size = logs.status.shape[0]
    keep = size if keep_runs is None else min(size, keep_runs)
    t = np.arange(s.n_log, dtype=np.float64) * (s.h * s.r_log)
    ref = evaluate(s.rp, t)
    runs = np.arange(size)
    sl = slice(0, keep)
    mets = compute_metrics(
        t, logs.y[:, :, 0:3], logs.y[:, :, 8], ref[:, 0:3], ref[:, 9],
        logs.stats[:, 0], logs.stats[:, 1],
    )  # fmt: skip
    metric_vars = {f"metric_{k}": (("run",), v, {"units": _unit_of(k)}) for k, v in mets.items()}
    speed_model = s.vehicle.motor_model == "rotor-speed"
    actuator_names = [f"{'omega' if speed_model else 'thrust'}_{i}" for i in range(s.n_rotors)]
    extra_vars = {}
    names = s.controller.log_names
    if names:
        extra_vars["controller_state"] = (
            ("run_logged", "time", "controller_state_name"),
            logs.cs[sl],
            {"units": "; ".join(f"{n} [{u}]" for n, u in zip(names, s.controller.log_units))},
        )
    if s.controller.resolved.get("kind") == "feedback-linearization":
        extra_vars["disturbance_true"] = (
            ("run_logged", "time", "controller_state_name"),
            _fl_true_disturbance(s, t, logs, keep),
            {"units": "as dhat_*; d of S3 eq. (58) from the logs (U1, v entries: NaN)"},
        )
    if speed_model:
        # Ω = √(f/b): the motor state where τ > 0, and the commanded speed where τ = 0
        b_rot = s.vehicle.rotor_b_N_s2 or 1.0
        extra_vars["rotor_speed"] = (
            ("run_logged", "time", "rotor"),
            np.sqrt(np.maximum(logs.f[sl], 0.0) / b_rot),
            {"units": "rad/s"},
        )
    ds = xr.Dataset(
        data_vars={
            "p_W": (("run_logged", "time", "axis"), logs.y[sl, :, 0:3], {"units": "m"}),
            "v_W": (("run_logged", "time", "axis"), logs.y[sl, :, 3:6], {"units": "m/s"}),
            "rpy": (("run_logged", "time", "angle"), logs.y[sl, :, 6:9], {"units": "rad"}),
            "w_B": (("run_logged", "time", "axis"), logs.y[sl, :, 9:12], {"units": "rad/s"}),
            "x": (
                ("run_logged", "time", "state"),
                logs.x[sl],
                {"units": "SI (see state names; rotor states in N)"},
            ),
            "thrust_cmd": (("run_logged", "time", "rotor"), logs.cmd[sl], {"units": "N"}),
            "thrust": (("run_logged", "time", "rotor"), logs.f[sl], {"units": "N"}),
            "clipped_rotors": (("run_logged", "time"), logs.sat[sl], {"units": "count"}),
            "p_ref_W": (("time", "axis"), ref[:, 0:3], {"units": "m"}),
            "v_ref_W": (("time", "axis"), ref[:, 3:6], {"units": "m/s"}),
            "yaw_ref": (("time",), ref[:, 9], {"units": "rad"}),
            "status": (("run",), logs.status, {"units": "code (rotorlab.status.Status)"}),
            "stop_time": (("run",), logs.stats[:, 0], {"units": "s"}),
            "saturation_time": (("run",), logs.stats[:, 1], {"units": "s"}),
            "x_final": (("run", "state"), logs.xf_final, {"units": "SI"}),
            "y_ctrl": (
                ("run_logged", "time", "measurement"),
                logs.yc[sl],
                {"units": "SI (measurement layout); what the controller read: truth or estimate"},
            ),
            **metric_vars,
            **extra_vars,
        },
        coords={
            "time": ("time", t, {"units": "s"}),
            "run": ("run", runs),
            "run_logged": ("run_logged", runs[sl]),
            "axis": ["x", "y", "z"],
            "angle": ["roll", "pitch", "yaw"],
            "rotor": np.arange(s.n_rotors),
            "measurement": list(MEASUREMENT),
            "state": [*s.plant.state_names, *actuator_names],
            **({"controller_state_name": list(names)} if names else {}),
        },
        attrs={
            "plant": s.plant.name,
            "integrator": s.scenario.plant.integrator,
            "physics_hz": 1.0 / s.h,
            "log_hz": 1.0 / (s.h * s.r_log),
            "vehicle": s.vehicle.name,
        },
    )
    statuses = tuple(Status(int(c)) for c in logs.status)
    messages = tuple(
        _message(int(c), float(logs.stats[i, 0]), s.scenario.duration_s)
        for i, c in enumerate(logs.status)
    )
    scenario = resolved_dict(s.scenario, s.vehicle, s.controller.resolved)
    return SimulationResult(
        dataset=ds,
        scenario=scenario,
        seed=s.scenario.seed,
        versions=versions(),
        statuses=statuses,
        messages=messages,
    )


def simulate(
    scenario: Scenario,
    *,
    seed: int | None = None,
    batch: int | None = None,
    engine: Literal["compiled", "python"] = "compiled",
    controller: AbstractController | None = None,
    keep_runs: int | None = None,
    progress: bool = False,
) -> SimulationResult:
    """Run a scenario and return its :class:`SimulationResult`.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`rotorlab.load_scenario`).
    seed, batch : int, optional
        Override the scenario's seed and batch size.
    engine : {"compiled", "python"}
        The compiled engine, or the Python loop driver (needed for ``controller``).
    controller : AbstractController, optional
        A controller written as a Python object (Python driver only), or a
        :class:`~rotorlab.control.KernelController` of the user's own compiled kernels, which
        both drivers run (the compiled engine binds them into the loop).
    keep_runs : int, optional
        Runs whose full time histories are kept (default: all for a single run, the
        scenario's ``batch.save_runs`` for a batch).
    progress : bool
        Show a progress bar (tqdm) over the runs.
    """
    if seed is not None:
        scenario = scenario.with_changes(seed=seed)
    if batch is not None:
        scenario = scenario.with_changes(**{"batch.size": batch})
    s = build(scenario)
    if isinstance(controller, KernelController):
        s = with_kernel_controller(s, controller)
        if engine == "compiled":
            controller = None
    elif controller is not None and engine != "python":
        raise ValueError(
            "controller objects run through the Python driver: pass engine='python' "
            "(or give a KernelController of compiled kernels to use the compiled engine)"
        )
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=s.batch, unit="run", desc=scenario.name, leave=False)
    step = bar.update if bar is not None else None
    try:
        if engine == "compiled":
            logs = run_compiled(s, progress=step)
        elif engine == "python":
            logs = run_python(s, controller, progress=step)
        else:
            raise ValueError(f"engine must be 'compiled' or 'python', got {engine!r}")
    finally:
        if bar is not None:
            bar.close()
    if keep_runs is None:
        keep_runs = s.batch if s.batch == 1 else scenario.batch.save_runs
    return to_result(s, logs, keep_runs=keep_runs)


__all__ = ["Setup", "build", "simulate"]
