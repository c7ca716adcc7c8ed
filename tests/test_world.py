"""The steppable world (rotorlab.world): flown in pieces it is `rotorlab run`, bit for bit;
resets, seeds and episodes are the campaign's runs; the external controller's commands; bad
input refused in one line."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import rotorlab as rl
from rotorlab.world import World, WorldError


def _scn(name: str = "beuchat-step", **changes):
    return rl.load_scenario(name).with_changes(duration_s=2.0, **changes)


def _same_result(a, b) -> list[str]:
    """The float variables of two results' datasets that differ (NaN equal to NaN)."""
    A, B = a.dataset, b.dataset
    return [
        v
        for v in A.data_vars
        if A[v].dtype.kind == "f" and not np.array_equal(A[v].values, B[v].values, equal_nan=True)
    ]


def _fly(w: World, ticks: int, command=None) -> int:
    calls = 0
    while not w.observe().done.all():
        w.step(command, ticks=ticks)
        calls += 1
    return calls


@pytest.mark.parametrize("ticks", [1, 7, 10, 10**9])
def test_world_in_pieces_is_the_run_bit_for_bit(ticks):
    scn = _scn()
    ref = rl.simulate(scn)
    w = World(scn, log=True)
    calls = _fly(w, ticks)
    assert calls == -(-(scn.n_steps + 1) // ticks)  # the last call logs the final step
    res = w.result()
    assert _same_result(ref, res) == []
    assert rl.metrics(ref) == rl.metrics(res)
    # and a world that flew in pieces differs from one whose vehicle was nudged: the
    # comparison can fail
    w2 = World(scn, log=True)
    w2.state.xf[0, 0] += 1e-9
    _fly(w2, ticks)
    assert "p_W" in _same_result(ref, w2.result())


def test_world_with_sensors_and_turbulence_in_pieces():
    """Kalman estimates, noise streams and a Dryden filter survive the pauses."""
    camp = rl.load_scenario("beuchat-robustness")  # Dryden + gust, sensors and Kalman filter
    scn = camp.run_of(None, camp.variants[0])
    assert scn.sensors.enabled and scn.campaign is None
    ref = rl.simulate(scn)
    w = World(scn, log=True)
    _fly(w, 13)
    assert _same_result(ref, w.result()) == []


def test_vehicle_b_is_run_of_its_seed_and_episode():
    """Vehicle b flies seed + b; its episode e is stream index first_run + e: the same run
    as `rotorlab run` with that seed gives (batch.perturb included)."""
    scn = _scn(**{"batch.perturb.p_W_m": [0.2, 0.2, 0.1], "batch.perturb.mass_rel": 0.05})
    w = World(scn, num=3, seed=11, first_run=1)
    _fly(w, 50)
    o = w.observe()
    for b in range(3):
        ref = rl.simulate(scn, seed=11 + b, batch=2, keep_runs=2)
        assert np.array_equal(ref.dataset["x_final"].values[1], w.state.xf[b])
    assert not np.array_equal(w.state.xf[0], w.state.xf[1])  # the seeds differ
    # a reset without a seed starts each vehicle's next episode (stream index first_run + 1)
    w.reset()
    assert (w.episode == 1).all() and (w.run_index() == 2).all()
    _fly(w, 50)
    ref = rl.simulate(scn, seed=12, batch=3, keep_runs=3)
    assert np.array_equal(ref.dataset["x_final"].values[2], w.state.xf[1])
    assert o.finished.all()


def test_reset_of_some_vehicles_leaves_the_others():
    scn = _scn()
    w = World(scn, num=3, seed=3)
    w.step(ticks=500)
    before = w.state.xf.copy()
    o = w.reset(mask=np.array([False, True, False]))
    assert np.array_equal(w.state.xf[[0, 2]], before[[0, 2]])
    assert o.t_s.tolist() == [500 * w.h, 0.0, 500 * w.h]
    assert w.episode.tolist() == [0, 1, 0]
    o = w.reset(mask=[2], seed=40)
    assert w.seeds.tolist() == [3, 4, 42] and w.episode.tolist() == [0, 1, 0]


def test_a_stopped_vehicle_stays_stopped_until_reset():
    scn = rl.load_scenario("hexa-rotor-loss")  # tumbles after its rotor fails
    w = World(scn)
    _fly(w, 200)
    o = w.observe()
    assert o.stopped[0] and not o.finished[0]
    assert rl.Status(int(o.status[0])).name.lower() == "tumbled"
    t, x = o.t_s.copy(), w.state.xf.copy()
    o2 = w.step(ticks=100)
    assert o2.t_s[0] == t[0] and np.array_equal(w.state.xf, x)
    assert w.status_names() == ["tumbled"]
    o3 = w.reset()
    assert o3.status[0] == 0 and o3.t_s[0] == 0.0


def test_external_position_level_with_zero_command_is_the_cascaded_pid():
    """`external` at the position level adds its command to the reference and goes through
    the cascaded PID: a zero command flies the cascaded PID's run, bit for bit."""
    scn = _scn()
    ref = rl.simulate(scn)
    ext = scn.with_changes(**{"controller.kind": "external", "controller.level": "position"})
    w = World(ext, log=True)
    assert w.command_size == 4 and w.command_spec.names[0] == "dp_W_x"
    _fly(w, 10, command=np.zeros(4))
    assert _same_result(ref, w.result()) == []
    # an offset moves the vehicle: 1 (= max_offset_m) along x
    w = World(ext)
    _fly(w, 10, command=np.array([1.0, 0.0, 0.0, 0.0]))
    o = w.observe()
    assert abs(o.y[0, 0] - (o.reference[0, 0] + 1.0)) < 0.3


@pytest.mark.parametrize(
    ("level", "size"),
    [("rotor-thrusts", 4), ("rotor-speeds", 4), ("ctbr", 4), ("attitude", 4), ("velocity", 4)],
)
def test_external_levels_hover_at_zero_and_respond(level, size):
    scn = rl.load_scenario("beuchat-step").with_changes(
        duration_s=1.0,
        **{
            "controller.kind": "external",
            "controller.level": level,
            "reference": [{"kind": "constant", "xyz_m": [0.0, 0.0, 0.0]}],
        },
    )
    if level == "rotor-speeds":
        scn = scn.with_changes(**{"vehicle.motor_model": "rotor-speed"})
    w = World(scn, num=2)
    assert w.command_size == size
    up = np.zeros((2, size))
    up[1] = 0.3 if level.startswith("rotor") else [0.3, 0, 0, 0]
    if level == "velocity":
        up[1] = [0.0, 0.0, 0.25, 0.0]  # 0.5 m/s up
    _fly(w, 10, command=up)
    z = w.observe().y[:, 2]
    assert abs(z[0]) < 0.05, f"{level}: a zero command drifts to z = {z[0]:.3f} m"
    assert z[1] > 0.2, f"{level}: an upward command reached only z = {z[1]:.3f} m"


def test_commands_clipped_counted_and_bad_ones_refused():
    ext = _scn(**{"controller.kind": "external", "controller.level": "ctbr"})
    w = World(ext, num=2)
    w.step(np.array([[2.0, 0.0, -3.0, 0.5], [0.0, 0.0, 0.0, 0.0]]), ticks=1)
    assert w.clipped.tolist() == [2, 0]
    assert w.command()[0].tolist() == [1.0, 0.0, -1.0, 0.5]
    with pytest.raises(WorldError, match=r"command\[1, 2\] \(w_B_y\): nan is not finite"):
        w.step(np.array([[0.0] * 4, [0.0, 0.0, np.nan, 0.0]]))
    with pytest.raises(WorldError, match=r"command: shape must be \(2, 4\)"):
        w.step(np.zeros(4))
    with pytest.raises(WorldError, match="command: must be a float array"):
        w.step(np.array([["a"] * 4] * 2))
    with pytest.raises(WorldError, match="ticks: must be an integer"):
        w.step(ticks=1.5)
    with pytest.raises(WorldError, match="ticks: must be in"):
        w.step(ticks=-1)
    with pytest.raises(WorldError, match="seed: must be in"):
        w.reset(seed=-3)
    with pytest.raises(WorldError, match="mask: vehicle indices"):
        w.reset(mask=[5])
    with pytest.raises(WorldError, match=r"mask: a bool mask must have shape \(2,\)"):
        w.reset(mask=[True])
    w.close()
    with pytest.raises(WorldError, match=r"World\.step: the world is closed"):
        w.step()
    pid = World(_scn())
    with pytest.raises(WorldError, match=r"'cascaded-pid'.*takes no command"):
        pid.step(np.zeros(4))
    with pytest.raises(WorldError, match="num: must be in"):
        World(_scn(), num=0)
    with pytest.raises(WorldError, match="beuchat-course is a comparison; pick case= one of step"):
        World("beuchat-course")
    with pytest.raises(WorldError, match="result: this world keeps no time histories"):
        pid.result()


def test_dispersions_at_reset_are_the_campaigns_draws():
    from rotorlab.experiments.campaign_plan import plan_campaign

    table = {
        "vehicle.mass_kg": {"dist": "normal", "std": 0.1, "mode": "relative"},
        "vehicle.motor_tau_s": {"dist": "uniform", "low": 0.01, "high": 0.03},
    }
    scn = _scn()
    w = World(scn, num=2, seed=7, dispersions=table, first_run=1)
    camp = rl.scenario_from_dict(
        {**scn.model_dump(mode="json"), "campaign": {"runs": 3, "dispersions": table}}
    )
    for b in range(2):
        plan = plan_campaign(camp.with_changes(seed=7 + b))
        assert w.draws[b] == plan.draws(0, 1)
    assert w.draws[0] != w.draws[1]
    _fly(w, 100)
    # the run a campaign flies for (seed 8, run 1) is vehicle 1's episode
    plan = plan_campaign(camp.with_changes(seed=8))
    ref = rl.simulate(plan.run_scenario(0, 1))
    assert np.array_equal(ref.dataset["x_final"].values[0], w.state.xf[1])
    w.reset()  # a fresh draw per episode
    assert w.draws[1] == plan_campaign(camp.with_changes(seed=8)).draws(0, 2)


_PROC = """
import numpy as np, rotorlab as rl
scn = rl.load_scenario("beuchat-gust").with_changes(duration_s=1.0)
w = rl.World(scn, num=3, seed=5, first_run=1)
while not w.observe().done.all():
    w.step(ticks=25)
print(repr(w.state.xf.tobytes().hex()[:4000]))
"""


def test_world_is_deterministic_across_processes():
    out = [
        subprocess.run(
            [sys.executable, "-c", _PROC], capture_output=True, text=True, check=True
        ).stdout
        for _ in range(2)
    ]
    assert out[0] == out[1] and len(out[0]) > 100


def test_a_loop_state_of_another_size_is_refused():
    """The loop writes its state between calls without bounds checks: the engine refuses a
    record of another size before the compiled code runs."""
    from rotorlab.experiments.assemble import build
    from rotorlab.experiments.drive import RunLogs
    from rotorlab.sim.engine import EngineError, compile_engine

    s = build(_scn(), batch=1)
    raw = RunLogs.empty(s, 1)
    engine = compile_engine(s.bindings)
    short = s.state0._replace(ls=s.state0.ls[:, :-1].copy())
    with pytest.raises(EngineError, match=r"ls: the loop state of this loop has \d+ entries"):
        engine.run(s.params, short, s.clock, s.limits, raw.logs, raw.status)
