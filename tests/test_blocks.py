"""Block registries, a user's blocks from outside the package, the actuators' limits, loss of
effectiveness on thrust, open-loop flight, the metric registry and the import direction."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import rotorlab as rl
from helpers import assert_drivers_agree
from rotorlab.blocks import REGISTRIES, SLOTS, Block, BlockError, BuildContext, controllers
from rotorlab.experiments import metrics as M
from rotorlab.experiments.scenario import ScenarioError, scenario_from_dict

SRC = Path(rl.__file__).parent


def hover(**changes):
    base = {
        "name": "hover",
        "duration_s": 2.0,
        "vehicle": {"preset": "crazyflie"},
        "reference": [{"kind": "constant", "xyz_m": [0.0, 0.0, 1.0]}],
        "initial": {"p_W_m": [0.1, -0.1, 0.9]},
    }
    return scenario_from_dict(base).with_changes(**changes) if changes else scenario_from_dict(base)


# ------------------------------------------------------------------ registries
def test_every_family_has_its_builtins_and_slots():
    assert set(REGISTRIES) == set(SLOTS)
    assert {"rigid-body", "euler", "malkow", "aboudonia"} <= set(REGISTRIES["plant"].kinds())
    assert set(REGISTRIES["actuator"].kinds()) >= {"thrust", "rotor-speed", "thrust-command"}
    assert {"cascaded-pid", "lqr-full", "lqr-outer", "feedback-linearization", "lpid", "nlpid",
            "open-loop"} <= set(controllers.kinds())  # fmt: skip
    # the vehicle's motor_model choices are exactly the registered actuators
    from typing import get_args

    from rotorlab.vehicles.model import Vehicle

    assert set(get_args(Vehicle.model_fields["motor_model"].annotation)) <= set(
        REGISTRIES["actuator"].kinds()
    )


def test_unknown_kind_is_refused_with_the_choices():
    with pytest.raises(ScenarioError, match=r"unknown controller kind 'nope'.*cascaded-pid"):
        hover(**{"controller.kind": "nope"})
    with pytest.raises(ScenarioError, match=r"controller: cannot import 'no_such_pkg\.mod'"):
        hover(**{"controller": {"kind": "no_such_pkg.mod:x"}})
    with pytest.raises(ScenarioError, match="unknown plant kind"):
        hover(**{"plant.model": "flying-carpet"})


def test_a_table_the_kind_does_not_read_is_refused():
    with pytest.raises(ScenarioError, match=r"controller\.fl: unknown key"):
        hover(**{"controller": {"kind": "cascaded-pid", "fl": {"dob": False}}})


def test_kind_switch_in_a_change_set_keeps_shared_keys_only():
    scn = rl.load_scenario("beuchat-step")
    lqr = scn.with_changes(**{"controller.kind": "lqr-outer",
                              "controller.lqr": {"preset": "crazyflie-outer"}})  # fmt: skip
    assert lqr.controller.gains == scn.controller.gains  # shared: kept
    full = scn.with_changes(**{"controller.kind": "lqr-full",
                               "controller.lqr": {"preset": "template-full"}})  # fmt: skip
    assert not hasattr(full.controller, "gains")  # only cascaded kinds read it: dropped


def test_a_builder_that_breaks_the_rules_is_refused(crazyflie):
    reg = REGISTRIES["controller"]

    @reg.register("test-broken")
    def _broken(spec, ctx):
        return Block(kernels={"outer": None})

    ctx = BuildContext(vehicle=crazyflie, rates=None, seed=0)
    with pytest.raises(BlockError, match=r"kernels must be exactly \['inner', 'outer'\]"):
        reg.build(None, ctx, kind="test-broken")
    with pytest.raises(BlockError, match="already registered"):
        REGISTRIES["plant"].register("rigid-body")(lambda spec, ctx: None)


# ------------------------------------------------------------------ a user's package
def test_users_blocks_from_entry_point_fly_from_toml(tmp_path):
    """The test package (tests/plugin_pkg, installed in the test run) registers a controller
    and a disturbance; a TOML file selects them by name; compiled = Python driver."""
    toml = tmp_path / "user.toml"
    toml.write_text(
        'name = "user"\nduration_s = 3.0\n[vehicle]\npreset = "crazyflie"\n'
        '[[reference]]\nkind = "constant"\nxyz_m = [0.2, 0.0, 1.0]\n'
        '[controller]\nkind = "test-pd-hover"\nkp = 4.0\nkd = 3.0\n'
        '[disturbance]\nkind = "test-push"\nt_on_s = 1.0\nforce_W_N = [0.01, 0.0, 0.0]\n'
    )
    scn = rl.load_scenario(toml)
    compiled = rl.simulate(scn)
    python = rl.simulate(scn, engine="python")
    assert compiled.ok, compiled.message
    assert_drivers_agree(compiled, python)
    ds = compiled.dataset
    assert list(ds.controller_state_name.values) == ["f_total"]
    p = ds.p_W.values[0, -1]
    assert abs(p[2] - 1.0) < 0.05 and abs(p[0] - 0.2) < 0.1  # the PD holds near the set-point
    # the push moved it: without the disturbance x ends elsewhere
    calm = rl.simulate(scn.with_changes(**{"disturbance.force_W_N": [0.0, 0.0, 0.0]}))
    assert abs(calm.dataset.p_W.values[0, -1, 0] - p[0]) > 1e-3
    # the resolved scenario re-runs to the same numbers
    again = rl.simulate(scenario_from_dict(compiled.scenario))
    np.testing.assert_array_equal(again.dataset.x.values, ds.x.values)


PUSH = {"kind": "test-push", "t_on_s": 1.0, "force_W_N": [0.01, 0.0, 0.0]}
"""The user's disturbance: the plug-in tests then share one compiled loop."""


