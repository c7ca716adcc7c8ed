"""Several vehicles in one world (rotorlab.experiments.worlds, rotorlab.interactions): a
one-vehicle world is today's run bit for bit; far-apart vehicles with every interaction on
fly as separate runs; ground contact (rest, take off, land, crash at touchdown); collisions
(stop, or bounce conserving momentum); downwash against each model's formula; bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import rotorlab as rl
from rotorlab import interactions as ia
from rotorlab.experiments.scenario import ScenarioError
from rotorlab.experiments.worlds import build_world, simulate_world, vehicle_scenarios
from rotorlab.plants import rigid_body
from rotorlab.status import Status

VARS = ("p_W", "v_W", "x", "thrust", "thrust_cmd", "y_ctrl")


def _same(a, b):
    for var in VARS:
        np.testing.assert_array_equal(a[var].values, b[var].values, err_msg=var)
    for k in a.data_vars:
        if k.startswith("metric_"):
            np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)


def test_a_one_vehicle_world_is_todays_run_bit_for_bit():
    base = rl.load_scenario("beuchat-step").with_changes(duration_s=4.0, **{"batch.size": 3})
    world = base.with_changes(**{"interactions.collisions.enabled": True})
    assert world.is_world and not base.is_world
    w = simulate_world(world)
    assert w.names == ("vehicle",)
    _same(rl.simulate(base).dataset, w.vehicles[0].dataset)


def test_far_apart_vehicles_with_every_interaction_fly_as_separate_runs():
    far = {
        "initial.p_W_m": [50.0, 0.0, 0.0],
        "reference": [
            {"kind": "step", "period_s": 5.0, "xyz_m": [0.5, 0.5, 0.5], "yaw_deg": 10.0},
            {"kind": "constant", "xyz_m": [50.0, 0.0, 0.0]},
        ],
    }
    scn = rl.load_scenario("beuchat-step").with_changes(
        duration_s=6.0,
        vehicles=[{"name": "a", "set": {}}, {"name": "b", "set": far}],
        **{
            "world.ground_z_m": -20.0,
            "interactions.contact.enabled": True,
            "interactions.collisions.enabled": True,
            "interactions.downwash.model": "jet",
        },
    )
    w = simulate_world(scn)
    assert w.ok
    assert any("the jet is a wind and 'a' has no drag" in x for x in w.warnings)
    for (_name, one), v in zip(vehicle_scenarios(scn), w.vehicles, strict=True):
        _same(rl.simulate(one).dataset, v.dataset)
    # the same world with the second vehicle 0.6 m above the first: they interact
    near = {**far, "initial.p_W_m": [0.0, 0.0, 0.6], "reference": far["reference"][:1]}
    near["reference"] = [*near["reference"], {"kind": "constant", "xyz_m": [0.0, 0.0, 0.6]}]
    w2 = simulate_world(  # (the jet is a wind, which a vehicle without drag does not feel)
        scn.with_changes(
            vehicles=[{"name": "a", "set": {}}, {"name": "b", "set": near}],
            **{"interactions.downwash.model": "gym-pybullet-drones"},
        )
    )
    assert not np.array_equal(
        w2.vehicles[0].dataset["p_W"].values, w.vehicles[0].dataset["p_W"].values
    )


def test_the_wakes_gaussian_skips_only_exact_zeros():
    """``gauss`` (the wakes' exp without the call where it underflows) equals math.exp bit
    for bit on both sides of the underflow, so skipping the far pairs' call changes nothing;
    compiled (in the loop) and in Python."""
    xs = np.concatenate(
        [-np.logspace(-6, 3, 2000), np.linspace(-746.5, -744.5, 4001), [0.0, -745.1332]]
    )
    for x in xs:
        want = math.exp(x)
        assert ia.gauss.py_func(x) == want and ia.gauss(x) == want, x
    assert math.exp(ia.EXP_ZERO) == 0.0 and math.exp(ia.EXP_ZERO + 1.0) > 0.0


def test_downwash_follows_each_models_formula_and_is_zero_above():
    """The interaction kernel at sampled points: the lower vehicle gets gym-pybullet-drones'
    force or the jet's wind, the upper nothing."""
    cf = rl.load_scenario("rl-hover").vehicle.resolve()
    rng = np.random.default_rng(0)
    for model in ("gym-pybullet-drones", "jet"):
        spec = ia.InteractionsSpec(downwash={"model": model})
        wp = ia.world_params(spec, None)
        ip = np.stack([ia.vehicle_params(spec, cf)] * 2)
        for _ in range(50):
            dz, r = rng.uniform(0.1, 2.0), rng.uniform(0.0, 0.3)
            ys = np.zeros((2, 12))
            ys[0, 2] = 1.0
            ys[1, :3] = [r, 0.0, 1.0 + dz]  # vehicle 1 above vehicle 0
            iw, st = np.zeros((2, 9)), np.zeros(2, dtype=np.int64)
            wr = ia.world_record(2, 1)[0]
            rps = np.zeros((2, 7))
            ia.interact(0.0, 1, ys, ys, np.ones(2, dtype=np.bool_), ip, wp, iw, st, wr, rps)
            rp = cf.rotor_radius_m
            if model == "gym-pybullet-drones":
                alpha = 2267.18 * (rp / (4 * dz)) ** 2
                beta = 0.16 * dz - 0.11
                want = -alpha * math.exp(-0.5 * (r / beta) ** 2)
                assert iw[0, 5] == pytest.approx(want, rel=1e-12, abs=1e-300)
                assert np.all(iw[0, [0, 1, 2, 3, 4, 6, 7, 8]] == 0.0)
            else:
                J, rho, area = cf.mass_kg * cf.gravity_m_s2, 1.225, 4 * math.pi * rp**2
                uc = min(
                    5.8 * math.sqrt(4 * J / (math.pi * rho)) / dz,
                    2 * math.sqrt(J / (2 * rho * area)),
                )
                want = uc * math.exp(-math.log(2) * (r / (0.094 * dz)) ** 2)
                assert -iw[0, 2] == pytest.approx(want, rel=1e-12, abs=1e-300)
                assert np.all(iw[0, [0, 1, 3, 4, 5, 6, 7, 8]] == 0.0)
            assert np.all(iw[1] == 0.0)  # nothing on the vehicle above
            assert st.tolist() == [0, 0]


def _ground(**changes):
    return rl.load_scenario("rl-hover").with_changes(
        **{
            "world.ground_z_m": 0.0,
            "initial.p_W_m": [0.0, 0.0, 0.0],
            "batch.perturb.p_W_m": [0.0, 0.0, 0.0],
            "interactions.contact.enabled": True,
            **changes,
        }
    )


def test_a_vehicle_rests_on_the_ground_with_idle_rotors():
    scn = _ground(
        duration_s=10.0,
        **{"controller.level": "rotor-thrusts", "controller.scale": "limits"},
    )
    ws = build_world(scn)
    ws.state0.cs[:, :4] = 0.0  # command slot: set below through the world's records
    from rotorlab.control import external

    lo = external.CS_COMMAND
    ws.state0.cs[:, lo : lo + 4] = -1.0  # thrust_min: idle rotors
    from rotorlab.experiments.worlds import run_world, world_result

    raw, wr = run_world(ws)
    res = world_result(ws, raw, wr)
    ds = res.vehicles[0].dataset
    assert res.ok, res.message
    z = ds["p_W"].values[0, :, 2]
    xy = ds["p_W"].values[0, :, :2]
    sag = 9.81 / (2 * math.pi * 20.0) ** 2
    assert np.all(np.abs(z[200:] + sag) < 2e-4)  # rests at its static sag, below 1 mm
    assert np.abs(xy).max() < 1e-9  # no drift
    assert np.abs(ds["thrust"].values[0, 10:]).max() < 1e-9


def test_take_off_and_land_under_the_cascaded_pid():
    up = {"kind": "ramp", "delay_s": 1.0, "period_s": 2.0, "xyz_m": [0.0, 0.0, 1.0]}
    down = {"kind": "ramp", "delay_s": 5.0, "period_s": 3.0, "xyz_m": [0.0, 0.0, -1.05]}
    scn = _ground(
        duration_s=11.0,
        reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, 0.0]}, up, down],
        **{"controller.kind": "cascaded-pid"},
    )
    res = simulate_world(scn)
    assert res.ok, res.message  # touched down slower than touchdown_speed_m_s: not crashed
    z = res.vehicles[0].dataset["p_W"].values[0, :, 2]
    assert z.max() > 0.9
    assert abs(z[-1]) < 0.01 and np.abs(z[-100:] - z[-1]).max() < 1e-3  # back on the ground


