"""Gymnasium environments (rotorlab.envs): check_env, the vector env against a SyncVectorEnv of
single envs in both autoreset modes, registered ids with their keyword arguments, clipping,
bad input, rendering, and the compiled policy against a numpy forward pass."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import rotorlab as rl  # noqa: E402
import rotorlab.envs  # noqa: E402  (registers the ids)
from rotorlab.control import mlp_policy  # noqa: E402
from rotorlab.envs import Env, VectorEnv  # noqa: E402
from rotorlab.world import World, WorldError  # noqa: E402

DATA = Path(__file__).parent / "data"
SHORT = {"episode_s": 0.3}  # 30 steps: truncations inside a short test


def test_single_env_passes_check_env_without_warnings():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("rotorlab/Hover-v0", render_mode="rgb_array").unwrapped
    assert isinstance(env, Env)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    assert env.observation_space.shape == (20,) and env.action_space.shape == (4,)
    assert env.observation_space.dtype == np.float32


@pytest.mark.parametrize("mode", ["next-step", "same-step"])
def test_vector_env_is_a_sync_vector_env_of_single_envs(mode):
    """Same seeds → same observations, rewards, terminations and truncations, through
    truncations and their autoresets (large random actions)."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    n = 3
    vec = VectorEnv("hover", n, autoreset_mode=mode, **SHORT)
    sync = SyncVectorEnv(
        [lambda: Env("hover", **SHORT) for _ in range(n)],
        autoreset_mode=AutoresetMode.NEXT_STEP if mode == "next-step" else AutoresetMode.SAME_STEP,
    )
    o1, _ = vec.reset(seed=7)
    o2, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(100):
        a = rng.uniform(-1.5, 1.5, size=(n, 4)).astype(np.float32)
        r1 = vec.step(a)
        r2 = sync.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        if mode == "same-step" and r1[2].any() | r1[3].any():
            done = r1[2] | r1[3]
            np.testing.assert_array_equal(r1[4]["_final_obs"], r2[4]["_final_obs"])
            for b in np.flatnonzero(done):
                np.testing.assert_array_equal(r1[4]["final_obs"][b], r2[4]["final_obs"][b])
        ends += int((r1[2] | r1[3]).sum())
    assert ends >= 6  # the episodes of 30 steps ended and were reset several times
    want = AutoresetMode.NEXT_STEP if mode == "next-step" else AutoresetMode.SAME_STEP
    assert vec.metadata["autoreset_mode"] == want


def test_a_terminated_env_says_why_in_its_info():
    """next-step mode: on the step a sub-environment stops, info["status"] names the stop
    (masked by "_status"), as the single environment's info does."""
    vec = VectorEnv("hover", 2, episode_s=2.0)
    one = Env("hover", episode_s=2.0)
    vec.reset(seed=4)
    one.reset(seed=4)
    a = np.array([[-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]], dtype=np.float32)  # no thrust
    for _ in range(100):
        _, _, term, _, info = vec.step(a)
        _, _, term1, _, info1 = one.step(a[0])
        assert term[0] == term1
        if term.any():
            break
    assert term.tolist() == [True, False]
    assert info["_status"].tolist() == [True, False]
    assert info["status"][0] == info1["status"] == "crashed"


def test_registered_ids_take_their_keyword_arguments():
    env = gym.make("rotorlab/Track-v0", scenario="beuchat-step", action="attitude", seed=3)
    assert env.unwrapped.core.task.action == "attitude"
    assert env.unwrapped.core.task.scenario.controller.level == "attitude"
    env.close()
    vec = gym.make_vec(
        "rotorlab/Hover-v0",
        num_envs=4,
        vectorization_mode="vector_entry_point",
        action="rotor-thrusts",
        seed=5,
    )
    assert vec.num_envs == 4 and vec.single_action_space.shape == (4,)
    obs, info = vec.reset()
    assert obs.shape == (4, 20) and info["episode"].tolist() == [0, 0, 0, 0]
    assert vec.unwrapped.core.world.seeds.tolist() == [5, 6, 7, 8]
    vec.close()
    way = gym.make("rotorlab/Waypoints-v0", waypoints=3, hold_s=0.5)
    way.reset(seed=1)
    ref0 = way.unwrapped.core.world.observe().reference[0, :3].copy()
    for _ in range(60):  # past the first switch at 0.5 s
        way.step(np.zeros(4, dtype=np.float32))
    ref1 = way.unwrapped.core.world.observe().reference[0, :3]
    assert not np.allclose(ref0, ref1)  # the reference moved to the next waypoint
    way.reset(seed=2)  # other waypoints for another seed
    assert not np.allclose(way.unwrapped.core.world.observe().reference[0, :3], ref0)


