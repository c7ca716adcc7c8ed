"""Output folders that are never left mixed, one-line errors for every command, statuses that
say what happened, metrics independent of the log rate, warnings for settings that cannot act.

Every flight here is the ``beuchat-step`` loop (cascaded PID, rigid body), shortened, so one
compiled loop serves the whole file.
"""

from __future__ import annotations

import json
import math
import os
import tomllib

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner

import rotorlab as rl
from helpers import one_line_error
from rotorlab.cli import main
from rotorlab.experiments import output
from rotorlab.experiments.metrics import (
    RUN_METRICS,
    TABLE_METRICS,
    Signals,
    evaluate,
)
from rotorlab.experiments.scenario import (
    SCENARIO_DIR,
    ScenarioError,
    load_scenario,
    set_dotted,
)
from rotorlab.status import Status

BASE = tomllib.loads((SCENARIO_DIR / "beuchat-step.toml").read_text())


def scenario_file(tmp_path, name="s.toml", **changes):
    """A short beuchat-step file with dotted changes."""
    data = json.loads(json.dumps(BASE))
    data["duration_s"] = 2.0
    for key, value in changes.items():
        set_dotted(data, key, value)
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return path


def short(**changes):
    return load_scenario("beuchat-step").with_changes(duration_s=2.0, **changes)


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


# ------------------------------------------------------------------ output folders
def test_builtin_name_wins_over_a_folder_of_that_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    src = scenario_file(tmp_path)
    for _ in range(2):  # the second run finds ./s (a folder) and must still read the file
        res = invoke("run", "./s.toml", "--out", "s", "--no-plots")
        assert res.exit_code == 0, res.output
    assert src.is_file()
    (tmp_path / "beuchat-step").mkdir()
    assert load_scenario("beuchat-step").name == "beuchat-step"  # bare name: the built-in
    assert load_scenario("builtin:beuchat-step").duration_s == 20.0
    with pytest.raises(ScenarioError, match=r"no built-in scenario named 'nope'"):
        load_scenario("builtin:nope")
    (tmp_path / "mine").write_text("duration_s = 1.0\n")
    with pytest.raises(ScenarioError, match=r"write \./mine"):
        load_scenario("mine")


def test_rerun_replaces_the_whole_folder_and_leftovers_go(tmp_path):
    src = scenario_file(tmp_path)
    out = tmp_path / "out"
    assert invoke("run", src, "--out", out).exit_code == 0
    assert (out / "thrust.png").exists() and (out / output.MARKER).exists()
    (out / "report.md").write_text("left from an earlier comparison")
    (out / "runs").mkdir()
    marker = json.loads((out / output.MARKER).read_text())  # as if that run had written them
    marker["files"] += ["report.md", "runs"]
    (out / output.MARKER).write_text(json.dumps(marker))
    res = invoke("run", src, "--out", out, "--no-plots")
    assert res.exit_code == 0, res.output
    names = {p.name for p in out.iterdir()}
    assert names == {output.MARKER, "scenario.toml", "log.nc", "metrics.json", "metrics.csv"}
    assert not list(tmp_path.glob("out.partial-*")) and not list(tmp_path.glob("out.old-*"))


def test_interrupted_write_leaves_the_previous_result(tmp_path, monkeypatch):
    src = scenario_file(tmp_path)
    out = tmp_path / "out"
    assert invoke("run", src, "--out", out, "--no-plots").exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(output.SimulationResult, "to_netcdf", interrupted)
    res = invoke("run", src, "--out", out, "--seed", "5", "--no-plots")
    assert res.exit_code == 130 and "interrupted" in res.output
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not list(tmp_path.glob("out.partial-*"))


def test_stale_partial_of_a_dead_process_is_removed(tmp_path):
    out = tmp_path / "out"
    stale = tmp_path / "out.partial-999999999"  # no such process
    stale.mkdir()
    with output.staged_output(out, what="test") as stage:
        (stage / "a.txt").write_text("x")
    assert not stale.exists() and (out / "a.txt").read_text() == "x"