def test_users_block_by_module_path():
    scn = hover(**{"controller": {"kind": "rotorlab_testblocks.blocks:test-pd-hover"},
                   "disturbance": PUSH})  # fmt: skip
    assert scn.controller.kind == "rotorlab_testblocks.blocks:test-pd-hover"
    assert rl.simulate(scn).ok


# ------------------------------------------------------------------ actuators own the limits
def test_actuators_clip_a_controller_that_asks_ten_times_the_limit(crazyflie):
    scn = hover(**{"controller": {"kind": "test-pd-hover", "thrust_scale": 10.0},
                   "disturbance": PUSH, "duration_s": 0.2})  # fmt: skip
    res = rl.simulate(scn)
    ds = res.dataset
    fmax = np.asarray(crazyflie.thrust_max_N)
    assert np.nanmax(ds.thrust_cmd.values) > 5 * fmax.max()  # the demand
    assert np.nanmax(ds.thrust.values) <= fmax.max() + 1e-12  # what the rotors delivered
    assert ds.clipped_rotors.values[0, 1] == crazyflie.n_rotors
    # every inner tick clipped: the saturation time is the whole run
    assert float(ds.saturation_time[0]) == pytest.approx(0.2, abs=2.5e-3)


# ------------------------------------------------------------------ loss of effectiveness
def test_effectiveness_acts_on_thrust_and_the_rotor_spins_as_commanded():
    """S3 eq. (17): after the fault the rotor runs at its commanded speed (no lag here) and
    delivers λ b Ω²."""
    scn = rl.load_scenario("aboudonia-s1").run_of(
        rl.load_scenario("aboudonia-s1").cases[0], rl.load_scenario("aboudonia-s1").variants[1]
    )
    scn = scn.with_changes(duration_s=60.0)
    res = rl.simulate(scn)
    assert res.ok, res.message
    ds = res.dataset
    b = res.scenario["vehicle"]["rotor_b_N_s2"]
    lam = scn.faults[0].effectiveness
    i = scn.faults[0].rotor - 1
    after = ds.time.values > scn.faults[0].t_s + 2.0
    omega = ds.rotor_speed.values[0, after, i]
    np.testing.assert_allclose(ds.thrust.values[0, after, i], lam * b * omega**2, rtol=1e-12)
    # the observer makes the rotor spin up to deliver the lost thrust: ~ω_h/√λ ≈ 600 rad/s
    hover_w = math.sqrt(res.scenario["vehicle"]["mass_kg"] * 9.81 / 4 / b)
    assert np.median(omega) == pytest.approx(hover_w / math.sqrt(lam), rel=0.05)
    assert 570 < np.median(omega) < 630
    # the commanded speed is the real one (τ = 0)
    np.testing.assert_allclose(omega**2 * b, ds.thrust_cmd.values[0, after, i], rtol=1e-9)


