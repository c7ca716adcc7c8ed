"""The built-in reproductions (comparisons of cases × variants) and the comparison machinery.

S3's two scenarios run at full length (a 100 s flight at 1 kHz takes well under a second once
compiled; scenario 2 compiles its own turbulence loop and sits in the slow suite); the S0 and S2
comparisons run shortened. Assertions are the documents' qualitative claims turned into
measured bounds.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from click.testing import CliRunner

import rotorlab as rl
from rotorlab.cli import main
from rotorlab.experiments.comparison import comparison_rows, run_comparison, write_comparison
from rotorlab.experiments.scenario import ScenarioError, scenario_from_dict
from rotorlab.viz.comparison_plots import comparison_figures


def rows_by(rows, variant, window=None, case=None):
    out = [
        r for r in rows
        if r["variant"] == variant and (window is None or r["window_s"] == window)
        and (case is None or r["case"] == case)
    ]  # fmt: skip
    assert len(out) == 1, (variant, window, case)
    return out[0]


def s1_case(case: str):
    scn = rl.load_scenario("aboudonia-s1")
    return scn.with_changes(cases=[c.model_dump() for c in scn.cases if c.name == case])


@pytest.fixture(scope="module")
def s1(tmp_path_factory):
    scn = s1_case("literal")  # the rigid-body case compiles its own loops: slow suite
    recs = run_comparison(scn)
    out = tmp_path_factory.mktemp("s1")
    files = write_comparison(scn, recs, out, figures=comparison_figures(scn, recs, out))
    return scn, recs, comparison_rows(scn, recs), out, files


def test_s1_writes_the_folder(s1):
    scn, recs, _rows, out, files = s1
    names = {p.name for p in files}
    assert {"comparison.csv", "comparison.md", "report.md", "literal-position.png",
            "literal-attitude.png", "literal-actuators.png",
            "literal-disturbance.png"} <= names  # fmt: skip
    with (out / "comparison.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(scn.cases) * len(scn.variants) * len(scn.report.windows_s) == 12
    report = (out / "report.md").read_text()
    for a in scn.report.assumptions:
        assert a in report
    assert "psi_o_deg" in report and "Verdict" in report
    # every row is re-runnable from its own resolved scenario, bit for bit
    again = rl.simulate(rl.load_scenario(out / "runs" / "literal--dob" / "scenario.toml"))
    ref = next(r for r in recs if r.key == "literal--dob").result
    np.testing.assert_array_equal(again.dataset.x.values, ref.dataset.x.values)


def test_s1_reproduces_the_papers_claims(s1):
    """S3, scenario 1 on S3's plant: before the failure all variants track alike; after it
    only the DOB variants keep the position and heading, the failed rotor speeding up to
    about ω_h/√0.6 ≈ 1.29 ω_h without saturating."""
    check_s1_claims(s1[2])


@pytest.mark.slow  # the rigid-body loops with faults compile for ~25 s
def test_s1_claims_hold_on_the_rigid_body():
    scn = s1_case("rigid-body")
    check_s1_claims(comparison_rows(scn, run_comparison(scn)))


def check_s1_claims(rows):
    omega_h = math.sqrt(2.25 * 9.81 / 4 / 2.55e-5)
    for v in ("dob", "no-dob"):
        assert rows_by(rows, v, "0-50")["status"] == "complete"
    before = [rows_by(rows, v, "0-50")["rmse_position_m"] for v in ("dob", "no-dob")]
    assert before[0] == pytest.approx(before[1], rel=0.01)
    dob, nodob = rows_by(rows, "dob", "60-100"), rows_by(rows, "no-dob", "60-100")
    assert dob["rmse_heading_deg"] < 0.1 and nodob["rmse_heading_deg"] > 20.0
    assert nodob["rmse_z_m"] > 2.5 * dob["rmse_z_m"]
    assert dob["saturation_s"] == 0.0
    assert dob["peak_actuator"] == pytest.approx(omega_h / math.sqrt(0.6), rel=0.02)
    assert nodob["peak_actuator"] > dob["peak_actuator"]
    # with full feed-forward and the DOB the tracking error all but vanishes after the fault
    assert rows_by(rows, "dob-ff", "60-100")["rmse_position_m"] < 2e-3


def test_s1_observer_estimate_matches_the_true_terms(s1):
    """d̂ against d of eq. (58) computed from the logs, after the fault (t > 52 s)."""
    from rotorlab.control.feedback_linearization import true_disturbance

    _, recs, _, _, _ = s1
    res = next(r for r in recs if r.key == "literal--dob").result
    ds = res.dataset
    t = ds.time.values
    cs = ds.controller_state.values[0]
    d = true_disturbance(t, ds.y_ctrl.values[0], cs, 2.25, 9.81, math.radians(50))
    # the result carries the same terms next to the estimates (controller_state layout)
    np.testing.assert_array_equal(ds.disturbance_true.values[0, :, 2:13], d)
    sel = t > 52.0
    # d_z2 (thrust loss along z) and d_r (yaw moment of the failed rotor) are constant there;
    # a first-order observer with L_d = 10 follows their slow variation within ~1 %
    for col, name in ((6, "dhat_z2"), (10, "dhat_r")):
        est = ds.controller_state.sel(controller_state_name=name).values[0, sel]
        err = np.max(np.abs(est - d[sel, col]))
        assert err < 0.02 * np.max(np.abs(d[sel, col]))


@pytest.mark.slow  # its own turbulence-enabled loop compiles for ~25 s; the slow CI step runs it
def test_s2_dob_rejects_the_wind():
    scn = rl.load_scenario("aboudonia-s2")
    scn = scn.with_changes(cases=[scn.cases[0].model_dump()])
    rows = comparison_rows(scn, run_comparison(scn))
    for window in ("20-60", "60-100"):
        dob = rows_by(rows, "dob", window)["rmse_position_m"]
        nodob = rows_by(rows, "no-dob", window)["rmse_position_m"]
        assert nodob > 3.0 * dob  # S3 Fig. 5: only the DOB variant follows the trajectory
    # the gust (20–40 s) raises the error of the uncompensated loop (S3: "after ~30 s"), against
    # the same flight in the constant mean wind: same seed, so the same turbulence (the windows
    # before the gust agree exactly). Measured ×1.28–1.39 over seeds 0–5 with both the
    # Box–Muller and the ziggurat normals; the old test's comparison with the 0–20 s window of
    # one flight (×1.5) held for 7 of those 12 turbulence draws only
    mean_wind = {"t1_s": 20.0, "t2_s": 40.0, "v1_m_s": [-10.0, -10.0, -5.0],
                 "v2_m_s": [-10.0, -10.0, -5.0]}  # fmt: skip
    calm = scn.with_changes(
        variants=[v.model_dump() for v in scn.variants if v.name == "no-dob"],
        **{"disturbance.gusts": [mean_wind]},
    )
    calm_rows = comparison_rows(calm, run_comparison(calm))
    before = [rows_by(r, "no-dob", "0-20")["rmse_position_m"] for r in (rows, calm_rows)]
    assert before[0] == before[1]
    assert (
        rows_by(rows, "no-dob", "20-60")["rmse_position_m"]
        > 1.2 * rows_by(calm_rows, "no-dob", "20-60")["rmse_position_m"]
    )


def test_malkow_comparison_shortened(tmp_path):
    scn = rl.load_scenario("malkow-lpid-vs-nlpid").with_changes(duration_s=8.0)
    recs = run_comparison(scn)
    files = write_comparison(scn, recs, tmp_path)
    rows = comparison_rows(scn, recs)
    assert len(rows) == 3 * 7
    for case in ("helix", "figure-eight", "step-and-climb"):
        lpid = rows_by(rows, "lpid", case=case)
        assert lpid["status"] == "complete"
        for key in ("ise_m2_s", "iae_m_s", "itae_m_s2", "rmse_position_m", "effort_N2_s"):
            assert np.isfinite(lpid[key]) and lpid[key] > 0
        # the nonlinear gains act: the fal NLPID on the position loops flies differently
        assert rows_by(rows, "nlpid-fal-pos", case=case)["itae_m_s2"] != lpid["itae_m_s2"]
    report = (tmp_path / "report.md").read_text()
    assert "ranked by `itae_m_s2`" in report
    assert {p.name for p in files} == {"comparison.csv", "comparison.md", "report.md"}


def test_beuchat_course_shortened():
    scn = rl.load_scenario("beuchat-course").with_changes(
        duration_s=6.0, **{"report.windows_s": [[0.0, 6.0]]}
    )
    rows = comparison_rows(scn, run_comparison(scn))
    assert len(rows) == 3 * 4
    for r in rows:
        assert r["status"] == "complete"
        # the step itself: 0.5 m per axis for 5 of 6 s; a stable loop stays below it
        assert r["rmse_x_m"] < 0.5 and r["max_abs_error_m"] < 1.5


def test_cli_runs_a_comparison(tmp_path):
    src = rl.experiments.scenario.SCENARIO_DIR / "aboudonia-s1.toml"
    text = src.read_text().replace("duration_s = 100.0", "duration_s = 55.0")
    text = text.replace("windows_s = [[0.0, 50.0], [50.0, 100.0], [60.0, 100.0]]",
                        "windows_s = [[0.0, 50.0], [50.0, 55.0]]")  # fmt: skip
    rigid = ('[[cases]]\nname = "rigid-body"\nlabel = "rotorlab\'s rigid body (physically '
             'consistent)"\n[cases.set]\n"plant.model" = "rigid-body"\n')  # fmt: skip
    assert rigid in text
    text = text.replace(rigid, "")  # the literal plant only (its loop is compiled already)
    path = tmp_path / "short.toml"
    path.write_text(text)
    res = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"])
    assert res.exit_code == 0, res.output
    assert "aboudonia-s1: 4 runs" in res.output and "best" in res.output
    assert (tmp_path / "o" / "comparison.md").exists()
    res = CliRunner().invoke(main, ["run", str(path), "--out", str(tmp_path / "p"), "--batch", "3"])
    assert res.exit_code != 0 and "comparison" in res.output


BASE = {
    "duration_s": 1.0,
    "vehicle": {"preset": "crazyflie"},
    "variants": [{"name": "a", "set": {"controller.kind": "cascaded-pid"}}],
}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"variants": [{"name": "a"}, {"name": "a"}]}, "names must be unique"),
        ({"variants": [{"name": "bad name!"}]}, "variants.0.name"),
        (
            {"variants": [{"name": "a", "set": {"controller.kind": "pid"}}]},
            "run a: .*controller.kind",
        ),
        (
            {"variants": [{"name": "a", "set": {"rates.inner_hz": 300.0}}]},
            "run a: .*not an integer",
        ),
        ({"report": {"windows_s": [[2.0, 1.0]]}}, "t1 = 1 s must be > t0 = 2 s"),
        ({"report": {"windows_s": [[5.0, 6.0]]}}, "after duration_s"),
        ({"report": {"primary_metric": "speed"}}, "primary_metric"),
        ({"cases": [{"name": "c", "set": {"initial.p_W_m": [0, 0]}}]}, "run c/a"),
    ],
)
def test_bad_comparison_inputs(changes, message):
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict({**BASE, **changes})


@pytest.mark.slow  # the LPID on S3's plant compiles its own loop (~25 s)
def test_mixed_comparison_plots_the_disturbance_only_where_the_truth_exists(tmp_path):
    """FL (with its true-disturbance post-processing) next to an LPID (none) with
    report.disturbance_plot = true: runs, and the figure holds the FL run only."""
    base = rl.load_scenario("aboudonia-s1")
    data = base.run_of(base.cases[0], base.variants[1]).model_dump(mode="python")
    data.update(
        duration_s=2.0,
        faults=[],
        variants=[
            {"name": "fl", "set": {}},
            {"name": "lpid", "set": {"controller": {"kind": "lpid"}}},
        ],
        report={"disturbance_plot": True, "windows_s": [[0.0, 2.0]]},
    )
    scn = scenario_from_dict(data)
    recs = run_comparison(scn)
    assert "disturbance_true" in recs[0].result.dataset
    assert "disturbance_true" not in recs[1].result.dataset
    files = comparison_figures(scn, recs, tmp_path)
    fig = [f for f in files if f.name.endswith("-disturbance.png")]
    assert len(fig) == 1 and fig[0].stat().st_size > 0


def test_a_case_longer_than_the_scenario_is_measured_to_its_own_end():
    """Without ``report.windows_s`` each row's window is its own run's whole flight: a case
    that sets a longer ``duration_s`` than the scenario's is measured to its end (it was cut
    at the scenario's duration)."""
    scn = rl.load_scenario("beuchat-step").with_changes(
        duration_s=1.0,
        cases=[{"name": "short", "set": {}}, {"name": "long", "set": {"duration_s": 3.0}}],
    )
    rows = comparison_rows(scn, run_comparison(scn))
    assert [r["window_s"] for r in rows] == ["0-1", "0-3"]
    long, short = rows[1], rows[0]
    assert long["itae_m_s2"] > short["itae_m_s2"]  # the step's error after 1 s counts too
