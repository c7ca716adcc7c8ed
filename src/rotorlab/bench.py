"""Benchmarks of docs/performance.md, run by ``rotorlab bench`` and ``benchmarks/run.py``.

* **P1** — one vehicle, closed loop: the built-in ``beuchat-step`` (Crazyflie preset,
  quaternion plant, motor lag, cascaded PID at 500/200 Hz, RK4 at 1 kHz, logging at 100 Hz),
  physics steps per second of wall time, excluding compilation (one warm-up run first).
* **P2** — the same loop for a batch of ``batch_size`` vehicles with per-vehicle parameters
  (``batch.perturb`` of the scenario: position, attitude, mass, inertia), vehicle-steps/s.
* **P3** — compilation: a fresh Python process with empty caches runs the scenario once
  (``compile_s``, wall time of that first ``simulate`` call); a second fresh process with the
  caches kept does the same (``cached_compile_s``).
* **P6** — realistic batches of ``batch_size`` vehicles: ``beuchat-gust`` (Crazyflie with
  drag, a 1−cos gust and Dryden turbulence) plus motion capture + gyro noise with the per-axis
  Kalman filter and a scheduled rotor fault (λ = 0.8 on rotor 1 at half time)
  (``realistic_batch_vehicle_steps_per_s``), and S3's feedback linearisation with the
  disturbance observer on the S3 plant in the wind of ``aboudonia-s2``
  (``fl_batch_vehicle_steps_per_s``).
* **P7** — the modern baselines: ``se3`` with the flatness feed-forward on the Crazyflie
  along a min-snap path (``se3_batch_vehicle_steps_per_s``, one vehicle:
  ``se3_single_steps_per_s``), the same with INDI's inner loop (``indi_batch_…``,
  ``indi_single_…``), and on RotorPy's Hummingbird
  preset with its rotor aerodynamics on and off (``aero_batch_…``, ``aero_off_batch_…``,
  interleaved; ``aero_over_off`` the median ratio: what the aerodynamics cost).
* **Reference** — a bare compiled loop (a 3-D point mass on a spring, RK4, no logs,
  no checks: :func:`reference_loop`) timed right before each P1 and P2 repeat, one thread
  (``reference_loop_steps_per_s``; ``single_vs_reference``, ``batch_vs_reference``: medians of
  the per-repeat ratios). A diagnostic of the minute: the loop is small and latency-bound, so
  it follows the core's clock but not contention for its front end and caches. Measured on a
  shared 2-core VM: it stayed at 55–58 M steps/s while P1 read 2.9 M in one process and 5.3 M in
  the next (pinned to one vCPU, both; seconds apart) — those swings are the host, not the clock.
* **Peer** — when ``rotorpy`` is installed, RotorPy's ``Environment.run`` flies its Crazyflie
  with its SE3 controller on a circle in the same process; ``ratio_vs_rotorpy`` is P1 over it.

Every figure is the median of ``repeats`` timed runs, with min and max; the machines are
noisy, so compare ratios measured in one run.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from rotorlab._jit import loop

_FRESH = """
import json, time
t0 = time.perf_counter()
import rotorlab as rl
scn = rl.load_scenario("beuchat-step")
t1 = time.perf_counter()
rl.simulate(scn)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_simulate_s": t2 - t1}))
"""


@loop
def reference_loop(n_steps: int, h: float) -> float:
    """A 3-D point mass on a spring (P control, no damping: the state stays of order one, never
    decays into subnormal numbers, which would slow the arithmetic a hundredfold) flown by RK4
    for ``n_steps`` steps of ``h`` [s]; returns a sum of the final state (so the work cannot be
    optimised away). The bench's yardstick of the machine's speed in the minute of a
    measurement, not a model of anything."""
    kp, kd = 4.0, 0.0
    px, py, pz, vx, vy, vz = 1.0, -0.5, 0.25, 0.0, 0.0, 0.0
    for _ in range(n_steps):
        # k1 … k4 of ṗ = v, v̇ = −kp p − kd v
        ax1, ay1, az1 = -kp * px - kd * vx, -kp * py - kd * vy, -kp * pz - kd * vz
        qx, qy, qz = px + 0.5 * h * vx, py + 0.5 * h * vy, pz + 0.5 * h * vz
        ux, uy, uz = vx + 0.5 * h * ax1, vy + 0.5 * h * ay1, vz + 0.5 * h * az1
        ax2, ay2, az2 = -kp * qx - kd * ux, -kp * qy - kd * uy, -kp * qz - kd * uz
        rx, ry, rz = px + 0.5 * h * ux, py + 0.5 * h * uy, pz + 0.5 * h * uz
        wx, wy, wz = vx + 0.5 * h * ax2, vy + 0.5 * h * ay2, vz + 0.5 * h * az2
        ax3, ay3, az3 = -kp * rx - kd * wx, -kp * ry - kd * wy, -kp * rz - kd * wz
        sx, sy, sz = px + h * wx, py + h * wy, pz + h * wz
        tx, ty, tz = vx + h * ax3, vy + h * ay3, vz + h * az3
        ax4, ay4, az4 = -kp * sx - kd * tx, -kp * sy - kd * ty, -kp * sz - kd * tz
        px += h / 6.0 * (vx + 2.0 * ux + 2.0 * wx + tx)
        py += h / 6.0 * (vy + 2.0 * uy + 2.0 * wy + ty)
        pz += h / 6.0 * (vz + 2.0 * uz + 2.0 * wz + tz)
        vx += h / 6.0 * (ax1 + 2.0 * ax2 + 2.0 * ax3 + ax4)
        vy += h / 6.0 * (ay1 + 2.0 * ay2 + 2.0 * ay3 + ay4)
        vz += h / 6.0 * (az1 + 2.0 * az2 + 2.0 * az3 + az4)
    return px + py + pz + vx + vy + vz


def _reference_rate(n_steps: int = 2_000_000) -> float:
    """Steps/s of :func:`reference_loop` (one thread, compiled beforehand by the caller)."""
    t = time.perf_counter()
    reference_loop(n_steps, 1e-3)
    return n_steps / (time.perf_counter() - t)


def _stats(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def _fresh_process(env: dict[str, str]) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", _FRESH], capture_output=True, text=True, env=env, check=True
    )
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def measure_compile() -> tuple[float, float]:
    """(first run with empty caches, first run with warm caches) in fresh processes [s]."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, ROTORLAB_CACHE_DIR=tmp, NUMBA_CACHE_DIR=tmp)
        cold = _fresh_process(env)["first_simulate_s"]
        warm = _fresh_process(env)["first_simulate_s"]
    return cold, warm


