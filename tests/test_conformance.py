"""Every registered kind of every block family, flown the same way (the day it registers).

SciPy's ODE tests parametrise each check over all the methods, so a new solver is tested the
day it is registered; this file does the same over the block registries: the built-in kinds
and those of the test plug-in (``tests/plugin_pkg``; the deliberately broken blocks of
``hostile.py`` test refusals elsewhere and are left out). For each kind: build it on the
Crazyflie (or on the vehicle its recipe names), check the block against the family's rules,
fly a 0.5 s hover, assert the documented status, write the resolved scenario and fly it again
bit for bit — through the Python driver here; in the slow step compiled, against the Python
driver (to round-off: :func:`helpers.assert_drivers_agree`) and replayed bit for bit.

A kind flies with the default recipe (``select`` it in an otherwise plain hover) unless
:data:`RECIPES` gives what it needs besides (its vehicle, its partner blocks); the test id
carries the kind's number out of the total, so the id list shows the count.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import rotorlab as rl
from helpers import assert_drivers_agree
from rotorlab.blocks import REGISTRIES, check_block
from rotorlab.experiments import builtin_blocks  # noqa: F401  (registers the built-in blocks)
from rotorlab.experiments.runner import block_kinds, build, run_python, to_result
from rotorlab.experiments.scenario import (
    BLOCK_TABLES,
    ScenarioError,
    dumps_toml,
    scenario_from_dict,
)  # fmt: skip
from rotorlab.status import Status

DATA = Path(__file__).parent / "data"
HOVER = {
    "name": "conformance",
    "duration_s": 0.5,
    "vehicle": {"preset": "crazyflie"},
    "initial": {"p_W_m": [0.0, 0.0, 1.0]},
    "reference": [{"kind": "constant", "xyz_m": [0.0, 0.0, 1.0]}],
    "rates": {"log_hz": 100.0},
}
S3 = {"vehicle": {"preset": "aboudonia", "motor_model": "rotor-speed"}}
RECIPES: dict[tuple[str, str], dict] = {
    # the paper plants fly their own vehicles; FL is S3's controller on S3's vehicle
    ("plant", "aboudonia"): S3,
    ("plant", "malkow"): {"vehicle": {"preset": "malkow", "motor_model": "rotor-speed"}},
    ("controller", "feedback-linearization"): {**S3, "plant": {"model": "aboudonia"}},
    ("controller", "lpid"): {"vehicle": {"preset": "malkow", "motor_model": "rotor-speed"},
                             "plant": {"model": "malkow"}},
    ("controller", "nlpid"): {"vehicle": {"preset": "malkow", "motor_model": "rotor-speed"},
                              "plant": {"model": "malkow"}},
    ("actuator", "rotor-speed"): S3,
    # a reference kind of one's own is the whole reference
    ("reference", "test-circle"): {"reference": [{"kind": "test-circle", "height_m": 1.0,
                                                  "radius_m": 0.05}]},
    ("controller", "test-baro-pd"): {"sensors": {"kind": "test-baro"}},
    # min-snap needs its waypoints (a 5 cm climb and a 10 deg turn over the hover)
    ("reference", "min-snap"): {"reference": [{"kind": "min-snap", "times_s": [0.0, 0.5],
                                               "waypoints_m": [[0.0, 0.0, 1.0], [0.0, 0.0, 1.05]],
                                               "yaw_deg": [0.0, 10.0]}]},
    # open loop: the hover thrusts, held (a 0.5 s hover drifts only by round-off)
    ("controller", "open-loop"): {"controller": {"quantity": "thrust_N", "times_s": [0.0],
                                                 "values": [[0.07848] * 4]}},
    # a trained policy needs its file (a small fixed network, tests/data/tiny_policy.npz)
    ("controller", "mlp-policy"): {"controller": {"file": str(DATA / "tiny_policy.npz")}},
    # the LQR kinds need their weights (a preset of the Crazyflie's)
    ("controller", "lqr-full"): {"controller": {"lqr": {"preset": "template-full"}}},
    ("controller", "lqr-outer"): {"controller": {"lqr": {"preset": "crazyflie-outer"}}},
    # faults act at 0.4 s, late enough that every vehicle is still flying at 0.5 s
    **{("fault", k): {"faults": [{"kind": k, "rotor": 1, "t_s": 0.4, "effectiveness": 0.8,
                                  "thrust_N": 0.1}]}
       for k in ("effectiveness", "stuck", "lost")},
}  # fmt: skip
"""What a kind needs besides being selected (merged into the hover, then the kind set)."""
EXPECTED: dict[tuple[str, str], Status] = {}
"""A kind's documented status after the 0.5 s hover where it is not ``complete``."""