def test_foreign_or_unwritable_out_refused_before_running(tmp_path):
    src = scenario_file(tmp_path)
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "cat.jpg").write_bytes(b"\xff\xd8")
    one_line_error(invoke("run", src, "--out", foreign), "not a rotorlab result folder")
    assert [p.name for p in foreign.iterdir()] == ["cat.jpg"]
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    one_line_error(invoke("run", src, "--out", a_file / "sub"), "is a file, not a folder")
    one_line_error(invoke("run", src, "--out", a_file), "is a file", "--out")
    cwd = os.getcwd()
    try:
        os.chdir(foreign)
        one_line_error(invoke("run", src, "--out", "."), "the current folder")
        one_line_error(invoke("run", src, "--out", ".."), "the current folder or one above")
    finally:
        os.chdir(cwd)
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        one_line_error(invoke("run", src, "--out", ro / "x"), "cannot write")


# ------------------------------------------------------------------ errors
def test_bad_inputs_of_every_kind_are_one_line(tmp_path):
    one_line_error(invoke("run", tmp_path, "--out", tmp_path / "o"), "is a folder")
    binary = tmp_path / "blob.toml"
    binary.write_bytes(bytes(range(256)))
    one_line_error(invoke("run", binary, "--out", tmp_path / "o"), "blob.toml", "not a text file")
    one_line_error(
        invoke("run", scenario_file(tmp_path, duration_s=True), "--out", tmp_path / "o"),
        "duration_s",
        "boolean",
    )
    one_line_error(
        invoke("run", scenario_file(tmp_path, **{"initial.p_W_m": [0, 0, -1]},
                                    **{"world.ground_z_m": 0.0}), "--out", tmp_path / "o"),
        "initial.p_W_m", "below world.ground_z_m",
    )  # fmt: skip
    one_line_error(
        invoke("run", scenario_file(tmp_path, **{"initial.rpy_deg": [60, 0, 0]},
                                    **{"limits.tumble_tilt_deg": 45}), "--out", tmp_path / "o"),
        "limits.tumble_tilt_deg",
    )  # fmt: skip
    one_line_error(
        invoke("run", scenario_file(tmp_path, duration_s=1e5, **{"rates.log_hz": 1000}),
               "--out", tmp_path / "o"),
        "rates.log_hz", "lower rates.log_hz",
    )  # fmt: skip
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["trim", "--vehicle", "no-such"], "no-such"),
        (["trim", "--vehicle", "."], "folder"),
        (["linearize", "--vehicle", "crazyflie", "--yaw-deg", "nan"], "--yaw-deg"),
        (["lqr", "--vehicle", "crazyflie", "--model", "full", "--q", "1", "--r", "1"],
         "weights given"),
        (["validity", "--vehicle", "crazyflie", "--out", "v", "--duration-s", "1e9"],
         "--duration-s"),
        (["wind", "--w20", "15", "--altitude-m", "5", "--airspeed-m-s", "5",
          "--duration-s", "1e9"], "exceeds the bound"),
        (["bench", "--batch-size", "0"], "--batch-size"),
        (["bench", "--repeats", "100000"], "--repeats"),
    ],
)  # fmt: skip
def test_every_command_fails_in_one_line(args, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line_error(invoke(*args), needle)


# ------------------------------------------------------------------ statuses
def test_fall_onto_the_ground_is_crashed():
    scn = short(
        reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, -20.0]}],
        **{"world.ground_z_m": -0.3},
    )
    res = rl.simulate(scn)
    assert res.status == Status.CRASHED, res.message
    assert res.dataset.stop_time.item() < 2.0
    assert np.nanmin(res.dataset.p_W.values[0, :, 2]) >= -0.3 - 0.05


