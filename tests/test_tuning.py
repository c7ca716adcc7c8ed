"""Tuning: objective, samplers, resume after SIGKILL, held-out test, outputs."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rotorlab.experiments.scenario import ScenarioError, TuningSpec, load_scenario
from rotorlab.experiments.tuning import ALL_FAILED, objective, run_tuning
from rotorlab.viz import campaign_plots

optuna = pytest.importorskip("optuna")
ROOT = Path(__file__).resolve().parents[1]

# beuchat-step's loop (shared with the other tests), two variants that differ in a gain
TUNE = """
extends = "beuchat-step"
name = "test-tune"
duration_s = 1.0

[[variants]]
name = "a"
[variants.set]
"controller.gains.k_att_1_s" = 12.0

[[variants]]
name = "b"
[variants.set]
"controller.gains.k_att_1_s" = 8.0

[campaign.dispersions]
"initial.p_W_m" = { dist = "normal", std = 0.05, mode = "offset" }

[tuning]
sampler = "SAMPLER"
trials = 6
batch = 2
train_runs = 2
test_runs = 3
metric = "rmse_position_m"
effort_weight = 10.0

[tuning.parameters]
"controller.gains.kp_xy_1_s2" = { low = 1.0, high = 8.0, log = true }
"controller.gains.kd_xy_1_s" = { low = 1.0, high = 6.0 }
"""


def _file(tmp_path: Path, sampler: str = "tpe", **repl: str) -> Path:
    text = TUNE.replace("SAMPLER", sampler)
    for a, b in repl.items():
        text = text.replace(a, b)
    path = tmp_path / f"tune-{sampler}.toml"
    path.write_text(text)
    return path


def _complete(db: Path) -> int:
    """Finished trials in an Optuna SQLite storage (read directly: fast enough to poll)."""
    import sqlite3

    if not db.is_file():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.1) as con:
            return int(con.execute("SELECT count(*) FROM trials WHERE state = 'COMPLETE'")
                       .fetchone()[0])  # fmt: skip
    except sqlite3.Error:  # the schema may not exist yet
        return 0


def _has_study(db: Path, variant: str) -> bool:
    import sqlite3

    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
        rows = con.execute("SELECT study_name FROM studies").fetchall()
    return (f"test-tune/{variant}",) in rows


def _trials(out: Path) -> list[dict[str, str]]:
    with (out / "trials.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_objective_terms():
    spec = TuningSpec.model_validate({
        "parameters": {"a": {"low": 0, "high": 1}}, "statistic": "median",
        "failure_penalty": 10.0, "effort_weight": 2.0, "saturation_weight": 3.0,
    })  # fmt: skip
    metric = np.array([1.0, 2.0, 3.0, 100.0])
    ok = np.array([True, True, True, False])
    t = objective(spec, metric, ok, np.full(4, 0.5), np.full(4, 0.1))
    assert t.metric_stat == 2.0  # the median of the completed runs; the failed one is out
    assert t.failure_rate == 0.25
    assert t.value == pytest.approx(2.0 + 10.0 * 0.25 + 2.0 * 0.5 + 3.0 * 0.1)
    assert objective(spec, metric, np.zeros(4, bool), metric, metric).value == ALL_FAILED
    with pytest.raises(ValueError, match="log = true needs low > 0"):
        TuningSpec.model_validate({"parameters": {"a": {"low": 0, "high": 1, "log": True}}})
    with pytest.raises(ValueError, match="windowed-only metric"):
        TuningSpec.model_validate({"parameters": {"a": {"low": 0, "high": 1}}, "metric": "x"})


def test_unknown_key_refused_before_anything_flies(tmp_path: Path):
    path = _file(tmp_path, **{'"controller.gains.kd_xy_1_s"': '"controller.gains.nope"'})
    with pytest.raises(ScenarioError, match=r"tuning\.parameters\.controller\.gains\.nope"):
        run_tuning(load_scenario(path), tmp_path / "o")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("sampler", ["tpe", "random", "cmaes", "nsga2"])
def test_each_sampler_tunes_and_writes_its_outputs(sampler: str, tmp_path: Path):
    out = tmp_path / "o"
    o = run_tuning(
        load_scenario(_file(tmp_path, sampler)),
        out,
        plots=campaign_plots if sampler == "tpe" else None,
    )
    assert o.flown == 12 and set(o.best) == {"a", "b"}
    rows = _trials(out)
    assert len(rows) == 12 and all(r["state"] == "complete" for r in rows)
    for v in ("a", "b"):
        vals = [float(r["value"]) for r in rows if r["variant"] == v]
        best = o.report["variants"][v]
        assert best["best_value"] == min(vals)  # the best trial is the minimum of J
        kp = best["best_params"]["controller.gains.kp_xy_1_s2"]
        assert 1.0 <= kp <= 8.0
        assert best["test"][0]["n"] == 3
    best_toml = (out / "best.toml").read_text()
    assert "kp_xy_1_s2" in best_toml
    tuned = load_scenario(out / "tuned-scenario.toml")  # runnable: a held-out campaign
    assert tuned.campaign is not None and tuned.campaign.first_run == 1_000_000
    sets = {v.name: v.set for v in tuned.variants}
    assert sets["a"]["controller.gains.kp_xy_1_s2"] == o.best["a"]["controller.gains.kp_xy_1_s2"]
    if sampler == "tpe":
        assert {"history.png", "report.md"} <= {f.name for f in o.files}
        assert "held-out" in (out / "report.md").read_text()


def test_train_and_test_see_different_runs(tmp_path: Path):
    from rotorlab.experiments.campaign import plan_campaign
    from rotorlab.experiments.tuning_core import TEST_FIRST_RUN, _campaign_view

    scn = load_scenario(_file(tmp_path))
    train = plan_campaign(_campaign_view(scn, runs=2, first_run=0))
    test = plan_campaign(_campaign_view(scn, runs=3, first_run=TEST_FIRST_RUN))
    train_draws = [train.draws(0, r)["initial.p_W_m"] for r in range(2)]
    test_draws = [test.draws(0, r)["initial.p_W_m"] for r in range(3)]
    assert train_draws[0] == [0.0, 0.0, 0.0]  # run 0: the nominal start
    assert not any(d == t for d in train_draws for t in test_draws)
    assert test.run_scenario(0, 0).run_index == TEST_FIRST_RUN


def test_sigkill_then_rerun_continues_and_reaches_the_uninterrupted_best(tmp_path: Path):
    ref_out = tmp_path / "ref"
    path = _file(tmp_path, "tpe", **{"trials = 6": "trials = 10"})
    ref = run_tuning(load_scenario(path), ref_out, plots=None)
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    cmd = [sys.executable, "-m", "rotorlab.cli", "tune", str(path), "--out", str(out),
           "--quiet", "--no-plots"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = out / "study.db"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if _complete(db) >= 3:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the study ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    storage = f"sqlite:///{db}"
    kept: dict[str, list] = {}
    for v in "ab":
        trials = (optuna.load_study(study_name=f"test-tune/{v}", storage=storage).trials
                  if _has_study(db, v) else [])  # fmt: skip
        kept[v] = [t for t in trials if t.state.name == "COMPLETE"]
    n_kept = sum(map(len, kept.values()))
    assert 3 <= n_kept < 20, n_kept  # killed mid-way through the two studies
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "kept from before" in res.stdout
    for v in "ab":
        s = optuna.load_study(study_name=f"test-tune/{v}", storage=storage)
        assert len(s.trials) == 10 and all(t.state.name == "COMPLETE" for t in s.trials)
        for t in kept[v]:  # no finished trial lost or repeated
            assert s.trials[t.number].value == t.value and s.trials[t.number].params == t.params
    # seeded per generation: the interrupted study asked and found what the uninterrupted did
    a, b = _trials(ref_out), _trials(out)
    assert [r["value"] for r in a] == [r["value"] for r in b]
    for v in "ab":
        best = optuna.load_study(study_name=f"test-tune/{v}", storage=storage).best_value
        assert ref.report["variants"][v]["best_value"] == best
    # another tuning into the same folder is refused
    other = _file(tmp_path, "random")
    with pytest.raises(ScenarioError, match="holds a different tuning"):
        run_tuning(load_scenario(other), out)


def test_per_variant_spaces_and_an_untuned_reference(tmp_path: Path):
    text = TUNE.replace("SAMPLER", "random").replace(
        "[tuning.parameters]\n"
        '"controller.gains.kp_xy_1_s2" = { low = 1.0, high = 8.0, log = true }\n'
        '"controller.gains.kd_xy_1_s" = { low = 1.0, high = 6.0 }\n',
        "[tuning.variant_parameters.b]\n"
        '"controller.gains.kp_xy_1_s2" = { low = 1.0, high = 8.0, log = true }\n',
    )
    path = tmp_path / "ref.toml"
    path.write_text(text)
    o = run_tuning(load_scenario(path), tmp_path / "o", plots=None)
    assert o.best["a"] == {} and set(o.best["b"]) == {"controller.gains.kp_xy_1_s2"}
    rows = _trials(tmp_path / "o")
    assert {r["variant"] for r in rows} == {"b"}  # only b has a study
    a = o.report["variants"]["a"]
    assert a["trial"] is None and a["train"]["runs"] == 2  # flown on the same training runs
    assert o.report["variants"]["b"]["best_value"] <= max(float(r["value"]) for r in rows)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[tuning.variant_parameters.b]", "[tuning.variant_parameters.zz]"))
    with pytest.raises(ScenarioError, match=r"variant_parameters\.zz: not a variant"):
        run_tuning(load_scenario(bad), tmp_path / "o2")


@pytest.mark.parametrize(
    "name", ["beuchat-tuned", pytest.param("malkow-tuned", marks=pytest.mark.slow)]
)
def test_builtin_tunings_end_to_end_shortened(name: str, tmp_path: Path):
    """Each built-in from the CLI with 2 trials per variant (full size: docs/tuning.md)."""
    out = tmp_path / name
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    res = subprocess.run([sys.executable, "-m", "rotorlab.cli", "tune", name, "--out", str(out),
                          "--trials", "2", "--quiet", "--no-plots"], env=env,
                         capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 0, res.stderr
    scn = load_scenario(name)
    summary = (out / "report.md").read_text()
    for v in scn.variants:
        assert f"| {v.name} |" in summary
    tuned = load_scenario(out / "tuned-scenario.toml")
    assert tuned.campaign is not None and len(tuned.cases) == len(scn.tuning.test_cases)


def test_fingerprint_of_settings_and_compiled_code_not_trials(tmp_path: Path):
    """More trials continue a study; other compiled code (``Plan.code``) does not."""
    from rotorlab.experiments import tuning_core

    scn = load_scenario(_file(tmp_path))
    assert scn.tuning is not None
    code = ("a" * 16,)
    more = scn.model_copy(update={"tuning": scn.tuning.model_copy(update={"trials": 99})})
    assert tuning_core._fingerprint(more, code) == tuning_core._fingerprint(scn, code)
    assert tuning_core._fingerprint(scn, ("b" * 16,)) != tuning_core._fingerprint(scn, code)