# ------------------------------------------------------------------ open loop
@pytest.mark.slow  # compiles its own loop (open-loop table on rotor-speed motors)
def test_open_loop_table_flies_the_commanded_rotor_speeds(tmp_path):
    v = rl.load_vehicle("aboudonia")
    b = v.rotor_b_N_s2
    w_h = math.sqrt(v.weight_N / 4 / b)
    table = [[w_h] * 4, [w_h * 1.05] * 4]
    scn = scenario_from_dict({
        "name": "ol", "duration_s": 1.0, "vehicle": {"preset": "aboudonia", "motor_tau_s": 0.0,
                                            "motor_model": "rotor-speed",
                                            "drag_areas_m2": [0.0, 0.0, 0.0]},
        "controller": {"kind": "open-loop", "times_s": [0.0, 0.5], "values": table},
    })  # fmt: skip
    assert scn.rates.inner_hz == scn.rates.physics_hz  # the default for open loop
    res = rl.simulate(scn)
    ds = res.dataset
    t = ds.time.values
    w = ds.rotor_speed.values[0]
    np.testing.assert_allclose(w[t < 0.5], w_h, rtol=1e-12)
    np.testing.assert_allclose(w[t >= 0.5], 1.05 * w_h, rtol=1e-12)
    # hover then climb: z stays 0 to 0.5 s, then accelerates at (1.05² − 1) g
    z = ds.p_W.values[0, :, 2]
    assert abs(z[t <= 0.5]).max() < 1e-9
    a = (1.05**2 - 1) * v.gravity_m_s2
    # constant thrust, no drag, level attitude: RK4 is exact for the quadratic (round-off)
    np.testing.assert_allclose(z[-1], 0.5 * a * 0.5**2, rtol=1e-9)
    # same table from a CSV file
    path = tmp_path / "table.csv"
    path.write_text("t_s,w1,w2,w3,w4\n" + "\n".join(
        ",".join(str(x) for x in [tk, *row]) for tk, row in zip([0.0, 0.5], table)))  # fmt: skip
    scn_f = scn.with_changes(controller={"kind": "open-loop", "file": str(path)})
    np.testing.assert_allclose(rl.simulate(scn_f).dataset.x.values, ds.x.values, rtol=1e-15)


def test_open_loop_warns_when_commands_are_held():
    from rotorlab.control.open_loop import HeldCommandWarning
    from rotorlab.experiments.runner import build

    scn = hover(**{"controller": {"kind": "open-loop", "quantity": "thrust_N",
                                  "times_s": [0.0], "values": [[0.07] * 4]},
                   "rates.inner_hz": 500.0, "duration_s": 0.1})  # fmt: skip
    with pytest.warns(HeldCommandWarning, match="held at the inner rate"):
        build(scn)  # the builder warns; nothing to fly


def test_initial_quaternion_and_rotor_speeds():
    q = [math.cos(0.2), 0.0, 0.0, math.sin(0.2)]  # yaw 0.4 rad
    a = rl.simulate(hover(**{"initial.q_WB": q, "duration_s": 0.5}))
    b = rl.simulate(hover(**{"initial.rpy_deg": [0.0, 0.0, math.degrees(0.4)],
                             "duration_s": 0.5}))  # fmt: skip
    np.testing.assert_allclose(a.dataset.x.values, b.dataset.x.values, atol=1e-12)
    np.testing.assert_allclose(a.dataset.q_WB.values[0, 0], q, atol=1e-15)
    with pytest.raises(ScenarioError, match="unit quaternion"):
        hover(**{"initial.q_WB": [1.0, 1.0, 0.0, 0.0]})
    with pytest.raises(ScenarioError, match="rpy_deg or q_WB"):
        hover(**{"initial.q_WB": q, "initial.rpy_deg": [1.0, 0.0, 0.0]})
    f0 = [0.05, 0.06, 0.07, 0.08]
    res = rl.simulate(hover(**{"initial.thrusts_N": f0, "duration_s": 0.01}))
    np.testing.assert_allclose(res.dataset.x.values[0, 0, 13:], f0)
    b = rl.load_vehicle("crazyflie").rotor_b_N_s2
    res = rl.simulate(hover(**{"initial.rotor_speeds_rad_s": [1500.0] * 4, "duration_s": 0.01}))
    np.testing.assert_allclose(res.dataset.x.values[0, 0, 13:], b * 1500.0**2, rtol=1e-15)
    with pytest.raises(ScenarioError, match=r"initial\.thrusts_N: 3 values"):
        rl.simulate(hover(**{"initial.thrusts_N": f0[:3]}))