def test_touching_down_too_fast_crashes():
    scn = _ground(
        duration_s=2.0,
        **{
            "initial.p_W_m": [0.0, 0.0, 1.0],
            "controller.level": "rotor-thrusts",
            "controller.scale": "limits",
            "interactions.contact.touchdown_speed_m_s": 2.0,
        },
    )
    ws = build_world(scn)
    from rotorlab.control import external
    from rotorlab.experiments.worlds import run_world, world_result

    ws.state0.cs[:, external.CS_COMMAND : external.CS_COMMAND + 4] = -1.0  # falls freely
    res = world_result(ws, *run_world(ws))
    assert res.vehicles[0].statuses[0] == Status.CRASHED
    t = float(res.vehicles[0].dataset["stop_time"].values[0])
    assert t == pytest.approx(math.sqrt(2 * 1.0 / 9.81), abs=0.01)  # 4.4 m/s at the ground


def _pair(response: bool, **changes):
    a = {"initial.p_W_m": [-0.3, 0.0, 1.0], "initial.v_W_m_s": [0.6, 0.0, 0.0]}
    b = {
        "initial.p_W_m": [0.3, 0.0, 1.0],
        "initial.v_W_m_s": [-0.3, 0.0, 0.0],
        "vehicle.mass_kg": 0.045,
    }
    return rl.load_scenario("rl-hover").with_changes(
        duration_s=1.5,
        vehicles=[{"name": "a", "set": a}, {"name": "b", "set": b}],
        **{
            "controller.level": "rotor-thrusts",  # command 0: hover thrusts, no control
            "batch.perturb.p_W_m": [0.0, 0.0, 0.0],
            "interactions.collisions.enabled": True,
            "interactions.collisions.response": response,
            **changes,
        },
    )