def measure_rotorpy(repeats: int, t_final: float) -> list[float] | None:
    """RotorPy steps/s (Crazyflie, SE3 control, circle, Environment.run at 100 Hz)."""
    try:
        import numpy as np
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return None
    rate = 100
    out = []
    for _ in range(repeats):
        env = Environment(
            vehicle=Multirotor(quad_params),
            controller=SE3Control(quad_params),
            trajectory=ThreeDCircularTraj(radius=np.array([0.5, 0.5, 0.0])),
            sim_rate=rate,
        )
        t = time.perf_counter()
        env.run(t_final=t_final, plot=False, animate_bool=False, verbose=False)
        out.append(t_final * rate / (time.perf_counter() - t))
    return out


def realistic_scenarios(quick: bool) -> dict[str, Any]:
    """The P6 scenarios (module docstring), as batches of perturbed copies."""
    import rotorlab as rl

    duration = 0.5 if quick else 2.0
    gust = rl.load_scenario("beuchat-gust").with_changes(
        duration_s=duration,
        **{
            "sensors.enabled": True,
            "batch.perturb.mass_rel": 0.05,
            "batch.perturb.p_W_m": [0.05, 0.05, 0.05],
        },
        faults=[{"rotor": 1, "t_s": duration / 2, "kind": "effectiveness", "effectiveness": 0.8}],
    )
    s2 = rl.load_scenario("aboudonia-s2")
    fl = s2.run_of(s2.cases[0], next(v for v in s2.variants if v.name == "dob")).with_changes(
        duration_s=duration, **{"batch.perturb.mass_rel": 0.05}
    )
    return {"realistic": gust, "fl": fl}


MIN_SNAP_PATH = {
    "kind": "min-snap",
    "waypoints_m": [
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.5],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 2.0],
        [0.0, 0.0, 1.0],
    ],
    "times_s": [0.0, 2.0, 4.0, 6.0, 8.0],
    "yaw_deg": [0.0, 30.0, 60.0, 10.0, 0.0],
}
"""The min-snap path of the P7 batches (and of the se3 tests)."""


