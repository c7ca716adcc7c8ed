"""Campaigns: dispersions, common random numbers, statistics, the store, resume and Dask."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from rotorlab.blocks import Dispersible
from rotorlab.experiments import statistics as st
from rotorlab.experiments.dispersion import Dispersion, DispersionSpec, check_dispersions
from rotorlab.experiments.scenario import ScenarioError, load_scenario, scenario_from_dict
from rotorlab.viz import campaign_plots

ROOT = Path(__file__).resolve().parents[1]

# A campaign on beuchat-step's loop (compiled once for the session and shared with the other
# tests of that scenario): two variants that differ only in gains, so both use one loop.
CAMPAIGN = """
extends = "beuchat-step"
name = "test-campaign"
duration_s = 1.0

[[variants]]
name = "course"
[variants.set]
"controller.gains.kp_xy_1_s2" = 4.0

[[variants]]
name = "soft"
[variants.set]
"controller.gains.kp_xy_1_s2" = 2.0

[campaign]
runs = 9
chunk_runs = 4
log_hz = 20.0
bootstrap_resamples = 500

[campaign.dispersions]
"vehicle.mass_kg" = { dist = "normal", std = 0.05, mode = "relative" }
"vehicle.motor_tau_s" = { dist = "uniform", low = 0.0, high = 0.03 }
"vehicle.inertia_kg_m2" = { dist = "uniform", low = -0.1, high = 0.1, mode = "relative" }
"initial.p_W_m" = { dist = "normal", std = 0.05, mode = "offset" }
"""


@pytest.fixture
def campaign_file(tmp_path: Path) -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(CAMPAIGN)
    return path


def _decl(**kw: object) -> Dispersible:
    base = {"name": "vehicle.mass_kg", "unit": "kg", "lower": 1e-6, "upper": 1e4}
    return Dispersible(**{**base, **kw})  # type: ignore[arg-type]


def _draws(d: Dispersion, n: int, seed: int = 3) -> np.ndarray:
    return np.array([d.draw(seed, r) for r in range(1, n + 1)], dtype=float)


# --------------------------------------------------------------------------- dispersions
def test_each_distribution_matches_its_law():
    n = 4000
    normal = Dispersion("k", DispersionSpec(dist="normal", mean=1.0, std=0.2), _decl(), 1.0, 4)
    x = _draws(normal, n)
    assert abs(x.mean() - 1.0) < 4 * 0.2 / math.sqrt(n)
    assert abs(x.std(ddof=1) - 0.2) < 0.01
    # a normal whose support crosses the declared bounds is the normal conditioned on them
    tn = Dispersion(
        "k", DispersionSpec(dist="normal", mean=0.0, std=1.0), _decl(lower=0.0, upper=1.0), 0.0, 4
    )
    assert tn.truncated
    y = _draws(tn, n)
    assert y.min() >= 0.0 and y.max() <= 1.0
    law = sps.truncnorm(0.0, 1.0)
    assert sps.kstest(y, law.cdf).pvalue > 1e-3
    u = _draws(
        Dispersion("k", DispersionSpec(dist="uniform", low=2.0, high=3.0), _decl(), 1.0, 4), n
    )
    assert sps.kstest(u, sps.uniform(2.0, 1.0).cdf).pvalue > 1e-3
    lu = _draws(
        Dispersion("k", DispersionSpec(dist="loguniform", low=0.5, high=2.0), _decl(), 1.0, 4), n
    )
    assert sps.kstest(lu, sps.loguniform(0.5, 2.0).cdf).pvalue > 1e-3
    ch = Dispersion(
        "faults.0.rotor",
        DispersionSpec(dist="choice", values=(1, 2, 3), weights=(1, 1, 2)),
        _decl(name="faults.rotor", unit="1", lower=1, upper=6),
        1,
        6,
    )
    picks = [ch.draw(0, r) for r in range(1, n + 1)]
    assert all(isinstance(p, int) for p in picks)
    freq = np.bincount(picks, minlength=4)[1:] / n
    np.testing.assert_allclose(freq, [0.25, 0.25, 0.5], atol=0.03)


def test_modes_per_rotor_and_joint_values():
    nominal = 0.032
    rel = Dispersion(
        "vehicle.mass_kg",
        DispersionSpec(dist="uniform", low=-0.1, high=0.1, mode="relative"),
        _decl(),
        nominal,
        4,
    )
    v = _draws(rel, 500)
    assert v.min() >= 0.9 * nominal - 1e-15 and v.max() <= 1.1 * nominal + 1e-15
    tau = Dispersion(
        "vehicle.motor_tau_s",
        DispersionSpec(dist="uniform", low=0.01, high=0.02),
        _decl(name="vehicle.motor_tau_s", unit="s", lower=0, upper=1, per_rotor=True),
        [0.005] * 6,
        6,
    )
    taus = np.array(tau.draw(0, 1))
    assert taus.shape == (6,) and len(set(taus.tolist())) == 6  # one draw per rotor
    J = [[1.0, 0.1, 0.0], [0.1, 2.0, 0.0], [0.0, 0.0, 3.0]]
    joint = Dispersion(
        "vehicle.inertia_kg_m2",
        DispersionSpec(dist="uniform", low=-0.1, high=0.1, mode="relative"),
        _decl(name="vehicle.inertia_kg_m2", lower=-1e3, upper=1e3, joint=True),
        J,
        4,
    )
    Jd = np.array(joint.draw(0, 1))
    ratio = Jd[np.array(J) != 0] / np.array(J)[np.array(J) != 0]
    np.testing.assert_allclose(ratio, ratio[0])  # one factor: symmetric, still physical
    off = Dispersion(
        "initial.p_W_m",
        DispersionSpec(dist="normal", std=0.1, mode="offset"),
        _decl(name="initial.p_W_m", unit="m", lower=-1e5, upper=1e5),
        [0.0, 0.0, 1.0],
        4,
    )
    p = np.array([off.draw(0, r) for r in range(1, 2001)])
    np.testing.assert_allclose(p.mean(axis=0), [0.0, 0.0, 1.0], atol=0.01)


def test_dispersions_refused_at_the_boundary():
    with pytest.raises(ValueError, match="outside the bounds"):
        Dispersion(
            "vehicle.mass_kg",
            DispersionSpec(dist="uniform", low=-2.0, high=0.1, mode="relative"),
            _decl(),
            1.0,
            4,
        )
    with pytest.raises(ValueError, match="needs low and high"):
        DispersionSpec(dist="uniform", low=1.0)
    with pytest.raises(ValueError, match="low > 0"):
        DispersionSpec(dist="loguniform", low=0.0, high=1.0)
    with pytest.raises(ValueError, match="declares it dispersible"):
        check_dispersions(
            {"vehicle.rotor_x_m": DispersionSpec(dist="normal", std=1.0)},
            [_decl()],
            {"vehicle": {"mass_kg": 1.0}},
            4,
        )
    base = load_scenario("beuchat-step").model_dump(mode="json")
    base.pop("batch")
    # a fault rotor beyond the vehicle's four is refused by the fault block's declaration
    data = {
        **base,
        "faults": [{"rotor": 1, "t_s": 0.5, "kind": "lost"}],
        "variants": [{"name": "a"}],
        "campaign": {
            "runs": 3,
            "dispersions": {"faults.0.rotor": {"dist": "choice", "values": [1, 5]}},
        },
    }
    from rotorlab.experiments.campaign import plan_campaign

    with pytest.raises(ScenarioError, match=r"faults.0.rotor.*outside the bounds \[1, 4\]"):
        plan_campaign(scenario_from_dict(data))
    data["campaign"] = {"runs": 3, "baseline": "zz"}
    with pytest.raises(ScenarioError, match=r"campaign\.baseline"):
        plan_campaign(scenario_from_dict(data))
    data["campaign"] = {"runs": 3, "log_hz": 300.0}
    with pytest.raises(ScenarioError, match=r"campaign\.log_hz"):
        plan_campaign(scenario_from_dict(data))


def test_dispersion_that_can_break_a_run_is_refused(campaign_file: Path):
    from rotorlab.experiments.campaign import plan_campaign

    data = load_scenario(campaign_file).model_dump(mode="json")
    disp = data["campaign"]["dispersions"]
    # an unbounded normal on the inertia reaches a non-physical J at the end of its support
    disp["vehicle.inertia_kg_m2"] = {"dist": "normal", "std": 0.05, "mode": "relative"}
    with pytest.raises(ScenarioError, match=r"inertia_kg_m2: at the end of its support"):
        plan_campaign(scenario_from_dict(data))
    disp["vehicle.inertia_kg_m2"] = {
        "dist": "truncnormal",
        "std": 0.05,
        "low": -0.2,
        "high": 0.2,
        "mode": "relative",
    }
    plan = plan_campaign(scenario_from_dict(data))
    J = np.array([plan.draws(0, r)["vehicle.inertia_kg_m2"] for r in range(1, 200)])
    J0 = np.array(plan.cells[0].nominal["vehicle"]["inertia_kg_m2"])
    scale = J[:, 0, 0] / J0[0, 0]
    assert scale.min() >= 0.8 and scale.max() <= 1.2


def test_common_random_numbers_and_independent_keys(campaign_file: Path):
    from rotorlab.experiments.campaign import plan_campaign

    plan = plan_campaign(load_scenario(campaign_file))
    assert [c.key for c in plan.cells] == ["course", "soft"]
    for run in (1, 5, 8):
        assert plan.draws(0, run) == plan.draws(1, run)  # run i: the same draws in every cell
    assert plan.draws(0, 1) != plan.draws(0, 2)
    # run 0 is the nominal scenario
    nominal = plan.run_scenario(0, 0)
    assert nominal.vehicle.resolve().mass_kg == 0.032 and nominal.run_index == 0
    # adding a dispersion does not change the draws of the others (one stream per key)
    extra = load_scenario(campaign_file).model_dump(mode="json")
    extra["campaign"]["dispersions"]["sensors.gyro_bias_deg_s"] = {"dist": "normal", "std": 1}
    plan2 = plan_campaign(scenario_from_dict(extra))
    for key, value in plan.draws(0, 3).items():
        assert plan2.draws(0, 3)[key] == value
    # the dispersed run is a plain scenario: its vehicle differs, its controller's does not
    s3 = plan.run_scenario(0, 3)
    assert s3.vehicle.resolve().mass_kg == pytest.approx(plan.draws(0, 3)["vehicle.mass_kg"])
    assert s3.design_vehicle is not None and s3.design_vehicle.resolve().mass_kg == 0.032
    assert s3.run_index == 3


def test_fingerprint_covers_the_compiled_code(campaign_file: Path, monkeypatch):
    """A campaign's (and a tuning's) fingerprint changes with the code its loops contain,
    so a resume after an edit of numeric code is refused instead of mixing numbers."""
    from rotorlab.experiments import runner
    from rotorlab.experiments.campaign import plan_campaign
    from rotorlab.sim import engine

    scn = load_scenario(campaign_file)
    plan = plan_campaign(scn)
    loops = {engine.code_digest(runner.build(c.scenario, batch=1).bindings) for c in plan.cells}
    assert plan.code == tuple(sorted(loops)) and all(len(d) == 16 for d in plan.code)
    assert plan_campaign(scn).fingerprint == plan.fingerprint  # the same code: the same one
    monkeypatch.setattr(engine, "code_digest", lambda b: "0" * 16)  # as if a kernel changed
    other = plan_campaign(scn)
    assert other.code == ("0" * 16,) and other.fingerprint != plan.fingerprint


# --------------------------------------------------------------------------- statistics
def test_describe_matches_numpy_and_the_normal_interval():
    rng = np.random.default_rng(0)
    x = rng.normal(2.0, 0.5, 400)
    d = st.describe(np.append(x, np.nan), seed=1, label="a", resamples=4000)
    assert d["n"] == 400  # NaN dropped
    assert d["mean"] == pytest.approx(x.mean())
    assert d["std"] == pytest.approx(x.std(ddof=1))
    assert d["median"] == pytest.approx(np.median(x))
    assert d["p5"] == pytest.approx(np.percentile(x, 5))
    assert d["p95"] == pytest.approx(np.percentile(x, 95))
    assert d["max"] == x.max()
    # the bootstrap interval of the mean ~ the closed form mean ± 1.96 s/√n
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)
    assert d["mean_ci_low"] == pytest.approx(x.mean() - half, abs=0.15 * half)
    assert d["mean_ci_high"] == pytest.approx(x.mean() + half, abs=0.15 * half)
    # the median's interval: the asymptotic form 1.96 √(π/2) σ/√n
    half_m = 1.96 * math.sqrt(math.pi / 2) * 0.5 / math.sqrt(x.size)
    assert d["median_ci_high"] - d["median_ci_low"] == pytest.approx(2 * half_m, rel=0.35)
    # seeded: the same label gives the same interval, another label another one
    again = st.describe(x, seed=1, label="a", resamples=4000)
    assert again["mean_ci_low"] == d["mean_ci_low"]
    other = st.describe(x, seed=1, label="b", resamples=4000)
    assert other["mean_ci_low"] != d["mean_ci_low"]
    assert st.describe(np.array([]), seed=0, label="x")["n"] == 0
    assert st.describe(np.full(5, 3.0), seed=0, label="x")["mean_ci_low"] == 3.0


def test_wilson_failures_and_paired_differences():
    # Wilson's closed form for k = 3 of n = 20 at 95 %
    k, n, z = 3, 20, sps.norm.ppf(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo, hi = st.wilson(k, n)
    assert lo == pytest.approx(centre - half) and hi == pytest.approx(centre + half)
    f = st.failures(["complete"] * 17 + ["diverged", "tumbled", "tumbled"])
    assert f["failures"] == 3 and f["failure_rate"] == 0.15
    assert f["reasons"] == {"diverged": 1, "tumbled": 2}
    rng = np.random.default_rng(1)
    base = rng.normal(1.0, 0.3, 300)
    better = base - 0.1 + rng.normal(0, 0.01, 300)  # paired: lower on nearly every run
    ok = np.ones(300, bool)
    ok[:10] = False
    res = st.paired(better, base, ok, seed=0, label="p", resamples=2000)
    d = (better - base)[10:]
    assert res["pairs"] == 290
    assert res["mean_diff"] == pytest.approx(d.mean())
    assert res["win_rate"] == pytest.approx(np.mean(d < 0))
    half = 1.96 * d.std(ddof=1) / math.sqrt(d.size)
    assert res["mean_diff_ci_low"] == pytest.approx(d.mean() - half, abs=0.2 * half)
    assert res["mean_diff_ci_high"] < 0  # significantly better
    ties = st.paired(base, base, np.ones(300, bool), seed=0, label="t")
    assert ties["win_rate"] == 0.5 and ties["mean_diff"] == 0.0


# --------------------------------------------------------------------------- flying
def test_chunks_do_not_change_numbers_and_worst_run_replays(campaign_file: Path):
    from rotorlab.experiments.campaign import plan_campaign, run_chunk
    from rotorlab.experiments.runner import simulate

    plan = plan_campaign(load_scenario(campaign_file))
    whole = run_chunk(plan, 1, 0, 6)
    parts = [run_chunk(plan, 1, 0, 2), run_chunk(plan, 1, 2, 6)]
    for name, vals in whole.metrics.items():
        joined = np.concatenate([p.metrics[name] for p in parts])
        np.testing.assert_array_equal(joined, vals, err_msg=name)
    np.testing.assert_array_equal(
        np.concatenate([p.position_error for p in parts]), whole.position_error
    )
    # a dispersed run replays on its own (re-runnable worst-run scenario) with equal numbers
    alone = simulate(plan.run_scenario(1, 4))
    for name in ("rmse_position_m", "max_abs_error_x_m", "saturation_time_s"):
        assert float(alone.dataset[f"metric_{name}"].values[0]) == whole.metrics[name][4]
    # the dispersions act: the runs differ, and run 0 is the nominal flight
    assert len(set(whole.metrics["rmse_position_m"].tolist())) == 6
    nominal = simulate(plan.run_scenario(1, 0))
    assert (
        float(nominal.dataset.metric_rmse_position_m.values[0])
        == whole.metrics["rmse_position_m"][0]
    )


def test_chunk_of_runs_with_and_without_drag_flies_each_run_as_alone(campaign_file: Path):
    """Dispersed body drag from a drag-free nominal: run 0 flies the plant without drag code,
    the others with it (rigid_body.specialise); one chunk holds both and every run's numbers
    are those of the run alone, in any chunking."""
    from rotorlab.experiments.campaign import plan_campaign, run_chunk
    from rotorlab.experiments.runner import build, simulate
    from rotorlab.plants import rigid_body as rb

    data = load_scenario(campaign_file).model_dump(mode="json")
    data["campaign"]["dispersions"] = {
        "vehicle.body_drag_N_s2_m2": {"dist": "uniform", "low": 0.0, "high": 0.02},
        "initial.v_W_m_s": {"dist": "normal", "std": 0.5, "mode": "offset"},
    }
    plan = plan_campaign(scenario_from_dict(data))
    kernels = [build(plan.run_scenario(0, r), batch=1).bindings.kernel("plant", "deriv")
               for r in range(4)]  # fmt: skip
    assert kernels == [rb.deriv_no_drag, rb.deriv, rb.deriv, rb.deriv]
    whole = run_chunk(plan, 0, 0, 4)
    parts = [run_chunk(plan, 0, 0, 1), run_chunk(plan, 0, 1, 4)]
    for name, vals in whole.metrics.items():
        np.testing.assert_array_equal(
            np.concatenate([p.metrics[name] for p in parts]), vals, err_msg=name
        )
    np.testing.assert_array_equal(whole.p_W, np.concatenate([p.p_W for p in parts]))
    for r in (0, 2):
        alone = simulate(plan.run_scenario(0, r))
        assert (
            float(alone.dataset["metric_rmse_position_m"].values[0])
            == (whole.metrics["rmse_position_m"][r])
        )
    assert len(set(whole.metrics["rmse_position_m"].tolist())) == 4


def _campaign_cmd(path: Path, out: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "rotorlab.cli",
        "run",
        str(path),
        "--out",
        str(out),
        "--no-plots",
        "--quiet",
        *extra,
    ]


def _zarr(path: Path) -> dict[str, np.ndarray]:
    import xarray as xr

    ds = xr.open_zarr(path, consolidated=False)
    return {k: ds[k].values for k in ds.data_vars}


def _same_results(a: Path, b: Path) -> None:
    for name in ("runs.csv", "statistics.csv", "paired.csv", "statistics.json", "report.md"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    za, zb = _zarr(a / "logs.zarr"), _zarr(b / "logs.zarr")
    for k in za:
        np.testing.assert_array_equal(za[k], zb[k], err_msg=k)


def test_sigkill_then_resume_equals_an_uninterrupted_run(campaign_file: Path, tmp_path: Path):
    from rotorlab.experiments.campaign import run_campaign

    ref = tmp_path / "ref"
    run_campaign(load_scenario(campaign_file), ref, plots=None)
    assert np.isfinite(_zarr(ref / "logs.zarr")["position_error_m"]).all()
    # a second run into the finished folder without --resume is refused, nothing is touched
    before = (ref / "runs.csv").read_bytes()
    with pytest.raises(ScenarioError, match="not empty; add --resume"):
        run_campaign(load_scenario(campaign_file), ref, plots=None)
    assert (ref / "runs.csv").read_bytes() == before
    # kill a campaign process once its first chunk is stored, then resume it
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    # smaller chunks than the reference's: the numbers must not depend on the chunking
    small = campaign_file.with_name("small-chunks.toml")
    small.write_text(CAMPAIGN.replace("chunk_runs = 4", "chunk_runs = 2"))
    proc = subprocess.Popen(
        _campaign_cmd(small, out), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "chunks").is_dir() and list((out / "chunks").glob("*.csv")):
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the campaign ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_chunks = len(list((out / "chunks").glob("*.csv")))
    assert 1 <= n_chunks < 8, n_chunks  # killed mid-campaign
    assert not (out / "runs.csv").exists()
    res = subprocess.run(
        _campaign_cmd(small, out, "--resume"), env=env, capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    assert "kept from before" in res.stdout
    _same_results(ref, out)
    # --resume into a folder of another campaign is refused
    other = campaign_file.with_name("other.toml")
    other.write_text(CAMPAIGN.replace("runs = 9", "runs = 8"))
    res = subprocess.run(
        _campaign_cmd(other, out, "--resume"), env=env, capture_output=True, text=True
    )
    assert res.returncode == 2 and "holds a different campaign" in res.stderr


def test_report_statistics_and_worst_runs(campaign_file: Path, tmp_path: Path):
    from rotorlab.experiments.campaign import run_campaign

    out = tmp_path / "c"
    o = run_campaign(load_scenario(campaign_file), out, plots=campaign_plots)
    names = {f.name for f in o.files}
    assert {
        "runs.csv",
        "statistics.csv",
        "report.md",
        "box.png",
        "ecdf.png",
        "envelope.png",
        "failures.png",
    } <= names
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 9
    stats = json.loads((out / "statistics.json").read_text())
    cell = stats["cells"][0]
    vals = np.array(
        [float(r.split(",")[rows[0].split(",").index("rmse_position_m")]) for r in rows[1:10]]
    )
    assert cell["metrics"]["rmse_position_m"]["mean"] == pytest.approx(vals.mean())
    assert stats["paired"][0]["variant"] == "soft" and stats["paired"][0]["pairs"] == 9
    report = (out / "report.md").read_text()
    assert "## Answer" in report and "vehicle.mass_kg" in report and "## Worst runs" in report
    worst = json.loads((out / "worst" / "course" / "metrics.json").read_text())
    i = int(np.argmax(vals))
    assert worst["metrics"]["rmse_position_m"] == vals[i]


@pytest.mark.skipif(shutil.which("dask") is None, reason="needs dask.distributed's 'dask' CLI")
def test_dask_cluster_gives_the_local_numbers_and_survives_a_lost_worker(
    campaign_file: Path, tmp_path: Path
):
    from rotorlab.experiments.campaign import run_campaign

    local = tmp_path / "local"
    run_campaign(load_scenario(campaign_file), local, plots=None)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    dask = shutil.which("dask")
    assert dask is not None
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        time.sleep(3)
        workers = [
            subprocess.Popen(
                [dask, "worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard"],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for _ in range(2)
        ]
        procs += workers
        from distributed import Client

        with Client(addr, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "dask"
        small = campaign_file.with_name("dask-chunks.toml")  # 8 chunks: work left at the kill
        small.write_text(CAMPAIGN.replace("chunk_runs = 4", "chunk_runs = 2"))
        proc = subprocess.Popen(
            _campaign_cmd(small, out, "--scheduler", addr),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "chunks").is_dir() and list((out / "chunks").glob("*.csv")):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the campaign ended before a worker could be killed"
        workers[0].send_signal(signal.SIGKILL)  # one worker dies mid-campaign
        stdout, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, stderr
        assert f"on {addr}" in stdout
        _same_results(local, out)
        # a tuning's generations on the surviving worker: the same trials as a local tuning
        pytest.importorskip("optuna")
        from rotorlab.experiments.tuning import run_tuning

        tune = campaign_file.with_name("tune.toml")
        tune.write_text(
            CAMPAIGN.split("[campaign]")[0]
            + '[tuning]\nsampler = "random"\ntrials = 4\nbatch = 2\ntest_runs = 2\n'
            '[tuning.parameters]\n"controller.gains.kd_xy_1_s" = { low = 1.0, high = 6.0 }\n'
        )
        here = run_tuning(load_scenario(tune), tmp_path / "tune-local")
        there = run_tuning(load_scenario(tune), tmp_path / "tune-dask", scheduler=addr)
        for v in here.best:
            assert (
                here.report["variants"][v]["best_value"]
                == there.report["variants"][v]["best_value"]
            )
        assert (tmp_path / "tune-local" / "trials.csv").read_text() == (
            tmp_path / "tune-dask" / "trials.csv"
        ).read_text()
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()


# --------------------------------------------------------------------------- around campaigns
def test_extends_merges_tables_and_replaces_arrays(tmp_path: Path):
    f = tmp_path / "child.toml"
    f.write_text(
        'extends = "beuchat-step"\nname = "child"\n[controller.gains]\nkp_xy_1_s2 = 2.5\n'
        '[[reference]]\nkind = "constant"\nxyz_m = [0.0, 0.0, 1.0]\n'
    )
    child = load_scenario(f)
    base = load_scenario("beuchat-step")
    assert child.name == "child" and child.duration_s == base.duration_s
    gains = child.controller.model_dump()["gains"]
    assert gains["kp_xy_1_s2"] == 2.5
    assert gains["kd_xy_1_s"] == base.controller.model_dump()["gains"]["kd_xy_1_s"]  # merged
    assert len(child.reference) == 1 and child.reference[0].kind == "constant"  # replaced
    g = tmp_path / "grandchild.toml"
    g.write_text('extends = "child.toml"\nduration_s = 2.0\n')  # relative to the file
    assert load_scenario(g).controller.model_dump()["gains"]["kp_xy_1_s2"] == 2.5
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "missing.toml"\n')
    with pytest.raises(ScenarioError, match="extends: no scenario file"):
        load_scenario(bad)
    loop = tmp_path / "loop.toml"
    loop.write_text('extends = "loop.toml"\n')
    with pytest.raises(ScenarioError, match="more than 5 levels"):
        load_scenario(loop)


def test_loop_cache_key_covers_exactly_the_code_a_loop_can_contain(tmp_path: Path):
    from rotorlab._jit import loop_digest, module_closure

    files = {
        str(p.relative_to(ROOT / "src"))
        for p in module_closure(["rotorlab.plants.rigid_body", "rotorlab.control.cascaded_pid"])
    }
    assert "rotorlab/plants/rigid_body.py" in files
    assert "rotorlab/math/rotations.py" in files  # imported by rigid_body: inlined into the loop
    assert "rotorlab/vehicles/kernel.py" in files
    for outside in (
        "rotorlab/cli.py",
        "rotorlab/experiments/campaign.py",
        "rotorlab/experiments/runner.py",
        "rotorlab/viz/plots.py",
    ):
        assert outside not in files, outside
    user = tmp_path / "mine.py"
    user.write_text("x = 1\n")
    a = loop_digest("src", ["rotorlab.plants.rigid_body"], [user])
    user.write_text("x = 2\n")
    assert loop_digest("src", ["rotorlab.plants.rigid_body"], [user]) != a  # a user's kernel edit
    assert loop_digest("src2", ["rotorlab.plants.rigid_body"], [user]) != loop_digest(
        "src", ["rotorlab.plants.rigid_body"], [user]
    )


def test_cli_campaign_options_refused_where_they_do_not_apply(campaign_file: Path):
    from click.testing import CliRunner

    from rotorlab.cli import main

    r = CliRunner().invoke(main, ["run", "beuchat-step", "--out", "x", "--runs", "3"])
    assert r.exit_code == 2 and "--runs: applies to campaigns" in r.output
    r = CliRunner().invoke(main, ["run", "beuchat-step", "--out", "x", "--resume"])
    assert r.exit_code == 2 and "--resume: applies to campaigns" in r.output
    r = CliRunner().invoke(main, ["run", str(campaign_file), "--out", "x", "--batch", "3"])
    assert r.exit_code == 2 and "is a campaign" in r.output
    r = CliRunner().invoke(main, ["run", str(campaign_file), "--out", "x", "--runs", "0"])
    assert r.exit_code == 2 and "--runs: must be in [1, 1000000]" in r.output


@pytest.mark.parametrize(
    "name",
    [
        "hexa-fault-campaign",  # one loop: in the default suite
        pytest.param("beuchat-robustness", marks=pytest.mark.slow),  # three loops of its own
        pytest.param("aboudonia-s2-campaign", marks=pytest.mark.slow),  # 100 s flights
        pytest.param("modern-vs-classic", marks=pytest.mark.slow),  # 12 loops with aero
    ],
)
def test_builtin_campaigns_end_to_end_shortened(name: str, tmp_path: Path):
    """Each built-in from the CLI with 4 runs per cell (full size: docs/campaigns.md)."""
    out = tmp_path / name
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "rotorlab.cli",
            "run",
            name,
            "--out",
            str(out),
            "--runs",
            "4",
            "--quiet",
        ],
        env=env,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    stats = json.loads((out / "statistics.json").read_text())
    plan_cells = json.loads((out / "campaign.json").read_text())["cells"]
    assert len(stats["cells"]) == len(plan_cells) and all(c["runs"] == 4 for c in stats["cells"])
    assert (out / "report.md").read_text().count("### Case") >= 1
    for c in plan_cells:
        assert (out / "worst" / c["key"] / "scenario.toml").is_file()


def test_cases_of_their_own_durations_share_the_logs_store(tmp_path: Path):
    """Cases with their own ``duration_s`` (0.5 s and 1.0 s): the Zarr time axis is the
    longest cell's, a shorter cell's samples are NaN after its end (the store was sized by the
    scenario's duration: the longer case failed to write), and each run's metrics are those
    of its own flight."""
    import xarray as xr

    from rotorlab.experiments.campaign import run_campaign

    text = CAMPAIGN.replace("duration_s = 1.0", "duration_s = 0.5") + (
        '\n[[cases]]\nname = "short"\n[cases.set]\nduration_s = 0.5\n'
        '\n[[cases]]\nname = "long"\n[cases.set]\nduration_s = 1.0\n'
    )
    text = text.replace("runs = 9", "runs = 2")
    path = tmp_path / "c.toml"
    path.write_text(text)
    out = tmp_path / "out"
    run_campaign(load_scenario(path), out, plots=None)
    z = xr.open_zarr(out / "logs.zarr", consolidated=False)
    cells = json.loads(z.attrs["cells"])
    assert z.sizes["time"] == 21  # 1.0 s at 20 Hz, both ends
    err = z.position_error_m.values
    short = cells.index("short--course")
    assert np.isnan(err[short, :, 11:]).all() and np.isfinite(err[short, :, :11]).all()
    assert np.isfinite(err[cells.index("long--course")]).all()
    with (out / "runs.csv").open(newline="") as fh:
        stops = {r["cell"]: float(r["stop_time_s"]) for r in csv.DictReader(fh)}
    assert stops["short--course"] == 0.5 and stops["long--course"] == 1.0