def test_colliding_vehicles_stop_and_the_record_names_the_pair():
    res = simulate_world(_pair(False))
    assert [v.statuses[0] for v in res.vehicles] == [Status.COLLIDED, Status.COLLIDED]
    ds = res.dataset
    r = 2 * ia.collision_radius(rl.load_scenario("rl-hover").vehicle.resolve())
    t_hit = (0.6 - r) / 0.9  # closing at 0.9 m/s
    assert float(ds["world_first_collision_time_s"].values[0]) == pytest.approx(t_hit, abs=2e-3)
    assert [float(ds[f"world_first_collision_{k}"].values[0]) for k in "ab"] == [0.0, 1.0]
    assert int(ds["world_collisions"].values[0]) == 1
    assert "collided" in res.message


def test_a_contact_response_conserves_momentum():
    res = simulate_world(_pair(True))
    assert res.ok, res.message
    v = res.dataset["v_W"].values[:, 0]  # (vehicle, time, axis)
    m = np.array([0.032, 0.045])
    p = np.einsum("v,vta->ta", m, v)
    assert int(res.dataset["world_collisions"].values[0]) == 1
    np.testing.assert_allclose(p[:, 0], p[0, 0], rtol=0, atol=1e-12)  # x momentum kept
    assert v[0, -1, 0] < 0.0 < v[1, -1, 0]  # they bounced apart


def test_bad_worlds_are_refused_naming_the_cause(tmp_path):
    def tmp_path_factory_file(text):
        path = tmp_path / "w.toml"
        path.write_text(text)
        return path

    base = rl.load_scenario("beuchat-step")
    with pytest.raises(ScenarioError, match=r"'a' and 'b' start 0\.05 m apart, inside each other"):
        build_world(
            base.with_changes(
                vehicles=[
                    {"name": "a", "set": {}},
                    {"name": "b", "set": {"initial.p_W_m": [0.05, 0.0, 0.0]}},
                ]
            )
        )
    with pytest.raises(ScenarioError, match=r"vehicles\.b: every vehicle of a world flies one"):
        build_world(
            base.with_changes(
                vehicles=[
                    {"name": "a", "set": {}},
                    {
                        "name": "b",
                        "set": {"initial.p_W_m": [2.0, 0.0, 0.0], "controller.kind": "external"},
                    },
                ]
            )
        )
    with pytest.raises(ScenarioError, match=r"vehicles.a.set: 'duration_s' is the world's"):
        base.with_changes(vehicles=[{"name": "a", "set": {"duration_s": 3.0}}])
    with pytest.raises(ScenarioError, match="vehicles: names must be unique"):
        base.with_changes(vehicles=[{"name": "a", "set": {}}, {"name": "a", "set": {}}])
    with pytest.raises(
        ScenarioError, match=r"vehicles\.b: .*initial\.p_W_m: z = -1 m starts below"
    ):
        build_world(
            base.with_changes(
                vehicles=[
                    {"name": "a", "set": {}},
                    {"name": "b", "set": {"initial.p_W_m": [2.0, 0.0, -1.0]}},
                ],
                **{"world.ground_z_m": 0.0, "initial.p_W_m": [0.0, 0.0, 0.5]},
            )
        )
    # vehicles = [] is what every written scenario.toml of one vehicle says: one vehicle
    empty = tmp_path_factory_file("vehicles = []\nextends = 'beuchat-step'\n")
    assert not rl.load_scenario(empty).is_world
    with pytest.raises(ScenarioError, match="radius_m"):
        base.with_changes(**{"interactions.collisions.radius_m": 0.0})


def _run_folder(tmp_path, scn, name):
    from rotorlab.api import run_scenario

    run_scenario(scn, tmp_path / name, plots=False)
    return tmp_path / name