def modern_scenarios(quick: bool) -> dict[str, Any]:
    """The P7 scenarios (module docstring): SE(3) with the flatness feed-forward on the
    Crazyflie along a min-snap path, and with INDI's inner loop; SE(3) on RotorPy's
    Hummingbird with its rotor aerodynamics on, and off (its coefficients 0), for the
    aerodynamics' cost."""
    import rotorlab as rl

    duration = 0.5 if quick else 2.0
    base = rl.load_scenario("beuchat-step").with_changes(
        duration_s=duration,
        reference=[MIN_SNAP_PATH],
        controller={"kind": "se3"},
        **{"initial.p_W_m": [0.0, 0.0, 1.0]},
    )
    aero = base.with_changes(vehicle={"preset": "rotorpy-hummingbird"})
    off = aero.with_changes(
        **{
            "vehicle.rotor_drag_kg_rad": 0.0,
            "vehicle.induced_inflow_kg_rad": 0.0,
            "vehicle.translational_lift_kg_m": 0.0,
            "vehicle.parasitic_drag_kg_m": [0.0, 0.0, 0.0],
        }
    )
    return {
        "se3": base,
        "indi": base.with_changes(controller={"kind": "indi"}),
        "aero": aero,
        "aero_off": off,
    }


def batch_rate(scn: Any, batch_size: int, repeats: int) -> list[float]:
    """Vehicle-steps/s of ``batch_size`` perturbed copies of ``scn`` (compiled first)."""
    from rotorlab.experiments import runner

    runner.run_compiled(runner.build(scn, batch=2))  # warm-up: compile or load the loop
    batch = runner.build(scn, batch=batch_size)
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        runner.run_compiled(batch, chunk=batch_size)
        out.append(batch.batch * batch.clock.n_steps / (time.perf_counter() - t))
    return out


_MEMORY = """
import json, sys
import rotorlab as rl
from rotorlab.experiments import runner
n, dur, keep = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
scn = rl.load_scenario("beuchat-step").with_changes(duration_s=dur)
s = runner.build(scn, batch=n)
runner.run_compiled(s, keep=None if keep == "all" else int(keep))
# the peak resident set of this process (VmHWM): getrusage's ru_maxrss would also count the
# parent's peak, which a child inherits at fork (Linux)
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM:")][0]
print(json.dumps({"max_rss_mb": int(hwm.split()[1]) / 1024}))
"""


def _rate(scn: Any, n: int) -> float:
    from rotorlab.experiments import runner

    s = runner.build(scn, batch=n)
    t = time.perf_counter()
    runner.run_compiled(s, chunk=n)
    return n * s.clock.n_steps / (time.perf_counter() - t)


def measure_scaling(*, quick: bool = False) -> dict[str, Any]:
    """How throughput and memory grow (``rotorlab bench --scaling``): vehicle-steps/s against
    batch size, threads and rotor count (``beuchat-step``'s loop, logs at 1 Hz, about the same
    number of vehicle-steps per point), and the peak memory of a fresh process against batch
    size and duration (logs at the batch default, 10 Hz, every run logged and only the
    default ``batch.save_runs`` = 10)."""
    import numba

    import rotorlab as rl
    from rotorlab.experiments import runner

    base = rl.load_scenario("beuchat-step").with_changes(
        **{"rates.log_hz": 1.0, "batch.log_hz": 1.0}
    )
    work = 2e6 if quick else 2e7
    sizes = [1, 10, 100, 1000] + ([] if quick else [10_000, 100_000])
    runner.run_compiled(runner.build(base.with_changes(duration_s=0.01)))  # compile or load

    def scenario(n: int, scn: Any = base) -> Any:
        dur = min(1000.0, max(0.2, round(work / (n * 1000.0), 1)))
        return scn.with_changes(duration_s=dur)

    by_size = [{"batch": n, "vehicle_steps_per_s": _rate(scenario(n), n)} for n in sizes]
    n_thr = 1000 if quick else 10_000
    max_threads = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    threads = []
    for k in range(1, max_threads + 1):
        numba.set_num_threads(k)
        threads.append(
            {"threads": k, "batch": n_thr, "vehicle_steps_per_s": _rate(scenario(n_thr), n_thr)}
        )
    numba.set_num_threads(max_threads)
    rotors = []
    for preset, n_rot in (("crazyflie", 4), ("hexa-x", 6), ("octo-x", 8)):
        scn = (
            base
            if preset == "crazyflie"
            else base.with_changes(**{"vehicle.preset": preset, "controller.gains": {}})
        )
        runner.run_compiled(runner.build(scn.with_changes(duration_s=0.01), batch=2))
        rotors.append(
            {
                "rotors": n_rot,
                "vehicle": preset,
                "batch": n_thr,
                "vehicle_steps_per_s": _rate(scenario(n_thr, scn), n_thr),
            }
        )
    grid = (
        [(100, 10.0, "all"), (1000, 10.0, "all"), (1000, 10.0, "10")]
        if quick
        else [
            (1000, 10.0, "all"),
            (10_000, 10.0, "all"),
            (10_000, 30.0, "all"),
            (1000, 10.0, "10"),
            (10_000, 10.0, "10"),
            (10_000, 60.0, "10"),
            (100_000, 1.0, "10"),
        ]
    )
    memory = []
    for n, dur, keep in grid:
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY, str(n), str(dur), keep],
            capture_output=True,
            text=True,
            check=True,
        )
        logged = n if keep == "all" else int(keep)
        memory.append(
            {
                "batch": n,
                "duration_s": dur,
                "logged_runs": logged,
                **json.loads(out.stdout.strip().splitlines()[-1]),
            }
        )
    return {
        "batch_size": by_size,
        "threads": threads,
        "rotors": rotors,
        "memory": memory,
        "scenario": "beuchat-step",
    }