def test_tilt_past_the_bound_is_tumbled():
    res = rl.simulate(short(**{"limits.tumble_tilt_deg": 5.0}))
    assert res.status == Status.TUMBLED, res.message
    rpy = res.dataset.rpy.values[0]
    ok = np.isfinite(rpy[:, 0])
    tilt = np.degrees(np.arccos(np.cos(rpy[ok, 0]) * np.cos(rpy[ok, 1])))
    assert tilt.max() <= 5.0 + 1e-9 and "tumbled" in res.message


def test_singular_start_of_the_euler_plant():
    scn = short(**{"plant.model": "euler", "initial.rpy_deg": [0.0, 90.0, 0.0],
                   "limits.tumble_tilt_deg": 180.0})  # fmt: skip
    res = rl.simulate(scn)
    assert res.status == Status.EULER_SINGULAR and res.dataset.stop_time.item() == 0.0


def test_run_that_stops_at_once_has_null_metrics(tmp_path):
    path = scenario_file(tmp_path, **{"initial.p_W_m": [5.0, 0.0, 0.0]},
                         **{"limits.max_distance_m": 1.0})  # fmt: skip
    res = invoke("run", path, "--out", tmp_path / "o", "--no-plots")
    assert res.exit_code == 1, res.output  # a run that did not complete
    summary = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert summary["status"] == "diverged"
    assert summary["metrics"]["rmse_x_m"] is None and summary["metrics"]["stop_time_s"] == 0.0
    row = (tmp_path / "o" / "metrics.csv").read_text().splitlines()[1].split(",")
    assert row[2] == ""  # rmse_x_m: no value, not 0.0


# ------------------------------------------------------------------ metrics
def test_batch_run_zero_equals_the_single_run():
    single = rl.simulate(short())
    batch = rl.simulate(short(), batch=3)
    assert batch.dataset.attrs["log_hz"] == 10.0 and single.dataset.attrs["log_hz"] == 100.0
    for k in RUN_METRICS:
        a = single.dataset[f"metric_{k}"].values[0]
        b = batch.dataset[f"metric_{k}"].values[0]
        assert a == b, k


@pytest.mark.parametrize("metrics_hz", [200.0, 1000.0])
def test_accumulators_agree_with_the_log_at_the_same_rate(metrics_hz):
    """Every metric's accumulator form equals its log form on a log at the metric rate."""
    from rotorlab.experiments import runner
    from rotorlab.experiments.metrics import Totals, evaluate_totals

    scn = short(**{"rates.metrics_hz": metrics_hz, "rates.log_hz": metrics_hz})
    s = runner.build(scn)
    raw = runner.run_compiled(s)
    res = runner.to_result(s, raw)
    names = tuple(dict.fromkeys((*RUN_METRICS, *TABLE_METRICS)))
    tot = Totals(acc=raw.logs.acc, dt=1.0 / metrics_hz, stop_time=raw.logs.stats[:, 0],
                 saturation_time=raw.logs.stats[:, 1])  # fmt: skip
    from_acc = evaluate_totals(tot, names)
    from_log = evaluate(Signals.from_result(res, s.hover_N), names)
    for k in names:
        assert from_acc[k][0] == pytest.approx(from_log[k][0], rel=1e-9, abs=1e-12), k
    assert from_acc["rmse_x_m"][0] > 0.05 and from_acc["effort_N2_s"][0] > 0.0
    # and by hand: ISE and ITAE of the logged error
    ds = res.dataset
    n = np.linalg.norm(ds.p_ref_W.values - ds.p_W.values[0], axis=1)
    dt = 1.0 / metrics_hz
    assert from_acc["ise_m2_s"][0] == pytest.approx(np.sum(n**2) * dt, rel=1e-9)
    assert from_acc["itae_m_s2"][0] == pytest.approx(np.sum(ds.time.values * n) * dt, rel=1e-9)