def test_animate_writes_a_gif_and_an_mp4_with_the_expected_frames(tmp_path):
    from PIL import Image

    from rotorlab.viz.animate import AnimateError, animate

    one = _run_folder(
        tmp_path, rl.load_scenario("beuchat-step").with_changes(duration_s=2.0), "one"
    )
    gif = animate(one, tmp_path / "one.gif", fps=10, progress=False)
    with Image.open(gif) as im:
        assert im.n_frames == 21  # 2 s at 10 frames per second, both ends
        assert im.size == (640, 560)
    world = _run_folder(tmp_path, _pair(True), "pair")
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    mp4 = animate(world, tmp_path / "pair.mp4", fps=20, speed=0.5, progress=False)
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == int(1.5 / 0.5 * 20) + 1
    assert seconds == pytest.approx(frames / 20, abs=0.06)
    with pytest.raises(AnimateError, match=r"give a \.mp4 or a \.gif"):
        animate(one, tmp_path / "x.avi")
    with pytest.raises(AnimateError, match=r"--case/--variant: .* is a single run"):
        animate(one, tmp_path / "x.gif", case="a")
    with pytest.raises(AnimateError, match=r"no log\.nc and no runs/"):
        animate(tmp_path, tmp_path / "x.gif")
    assert not (tmp_path / "x.gif").exists()


def test_a_follower_holds_its_offset_in_the_leaders_heading_frame():
    lead = {
        "initial.p_W_m": [0.0, 0.0, 1.0],
        "initial.rpy_deg": [0.0, 0.0, 90.0],
        "reference": [
            {"kind": "constant", "xyz_m": [0.0, 0.0, 1.0], "yaw_deg": 90.0},
            {"kind": "ramp", "delay_s": 1.0, "period_s": 3.0, "xyz_m": [1.0, 0.0, 0.5]},
        ],
    }
    follower = {
        "initial.p_W_m": [-0.5, -0.5, 1.0],
        "formation.leader": "lead",
        "formation.offset_m": [-0.5, 0.5, 0.0],
    }
    scn = rl.load_scenario("beuchat-step").with_changes(
        duration_s=10.0,
        vehicles=[{"name": "lead", "set": lead}, {"name": "f", "set": follower}],
        **{"interactions.collisions.enabled": True},
    )
    res = simulate_world(scn)
    assert res.ok, res.message
    p = res.dataset["p_W"].values[:, 0]  # (vehicle, time, axis)
    # R_z(90°) (−0.5, 0.5, 0) = (−0.5, −0.5, 0): behind-left of a leader facing +y
    np.testing.assert_allclose(p[1, -1] - p[0, -1], [-0.5, -0.5, 0.0], atol=2e-3)
    assert abs(res.dataset["rpy"].values[1, 0, -1, 2] - math.pi / 2) < 1e-2  # its yaw
    mid = p[1, 250] - p[0, 250]  # while the leader moves (t = 2.5 s): the follower keeps up
    assert np.linalg.norm(mid - [-0.5, -0.5, 0.0]) < 0.1
    from rotorlab.experiments.worlds import world_summary

    w = world_summary(res)["world"]
    assert w["formation_followers"] == ["f"] and 0 < w["formation_rmse_m"] < 0.1
    with pytest.raises(ScenarioError, match=r"formation\.leader 'x' is not a vehicle"):
        build_world(
            scn.with_changes(
                vehicles=[
                    {"name": "lead", "set": lead},
                    {"name": "f", "set": {**follower, "formation.leader": "x"}},
                ]
            )
        )
    with pytest.raises(ScenarioError, match=r"a cycle of leaders \(lead → f → lead\)"):
        build_world(
            scn.with_changes(
                vehicles=[
                    {"name": "lead", "set": {**lead, "formation.leader": "f"}},
                    {"name": "f", "set": follower},
                ]
            )
        )


def test_a_slower_interaction_rate_holds_the_interactions_between_updates():
    scn = rl.load_scenario("crazyswarm-downwash").with_changes(
        cases=[],
        variants=[],
        duration_s=3.0,
        **{"interactions.downwash.model": "gym-pybullet-drones"},
    )
    every_step = simulate_world(scn)
    same = simulate_world(scn.with_changes(**{"interactions.rate_hz": 1000.0}))
    _same(every_step.vehicles[0].dataset, same.vehicles[0].dataset)  # 1 kHz: every step
    slow = simulate_world(scn.with_changes(**{"interactions.rate_hz": 200.0}))
    a = every_step.vehicles[0].dataset["p_W"].values
    b = slow.vehicles[0].dataset["p_W"].values
    assert not np.array_equal(a, b) and np.abs(a - b).max() < 5e-3  # held 5 ms: close
    with pytest.raises(ScenarioError, match=r"interactions\.rate_hz: 300 Hz must divide"):
        build_world(scn.with_changes(**{"interactions.rate_hz": 300.0}))
    with pytest.raises(ScenarioError, match="whole multiple of the outer rate"):
        build_world(scn.with_changes(**{"interactions.rate_hz": 100.0}))


