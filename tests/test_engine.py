"""The closed-loop engine: drivers agree, determinism, exit statuses, user kernels, the flip."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import rotorlab as rl
from _blocks import idle_outer, nan_inner, pitch_torque_inner
from helpers import assert_drivers_agree
from rotorlab.actuators.allocation import pack_allocation
from rotorlab.control import KernelController
from rotorlab.experiments.scenario import ScenarioError
from rotorlab.sim.engine import Bindings, EngineError, compile_engine


@pytest.fixture(scope="module")
def short(step_scenario):
    return step_scenario.with_changes(duration_s=6.0)


def _digest(res) -> str:
    h = hashlib.sha256()
    for name in ("x", "thrust_cmd", "thrust"):
        h.update(np.ascontiguousarray(res.dataset[name].values).tobytes())
    return h.hexdigest()


def test_compiled_and_python_drivers_agree(short):
    a = rl.simulate(short)
    b = rl.simulate(short, engine="python")
    assert_drivers_agree(a, b, ("x", "thrust_cmd"))
    assert a.dataset["saturation_time"].item() == b.dataset["saturation_time"].item()


def test_same_seed_same_numbers_in_one_process(short):
    assert _digest(rl.simulate(short, batch=3)) == _digest(rl.simulate(short, batch=3))


def test_batch_run_independent_of_batch_size_and_position(short):
    small = rl.simulate(short, batch=3, keep_runs=3)
    large = rl.simulate(short, batch=6, keep_runs=6)
    single = rl.simulate(short)
    for run in range(3):
        np.testing.assert_array_equal(
            small.dataset["x_final"].sel(run=run).values,
            large.dataset["x_final"].sel(run=run).values,
        )
    # run 0 of a batch is the nominal scenario = the single run (logged at the batch rate)
    np.testing.assert_array_equal(
        single.dataset["x_final"].sel(run=0).values, small.dataset["x_final"].sel(run=0).values
    )


def test_different_seeds_differ_and_perturbations_apply(short):
    a = rl.simulate(short, batch=3, seed=1)
    b = rl.simulate(short, batch=3, seed=2)
    fa, fb = a.dataset["x_final"].values, b.dataset["x_final"].values
    np.testing.assert_array_equal(fa[0], fb[0])  # run 0 is nominal for every seed
    assert not np.array_equal(fa[1], fb[1])
    assert not np.array_equal(fa[1], fa[2])


SCRIPT = textwrap.dedent(
    """
    import hashlib, json, numpy as np, rotorlab as rl
    scn = rl.load_scenario("beuchat-step").with_changes(duration_s=3.0)
    res = rl.simulate(scn, batch=4, keep_runs=4)
    h = hashlib.sha256(np.ascontiguousarray(res.dataset["x"].values).tobytes()).hexdigest()
    print(json.dumps({"digest": h}))
    """
)


def _fresh_process(threads: int) -> str:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])["digest"]


def test_two_fresh_processes_and_thread_counts_agree():
    assert _fresh_process(1) == _fresh_process(2) == _fresh_process(2)


def test_rows_on_threads_in_blocks_agree_bit_for_bit(step_scenario):
    """Engine.run hands blocks of rows to its threads; every row runs the one compiled entry
    point, so 1, 2 or 3 threads (blocks of 1 row up to the whole batch) give the same bits,
    and a thread count below 1 is refused."""
    from rotorlab.experiments import drive, runner

    s = runner.build(step_scenario.with_changes(duration_s=0.5), batch=7)
    eng = compile_engine(s.bindings)
    finals = []
    for threads in (1, 2, 3):
        out = runner.RunLogs.empty(s, s.batch)
        state = drive._slice(s.state0, 0, s.batch, copy=True)
        eng.run(s.params, state, s.clock, s.limits, out.logs, out.status, threads=threads)
        assert set(out.status) == {0}
        finals.append((state.xf, out.logs.x))
    for xf, x in finals[1:]:
        np.testing.assert_array_equal(xf, finals[0][0])
        np.testing.assert_array_equal(x, finals[0][1])
    assert not np.array_equal(finals[0][0][0], finals[0][0][1])  # the rows are perturbed
    with pytest.raises(EngineError, match="threads: must be at least 1, got 0"):
        eng.run(s.params, state, s.clock, s.limits, out.logs, out.status, threads=0)


def test_threads_stop_taking_blocks_after_a_failed_block(step_scenario):
    """A block that fails stops the other threads at their next block (they do not fly the
    rest of the batch first), and its error reaches the caller."""
    import time
    import types

    from rotorlab.experiments import runner
    from rotorlab.sim.engine import Engine

    s = runner.build(step_scenario.with_changes(duration_s=0.01), batch=64)
    blocks = []

    def run_rows(p, st, c, lim, lg, status, lo, hi):
        blocks.append((lo, hi))
        if lo == 0:
            raise RuntimeError("block 0 failed")
        time.sleep(0.02)

    eng = Engine(s.bindings, types.SimpleNamespace(run_rows=run_rows))
    out = runner.RunLogs.empty(s, s.batch)
    with pytest.raises(RuntimeError, match="block 0 failed"):
        eng.run(s.params, s.state0, s.clock, s.limits, out.logs, out.status, threads=2)
    assert blocks[0] == (0, 4)  # 64 rows, 2 threads: blocks of 64 // 16 rows
    assert len(blocks) <= 3  # block 0, and at most the other thread's current and next one


def test_scratch_arrays_on_the_stack_and_on_the_heap():
    """rotorlab._jit.scratch: zeroed, of the asked length on the stack (constant n = size)
    and on the heap (n = 0, or a size other than n), the same as its Python version."""
    import numba

    from rotorlab._jit import scratch

    @numba.njit
    def fill(m):
        a = scratch(5, 5)  # stack
        b = scratch(0, m)  # heap: no constant size
        c = scratch(5, m)  # heap when m != 5
        for i in range(5):
            a[i] += i
        b[0] += 3.0
        c[c.shape[0] - 1] += 1.0
        return a.sum(), b.sum(), c.shape[0], c.sum(), a.shape[0]

    for m in (5, 7):
        assert fill(m) == fill.py_func(m) == (10.0, 3.0, m, 1.0, 5)
    with pytest.raises(numba.TypingError):
        numba.njit(lambda m: scratch(m, m))(3)  # n must be a compile-time constant


def test_a_borrowed_row_is_the_row_without_a_reference_count():
    """rotorlab._jit.borrow(a, b): compiled, the row a[b] of a C or strided array of 2 or 3
    dimensions (its values, shape, and writes reaching a), as in Python; it refuses 1-D
    arrays and non-integer rows at typing."""
    import numba

    from rotorlab._jit import borrow

    @numba.njit
    def touch2(a, b):
        r = borrow(a, b)
        r[0] += 1.0
        return r.sum(), r.shape

    @numba.njit
    def touch3(a, b):
        r = borrow(a, b)
        r[0, 0] += 1.0
        return r.sum(), r.shape

    for a in (np.arange(24.0).reshape(4, 6), np.arange(60.0).reshape(3, 4, 5)):
        touch = touch2 if a.ndim == 2 else touch3
        for x in (a, a[:, ::2]):  # C and strided
            want = x.copy()
            got = touch(x.copy(), 2), touch.py_func(x.copy(), 2)
            want[2].flat[0] += 1.0
            assert got[0] == got[1] == (want[2].sum(), want[2].shape)
            y = x.copy()
            touch(y, 1)
            assert y[1].flat[0] == x[1].flat[0] + 1.0 and np.sum(y != x) == 1
    with pytest.raises(numba.TypingError):
        numba.njit(lambda a: borrow(a, 0))(np.zeros(3))
    with pytest.raises(numba.TypingError):
        numba.njit(lambda a: borrow(a, 0.5))(np.zeros((3, 2)))


def test_inliner_copies_share_one_scope_per_ir_copy():
    """rotorlab._jit._InlinerCopies (numba's inliner's ``copy``): the blocks of one IR copy
    share one new scope, equal to the original's; copying the same IR again, or another IR,
    gives new objects; and a kernel inlined at two sites still compiles to Python's answer."""
    import copy

    import numba
    from numba.core import inline_closurecall as icc
    from numba.core.compiler import run_frontend

    from rotorlab._jit import _InlinerCopies, helper

    def branchy(x, n):
        s = 0.0
        for i in range(n):
            if x > i:
                s += x - i
            else:
                s -= 1.0
        return s

    ir = run_frontend(branchy)
    assert len(ir.blocks) > 3
    copier = _InlinerCopies()
    first = {k: copier.deepcopy(b) for k, b in ir.blocks.items()}
    scopes = {id(b.scope) for b in first.values()}
    assert len(scopes) == 1  # plain per-block deep copies give one scope per block
    plain = [copy.deepcopy(b) for b in ir.blocks.values()]  # kept: ids stay unique
    assert len({id(b.scope) for b in plain}) == len(ir.blocks)
    (scope,) = {b.scope for b in first.values()}
    assert scope is not ir.blocks[min(ir.blocks)].scope
    assert scope == ir.blocks[min(ir.blocks)].scope  # equal by value
    again = {k: copier.deepcopy(b) for k, b in ir.blocks.items()}
    assert all(again[k] is not first[k] for k in ir.blocks)  # the same IR again: new objects
    assert again[min(again)].scope is not scope
    for k, b in ir.blocks.items():
        assert first[k] == b and first[k] is not b
    assert copier.deepcopy([1, [2]]) == [1, [2]]  # anything without a scope: plain deepcopy
    assert isinstance(icc.copy, _InlinerCopies)  # installed where numba's inliner reads it

    inner = helper(branchy)

    @numba.njit
    def twice(x):
        return inner(x, 5) + inner(x + 1.5, 3)

    for x in (-1.0, 0.5, 2.5, 7.0):
        assert twice(x) == branchy(x, 5) + branchy(x + 1.5, 3)