def _registered() -> list[tuple[str, str]]:
    out = []
    for family, registry in REGISTRIES.items():
        for entry in registry.entries():
            if not entry.module.endswith(".hostile"):
                out.append((family, entry.kind))
    return out


KINDS = _registered()


def _select(family: str, kind: str) -> dict:
    data = {**HOVER, **RECIPES.get((family, kind), {})}
    table, key, _default = BLOCK_TABLES[family]
    if family == "actuator":
        data["vehicle"] = {**data["vehicle"], "motor_model": kind}
    elif family == "plant":
        data["plant"] = {**data.get("plant", {}), "model": kind}
    elif family in ("reference", "fault"):
        entries = data.get(table) or [{}]
        if not any(e.get(key) == kind for e in entries):
            entries = [{**entries[0], key: kind}]
        data[table] = entries
    else:
        data[table] = {**data.get(table, {}), key: kind}
    if family == "fault":  # a fault spec takes only its own kind's value
        data[table] = [{k: v for k, v in e.items()
                        if k not in ("effectiveness", "thrust_N") or
                        ((k == "effectiveness") == (kind == "effectiveness") and kind != "lost")}
                       for e in data[table]]  # fmt: skip
    return data


def _fly_python(scn):
    s = build(scn)
    return s, to_result(s, run_python(s))


@pytest.mark.parametrize(
    ("family", "kind"),
    KINDS,
    ids=[f"{i + 1}of{len(KINDS)}-{f}-{k}" for i, (f, k) in enumerate(KINDS)],
)
def test_every_registered_kind_flies_and_replays(family, kind, tmp_path):
    scn = scenario_from_dict(_select(family, kind), origin=f"{family}:{kind}")
    s, res = _fly_python(scn)
    assert block_kinds(scn, s.vehicle)[family].split(", ")[0] == kind
    check_block(family, kind, s.blocks[family])  # the family's rules, again, on what flew
    want = EXPECTED.get((family, kind), Status.COMPLETE)
    assert res.statuses == (want,), res.messages
    assert math.isclose(float(res.dataset.stop_time[0]), 0.5) or want != Status.COMPLETE
    assert np.all(np.isfinite(res.dataset.p_W.values))
    # the resolved scenario (every gain explicit) flies the same numbers, bit for bit
    path = tmp_path / "scenario.toml"
    path.write_text(dumps_toml(res.scenario))
    again = rl.load_scenario(path)
    _s2, res2 = _fly_python(again)
    for var in ("p_W", "w_B", "thrust_cmd", "y_ctrl"):
        np.testing.assert_array_equal(res2.dataset[var].values, res.dataset[var].values, var)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("family", "kind"),
    KINDS,
    ids=[f"{i + 1}of{len(KINDS)}-{f}-{k}" for i, (f, k) in enumerate(KINDS)],
)
def test_every_registered_kind_compiled_equals_python(family, kind, tmp_path):
    scn = scenario_from_dict(_select(family, kind), origin=f"{family}:{kind}")
    compiled = rl.simulate(scn)
    _s, py = _fly_python(scn)
    assert compiled.statuses == py.statuses
    assert_drivers_agree(compiled, py, ("x", "thrust_cmd", "y_ctrl"))
    (tmp_path / "s.toml").write_text(dumps_toml(compiled.scenario))
    again = rl.simulate(rl.load_scenario(tmp_path / "s.toml"))
    for var in ("x", "thrust_cmd", "y_ctrl"):  # compiled replays bit for bit
        np.testing.assert_array_equal(again.dataset[var].values, compiled.dataset[var].values)


def test_the_conformance_list_covers_every_family_and_the_plugins():
    families = {f for f, _k in KINDS}
    assert families == set(REGISTRIES)
    kinds = {k for _f, k in KINDS}
    assert {"test-pd-hover", "test-push", "test-circle", "test-baro", "test-baro-pd"} <= kinds
    assert len(KINDS) >= 27


# ------------------------------------------------- a user's families, from a TOML file
USER = Path(__file__).parent / "data" / "user_families.toml"