def test_the_steppable_world_flies_worlds_bit_for_bit():
    """rotorlab.World on a world scenario (a formation through turbulence, collisions on):
    stepped 1, 7 and all ticks at a time it is simulate_world; a reset world restarts."""
    from rotorlab.world import World

    scn = rl.load_scenario("formation-gust").with_changes(
        variants=[], duration_s=2.0, **{"batch.size": 1}
    )
    want = simulate_world(scn)
    for ticks in (1, 7, 100_000):
        w = World(scn, num=1, log=True)
        assert w.m == 3 and w.vehicle_names == ("leader", "left", "right")
        while not w.observe().done.all():
            w.step(ticks=ticks)
        got = w.result()
        for a, b in zip(want.vehicles, got.vehicles, strict=True):
            _same(a.dataset, b.dataset)
        w.close()
    # a pause between ticks (odd steps at 1 kHz: no 500 Hz tick) shows the full true output,
    # though the world's intermediate steps write only p_W, v_W (PV_STATE): the angles too
    w = World(scn, num=1, log=False)
    for _ in range(5):
        w.step(ticks=7)
        o = w.observe()
        full = np.zeros_like(o.y)
        for row in range(w.m):
            rigid_body.output(w.state.xf[row], full[row])
        np.testing.assert_array_equal(o.y, full)
    w.close()
    w = World(scn, num=2, seed=5, log=False)
    fresh = w.observe()
    w.step(ticks=300)
    w.reset(mask=[1], seed=[6])  # world 1 (rows 3-5) restarts its first episode; 0 flies on
    o = w.observe()
    assert o.t_s.tolist() == [0.3] * 3 + [0.0] * 3
    np.testing.assert_array_equal(o.y[3:], fresh.y[3:])
    from rotorlab.experiments.worlds import vehicle_seed

    assert w.seeds.tolist() == [vehicle_seed(s, j) for s in (5, 6) for j in range(3)]
    w.reset(mask=[0])  # the next episode: another stream index, another start
    assert not np.array_equal(w.observe().y[:3], fresh.y[:3])
    w.close()


def test_a_pettingzoo_parallel_env_has_one_agent_per_vehicle():
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test

    from rotorlab.envs import VectorEnv
    from rotorlab.envs.pettingzoo import ParallelEnv
    from rotorlab.world import WorldError

    scn = rl.load_scenario("crazyswarm-downwash").with_changes(cases=[], variants=[])
    env = ParallelEnv(scn, action="attitude", episode_s=0.5, seed=3)
    assert env.possible_agents == ["lower", "upper"]
    parallel_api_test(env, num_cycles=60)
    env.close()
    ends = {}
    for model in ("none", "gym-pybullet-drones"):
        still = {"batch.perturb.p_W_m": [0.0, 0.0, 0.0], "batch.perturb.mass_rel": 0.0}
        env = ParallelEnv(  # (unperturbed: the fit's wake is ~1 cm wide at 0.6 m)
            scn.with_changes(**{"interactions.downwash.model": model, **still}),
            action="attitude",
            episode_s=0.5,
        )
        obs, _ = env.reset(seed=3)
        zero = {a: np.zeros(4, dtype=np.float32) for a in env.agents}
        for _ in range(20):
            obs, *_ = env.step(zero)
        ends[model] = obs
    # the same episode with and without downwash: the lower vehicle is pushed down (its
    # e_z = r_z − p_z grows), the upper one flies exactly the same
    assert ends["gym-pybullet-drones"]["lower"][2] - ends["none"]["lower"][2] > 1e-3
    np.testing.assert_array_equal(ends["gym-pybullet-drones"]["upper"], ends["none"]["upper"])
    env.close()
    env = ParallelEnv(scn, action="attitude", episode_s=0.5, seed=3)
    env.reset(seed=1)
    good = np.zeros(4)
    for bad, needle in (
        (np.zeros(3), r"actions\['lower'\]: shape must be \(4,\) .* got \(3,\)"),
        ([0.0, np.nan, 0.0, 0.0], r"actions\['lower'\]\[1\]: nan is not finite"),
        ("x", r"actions\['lower'\]: must be numbers"),
    ):
        with pytest.raises(WorldError, match=needle):
            env.step({"lower": bad, "upper": good})
    with pytest.raises(WorldError, match=r"actions: unknown agents \['ghost'\]"):
        env.step({"lower": good, "upper": good, "ghost": good})
    with pytest.raises(WorldError, match=r"actions: no action for \['upper'\]"):
        env.step({"lower": good})
    env.close()
    with pytest.raises(WorldError, match="a world of 2 vehicles, a multi-agent environment"):
        VectorEnv("hover", 2, scenario=scn)
    with pytest.raises(WorldError, match="has one vehicle; a ParallelEnv needs a world"):
        ParallelEnv("rl-hover")