def test_dispersions_at_reset_are_the_campaign_draws_of_each_env():
    from rotorlab.experiments.campaign_plan import plan_campaign

    table = {"vehicle.mass_kg": {"dist": "uniform", "low": -0.1, "high": 0.1, "mode": "relative"}}
    vec = VectorEnv("hover", 2, dispersions=table, seed=4, **SHORT)
    vec.reset(seed=4)
    w = vec.core.world
    scn = vec.core.task.scenario
    camp = rl.scenario_from_dict(
        {
            **scn.model_dump(mode="json"),
            "campaign": {
                "runs": 3,
                "dispersions": {**rotorlab.envs.core.START_DISPERSIONS, **table},
            },
        }
    )
    for b in range(2):  # episode 0 of env b = run 1 of the campaign with seed 4 + b
        assert w.draws[b] == plan_campaign(camp.with_changes(seed=4 + b)).draws(0, 1)
    masses = {round(d["vehicle.mass_kg"], 12) for d in w.draws}
    assert len(masses) == 2
    # recorded in the info: at reset, and for each sub-environment when it is reset again
    _, info = vec.reset(seed=4)
    assert info["_draws"].all() and info["draws"][1] == w.draws[1]
    first = [dict(d) for d in w.draws]
    a = np.zeros((2, 4), dtype=np.float32)
    for _ in range(31):  # the 30-step episodes end; next-step resets them on this step
        _, _, _, _, info = vec.step(a)
    assert info["_draws"].all() and info["draws"][0] == w.draws[0]
    assert w.episode.tolist() == [1, 1] and info["draws"][0] != first[0]  # a fresh draw