def scaling_figure(scaling: dict[str, Any], path: str) -> str:
    """The scaling table as one PNG with log axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(10, 7), layout="constrained")
    b = scaling["batch_size"]
    ax[0, 0].loglog([r["batch"] for r in b], [r["vehicle_steps_per_s"] for r in b], "o-")
    ax[0, 0].set(
        xlabel="batch size [vehicles]", ylabel="vehicle-steps/s", title="throughput vs batch size"
    )
    t = scaling["threads"]
    ax[0, 1].plot([r["threads"] for r in t], [r["vehicle_steps_per_s"] for r in t], "o-")
    ax[0, 1].set_xticks([r["threads"] for r in t])
    ax[0, 1].set(
        xlabel="threads",
        ylabel="vehicle-steps/s",
        yscale="log",
        title=f"threads (batch {t[0]['batch']})",
    )
    r = scaling["rotors"]
    ax[1, 0].plot([x["rotors"] for x in r], [x["vehicle_steps_per_s"] for x in r], "o-")
    ax[1, 0].set_xticks([x["rotors"] for x in r])
    ax[1, 0].set(
        xlabel="rotors",
        ylabel="vehicle-steps/s",
        yscale="log",
        title=f"rotor count (batch {r[0]['batch']})",
    )
    mem = scaling["memory"]
    for every in (True, False):
        for dur in sorted({m["duration_s"] for m in mem}):
            pts = [
                m
                for m in mem
                if m["duration_s"] == dur and (m["logged_runs"] == m["batch"]) == every
            ]
            if pts:
                ax[1, 1].loglog(
                    [m["batch"] for m in pts],
                    [m["max_rss_mb"] for m in pts],
                    "o-" if every else "s--",
                    label=f"{dur:g} s, " + ("every run logged" if every else "10 runs logged"),
                )
    ax[1, 1].set(
        xlabel="batch size [vehicles]",
        ylabel="peak memory [MB]",
        title="peak memory of a fresh process (logs at 10 Hz)",
    )
    ax[1, 1].legend(fontsize="small")
    for a in ax.ravel():
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"rotorlab scaling ({scaling['scenario']})")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_benchmarks(
    *,
    repeats: int = 5,
    batch_size: int = 10_000,
    quick: bool = False,
    scaling: bool = False,
    notify: Any = None,
) -> dict[str, Any]:
    """Measure P1, P2, P3 (and the RotorPy ratio when available); see module docstring.
    ``notify`` hears one line as each phase starts (the whole takes minutes)."""
    import rotorlab as rl
    from rotorlab.experiments import runner

    t_start = time.perf_counter()

    def phase(what: str) -> None:
        if notify is not None:
            notify(f"bench: {what} (at {time.perf_counter() - t_start:.0f} s)")

    if not 1 <= repeats <= 100:
        raise ValueError(f"--repeats: must be in [1, 100], got {repeats}")
    if not 1 <= batch_size <= 200_000:
        raise ValueError(f"--batch-size: must be in [1, 200000], got {batch_size}")
    scn = rl.load_scenario("beuchat-step")
    if quick:
        scn = scn.with_changes(duration_s=5.0)
    phase(f"P1 single vehicle, {repeats} repeats (the first may compile the loop)")
    single = runner.build(scn)
    runner.run_compiled(single)  # warm-up: compile or load from cache
    reference_loop(10, 1e-3)  # compile or load the yardstick
    p1, ref1 = [], []
    for _ in range(repeats):
        ref1.append(_reference_rate())
        t = time.perf_counter()
        runner.run_compiled(single)
        p1.append(single.clock.n_steps / (time.perf_counter() - t))
    phase(f"P2 batch of {batch_size:,} runs")
    batch_scn = scn.with_changes(duration_s=0.5 if quick else 2.0)
    batch = runner.build(batch_scn, batch=batch_size)
    runner.run_compiled(runner.build(batch_scn, batch=2))  # warm-up of the batch loop
    p2, ref2 = [], []
    for _ in range(max(1, min(repeats, 3))):
        ref2.append(_reference_rate())
        t = time.perf_counter()
        runner.run_compiled(batch, chunk=batch_size)
        p2.append(batch.batch * batch.clock.n_steps / (time.perf_counter() - t))
    phase("P6 realistic batches (wind + sensors + fault; FL + DOB)")
    p6 = {
        k: _stats(batch_rate(v, batch_size, max(1, min(repeats, 3))))
        for k, v in realistic_scenarios(quick).items()
    }
    phase("P7 SE(3) and rotor aerodynamics batches")
    p7_scn = modern_scenarios(quick)
    p7_rates: dict[str, list[float]] = {k: [] for k in p7_scn}
    for v in p7_scn.values():
        batch_rate(v, 2, 1)  # compile or load each loop first
    for r in range(max(1, min(repeats, 3))):  # interleaved: the aerodynamics' cost is a ratio
        for k in list(p7_scn) if r % 2 == 0 else list(p7_scn)[::-1]:
            p7_rates[k] += batch_rate(p7_scn[k], batch_size, 1)
    p7 = {k: _stats(v) for k, v in p7_rates.items()}
    p7_single = {  # one vehicle, 10 s (P1's shape), compiled loops already loaded
        k: _stats(batch_rate(p7_scn[k].with_changes(duration_s=2.0 if quick else 10.0), 1,
                             max(1, min(repeats, 3))))
        for k in ("se3", "indi")
    }  # fmt: skip
    phase("P3 first compile and cached load, in fresh processes")
    cold, warm = measure_compile()
    phase("the RotorPy peer (when installed)")
    peer = measure_rotorpy(max(1, min(repeats, 3)), 1.0 if quick else 2.0)
    p1s, p2s = _stats(p1), _stats(p2)
    res: dict[str, Any] = {
        "single_steps_per_s": p1s["median"],
        "single_stats": p1s,
        "batch_vehicle_steps_per_s": p2s["median"],
        "batch_stats": p2s,
        "batch_size": batch_size,
        "realistic_batch_vehicle_steps_per_s": p6["realistic"]["median"],
        "realistic_batch_stats": p6["realistic"],
        "fl_batch_vehicle_steps_per_s": p6["fl"]["median"],
        "fl_batch_stats": p6["fl"],
        "se3_batch_vehicle_steps_per_s": p7["se3"]["median"],
        "se3_batch_stats": p7["se3"],
        "indi_batch_vehicle_steps_per_s": p7["indi"]["median"],
        "indi_batch_stats": p7["indi"],
        "se3_single_steps_per_s": p7_single["se3"]["median"],
        "indi_single_steps_per_s": p7_single["indi"]["median"],
        "aero_batch_vehicle_steps_per_s": p7["aero"]["median"],
        "aero_off_batch_vehicle_steps_per_s": p7["aero_off"]["median"],
        "aero_over_off": statistics.median(
            a / b for a, b in zip(p7_rates["aero"], p7_rates["aero_off"], strict=True)
        ),
        "reference_loop_steps_per_s": statistics.median(ref1 + ref2),
        "reference_loop_stats": _stats(ref1 + ref2),
        "single_vs_reference": statistics.median(a / b for a, b in zip(p1, ref1)),
        "batch_vs_reference": statistics.median(a / b for a, b in zip(p2, ref2)),
        "compile_s": cold,
        "cached_compile_s": warm,
        "compile_cold_s": cold,
        "compile_warm_s": warm,
        "repeats": repeats,
        "scenario": scn.name,
        "targets": {
            "P1_steps_per_s": 5e6,
            "P2_vehicle_steps_per_s": 1e7,
            "P3_first_s": 10.0,
            "P3_cached_s": 1.0,
            "P6_realistic_vehicle_steps_per_s": 3e6,
            "P6_fl_vehicle_steps_per_s": 3e6,
        },
        "rotorpy_steps_per_s": None,
        "ratio_vs_rotorpy": None,
    }
    if scaling:
        phase("scaling: batch size, threads, rotors, memory")
        res["scaling"] = measure_scaling(quick=quick)
    if peer is not None:
        res["rotorpy_steps_per_s"] = statistics.median(peer)
        res["rotorpy_stats"] = _stats(peer)
        res["ratio_vs_rotorpy"] = p1s["median"] / statistics.median(peer)
    return res


ENV_SIZES = (1, 64, 1024, 4096, 16384)
"""``rotorlab bench --env``: the numbers of environments measured."""


def measure_env(
    sizes: tuple[int, ...] = ENV_SIZES, *, seconds: float = 3.0, repeats: int = 3
) -> dict[str, Any]:
    """Gymnasium ``rotorlab/Hover-v0`` throughput (``rotorlab bench --env``): for each
    ``num_envs``, env-steps/s and physics vehicle-steps/s (100 Hz control, 10 physics steps of
    1 kHz per env step, observation, reward and autoresets included; the action a zero
    command at the position level — the cascaded PID holds every vehicle through its episode
    as a trained policy would (``terminations`` counts those that stopped: a few perturbed
    starts in ~20,000 episodes; a held random attitude command let ~20 % of them sink to the
    ground) — so resets
    come at the 5 s truncations), the median of ``repeats`` runs of ``seconds`` each; memory
    per env (the world's and the environment's arrays); and, in the same process, the
    engine's own batch rate on the same loop (4,096 vehicles, whole 5 s episodes in one
    call) and P2."""
    import gymnasium as gym

    import rotorlab.envs  # noqa: F401  (registers the ids)
    from rotorlab.world import World

    rows = []
    for n in sizes:
        env = gym.make_vec(
            "rotorlab/Hover-v0",
            num_envs=n,
            vectorization_mode="vector_entry_point",
            action="position",
        )
        env.reset(seed=0)
        a = np.zeros((n, 4), dtype=np.float32)
        for _ in range(5):
            env.step(a)
        rates = []
        stopped = 0
        for _ in range(repeats):
            steps = 0
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                for _ in range(20):
                    stopped += int(env.step(a)[2].sum())
                steps += 20
            rates.append(n * steps / (time.perf_counter() - t0))
        core: Any = getattr(env.unwrapped, "core")  # noqa: B009 (a rotorlab VectorEnv)
        w = core.world
        records = (*w.params, *w.state, *w._raw.logs, w._raw.status, w._raw.xf_final)
        nbytes = sum(int(x.nbytes) for x in records)
        nbytes += sum(int(x.nbytes) for x in (core._obs, core._prev, core._rew))
        env.close()
        med = float(np.median(rates))
        rows.append(
            {
                "num_envs": n,
                "env_steps_per_s": med,
                "env_steps_per_s_range": [float(min(rates)), float(max(rates))],
                "physics_vehicle_steps_per_s": med * core.ticks,
                "bytes_per_env": nbytes / n,
                "terminations": stopped,
            }
        )
    from rotorlab.experiments.scenario import load_scenario

    # the same compiled loop as the environments' (the level is a parameter): at the position
    # level with a zero command the cascaded PID flies every vehicle through its 5 s
    held = load_scenario("rl-hover").with_changes(**{"controller.level": "position"})
    w = World(held, num=4096, seed=0, first_run=1)
    engine = []
    for _ in range(repeats):
        w.reset(seed=0)
        t0 = time.perf_counter()
        w.advance(w.n_steps + 1)
        engine.append(4096 * w.n_steps / (time.perf_counter() - t0))
    w.close()
    p2 = batch_rate(load_scenario("beuchat-step").with_changes(duration_s=2.0), 10_000, repeats)
    return {
        "envs": rows,
        "engine_world_vehicle_steps_per_s": float(np.median(engine)),
        "p2_vehicle_steps_per_s": float(np.median(p2)),
        "control_hz": 100.0,
        "physics_steps_per_env_step": 10,
    }


WORLD_SIZES = (2, 4, 8, 16, 32, 64)
"""``rotorlab bench --worlds``: the vehicles per world measured."""


def world_scenario(m: int, duration_s: float = 2.0, rate_hz: float | None = None) -> Any:
    """``m`` Crazyflies hovering on a grid 1 m apart under the cascaded PID, each 1 cm above
    the one before (so every pair's downwash is evaluated), with every interaction on:
    ground contact, collisions (no response: none happens), gym-pybullet-drones' downwash."""
    from rotorlab.experiments.scenario import load_scenario

    side = math.ceil(math.sqrt(m))
    vehicles = []
    for j in range(m):
        p = [float(j % side), float(j // side), 1.0 + 0.01 * j]
        vehicles.append(
            {
                "name": f"v{j}",
                "set": {"initial.p_W_m": p, "reference": [{"kind": "constant", "xyz_m": p}]},
            }
        )
    return load_scenario("beuchat-step").with_changes(
        duration_s=duration_s,
        vehicles=vehicles,
        **{
            "world.ground_z_m": 0.0,
            "interactions.contact.enabled": True,
            "interactions.collisions.enabled": True,
            "interactions.downwash.model": "gym-pybullet-drones",
            "interactions.rate_hz": rate_hz,
        },
    )


def measure_worlds(
    sizes: tuple[int, ...] = WORLD_SIZES,
    *,
    repeats: int = 3,
    vehicles: int = 16_000,
    rate_hz: float | None = None,
) -> dict[str, Any]:
    """Worlds of M vehicles with every interaction on (:func:`world_scenario`, 2 s at 1 kHz):
    vehicle-steps/s of min(1,000, ``vehicles`` / M) worlds, and in the same run the same
    vehicles flown as independent rows of one batch (no world: ``Engine.run``), the median of
    ``repeats`` each; the ratio is what sharing a world costs. ``rate_hz``: the interactions'
    rate (default every physics step)."""
    from rotorlab.experiments import worlds as W
    from rotorlab.sim.engine import compile_engine

    rows = []
    for m in sizes:
        n_worlds = max(1, min(1000, vehicles // m))
        ws = W.build_world(world_scenario(m, rate_hz=rate_hz), batch=n_worlds)
        W.run_world(W.build_world(world_scenario(m, rate_hz=rate_hz), batch=1))  # compile
        engine = compile_engine(ws.bindings)
        plain = compile_engine(ws.setups[0].bindings)  # the same blocks, no world
        from rotorlab.experiments.drive import RunLogs

        logs = RunLogs.empty(ws.setups[0], ws.rows)
        world, batch = [], []
        steps = ws.rows * ws.clock.n_steps
        for _ in range(repeats):
            st = type(ws.state0)._make(a.copy() for a in ws.state0)
            wr = W.ia.world_record(m, n_worlds)
            t0 = time.perf_counter()
            engine.run_worlds(
                ws.params, st, ws.clock, ws.limits, logs.logs, logs.status,
                ws.wp, ws.ip, wr, ws.hover, m, every=ws.every,
            )  # fmt: skip
            world.append(steps / (time.perf_counter() - t0))
            stopped = int(np.sum(logs.status != 0))
            st = type(ws.state0)._make(a.copy() for a in ws.state0)
            t0 = time.perf_counter()
            plain.run(ws.params, st, ws.clock, ws.limits, logs.logs, logs.status)
            batch.append(steps / (time.perf_counter() - t0))
        w, b = float(np.median(world)), float(np.median(batch))
        rows.append(
            {
                "vehicles_per_world": m,
                "worlds": n_worlds,
                "world_vehicle_steps_per_s": w,
                "independent_vehicle_steps_per_s": b,
                "ratio": w / b,
                "stopped": stopped,
            }
        )
    return {"worlds": rows, "duration_s": 2.0, "physics_hz": 1000.0, "interaction_hz": rate_hz}