def test_a_consensus_formation_agrees_on_its_relative_places():
    slots = {"a": [0.0, 0.0, 0.0], "b": [0.8, 0.0, 0.0], "c": [0.4, 0.7, 0.0]}
    starts = {"a": [0.1, -0.2, 1.0], "b": [1.2, 0.3, 1.3], "c": [0.2, 1.1, 0.8]}
    vehicles = [
        {
            "name": n,
            "set": {
                "initial.p_W_m": starts[n],
                "formation.slot_m": slots[n],
                "formation.neighbours": [o for o in slots if o != n],
            },
        }
        for n in slots
    ]
    scn = rl.load_scenario("beuchat-step").with_changes(
        duration_s=8.0, vehicles=vehicles, **{"interactions.collisions.enabled": True}
    )
    res = simulate_world(scn)
    assert res.ok, res.message
    p = res.dataset["p_W"].values[:, 0, -1]  # (vehicle, axis) at the end
    for i, j in ((0, 1), (0, 2), (1, 2)):
        want = np.subtract(slots["abc"[j]], slots["abc"[i]])
        np.testing.assert_allclose(p[j] - p[i], want, atol=5e-3)
    # where the group ends up is not held (no one leads): only the relative places are
    assert np.abs(p).max() < 3.0
    with pytest.raises(ScenarioError, match="a leader or neighbours"):
        bad = [dict(v) for v in vehicles]
        bad[0] = {"name": "a", "set": {**vehicles[0]["set"], "formation.leader": "b"}}
        build_world(scn.with_changes(vehicles=bad))
    with pytest.raises(ScenarioError, match="'z' is not a vehicle of this world"):
        bad = [dict(v) for v in vehicles]
        bad[2] = {"name": "c", "set": {**vehicles[2]["set"], "formation.neighbours": ["z"]}}
        build_world(scn.with_changes(vehicles=bad))


def test_ground_effect_follows_cheeseman_bennett():
    cf = rl.load_scenario("rl-hover").vehicle.resolve()
    spec = ia.InteractionsSpec(ground_effect=True)
    ip = np.stack([ia.vehicle_params(spec, cf)])
    R, W = cf.rotor_radius_m, cf.mass_kg * cf.gravity_m_s2
    for ground, on in ((0.0, True), (None, False)):
        wp = ia.world_params(spec if on else ia.InteractionsSpec(), ground)
        for h in (0.2 * R, 0.6 * R, R, 3 * R, 30 * R):
            ys = np.zeros((1, 12))
            ys[0, 2] = h
            iw, st = np.zeros((1, 9)), np.zeros(1, dtype=np.int64)
            ia.interact(0.0, 1, ys, ys, np.ones(1, np.bool_), ip, wp, iw, st,
                        ia.world_record(1, 1)[0], np.zeros((1, 7)))  # fmt: skip
            z = max(h, R / 2)
            want = W * (1 / (1 - (R / (4 * z)) ** 2) - 1) if on and h <= 20 * R else 0.0
            assert iw[0, 5] == pytest.approx(want, rel=1e-12, abs=0.0)
    assert ia.ground_effect(0.6 * R, R, W) > ia.ground_effect(3 * R, R, W) > 0.0


def test_dispersions_at_reset_in_a_stepped_world_are_the_campaigns_draws():
    """A dispersed world: each world's draw is the campaign's for (its seed, stream index),
    every vehicle of the world flies it (the base scenario's keys), each vehicle's blocks keep
    its own nominal model, and the world flown whole is simulate_world of the drawn run."""
    from rotorlab.experiments.campaign_plan import plan_campaign
    from rotorlab.world import World

    table = {"vehicle.mass_kg": {"dist": "uniform", "low": -0.1, "high": 0.1, "mode": "relative"}}
    scn = rl.load_scenario("crazyswarm-downwash").with_changes(
        cases=[], variants=[], duration_s=1.0, **{"interactions.downwash.model": "jet"}
    )
    w = World(scn, num=2, seed=7, dispersions=table, first_run=1, log=True)
    camp = rl.scenario_from_dict(
        {**scn.model_dump(mode="json"), "campaign": {"runs": 3, "dispersions": table}}
    )
    for b in range(2):
        plan = plan_campaign(camp.with_changes(seed=7 + b))
        assert w.draws[2 * b] == w.draws[2 * b + 1] == plan.draws(0, 1)
    assert w.draws[0] != w.draws[2]
    mass = w.params.vp[:, 0]  # the packed vehicle's first entry: its mass (drawn, ±10 %)
    assert mass[0] == mass[1] != mass[2] == mass[3]
    while not w.observe().done.all():
        w.step(ticks=50)
    got = w.result()
    plan = plan_campaign(camp.with_changes(seed=8))
    want = simulate_world(plan.run_scenario(0, 1))
    for a, b in zip(want.vehicles, got.vehicles, strict=True):
        np.testing.assert_array_equal(a.dataset["p_W"].values[0], b.dataset["p_W"].values[1])


WORLD_CAMPAIGN = """
extends = "crazyswarm-downwash"
name = "dw-campaign"
duration_s = 2.0
cases = []

[campaign]
runs = 6
chunk_runs = 2
baseline = "none"
log_hz = 50.0
metrics = ["rmse_position_m", "rmse_z_m"]

[campaign.dispersions]
"vehicle.mass_kg" = { dist = "uniform", low = -0.1, high = 0.1, mode = "relative" }
"initial.p_W_m" = { dist = "truncnormal", std = 0.02, low = -0.05, high = 0.05, mode = "offset" }
"""