def test_user_families_fly_from_toml_compiled_and_python(tmp_path):
    """A user's reference kind, a sensing kind adding one measurement entry read by its own
    controller, and a second disturbance adding to the wind — from a TOML file, compiled and
    through the Python driver (the same to round-off); the resolved scenario flies the same
    numbers again, bit for bit."""
    scn = rl.load_scenario(USER)
    compiled = rl.simulate(scn)
    _s, py = _fly_python(scn)
    assert compiled.statuses == py.statuses == (Status.COMPLETE,)
    ds = compiled.dataset
    # the added entry is in the layout, after the plant's 12, and it is the barometer
    assert list(ds.measurement.values[12:]) == ["baro_z"]
    baro = ds.y_ctrl.sel(measurement="baro_z").values[0]
    err = baro - ds.p_W.values[0, :, 2] - 0.01  # bias 0.01 m, noise σ = 0.002 m
    assert 0.001 < np.std(err) < 0.004 and abs(np.mean(err)) < 0.001
    # the drivers agree to round-off (the compiled loop fuses multiply-adds across inlined
    # kernels, which kernels called one by one from Python cannot: tests/helpers.py)
    assert_drivers_agree(compiled, py, ("x", "thrust_cmd", "y_ctrl"))
    # the controller follows the circle (a user's reference kind) to within a few cm
    assert float(ds.metric_rmse_position_m[0]) < 0.05
    path = tmp_path / "scenario.toml"
    path.write_text(dumps_toml(compiled.scenario))
    again = rl.simulate(rl.load_scenario(path))
    for var in ("p_W", "w_B", "thrust_cmd", "y_ctrl"):
        np.testing.assert_array_equal(again.dataset[var].values, ds[var].values, var)


def test_summed_disturbances_add_exactly_and_keep_each_stream():
    """A wind and a push summed give the numbers of one wind table with that force (d is
    their sum, bit for bit); adding a zero push leaves a Dryden wind's realisation (its own
    stream and stationary start) unchanged, bit for bit."""
    base = rl.load_scenario("beuchat-gust").with_changes(duration_s=1.0)
    wind = base.disturbance.model_dump()
    push = {"kind": "test-push", "t_on_s": 0.0, "force_W_N": [0.01, -0.02, 0.005]}
    one = base.with_changes(disturbance={**wind, "force_W_N": push["force_W_N"]})
    two = base.with_changes(disturbance=[{**wind, "force_W_N": [0.0, 0.0, 0.0]}, push])
    a, b = rl.simulate(one, engine="python"), rl.simulate(two, engine="python")
    np.testing.assert_array_equal(a.dataset.p_W.values, b.dataset.p_W.values)
    turbulent = {**wind, "dryden": {"w20_m_s": 3.0, "altitude_m": 2.0, "airspeed_m_s": 1.0}}
    alone = base.with_changes(disturbance=turbulent)
    zero = {**push, "force_W_N": [0.0, 0.0, 0.0]}
    summed = base.with_changes(disturbance=[turbulent, zero])
    c, d = rl.simulate(alone, engine="python"), rl.simulate(summed, engine="python")
    np.testing.assert_array_equal(c.dataset.p_W.values, d.dataset.p_W.values)
    assert not np.array_equal(a.dataset.p_W.values, c.dataset.p_W.values)  # it did blow


def test_a_listed_disturbances_warning_names_its_entry():
    late = {"kind": "wind", "gusts": [{"t1_s": 5.0, "t2_s": 6.0, "v1_m_s": [0, 0, 0],
                                        "v2_m_s": [1, 0, 0]}]}  # fmt: skip
    s = build(scenario_from_dict({**HOVER, "disturbance": [{"kind": "test-push"}, late]}))
    assert any(w.startswith("disturbance.1.gusts.0: starts at t1_s = 5 s") for w in
               s.blocks["disturbance"].warnings), s.blocks["disturbance"].warnings  # fmt: skip


def test_a_list_family_refuses_kinds_of_two_blocks_and_empty_disturbance_lists():
    data = {**HOVER, "reference": [{"kind": "constant"}, {"kind": "test-circle"}]}
    with pytest.raises(
        ScenarioError,
        match=r"reference: kinds 'constant' .* and "
        r"'test-circle' .* are built by different blocks",
    ):
        build(scenario_from_dict(data))
    with pytest.raises(ScenarioError, match=r"disturbance: an empty list"):
        scenario_from_dict({**HOVER, "disturbance": []})
    with pytest.raises(ScenarioError, match=r"disturbance: 1: unknown disturbance kind 'gale'"):
        scenario_from_dict({**HOVER, "disturbance": [{"kind": "wind"}, {"kind": "gale"}]})