def _user_controller(vehicle, tau_y: float) -> KernelController:
    cp = np.concatenate([[vehicle.weight_N, tau_y], pack_allocation(vehicle)])
    return KernelController(idle_outer, pitch_torque_inner, cp, np.zeros(1))


def test_flip_through_90_deg_pitch(step_scenario):
    """The quaternion plant flips through pitch 90° and stays finite; the Euler model (S2
    eq. 2.15) stops with EULER_SINGULAR instead of producing garbage."""
    # diagonal J: a pure pitch torque gives a pure pitch rotation, straight through β = 90°
    # (with the full Crazyflie J the coupling carries the Euler model around the pole)
    scn = step_scenario.with_changes(
        duration_s=1.5,
        reference=[],
        **{"vehicle.inertia_kg_m2": [[16.57e-6, 0, 0], [0, 16.66e-6, 0], [0, 0, 29.26e-6]]},
        **{"limits.tumble_tilt_deg": 180.0},  # the flip is the point: no tumbled stop
    )
    vehicle = scn.vehicle.resolve()
    ctrl = _user_controller(vehicle, 5e-5)  # ẇ_y ≈ 3 rad/s²: pitch passes 90° near t = 1 s
    quat = rl.simulate(scn, controller=ctrl)
    assert quat.status == rl.Status.COMPLETE
    x = quat.dataset["x"].values[0]
    assert np.all(np.isfinite(x))
    w_y = quat.dataset["w_B"].values[0, :, 1]
    pitch_angle = np.cumsum(w_y) / 100.0  # integrated body pitch rate (no roll/yaw here)
    assert pitch_angle.max() > np.pi / 2 + 0.2
    euler = rl.simulate(scn.with_changes(**{"plant.model": "euler"}), controller=ctrl)
    assert euler.status == rl.Status.EULER_SINGULAR
    assert "pitch ±90°" in euler.messages[0]
    stop = float(euler.dataset["stop_time"].item())
    assert 0.3 < stop < 1.5
    # up to the stop both models agree
    t = euler.dataset["time"].values
    ok = t < stop - 0.05
    np.testing.assert_allclose(
        euler.dataset["rpy"].values[0, ok, 1], quat.dataset["rpy"].values[0, ok, 1], atol=1e-8
    )