def test_actions_are_clipped_and_counted_and_bad_input_refused():
    env = Env("hover")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0, 0.0, 0.0, -1.5], dtype=np.float32))
    assert info["clipped"] == 2
    with pytest.raises(WorldError, match=r"action: shape must be \(4,\)"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(WorldError, match=r"action\[0, 1\] \(w_B_x\): nan is not finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(WorldError, match="action: must be a float array"):
        env.step(np.array(["a", "b", "c", "d"]))
    with pytest.raises(WorldError, match="seed: must be a non-negative integer"):
        env.reset(seed=-1)
    with pytest.raises(WorldError, match="seed: must be a non-negative integer"):
        env.reset(seed="7")
    with pytest.raises(WorldError, match=r"options: rotorlab environments take no reset options"):
        env.reset(options={"foo": 1})
    env.close()
    with pytest.raises(WorldError, match=r"Env\.step: the environment is closed"):
        env.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(WorldError, match="action: 'thrust' is not one of"):
        Env("hover", action="thrust")
    with pytest.raises(WorldError, match="task: 'fly' is not one of"):
        Env("fly")
    with pytest.raises(WorldError, match=r"cannot serve the hover task: .*outer_hz = 1000 / 300"):
        Env("hover", control_hz=300.0)
    with pytest.raises(WorldError, match="reward: unknown term 'speed'"):
        Env("hover", reward={"speed": 1.0})
    with pytest.raises(rl.experiments.scenario.ScenarioError, match="vehicle"):
        weak = rl.load_scenario("rl-hover").with_changes(
            **{"vehicle.thrust_max_N": [0.05] * 4}
        )  # Σ f_max < m g: no hover
        Env("hover", scenario=weak)
    vec = VectorEnv("hover", 2)
    vec.reset(seed=0)
    with pytest.raises(WorldError, match=r"action: shape must be \(2, 4\)"):
        vec.step(np.zeros((3, 4), dtype=np.float32))
    vec.close()
    with pytest.raises(WorldError, match=r"VectorEnv\.step: the environment is closed"):
        vec.step(np.zeros((2, 4), dtype=np.float32))


def test_rgb_array_frames_headless():
    env = Env("hover", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(4, dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # arms, axes, text: not blank
    frame2 = env.render()
    assert frame2.shape == frame.shape  # constant size, as RecordVideo needs
    env.close()


def test_compiled_policy_acts_as_its_numpy_forward_pass():
    """mlp-policy in the compiled loop: at every outer tick its action equals the numpy
    network on the observation of that tick (same observation code as the environments)."""
    data = mlp_policy.load_policy(DATA / "tiny_policy.npz")
    scn = rl.load_scenario("rl-hover").with_changes(
        duration_s=1.0,
        **{"controller.kind": "mlp-policy", "controller.file": str(DATA / "tiny_policy.npz")},
    )
    w = World(scn, num=2, seed=3, first_run=1)
    ls, lay = w.loop_view()
    a_slot = slice(mlp_policy.external.CS_COMMAND, mlp_policy.external.CS_COMMAND + 4)
    obs = np.zeros((2, 20))
    worst = 0.0
    for _ in range(90):
        mlp_policy.observe_batch(
            ls, lay.yc.start, lay.r.start, w.state.cs, a_slot.start, 4, np.zeros((2, 0)), obs
        )
        want = mlp_policy.numpy_forward(data, obs)
        w.step(ticks=10)  # the outer tick at the pause computes the action
        got = w.state.cs[:, a_slot]
        worst = max(worst, float(np.abs(got - want).max()))
    assert worst < 1e-12
    assert np.abs(got).max() > 1e-3  # the network acts (not a zero command)


def test_integral_observation_in_the_env_is_the_compiled_policys(tmp_path):
    """With integral_m_s, the environment's observation ends with the clipped integral of the
    position error, and a policy reading it flies the same in the compiled loop as an agent
    acting with it through the environment (the two integrals agree step by step)."""
    from rotorlab.envs import Core, make_task

    core = Core(make_task("hover", integral_m_s=0.05, episode_s=1.5), 2, seed=3)
    assert core.n_obs == 23 and core.obs_names[-3:] == mlp_policy.INTEGRAL_NAMES
    rng = np.random.default_rng(0)
    W = [rng.normal(0, 0.4, (16, 23)), rng.normal(0, 0.2, (4, 16))]
    W[0][:, 20:] *= 60.0  # the integral entries (a few cm s) steer the action
    gains = dict(core.world.setup.blocks["controller"].resolved["gains"])
    path = mlp_policy.write_policy(
        tmp_path / "i.npz", W, [np.zeros(16), np.zeros(4)], level="ctbr", gains=gains,
        integral_m_s=0.05,
    )  # fmt: skip
    data = mlp_policy.load_policy(path)
    scn = core.task.scenario.with_changes(
        **{"controller.kind": "mlp-policy", "controller.file": str(path)}
    )
    w = World(scn, num=2, seed=3, first_run=1)
    obs = core.reset(None).copy()
    assert np.all(obs[:, 20:] == 0.0)  # I_0 = 0
    integ = np.zeros((2, 3))
    clipped = False
    worst = 0.0
    for _ in range(120):
        obs, *_ = core.step(mlp_policy.numpy_forward(data, obs))
        o = w.step(ticks=core.ticks)
        # the documented recursion, in numpy, on the environment's own errors
        integ = np.clip(integ + obs[:, 0:3] / core.task.control_hz, -0.05, 0.05)
        assert np.allclose(obs[:, 20:], integ, rtol=0, atol=1e-12)
        clipped |= bool(np.any(np.abs(integ) == 0.05))
        worst = max(worst, float(np.abs(o.y - core.world.observe().y).max()))
    assert clipped  # the bound was reached and held
    assert worst < 1e-9
    # the integral matters: a policy that ignores it flies elsewhere
    data0 = dict(data)
    data0["W0"] = data["W0"].copy()
    data0["W0"][:, 20:] = 0.0
    core0 = Core(make_task("hover", integral_m_s=0.05, episode_s=1.5), 2, seed=3)
    obs = core0.reset(None).copy()
    for _ in range(120):
        obs, *_ = core0.step(mlp_policy.numpy_forward(data0, obs))
    assert np.abs(core0.world.observe().y - o.y).max() > 1e-3


def test_policy_file_errors_name_the_entry(tmp_path):
    bad = tmp_path / "p.npz"
    np.savez(bad, format="something-else")
    base = rl.load_scenario("rl-hover")
    for file, match in (
        (tmp_path / "missing.npz", "no such file"),
        (bad, "format 'something-else'"),
        ("builtin:nope", "no shipped policy 'nope'"),
    ):
        with pytest.raises(rl.experiments.scenario.ScenarioError, match=match):
            rl.simulate(
                base.with_changes(**{"controller.kind": "mlp-policy", "controller.file": str(file)})
            )
    # a rotor-level policy of a quadrotor does not fit a hexarotor (a ctbr one does)
    W = [np.zeros((8, 20)), np.zeros((4, 8))]
    quad = mlp_policy.write_policy(
        tmp_path / "quad.npz", W, [np.zeros(8), np.zeros(4)], level="rotor-thrusts", gains={}
    )
    hexa = rl.load_scenario("hexa-rotor-loss").with_changes(
        **{"controller.kind": "mlp-policy", "controller.file": str(quad)}
    )
    with pytest.raises(
        rl.experiments.scenario.ScenarioError,
        match="the policy gives 4 actions; level 'rotor-thrusts' on this vehicle takes 6",
    ):
        rl.simulate(hexa)


def test_reward_is_the_documented_formula():
    """Each term of docs/rl.md's reward, recomputed in numpy from the observation and the
    actions, equals the compiled reward; the stop penalty comes once."""
    from rotorlab.envs import REWARD, Core, make_task

    core = Core(make_task("hover", episode_s=2.0), 4, seed=2)
    core.reset(None, seed=2)
    rng = np.random.default_rng(1)
    c = REWARD
    prev = np.zeros((4, 4))
    penalties = 0
    for _ in range(150):
        a = rng.uniform(-1.0, 1.0, size=(4, 4)) * np.array([0.3, 1.0, 1.0, 0.2])
        was = core.world.observe().stopped
        obs, rew, term, _trunc = core.step(a)
        ep = np.linalg.norm(obs[:, 0:3], axis=1)
        want = (
            c["alive"]
            - c["position"] * ep
            - c["velocity"] * np.linalg.norm(obs[:, 3:6], axis=1)
            - c["rate"] * np.linalg.norm(obs[:, 12:15], axis=1)
            - c["yaw"] * np.abs(obs[:, 15])
            - c["action"] * np.sum(a * a, axis=1)
            - c["action_change"] * np.sum((a - prev) ** 2, axis=1)
            + c["precision"] * np.exp(-((ep / c["precision_m"]) ** 2))
        )
        first = term & ~was
        want = np.where(first, want - c["crash"], want)
        penalties += int(first.sum())
        live = ~was
        np.testing.assert_allclose(rew[live], want[live], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(obs[:, 16:][live], a[live])  # the last action, held
        prev = np.where(live[:, None], a, prev)
    assert penalties >= 1  # the rate commands above tumble some of them


def test_a_policy_flown_at_another_rate_than_trained_is_warned(tmp_path):
    W = [np.zeros((8, 20)), np.zeros((4, 8))]
    path = mlp_policy.write_policy(
        tmp_path / "p.npz",
        W,
        [np.zeros(8), np.zeros(4)],
        level="attitude",
        gains={},
        extra={"control_hz": 100.0},
    )
    base = rl.load_scenario("rl-hover").with_changes(
        duration_s=0.2, **{"controller.kind": "mlp-policy", "controller.file": str(path)}
    )
    assert not any("trained acting" in w for w in rl.simulate(base).warnings)
    fast = base.with_changes(**{"rates.outer_hz": 250.0})
    said = [w for w in rl.simulate(fast).warnings if "trained acting" in w]
    assert said == [
        "controller.file: the policy was trained acting at 100 Hz; this scenario's outer loop "
        "(where it acts) runs at 250 Hz"
    ]


def test_the_threaded_observation_pass_equals_the_single_one(monkeypatch):
    """From SPLIT_ROWS envs the observation/reward pass runs across the world's threads:
    the same numbers as one pass, bit for bit."""
    from rotorlab.envs import core as env_core

    n = env_core.SPLIT_ROWS
    a = np.random.default_rng(3).uniform(-0.3, 0.3, (n, 4))
    out = {}
    for split in (False, True):
        monkeypatch.setattr(env_core, "SPLIT", split)
        c = env_core.Core(env_core.make_task("hover", action="attitude"), n, seed=1, threads=2)
        c.reset(None, seed=1)
        steps = [tuple(x.copy() for x in c.step(a)) for _ in range(5)]
        out[split] = steps
        c.world.close()
    for s1, s2 in zip(out[False], out[True]):
        for x, y in zip(s1, s2):
            np.testing.assert_array_equal(x, y)