def test_a_plant_and_a_sensing_block_both_add_entries_in_order():
    """The layout: the plant's 12, the plant's own (speed_W), then the sensing block's
    (baro_z); the truth of the plant's entry reaches the controller unchanged."""
    data = {**HOVER, "plant": {"model": "test-rigid-speed"}, "sensors": {"kind": "test-baro"},
            "initial": {"p_W_m": [0.0, 0.0, 1.0], "v_W_m_s": [0.3, 0.0, 0.4]}}  # fmt: skip
    s, res = _fly_python(scenario_from_dict(data))
    assert s.measurement[12:] == ("speed_W", "baro_z")
    ds = res.dataset
    speed = np.linalg.norm(ds.v_W.values[0], axis=-1)
    np.testing.assert_allclose(ds.y_ctrl.sel(measurement="speed_W").values[0], speed, rtol=1e-15)
    np.testing.assert_array_equal(
        ds.y_ctrl.sel(measurement="baro_z").values[0], ds.p_W.values[0, :, 2]
    )  # no bias, no noise: the truth


@pytest.mark.parametrize("enabled", [False, True])
def test_the_builtin_sensing_passes_a_plants_entry_through_and_adds_rotor_speeds(enabled):
    """With the plant's own entry (speed_W) and ``rotor_speeds = true``: the layout is the 12,
    speed_W, then rotor_speed_0..3; speed_W reaches the controller as the truth with sensors
    off and on (before, the built-in sensing left it at 0, on or off), the speeds are the
    thrust lag's √(f/b)."""
    sensors = {"rotor_speeds": True, "enabled": enabled, "use_estimate": False}
    data = {**HOVER, "plant": {"model": "test-rigid-speed"}, "sensors": sensors,
            "initial": {"p_W_m": [0.0, 0.0, 1.0], "v_W_m_s": [0.3, 0.0, 0.4]},
            "rates": {"log_hz": 500.0}}  # fmt: skip
    s, res = _fly_python(scenario_from_dict(data))
    names = tuple(f"rotor_speed_{i}" for i in range(4))
    assert s.measurement[12:] == ("speed_W", *names)
    ds = res.dataset
    speed = np.linalg.norm(ds.v_W.values[0], axis=-1)
    np.testing.assert_allclose(ds.y_ctrl.sel(measurement="speed_W").values[0], speed, rtol=1e-15)
    spin = np.sqrt(ds.thrust.values[0, 1:] / 2.3e-8)  # the gyro's rate is the log's (500 Hz)
    got = ds.y_ctrl.sel(measurement=list(names)).values[0, 1:]
    np.testing.assert_allclose(got, spin, rtol=1e-12)


def test_a_controller_that_reads_an_added_entry_refuses_a_scenario_without_it():
    data = {**HOVER, "controller": {"kind": "test-baro-pd"}}
    with pytest.raises(
        ScenarioError,
        match=r"reads the measurement entry 'baro_z'; give "
        r"\[sensors\] kind = 'test-baro'",
    ):
        build(scenario_from_dict(data))


@pytest.mark.parametrize(
    ("family", "where"),
    [("plant", "plant.model"), ("actuator", "vehicle.motor_model"), ("reference", "reference.0"),
     ("sensing", "sensors"), ("disturbance", "disturbance"), ("fault", "faults.0"),
     ("controller", "controller")],
)  # fmt: skip
def test_an_unknown_kind_in_any_family_is_one_line_naming_the_field_and_the_kinds(family, where):
    data = _select(family, "nope")
    with pytest.raises(ScenarioError) as err:
        build(scenario_from_dict(data))
    msg = str(err.value)
    assert "\n" not in msg and where in msg and f"unknown {family} kind 'nope'" in msg, msg
    assert all(k in msg for k in REGISTRIES[family].kinds()[:2]), msg