# ------------------------------------------------------------------ metric registry
def _signals(t, e_x, yaw_err=None, cmd=None, hover_f=1.0):
    T = len(t)
    p = np.zeros((1, T, 3))
    p[0, :, 0] = -e_x  # p_ref = 0 → e = −p
    yaw = np.zeros((1, T)) if yaw_err is None else -yaw_err[None]
    return M.Signals(
        t=t, p=p, yaw=yaw, p_ref=np.zeros((T, 3)), yaw_ref=np.zeros(T),
        cmd=np.full((1, T, 4), hover_f) if cmd is None else cmd, clipped=np.zeros((1, T)),
        stop_time=np.array([t[-1]]), saturation_time=np.array([0.25]), hover=np.full(4, hover_f),
    )  # fmt: skip


def test_metrics_on_a_known_signal():
    """e_x = sin(2π t) sampled at 1 kHz over one period: RMS 1/√2, max 1, ISE 1/2, IAE 2/π,
    ITAE over [0, 1) = ∫ t |sin 2πt| dt = 1/π (rectangle rule, error O(Δt))."""
    t = np.arange(0, 1.0, 1e-3)
    s = _signals(t, np.sin(2 * np.pi * t), yaw_err=np.full(len(t), 0.1))
    v = {k: float(a[0]) for k, a in M.evaluate(s, list(M.METRICS)).items()}
    assert v["rmse_x_m"] == pytest.approx(1 / math.sqrt(2), rel=1e-9)
    assert v["rmse_y_m"] == 0.0 and v["rmse_position_m"] == pytest.approx(v["rmse_x_m"])
    assert v["max_abs_error_x_m"] == pytest.approx(1.0, abs=2e-5)
    assert v["ise_m2_s"] == pytest.approx(0.5, rel=1e-6)
    assert v["iae_m_s"] == pytest.approx(2 / math.pi, rel=1e-5)
    assert v["itae_m_s2"] == pytest.approx(1 / math.pi, rel=2e-3)
    assert v["rmse_yaw_rad"] == pytest.approx(0.1) and v["rmse_heading_deg"] == pytest.approx(
        math.degrees(0.1)
    )
    assert v["effort_N2_s"] == 0.0 and v["peak_actuator"] == 1.0
    assert v["saturation_time_s"] == 0.25 and v["stop_time_s"] == t[-1]
    # a window: the second half only
    w = M.evaluate(s, ["iae_m_s", "itae_m_s2"], 0.5, 1.0)
    assert float(w["iae_m_s"][0]) == pytest.approx(1 / math.pi, rel=1e-5)


def test_every_metric_has_unit_and_meaning_and_a_window_without_samples_is_nan():
    t = np.arange(0, 1.0, 0.1)
    s = _signals(t, np.ones(len(t)))
    out = M.evaluate(s, list(M.METRICS), 5.0, 6.0)
    for name, m in M.METRICS.items():
        assert m.unit and m.meaning and m.label, name
        if name not in ("saturation_time_s", "stop_time_s"):
            assert np.isnan(out[name][0]), name
    assert set(M.RUN_METRICS) <= set(M.METRICS) and set(M.TABLE_METRICS) <= set(M.METRICS)
    with pytest.raises(ScenarioError, match="unknown metric 'speed'"):
        hover(**{"report.primary_metric": "speed"})