def test_a_campaign_of_worlds_resumes_to_the_same_bytes(tmp_path):
    """Every run of a campaign of worlds is a world (its metrics the vehicles' means, its world
    records in runs.csv); stopped after two chunks and resumed, the campaign's files are those
    of the campaign flown at once, byte for byte."""
    import csv

    import xarray as xr

    from rotorlab.experiments.campaign import run_campaign

    path = tmp_path / "c.toml"
    path.write_text(WORLD_CAMPAIGN)
    scn = rl.load_scenario(path)
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    run_campaign(scn, ref, plots=None)
    with (ref / "runs.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 18 and all(r["status"] == "complete" for r in rows)
    sep = {r["variant"]: float(r["world:min_separation_m"]) for r in rows if r["run"] == "3"}
    assert 0.5 < sep["none"] <= 0.65  # the stacked pair, 0.6 m apart at the start
    rmse = {r["variant"]: float(r["rmse_z_m"]) for r in rows if r["run"] == "3"}
    assert rmse["gpd"] > rmse["none"] and rmse["jet"] > rmse["none"]  # downwash pushes down
    # per vehicle: the run's metric is the mean of its vehicles' columns
    names = [k.split(":")[1] for k in rows[0] if k.startswith("vehicle:") and k.endswith("status")]
    assert names == ["lower", "upper"]
    for r in rows:
        both = [float(r[f"vehicle:{v}:rmse_z_m"]) for v in names]
        assert float(r["rmse_z_m"]) == pytest.approx(np.mean(both), rel=1e-14)
        assert all(r[f"vehicle:{v}:status"] == "complete" for v in names)
    stats = json.loads((ref / "statistics.json").read_text())
    cells = {c["variant"]: c for c in stats["cells"]}
    for variant, c in cells.items():
        col = [float(r["vehicle:lower:rmse_z_m"]) for r in rows if r["variant"] == variant]
        got = c["vehicles"]["lower"]["metrics"]["rmse_z_m"]
        assert got["n"] == 6 and got["mean"] == pytest.approx(np.mean(col), rel=1e-12)
        seps = [float(r["world:min_separation_m"]) for r in rows if r["variant"] == variant]
        assert c["world"]["min_separation_m"]["mean"] == pytest.approx(np.mean(seps), rel=1e-12)
        assert c["world"]["collided_runs"]["count"] == 0
    paired = {(q["variant"], q["metric"]): q for q in stats["paired"]}
    for variant in ("gpd", "jet"):  # the lower vehicle sags under the wake
        low = paired[(variant, "vehicle:lower:rmse_z_m")]
        assert low["mean_diff_ci_low"] > 0 and low["win_rate"] < 0.5
        up = paired[(variant, "vehicle:upper:rmse_z_m")]
        assert abs(up["mean_diff"]) < 0.1 * low["mean_diff"]  # the upper one hardly feels it
    report = (ref / "report.md").read_text()
    assert "## Per vehicle" in report and "## World records" in report
    flat = (ref / "statistics.csv").read_text()
    assert "vehicle:lower:rmse_z_m" in flat and "world:min_separation_m" in flat
    run_campaign(scn, cut, plots=None, max_chunks=2)
    assert not (cut / "runs.csv").exists()
    run_campaign(scn, cut, plots=None, resume=True)
    for name in ("runs.csv", "statistics.csv", "paired.csv", "statistics.json", "report.md"):
        assert (ref / name).read_bytes() == (cut / name).read_bytes(), name
    za = xr.open_zarr(ref / "logs.zarr", consolidated=False)
    zb = xr.open_zarr(cut / "logs.zarr", consolidated=False)
    for k in za.data_vars:
        np.testing.assert_array_equal(za[k].values, zb[k].values, err_msg=k)


def test_per_vehicle_dispersions_draw_each_vehicle_its_own():
    """``vehicles.<name>.<key>`` disperses one vehicle of a world from its own stream (against
    its own nominal); the others keep theirs; bad names are refused in one line."""
    from rotorlab.experiments.campaign_plan import plan_campaign
    from rotorlab.experiments.worlds import vehicle_scenarios
    from rotorlab.world import World

    table = {
        "vehicles.upper.vehicle.mass_kg": {
            "dist": "uniform", "low": -0.2, "high": 0.2, "mode": "relative",
        },
        "vehicles.lower.initial.p_W_m": {
            "dist": "uniform", "low": -0.05, "high": 0.05, "mode": "offset",
        },
    }  # fmt: skip
    scn = rl.load_scenario("crazyswarm-downwash").with_changes(
        cases=[], variants=[], duration_s=1.0
    )
    camp = rl.scenario_from_dict(
        {**scn.model_dump(mode="json"), "campaign": {"runs": 4, "dispersions": table}}
    )
    plan = plan_campaign(camp)
    masses, starts = [], []
    for i in range(1, 4):
        ones = dict(vehicle_scenarios(plan.run_scenario(0, i)))
        masses.append(
            (ones["lower"].vehicle.resolve().mass_kg, ones["upper"].vehicle.resolve().mass_kg)
        )
        starts.append((ones["lower"].initial.p_W_m, ones["upper"].initial.p_W_m))
    assert all(lo == 0.032 for lo, _ in masses)  # the lower one keeps its mass
    assert len({up for _, up in masses}) == 3 and all(0.0256 <= up <= 0.0384 for _, up in masses)
    assert all(up == (0.0, 0.0, 1.6) for _, up in starts)  # the upper one keeps its start
    assert len({lo for lo, _ in starts}) == 3
    draws = plan.draws(0, 1)
    assert draws["vehicles.upper.vehicle.mass_kg"] == masses[0][1]
    w = World(scn, num=2, seed=0, dispersions=table, first_run=1)
    assert w.draws[0] == plan.draws(0, 1)  # world 0: seed 0, stream 1 — the campaign's run 1
    assert w.params.vp[1, 0] == masses[0][1] and w.params.vp[0, 0] == 0.032
    with pytest.raises(ScenarioError, match=r"'middle' is not a vehicle of this world"):
        bad = {"vehicles.middle.vehicle.mass_kg": table["vehicles.upper.vehicle.mass_kg"]}
        plan_campaign(camp.with_changes(**{"campaign.dispersions": bad}))


def test_the_wind_is_logged_and_a_jet_shows_in_it():
    scn = rl.load_scenario("crazyswarm-downwash").with_changes(
        cases=[], variants=[], duration_s=1.0,
        **{"interactions.downwash.model": "jet", "disturbance.wind_W_m_s": [1.0, 0.0, 0.0]},
    )  # fmt: skip
    res = simulate_world(scn)
    wind = res.dataset["wind_W"].values[:, 0]  # (vehicle, time, axis)
    assert np.isnan(wind[:, -1]).all()  # the last sample starts no step
    np.testing.assert_array_equal(wind[1, :-1], np.tile([1.0, 0.0, 0.0], (wind.shape[1] - 1, 1)))
    assert (wind[0, :-1, 2] < -1.0).all()  # the upper one's jet blows down on the lower one
    from rotorlab.viz.animate import tracks_of

    tr = tracks_of(res.dataset)
    assert tr[0].wind is not None and tr[0].wind[5, 2] == wind[0, 5, 2]


_TWO = """extends = "beuchat-step"
duration_s = 1.0
[[vehicles]]
name = "a"
set = {{ "initial.p_W_m" = [0.0, 0.0, 1.0] {a} }}
[[vehicles]]
name = "b"
set = {{ "initial.p_W_m" = [{bx}, 0.0, 1.0] {b} }}
{rest}
"""


@pytest.mark.parametrize(
    ("a", "b", "bx", "rest", "needles"),
    [
        ("", "", 0.05, "", ["'a' and 'b' start 0.05 m apart"]),
        (
            "",
            "",
            2.0,
            "[initial]\np_W_m = [0.0, 0.0, 2.0]\n[world]\nground_z_m = 1.5\n",
            ["vehicles.a", "below world.ground_z_m = 1.5 m"],
        ),
        ("", ', "formation.leader" = "c"', 2.0, "", ["formation.leader 'c'", "(a, b)"]),
        (
            ', "formation.leader" = "b"',
            ', "formation.leader" = "a"',
            2.0,
            "",
            ["a cycle of leaders (a → b → a)"],
        ),
        ("", ', "formation.neighbours" = ["z"]', 2.0, "", ["formation.neighbours: 'z'"]),
        ("", "", 2.0, "[interactions.collisions]\nradius_m = -0.1\n", ["radius_m"]),
        ("", ', "duration_s" = 3.0', 2.0, "", ["vehicles.b.set: 'duration_s' is the world's"]),
    ],
)
def test_bad_worlds_on_the_command_line_are_one_line_exit_2(tmp_path, a, b, bx, rest, needles):
    from click.testing import CliRunner

    from helpers import one_line_error
    from rotorlab.cli import main

    path = tmp_path / "w.toml"
    path.write_text(_TWO.format(a=a, b=b, bx=bx, rest=rest))
    res = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    one_line_error(res, *needles)
    assert not (tmp_path / "o").exists()


def test_a_formation_outside_a_world_is_refused():
    base = rl.load_scenario("beuchat-step")
    for key, value in (("leader", "a"), ("neighbours", ["a"])):
        with pytest.raises(ScenarioError, match=rf"formation\.{key}: .*only in a world"):
            vehicle_scenarios(base.with_changes(**{f"formation.{key}": value}))