def test_tumbled_stops_at_the_first_tick_past_the_tilt_limit(step_scenario):
    """With every step a tick (log at the physics rate), a pitch-over stops as ``tumbled`` at
    the first step where cos γ cos β < cos(max tilt), read off the same flight without the limit
    (the loop skips the cosines while |γ| + |β| is clearly below the limit)."""
    scn = step_scenario.with_changes(
        duration_s=1.5, reference=[],
        **{"vehicle.inertia_kg_m2": [[16.57e-6, 0, 0], [0, 16.66e-6, 0], [0, 0, 29.26e-6]],
           "rates.log_hz": 1000.0, "limits.tumble_tilt_deg": 180.0},
    )  # fmt: skip
    ctrl = _user_controller(scn.vehicle.resolve(), 5e-5)
    free = rl.simulate(scn, controller=ctrl).dataset
    rpy = free["rpy"].values[0]
    tilt_cos = np.cos(rpy[:, 0]) * np.cos(rpy[:, 1])
    limited = rl.simulate(scn.with_changes(**{"limits.tumble_tilt_deg": 60.0}), controller=ctrl)
    assert limited.status == rl.Status.TUMBLED
    first = int(np.argmax(tilt_cos < np.cos(np.radians(60.0))))
    assert first > 0
    assert float(limited.dataset["stop_time"].item()) == pytest.approx(free["time"].values[first])