def test_metrics_csv_of_many_runs_is_vectorised(tmp_path):
    """20,000 runs' CSV from the accumulators: no per-run Dataset selection (a synthetic
    result; the write must be linear in the runs, so it is timed by its cost only here)."""
    import xarray as xr

    from rotorlab.sim.result import SimulationResult

    n = 20_000
    rng = np.random.default_rng(0)
    data = {f"metric_{k}": (("run",), rng.random(n)) for k in RUN_METRICS}
    data["metric_rmse_x_m"][1][7] = np.nan
    res = SimulationResult(
        dataset=xr.Dataset(data, coords={"run": np.arange(n)}),
        scenario={}, seed=0, versions={}, statuses=(Status.COMPLETE,) * n, messages=("",) * n,
    )  # fmt: skip
    cols = output.per_run_columns(res)
    lines = ["x", *map(",".join, zip(*[output.csv_column(c) for c in cols.values()]))]
    assert len(lines) == n + 1
    cells = lines[8].split(",")
    assert cells[0] == "7" and cells[2] == ""
    assert float(lines[2].split(",")[2]) == data["metric_rmse_x_m"][1][1]


# ------------------------------------------------------------------ silent physics
def test_wind_without_drag_and_late_events_are_warned(tmp_path):
    wind = {
        "kind": "wind",
        "wind_W_m_s": [10.0, 0.0, 0.0],
        "gusts": [{"t1_s": 5.0, "t2_s": 6.0, "v1_m_s": [0, 0, 0], "v2_m_s": [1, 0, 0]}],
    }
    path = scenario_file(tmp_path, disturbance=wind,
                         faults=[{"rotor": 1, "t_s": 3.0, "kind": "lost"}])  # fmt: skip
    res = invoke("run", path, "--out", tmp_path / "o", "--no-plots")
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "o" / "metrics.json").read_text())
    warnings = summary["warnings"]
    assert any("wind cannot act" in w for w in warnings)
    assert any(w.startswith("disturbance.gusts.0") and "never acts" in w for w in warnings)
    assert any(w.startswith("faults.0") and "never acts" in w for w in warnings)
    assert res.output.count("warning:") == 3
    loaded = rl.load_result(tmp_path / "o" / "log.nc")
    assert loaded.warnings == tuple(warnings)
    # with drag the wind acts and no warning is given
    drag = short(disturbance={"kind": "wind", "wind_W_m_s": [1.0, 0.0, 0.0]},
                 **{"vehicle.body_drag_N_s2_m2": [0.01, 0.01, 0.01]})  # fmt: skip
    assert rl.simulate(drag).warnings == ()


def test_fault_on_a_missing_rotor_is_refused():
    with pytest.raises(ScenarioError, match=r"faults.0.rotor: 7 but the vehicle has 4 rotors"):
        rl.simulate(short(faults=[{"rotor": 7, "t_s": 1.0, "kind": "lost"}]))


# ------------------------------------------------------------------ rules and reports
def test_lpid_rule_keeps_each_loop_within_its_sample_rate():
    from rotorlab.control.decoupled_pid import DecoupledPIDSpec, bandwidths

    v = rl.load_vehicle("aboudonia")  # no motor lag
    assert max(v.motor_tau_s) == 0.0
    w_att, w_pos = bandwidths(DecoupledPIDSpec(), v, inner_hz=1000.0, outer_hz=1000.0)
    assert w_att == pytest.approx(2 * math.pi * 1000.0 / 60.0)  # crossover 3ω = 2π f/20
    assert w_pos == pytest.approx(w_att / 5.0)
    w_att, w_pos = bandwidths(DecoupledPIDSpec(), v, inner_hz=1000.0, outer_hz=50.0)
    assert w_pos == pytest.approx(2 * math.pi * 50.0 / 60.0)
    lagged = v.replace(motor_tau_s=[0.05] * 4)
    assert bandwidths(DecoupledPIDSpec(), lagged, 1000.0, 100.0)[0] == pytest.approx(5.0)
    # and each attitude loop within its rotors' torque room: 3 J ω² · 5° = τ_max at hover
    # (S3's vehicle: 4 rotors at 5.52 N hover, 0…15 N, arm 0.2 m, c = d/b = 0.0251 m)
    from rotorlab.control.decoupled_pid import loop_bandwidths

    w = loop_bandwidths(DecoupledPIDSpec(), v, 1000.0, 1000.0)
    f_h = v.mass_kg * v.gravity_m_s2 / 4
    tau_yaw = 4 * abs(v.rotor_c_m[0]) * f_h
    assert w["yaw"] == pytest.approx(math.sqrt(tau_yaw / (3 * v.J[2, 2] * math.radians(5))))
    assert w["yaw"] < w["roll"] < 2 * math.pi * 1000.0 / 60.0
    assert w["x"] == pytest.approx(min(w["roll"], w["pitch"]) / 5.0)