# ------------------------------------------------------------------ import direction
LAYERS = [
    {"conventions", "status", "_jit", "_io", "_version", "math", "progress"},
    {"vehicles"},
    {"blocks"},
    {"plants", "actuators", "environment"},
    {"analysis"},
    {"estimation", "references"},
    {"sensors", "control", "interactions"},
    {"sim"},
    {"experiments"},
    {"viz"},
    {"world"},
    {"envs"},
    {"cli", "bench", "api", "__init__"},
]
DYNAMIC_LOADS = {
    # module: what it loads with importlib, by design (checked like its imports)
    "rotorlab": "every module named in its _LAZY table (the public API, loaded lazily)",
    "rotorlab.blocks": "a scenario's 'package.module:kind' and the rotorlab.blocks entry "
    "points: a user's modules, never rotorlab's own",
    "rotorlab.sim.engine": "the generated loop file (spec_from_file_location): the template "
    "bound to kernels, outside the package",
}
"""Every importlib use in ``src``: a new one fails :func:`test_importlib_loads_are_listed`
until it is listed here with what it loads."""


def _layer(module: str) -> int:
    part = module.split(".")[1] if "." in module else "__init__"
    for i, names in enumerate(LAYERS):
        if part in names:
            return i
    raise AssertionError(f"{module}: no layer")


def _imports(path: Path) -> set[str]:
    """Every rotorlab module a file imports, at the top or inside functions (also under
    ``TYPE_CHECKING``), and for the root package the modules of its lazy table."""
    out = set()
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("rotorlab")}
        elif isinstance(node, ast.ImportFrom) and node.module == "rotorlab":
            for a in node.names:  # a submodule, or (no such file) an attribute of the root
                sub = SRC / a.name
                is_module = sub.with_suffix(".py").exists() or (sub / "__init__.py").exists()
                out.add(f"rotorlab.{a.name}" if is_module else "rotorlab")
        elif (
            isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rotorlab")
        ):
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if (
                path.name == "__init__.py"
                and path.parent == SRC
                and node.value.startswith("rotorlab.")
            ):
                out.add(node.value)  # the root's _LAZY table: importlib loads
    return out


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def test_imports_run_one_way_and_have_no_cycle():
    """Every module, the loop template (its default bindings are imports like any other) and
    the root package (its lazy table) included."""
    files = [f for f in SRC.rglob("*.py") if "__pycache__" not in f.parts]
    modules = {_module_name(f): f for f in files}
    graph = {}
    bad = []
    for name, f in modules.items():
        deps = {d for d in _imports(f) if d in modules and d != name}
        graph[name] = deps
        for d in deps:
            if _layer(d) > _layer(name):
                bad.append(f"{name} imports {d} (upward)")
    assert not bad, "\n".join(sorted(bad))
    assert {"rotorlab.experiments.runner", "rotorlab.api"} <= graph["rotorlab"]
    assert "rotorlab.plants.rigid_body" in graph["rotorlab.sim._loop_template"]
    # no cycle (depth-first search); the root package is the top, importing lazily
    state: dict[str, int] = {}

    def visit(n, path):
        state[n] = 1
        for d in graph.get(n, ()):
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " → ".join([*path, n, d]))
            if d not in state:
                visit(d, [*path, n])
        state[n] = 2

    for n in graph:
        if n not in state:
            visit(n, [])


def test_importlib_loads_are_listed():
    """No module loads code past the import graph above except those listed, for the reason
    listed (an ``importlib`` load is invisible to the import-direction check)."""
    found = set()
    for f in SRC.rglob("*.py"):
        if "__pycache__" in f.parts:
            continue
        text = f.read_text()
        if "importlib" in text and ("import_module" in text or "spec_from_file" in text):
            found.add(_module_name(f))
    assert found == set(DYNAMIC_LOADS), found ^ set(DYNAMIC_LOADS)


def test_viz_imports_no_controller():
    for f in (SRC / "viz").rglob("*.py"):
        assert not any(m.startswith("rotorlab.control") for m in _imports(f)), f.name


def test_dispersible_parameters_are_declared_with_units_and_bounds():
    from rotorlab.experiments.runner import build

    s = build(rl.load_scenario("beuchat-gust"))
    names = {d.name: d for b in s.blocks.values() for d in b.dispersible}
    assert {"vehicle.motor_tau_s", "disturbance.wind_W_m_s", "faults.effectiveness",
            "sensors.position_noise_m"} <= set(names)  # fmt: skip
    for d in names.values():
        assert d.unit and d.lower < d.upper and d.description, d.name