def test_compiled_and_python_agree_on_user_kernels(step_scenario):
    scn = step_scenario.with_changes(duration_s=0.5, reference=[])
    ctrl = _user_controller(scn.vehicle.resolve(), 1e-5)
    a = rl.simulate(scn, controller=ctrl)
    b = rl.simulate(scn, controller=ctrl, engine="python")
    assert_drivers_agree(a, b)


def test_nan_command_stops_with_status(step_scenario):
    scn = step_scenario.with_changes(duration_s=1.0)
    v = scn.vehicle.resolve()
    ctrl = KernelController(idle_outer, nan_inner, np.array([v.weight_N]), np.zeros(1))
    for engine in ("compiled", "python"):
        res = rl.simulate(scn, controller=ctrl, engine=engine)
        assert res.status == rl.Status.NAN_COMMAND
        assert res.dataset["stop_time"].item() == pytest.approx(0.1, abs=2e-3)
        assert "NaN" in res.messages[0]


def test_python_object_controller_nan_is_a_status_not_a_traceback(step_scenario):
    class Broken(rl.control.AbstractController if hasattr(rl, "control") else object):
        pass

    from rotorlab.control import AbstractController

    class NanController(AbstractController):
        def reset(self):
            pass

        def outer(self, t, y, r):
            return 0

        def inner(self, t, y, cmd):
            cmd[:] = np.nan
            return 0

    res = rl.simulate(
        step_scenario.with_changes(duration_s=0.2), engine="python", controller=NanController()
    )
    assert res.status == rl.Status.NAN_COMMAND
    assert res.dataset["stop_time"].item() == 0.0


def test_fly_away_stops_as_diverged(step_scenario):
    scn = step_scenario.with_changes(
        duration_s=5.0,
        reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, 10.0]}],
        **{"limits.max_distance_m": 2.0},
    )
    res = rl.simulate(scn)
    assert res.status == rl.Status.DIVERGED
    p = res.dataset["p_W"].values[0]
    last = p[np.isfinite(p[:, 2])][-1]
    assert np.linalg.norm(last) <= 2.0 + 1e-9


def test_saturation_is_clipped_and_timed(step_scenario):
    """A 5 m climb demand saturates the Crazyflie's rotors; thrust never exceeds its limit."""
    scn = step_scenario.with_changes(
        duration_s=3.0, reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, 5.0]}]
    )
    res = rl.simulate(scn)
    f = res.dataset["thrust"].values
    assert np.nanmax(f) <= 0.1597 + 1e-12
    sat = res.dataset["saturation_time"].item()
    assert 0.05 < sat < 3.0
    clipped = res.dataset["clipped_rotors"].values[0]
    assert np.nanmax(clipped) >= 1


def test_step_response_settles(step_scenario):
    """Beuchat's step: within 1 cm of the set-point before each toggle, yaw within 0.5°."""
    res = rl.simulate(step_scenario)
    ds = res.dataset
    for t_check, target in ((4.95, 0.5), (9.95, 0.0), (14.95, 0.5)):
        p = ds["p_W"].sel(time=t_check, method="nearest").values[0]
        np.testing.assert_allclose(p, target, atol=0.01)
        yaw = ds["rpy"].sel(time=t_check, method="nearest").values[0, 2]
        assert abs(np.degrees(yaw) - (10.0 if target else 0.0)) < 0.5