@pytest.mark.slow
def test_lpid_default_rule_flies_the_s3_vehicle_without_a_motor_lag():
    """The case that tumbled under the former rule (ω_att 314 rad/s at 1 kHz)."""
    scn = load_scenario("aboudonia-s1")
    case = next(c for c in scn.cases if c.name == "rigid-body")
    run = scn.run_of(case, scn.variants[0]).with_changes(
        duration_s=40.0, **{"controller.kind": "lpid"}, faults=[]
    )
    res = rl.simulate(run)
    assert res.ok, res.message
    rpy = res.dataset.rpy.values[0]
    assert np.degrees(np.abs(rpy[:, :2])).max() < 30.0
    assert res.dataset.metric_rmse_position_m.item() < 0.5


def test_comparison_tables_render_as_markdown():
    import re

    from rotorlab.experiments.comparison import TABLE_KEYS, markdown_table

    rows = [{"case": "a", "variant": "b|c", "window_s": "0-1", "status": "complete",
             **{k: 1.0 for k, _ in TABLE_KEYS}}]  # fmt: skip
    lines = markdown_table(rows).splitlines()

    def cells(line):  # GitHub's rule: cells split on pipes not preceded by a backslash
        return re.split(r"(?<!\\)\|", line.strip())[1:-1]

    n = 3 + len(TABLE_KEYS) + 1
    assert [len(cells(ln)) for ln in lines] == [n, n, n]
    assert "max \\|eψ\\| [°]" in lines[0] and "b\\|c" in lines[2]


def test_thrust_figure_tells_the_rotors_apart():
    from rotorlab.viz.plots import rotor_style, thrust_figure

    res = rl.simulate(short())
    fig = thrust_figure(res)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 4
    styles = {(rotor_style(i)["color"], rotor_style(i)["ls"], rotor_style(i)["marker"])
              for i in range(8)}  # fmt: skip
    assert len(styles) == 8
    labels = [ln.get_label() for ax in panels for ln in ax.get_lines()]
    assert {f"rotor {i} delivered" for i in range(1, 5)} <= set(labels)
    assert fig.legends and all(not ax.get_legend() for ax in panels)  # legend below the axes


def test_scenario_docs_are_readable():
    """Every key has a meaning, types are words (no Python reprs), choices and bounds shown."""
    from pathlib import Path

    from rotorlab.experiments.schema_doc import undocumented

    assert undocumented() == []
    doc = (Path(__file__).parents[1] / "docs" / "scenarios.md").read_text()
    for raw in ("FieldInfo", "typing.", "Annotated", "NoneType", "<class"):
        assert raw not in doc, raw
    assert "| `plant.integrator` | one of `rk4`, `euler`, `dop853` |" in doc
    assert "| `duration_s` | number | required | > 0, ≤ 1e6 |" in doc
    assert "| `vehicle.thrust_min_N` | number or list | `0.0` for every rotor |" in doc
    assert "`ramp` rises from 0 to A over P seconds" in doc


def test_reference_names_match_the_vector():
    from rotorlab.conventions import REFERENCE
    from rotorlab.references import REF_SIZE

    assert len(REFERENCE) == REF_SIZE == 18