# every interaction of a world ([interactions], [formation]) in a world where it acts: three
# Crazyflies, one 0.5 m above another's axis (downwash), one flying at the lower one
# (collision: sent to the lower one's place), the lower one 0.12 m above the ground
_W = {"world.ground_z_m": 0.0}
_DRAG = {"vehicle.body_drag_N_s2_m2": [0.01, 0.01, 0.01]}
_AT_LOW = {"vehicles.2.set.reference": [{"kind": "constant", "xyz_m": [0.0, 0.0, 0.12]}]}
INTERACTIONS: dict[str, dict] = {
    "contact": {  # the lower one asked 5 cm into the ground: the ground holds it
        **_W,
        "interactions.contact.enabled": True,
        "interactions.contact.height_m": 0.12,
        "vehicles.0.set.reference": [{"kind": "constant", "xyz_m": [0.0, 0.0, 0.07]}],
    },
    "ground-effect": {**_W, "interactions.ground_effect": True},
    "collisions-stop": {"interactions.collisions.enabled": True, **_AT_LOW},
    "collisions-response": {
        "interactions.collisions.enabled": True,
        "interactions.collisions.response": True,
        **_AT_LOW,
    },
    "downwash-gym-pybullet-drones": {"interactions.downwash.model": "gym-pybullet-drones"},
    # the jet moves air: it acts through drag (a body drag coefficient, assumed for the test)
    "downwash-jet": {"interactions.downwash.model": "jet", **_DRAG},
    "rate-200hz": {"interactions.downwash.model": "jet", "interactions.rate_hz": 200.0, **_DRAG},
    "leader": {"vehicles.1.set.formation.leader": "low"},
    "consensus": {
        "vehicles.0.set.formation.neighbours": ["side"],
        "vehicles.2.set.formation.neighbours": ["low"],
    },
}


def _world(changes: dict) -> object:
    vehicles = [
        {"name": "low", "set": {"initial.p_W_m": [0.0, 0.0, 0.12]}},
        {"name": "high", "set": {"initial.p_W_m": [0.01, 0.0, 0.62]}},
        {"name": "side", "set": {"initial.p_W_m": [0.4, 0.0, 0.12],
                                 "initial.v_W_m_s": [-1.0, 0.0, 0.0]}},
    ]  # fmt: skip
    for v in vehicles:
        p = v["set"]["initial.p_W_m"]
        v["set"]["reference"] = [{"kind": "constant", "xyz_m": p}]
    own = {k: v for k, v in changes.items() if k.startswith("vehicles.")}
    for key, value in own.items():  # vehicles.J.set.KEY: vehicle J's own change
        j, field = int(key.split(".")[1]), key.split(".", 3)[3]
        vehicles[j]["set"][field] = value
    rest = {k: v for k, v in changes.items() if k not in own}
    return rl.load_scenario("beuchat-step").with_changes(
        duration_s=0.4, vehicles=vehicles, **{"rates.log_hz": 100.0, **rest}
    )


@pytest.mark.parametrize("name", list(INTERACTIONS))
def test_every_interaction_compiled_equals_python_and_replays(name, tmp_path):
    """Each interaction in a world where it acts: the compiled world and the Python driver
    (the template's world driver as Python, the same kernels) fly the same numbers to
    round-off and stop alike; the written scenario flies again bit for bit; and the
    interaction changes the flight (against the same world without it)."""
    from rotorlab.experiments import worlds as W

    scn = _world(INTERACTIONS[name])
    ws = W.build_world(scn, batch=1)
    compiled = W.world_result(ws, *W.run_world(ws))
    py = W.world_result(ws, *W.run_world(ws, python=True))
    assert [v.statuses for v in compiled.vehicles] == [v.statuses for v in py.vehicles]
    for a, b in zip(compiled.vehicles, py.vehicles, strict=True):
        assert_drivers_agree(a, b, ("x", "thrust_cmd", "y_ctrl", "disturbance"))
    for var in compiled.dataset.data_vars:
        if var.startswith("world_"):
            np.testing.assert_allclose(
                compiled.dataset[var].values, py.dataset[var].values, rtol=1e-9, err_msg=var
            )
    (tmp_path / "s.toml").write_text(dumps_toml(compiled.scenario))
    again = W.simulate_world(rl.load_scenario(tmp_path / "s.toml"), batch=1)
    for a, b in zip(again.vehicles, compiled.vehicles, strict=True):
        for var in ("x", "thrust_cmd", "y_ctrl"):
            np.testing.assert_array_equal(a.dataset[var].values, b.dataset[var].values, var)
    # it acts: against the same world without it, a vehicle stops or flies elsewhere
    same = {  # the world, its vehicles and their references, without the interaction
        k: v
        for k, v in INTERACTIONS[name].items()
        if not k.startswith("interactions.") and ".formation." not in k
    }
    plain = W.simulate_world(_world(same), batch=1)
    moved = [
        a.statuses != b.statuses
        or float(np.nanmax(np.abs(a.dataset.x.values - b.dataset.x.values))) > 1e-6
        for a, b in zip(compiled.vehicles, plain.vehicles, strict=True)
    ]
    assert any(moved), name
