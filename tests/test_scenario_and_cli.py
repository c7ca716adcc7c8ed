"""Scenario validation (every bad input with its message), the CLI end to end, fuzzing."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

import rotorlab as rl
from rotorlab.cli import main
from rotorlab.experiments.scenario import (
    SCENARIO_DIR,
    ScenarioError,
    list_builtin,
    load_scenario,
    scenario_from_dict,
    set_dotted,
)

BASE = tomllib.loads((SCENARIO_DIR / "beuchat-step.toml").read_text())


def with_(path: str, value):
    data = json.loads(json.dumps(BASE))
    set_dotted(data, path, value)
    return data


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("duration_s", 0.0, r"duration_s: Input should be greater than 0"),
        ("duration_s", -1.0, r"duration_s: Input should be greater than 0"),
        ("duration_s", float("nan"), r"duration_s: Input should be a finite number"),
        ("duration_s", "long", r"duration_s: Input should be a valid number"),
        ("duration_s", 0.0005, r"not a whole number of physics steps"),
        ("rates.inner_hz", 300.0, r"rates: .*inner_hz: physics_hz / inner_hz = 1000 / 300"),
        ("rates.log_hz", 3000.0, r"log_hz = 3000 Hz is faster than physics_hz"),
        ("rates.outer_hz", 0.0, r"rates.outer_hz: Input should be greater than 0"),
        (
            "vehicle.mass_kg",
            -0.1,
            r"vehicle.mass_kg: Input should be greater than or equal to 0.000001",
        ),
        ("vehicle.wingspan_m", 1.0, r"vehicle: unknown key 'wingspan_m'"),
        ("vehicle.preset", "nope", r"unknown vehicle preset 'nope'"),
        (
            "plant.model",
            "magic",
            r"plant.model: unknown plant kind 'magic'; choose one of rigid-body, euler, malkow",
        ),
        ("plant.integrator", "rk45", r"plant.integrator: Input should be 'rk4', 'euler'"),
        (
            "controller.gains.kp_xy_1_s2",
            -1.0,
            r"kp_xy_1_s2: Input should be greater than or equal to 0",
        ),
        (
            "controller.gains.max_tilt_deg",
            95.0,
            r"max_tilt_deg: Input should be less than or equal to 80",
        ),
        ("controller.gains.roll_rate.kp", 1.0, r"roll_rate.kp: unknown key"),
        (
            "controller.kind",
            "mpc",
            r"controller: unknown controller kind 'mpc'; choose one of cascaded-pid",
        ),
        (
            "initial.p_W_m",
            [0.0, 0.0],
            r"initial.p_W_m: Tuple should have at most 3 items|Field required",
        ),
        ("batch.size", 0, r"batch.size: Input should be greater than or equal to 1"),
        ("batch.perturb.mass_rel", 0.5, r"mass_rel: Input should be less than or equal to 0.3"),
        ("limits.max_distance_m", float("inf"), r"limits.max_distance_m: Input should be a finite"),
        ("speed", 3, r"speed: unknown key"),
    ],
)
def test_bad_scenario_refused_with_message(path, value, message):
    import re

    with pytest.raises(ScenarioError) as info:
        sc = scenario_from_dict(with_(path, value))
        sc.vehicle.resolve()
    assert re.search(message, str(info.value)), str(info.value)


def test_bad_reference_kind():
    data = with_("reference", [{"kind": "square", "period_s": 1.0}])
    with pytest.raises(
        ScenarioError,
        match=r"reference.0: unknown reference kind 'square'; "
        r"choose one of constant, step, sine, sawtooth, ramp",
    ):
        scenario_from_dict(data)


def test_infeasible_vehicle_reported_at_build():
    scn = scenario_from_dict(with_("vehicle.mass_kg", 0.2))
    with pytest.raises(ScenarioError, match=r"vehicle: hover infeasible: total thrust"):
        rl.simulate(scn)


def test_builtin_listed_and_loadable():
    assert "beuchat-step" in list_builtin()
    scn = load_scenario("beuchat-step")
    assert scn.duration_s == 20.0 and scn.rates.inner_hz == 500.0 and scn.rates.outer_hz == 200.0


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    res = CliRunner().invoke(main, ["run", "beuchat-step", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_cli_run_writes_the_folder(run_dir):
    for name in (
        "scenario.toml",
        "log.nc",
        "metrics.json",
        "metrics.csv",
        "position.png",
        "attitude.png",
        "thrust.png",
    ):
        assert (run_dir / name).stat().st_size > 0, name
    summary = json.loads((run_dir / "metrics.json").read_text())
    assert summary["status"] == "complete"
    for key in (
        "rmse_x_m",
        "rmse_y_m",
        "rmse_z_m",
        "rmse_yaw_rad",
        "max_abs_error_x_m",
        "max_abs_error_y_m",
        "max_abs_error_z_m",
        "saturation_time_s",
    ):
        assert isinstance(summary["metrics"][key], float), key
    # the step reference: half the time 0.5 m away from the start → RMS error well above 0
    assert 0.05 < summary["metrics"]["rmse_x_m"] < 0.3


def test_resolved_scenario_reruns_to_identical_numbers(run_dir, tmp_path):
    out2 = tmp_path / "again"
    res = CliRunner().invoke(main, ["run", str(run_dir / "scenario.toml"), "--out", str(out2)])
    assert res.exit_code == 0, res.output
    a = rl.load_result(run_dir / "log.nc")
    b = rl.load_result(out2 / "log.nc")
    np.testing.assert_array_equal(a.dataset["x"].values, b.dataset["x"].values)


def test_cli_metrics_match_recomputation(run_dir):
    res = rl.load_result(run_dir / "log.nc")
    ds = res.dataset
    err = ds["p_ref_W"].values[:, 0] - ds["p_W"].values[0, :, 0]
    summary = json.loads((run_dir / "metrics.json").read_text())
    # metrics.json comes from the loop's accumulators at the outer rate (200 Hz), the log is at
    # 100 Hz: the same RMS to sampling accuracy (exact agreement at equal rates is tested in
    # test_outputs_and_errors)
    assert summary["metrics"]["rmse_x_m"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=2e-2)
    assert summary["metrics"]["rmse_x_m"] != np.sqrt(np.mean(err**2))


def test_cli_bad_file_one_line_and_exit_code(tmp_path):
    bad = tmp_path / "bad.toml"
    data = with_("rates.inner_hz", 300.0)
    bad.write_text(tomli_w.dumps(data))
    res = CliRunner().invoke(main, ["run", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "inner_hz" in lines[0]
    assert "Traceback" not in res.output
    assert not (tmp_path / "o").exists(), "nothing written for a refused scenario"


def test_cli_not_toml_and_missing(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("duration_s = = 3\n")
    res = CliRunner().invoke(main, ["run", str(broken), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "not valid TOML" in res.output
    res = CliRunner().invoke(main, ["run", "no-such-thing", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "built-in: " in res.output and "beuchat-step" in res.output
    res = CliRunner().invoke(
        main, ["run", "beuchat-step", "--out", str(tmp_path / "o"), "--batch", "0"]
    )
    assert res.exit_code == 2 and "--batch: must be ≥ 1" in res.output


def test_cli_list():
    res = CliRunner().invoke(main, ["list"])
    assert res.exit_code == 0
    for name in (
        "crazyflie",
        "dfall-template",
        "malkow",
        "aboudonia",
        "hexa-x",
        "octo-x",
        "beuchat-step",
    ):
        assert name in res.output


def test_cli_batch_writes_per_run_metrics(tmp_path):
    out = tmp_path / "b"
    base = tmp_path / "short.toml"
    base.write_text(tomli_w.dumps(with_("duration_s", 2.0)))
    res = CliRunner().invoke(
        main, ["run", str(base), "--out", str(out), "--batch", "5", "--no-plots"]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["metrics"]["n_runs"] == 5 and isinstance(summary["metrics"]["n_runs"], int)
    assert summary["statistic"].startswith("median over the 5 runs")
    assert len((out / "metrics.csv").read_text().strip().splitlines()) == 6


def test_user_vehicle_file_in_scenario(tmp_path):
    veh = tmp_path / "quad.toml"
    veh.write_text(tomli_w.dumps(rl.load_vehicle("dfall-template").to_toml_dict()))
    data = with_("vehicle", {"file": "quad.toml"})
    data["controller"] = {"kind": "cascaded-pid"}
    data["duration_s"] = 2.0
    scn_path = tmp_path / "scn.toml"
    scn_path.write_text(tomli_w.dumps(data))
    res = rl.simulate(load_scenario(scn_path))
    assert res.ok, res.message


# ---------------------------------------------------------------- fuzzing scenario files
FIELDS = [
    "duration_s", "rates.physics_hz", "rates.inner_hz", "rates.outer_hz", "rates.log_hz",
    "vehicle.mass_kg", "controller.gains.kp_xy_1_s2", "controller.gains.max_tilt_deg",
    "limits.max_distance_m", "batch.size", "initial.p_W_m",
]  # fmt: skip
bad_values = st.one_of(
    st.just(float("nan")), st.just(float("inf")), st.just(-1.0), st.just(0.0),
    st.just("text"), st.just([1.0]), st.just({"a": 1}), st.just(-1e9), st.just(True),
)  # fmt: skip


@given(st.sampled_from(FIELDS), bad_values)
def test_mutated_scenarios_fail_only_by_validation(field, value):
    """A mutated file is either refused with ScenarioError or is still a valid scenario."""
    try:
        scn = scenario_from_dict(with_(field, value))
        scn.vehicle.resolve()
    except ScenarioError as exc:
        assert str(exc)
        return
    assert scn.duration_s > 0


@given(st.floats(0.5, 2.0), st.sampled_from([100.0, 200.0, 250.0]))
def test_valid_variations_simulate_briefly(mass_scale, outer_hz):
    scn = scenario_from_dict(with_("duration_s", 0.2)).with_changes(
        **{"rates.outer_hz": outer_hz, "vehicle.mass_kg": 0.032 * min(mass_scale, 1.5)}
    )
    res = rl.simulate(scn)
    assert res.status in (rl.Status.COMPLETE, rl.Status.DIVERGED)
    assert res.dataset["stop_time"].item() > 0.0


def test_docs_scenarios_is_current():
    """Every scenario key is documented (the page is generated from the models)."""
    from pathlib import Path

    from rotorlab.experiments.schema_doc import render

    doc = Path(__file__).parents[1] / "docs" / "scenarios.md"
    assert doc.read_text() == render(), "regenerate: python -m rotorlab.experiments.schema_doc"


def test_the_old_name_of_the_tumble_bound_is_read_with_a_warning():
    """``limits.max_tilt_deg`` (the former name; the command clip of the controllers keeps it)
    is now ``limits.tumble_tilt_deg``: an old file still loads, said with a FutureWarning, and
    means the same; both names together are refused."""
    data = with_("limits", {"max_tilt_deg": 45.0})
    with pytest.warns(FutureWarning, match=r"renamed limits.tumble_tilt_deg"):
        old = scenario_from_dict(data)
    assert old.limits.tumble_tilt_deg == 45.0
    assert "max_tilt_deg" not in old.model_dump()["limits"]
    with pytest.raises(ScenarioError, match=r"limits: max_tilt_deg: renamed tumble_tilt_deg"):
        scenario_from_dict(with_("limits", {"max_tilt_deg": 45.0, "tumble_tilt_deg": 40.0}))


def test_run_scenario_is_what_the_cli_runs(tmp_path):
    """``rotorlab.run_scenario`` runs any scenario into its folder — a single run and a
    comparison here — and returns the lines ``rotorlab run`` prints, the same ones."""
    single = rl.load_scenario("beuchat-step").with_changes(duration_s=1.0)
    o = rl.run_scenario(single, tmp_path / "one", plots=False)
    assert o.kind == "run" and o.ok and o.result is not None
    assert {p.name for p in (tmp_path / "one").iterdir()} >= {"log.nc", "metrics.json"}
    assert o.lines[0].startswith("beuchat-step: complete")
    (tmp_path / "one.toml").write_text(tomli_w.dumps(o.result.scenario))
    cli = CliRunner().invoke(
        main, ["run", str(tmp_path / "one.toml"), "--out", str(tmp_path / "cli"), "--no-plots",
               "--quiet"],
    )  # fmt: skip
    assert cli.exit_code == 0, cli.output
    printed = cli.output.splitlines()
    assert printed[:2] == list(o.lines[:2])  # the same status and numbers, printed
    assert printed[2] == o.lines[2].replace(str(tmp_path / "one"), str(tmp_path / "cli"))
    two = single.with_changes(
        variants=[{"name": "a"}, {"name": "b", "set": {"controller.gains.kp_z_1_s2": 4.0}}]
    )
    c = rl.run_scenario(two, tmp_path / "two", plots=False)
    assert c.kind == "comparison" and (tmp_path / "two" / "comparison.csv").exists()
    assert str(tmp_path / "two") in c.lines[-1]
    with pytest.raises(ScenarioError, match=r"--runs: applies to campaigns"):
        rl.run_scenario(single, tmp_path / "x", runs=3)


def test_with_changes_leaves_the_callers_tables_alone():
    """A table given whole and a dotted key into it: the scenario gets both, the caller's
    dict (e.g. a variant's ``set``) is not changed (it was: the dotted key wrote into it)."""
    table = {"kind": "se3", "feedforward": "yaw-rate"}
    scn = rl.load_scenario("beuchat-step").with_changes(
        controller=table, **{"controller.k_x": [1.0, 2.0, 3.0]}
    )
    assert table == {"kind": "se3", "feedforward": "yaw-rate"}
    assert scn.controller.k_x == (1.0, 2.0, 3.0) and scn.controller.feedforward == "yaw-rate"