def test_rotating_start_and_reference_about_z_rotates_trajectory(step_scenario):
    """World-z rotation symmetry (the controller rotates errors into the body-yaw frame)."""
    base = step_scenario.with_changes(
        duration_s=3.0,
        reference=[{"kind": "constant", "xyz_m": [0.5, 0.2, 0.3], "yaw_deg": 20.0}],
        **{"vehicle.inertia_kg_m2": [[16.6e-6, 0, 0], [0, 16.6e-6, 0], [0, 0, 29.26e-6]]},
    )
    rot = base.with_changes(
        reference=[{"kind": "constant", "xyz_m": [-0.2, 0.5, 0.3], "yaw_deg": 110.0}],
        **{"initial.rpy_deg": [0.0, 0.0, 90.0]},
    )
    a, b = rl.simulate(base), rl.simulate(rot)
    pa, pb = a.dataset["p_W"].values[0], b.dataset["p_W"].values[0]
    Rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    # round-off differs between the two runs (sin/cos of 90°), nothing else
    np.testing.assert_allclose(pb, pa @ Rz.T, atol=1e-9)


def test_rates_must_divide_physics_rate(step_scenario):
    with pytest.raises(
        ScenarioError,
        match=r"rates.*inner_hz: physics_hz / inner_hz = 1000 / 400 = 2.5 is not an integer",
    ):
        step_scenario.with_changes(**{"rates.inner_hz": 400.0})


def test_engine_refuses_unimportable_kernel(tmp_path):
    from rotorlab._jit import kernel

    @kernel
    def local_outer(t, y, r, cs, cp):
        return 0

    bad = Bindings.default().replace("controller", outer=local_outer)
    with pytest.raises(EngineError, match="must be a top-level function of an importable module"):
        compile_engine(bad)


def test_loop_compiled_for_a_rotor_count_refuses_another():
    """Bindings.rotors = N (and .states, .plant_states) give constant-length rotor (and stage)
    loops and constant actuator offsets; arrays of another N would be indexed with the wrong
    stride, so the engine refuses them first (both drivers)."""
    from dataclasses import replace

    from rotorlab.experiments import runner

    hexa = runner.build(rl.load_scenario("hexa-rotor-loss"))
    assert hexa.bindings.rotors == 6
    quad_loop = compile_engine(replace(hexa.bindings, rotors=4))
    out = runner.RunLogs.empty(hexa, 1)
    with pytest.raises(EngineError, match="compiled for 4 rotors, the run has 6"):
        quad_loop.run(hexa.params, hexa.state0, hexa.clock, hexa.limits, out.logs, out.status)
    with pytest.raises(EngineError, match="compiled for 4 rotors, the run has 6"):
        quad_loop.run_python(
            hexa.params, hexa.state0, hexa.clock, hexa.limits, out.logs, out.status
        )
    assert hexa.bindings.states == 13 + 6  # quaternion rigid body + six thrust lags
    longer = compile_engine(replace(hexa.bindings, states=20))
    with pytest.raises(EngineError, match="compiled for 20 engine states, the run has 19"):
        longer.run(hexa.params, hexa.state0, hexa.clock, hexa.limits, out.logs, out.status)
    assert hexa.bindings.plant_states == hexa.clock.nx == 13
    euler_nx = compile_engine(replace(hexa.bindings, plant_states=12))
    with pytest.raises(EngineError, match="compiled for 12 plant states, the clock has nx = 13"):
        euler_nx.run_python(hexa.params, hexa.state0, hexa.clock, hexa.limits, out.logs, out.status)
    with pytest.raises(EngineError, match=r"rotors: must be in \[0, 64\]"):
        compile_engine(replace(hexa.bindings, rotors=-1))
    with pytest.raises(EngineError, match=r"plant_states: must be in \[0, 19\]"):
        compile_engine(replace(hexa.bindings, plant_states=20))


def test_result_round_trip(tmp_path, short):
    res = rl.simulate(short)
    path = res.to_netcdf(tmp_path / "log.nc")
    back = rl.load_result(path)
    assert back.status == res.status and back.seed == res.seed
    assert back.scenario == res.scenario
    np.testing.assert_array_equal(back.dataset["x"].values, res.dataset["x"].values)
    assert back.dataset["p_W"].attrs["units"] == "m"
    assert not Path(str(path) + ".partial").exists()
