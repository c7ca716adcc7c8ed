"""Sensors (S2 noise levels, own rates) and S2's steady-state point-mass Kalman filter."""

from __future__ import annotations

import control
import numpy as np
import pytest

import rotorlab as rl
from helpers import assert_drivers_agree
from rotorlab.estimation import point_mass_kf
from rotorlab.experiments.scenario import ScenarioError


def test_kalman_gain_is_the_discrete_riccati_solution():
    kf = point_mass_kf(1 / 200, 5.0, 0.005)
    # python-control's dlqe returns the one-step predictor gain L = F K, with K = P Hᵀ (H P Hᵀ
    # + R)⁻¹ the update gain used here; both share the predicted covariance P
    L, P, _ = control.dlqe(kf.F, np.eye(2), np.array([[1.0, 0.0]]), kf.Q, np.array([[kf.R]]))
    np.testing.assert_allclose(kf.F @ kf.gain, np.ravel(L), rtol=1e-9)
    np.testing.assert_allclose(kf.P_pred, P, rtol=1e-9)
    # Riccati residual of the predicted covariance
    H = np.array([[1.0, 0.0]])
    F, Q, R, Pp = kf.F, kf.Q, kf.R, kf.P_pred
    res = F @ (Pp - Pp @ H.T @ H @ Pp / (H @ Pp @ H.T + R)) @ F.T + Q - Pp
    assert np.max(np.abs(res)) < 1e-12 * np.max(np.abs(Pp)) + 1e-18


def test_kalman_bad_noise_refused():
    with pytest.raises(ValueError, match="must all be > 0"):
        point_mass_kf(0.005, 0.0, 0.005)


@pytest.fixture(scope="module")
def noisy(step_scenario):
    scn = step_scenario.with_changes(duration_s=8.0, sensors={"enabled": True})
    return scn, rl.simulate(scn)


def _truth(ds):
    return np.concatenate(
        [ds["p_W"].values[0], ds["v_W"].values[0], ds["rpy"].values[0], ds["w_B"].values[0]],
        axis=1,
    )


def test_estimate_better_than_raw_noise_and_gyro_noise_level(noisy):
    _, res = noisy
    ds = res.dataset
    err = ds["y_ctrl"].values[0] - _truth(ds)
    late = slice(100, None)  # after the filter's start-up
    pos_std = np.std(err[late, 0:3], axis=0)
    assert np.all(pos_std < np.array([0.005, 0.005, 0.010]))  # filtered below the mocap noise
    gyro_std = np.std(err[late, 9:12], axis=0)
    # 700 samples of N(0, (1°/s)²): the std estimate is within ±15 % at 4 standard errors
    np.testing.assert_allclose(gyro_std, np.radians(1.0), rtol=0.15)
    assert res.ok


def test_truth_switch_and_seed_dependence(noisy):
    scn, res = noisy
    truth = rl.simulate(scn.with_changes(**{"sensors.use_estimate": False}))
    ds = truth.dataset
    np.testing.assert_array_equal(ds["y_ctrl"].values[0], _truth(ds))
    other = rl.simulate(scn, seed=5)
    assert not np.array_equal(other.dataset["y_ctrl"].values, res.dataset["y_ctrl"].values)
    again = rl.simulate(scn)
    np.testing.assert_array_equal(again.dataset["x"].values, res.dataset["x"].values)


def test_sensor_noise_independent_of_wind_stream(step_scenario):
    """Turning turbulence on does not change the sensor noise draws (separate streams)."""
    base = step_scenario.with_changes(duration_s=0.5, sensors={"enabled": True})
    windy = base.with_changes(
        disturbance={"dryden": {"w20_m_s": 3.0, "altitude_m": 1.0, "airspeed_m_s": 1.0}}
    )
    a, b = rl.simulate(base), rl.simulate(windy)
    ea = a.dataset["y_ctrl"].values[0, 0, 9:12] - a.dataset["w_B"].values[0, 0]
    eb = b.dataset["y_ctrl"].values[0, 0, 9:12] - b.dataset["w_B"].values[0, 0]
    np.testing.assert_array_equal(ea, eb)


def test_batch_vs_single_and_drivers_with_noise(noisy):
    scn, _ = noisy
    short = scn.with_changes(duration_s=1.0)
    b3 = rl.simulate(short, batch=3, keep_runs=3)
    b5 = rl.simulate(short, batch=5, keep_runs=5)
    np.testing.assert_array_equal(b3.dataset["x"].values, b5.dataset["x"].values[:3])
    py = rl.simulate(short, engine="python")
    assert_drivers_agree(rl.simulate(short), py)


def test_sensor_rate_must_divide_physics_rate(step_scenario):
    with pytest.raises(
        ScenarioError, match=r"sensors.mocap_hz: physics_hz / mocap_hz = 1000 / 300"
    ):
        step_scenario.with_changes(sensors={"enabled": True, "mocap_hz": 300.0})


def test_hover_kf_gain_is_the_discrete_riccati_solution(crazyflie):
    from rotorlab.analysis.linearize import hover_model
    from rotorlab.analysis.lqr import zoh
    from rotorlab.estimation import HOVER_KF_H, hover_kf_noise, steady_state_kf

    lin = hover_model(crazyflie, inputs="actuators")
    Ad, _ = zoh(lin.A, lin.B, 1 / 200)
    Q = hover_kf_noise(1 / 200, 5.0, 50.0)
    R = np.diag([0.005**2] * 2 + [0.01**2] + [np.radians(0.1) ** 2] * 3 + [np.radians(1) ** 2] * 3)
    K, P = steady_state_kf(Ad, HOVER_KF_H, Q, R)
    L, P2, _ = control.dlqe(Ad, np.eye(12), HOVER_KF_H, Q, R)
    np.testing.assert_allclose(Ad @ K, L, rtol=1e-6, atol=1e-9)  # dlqe gives the predictor gain
    np.testing.assert_allclose(P, P2, rtol=1e-6, atol=1e-14)


def test_hover_kf_flies_and_estimates(step_scenario):
    scn = step_scenario.with_changes(
        duration_s=6.0, sensors={"enabled": True, "estimator": "hover-kf"}
    )
    res = rl.simulate(scn)
    assert res.ok
    err = res.dataset["y_ctrl"].values[0] - _truth(res.dataset)
    assert np.all(np.std(err[100:, 0:3], axis=0) < np.array([0.005, 0.005, 0.010]))
    assert np.all(np.std(err[100:, 6:8], axis=0) < np.radians(0.1))  # below the mocap noise
    py = rl.simulate(scn.with_changes(duration_s=0.5), engine="python")
    cc = rl.simulate(scn.with_changes(duration_s=0.5))
    assert_drivers_agree(cc, py)


def test_mocap_delay_lags_the_measurement(step_scenario):
    """Noise-free motion capture, 20 ms delay: the estimate follows the truth 20 ms late."""
    scn = step_scenario.with_changes(
        duration_s=2.0,
        sensors={"enabled": True, "position_noise_m": [0, 0, 0], "angle_noise_deg": [0, 0, 0],
                 "gyro_noise_deg_s": [0, 0, 0], "mocap_delay_s": 0.02},
        **{"rates.log_hz": 200.0},
    )  # fmt: skip
    res = rl.simulate(scn)
    x_true = res.dataset["p_W"].values[0, :, 0]
    x_est = res.dataset["y_ctrl"].values[0, :, 0]
    lag = 4  # 20 ms at the 200 Hz log
    moving = slice(20, 200)
    # near-unit gains without noise: the estimate is the 20 ms old sample, ±5 % of the motion
    shifted = np.abs(x_est[moving] - x_true[moving.start - lag : moving.stop - lag]).max()
    unshifted = np.abs(x_est[moving] - x_true[moving]).max()
    assert shifted < 0.2 * unshifted


def test_bad_sensor_delay(step_scenario):
    with pytest.raises(ScenarioError, match=r"mocap_delay_s = 0.0123 s must be a whole number"):
        step_scenario.with_changes(sensors={"enabled": True, "mocap_delay_s": 0.0123})
    with pytest.raises(ScenarioError, match=r"sensors.estimator: Input should be 'per-axis'"):
        step_scenario.with_changes(sensors={"enabled": True, "estimator": "ekf"})


def test_runs_kept_without_logs_have_the_same_numbers(step_scenario):
    """A batch logs only the runs it keeps (``batch.save_runs``); the others fly with a log of
    one row, and the log rate changes no result: the same metrics, status, times and final
    states as when every run is logged (sensors with the filter on, perturbed vehicles)."""
    scn = step_scenario.with_changes(
        duration_s=1.0, sensors={"enabled": True}, **{"batch.perturb.mass_rel": 0.05}
    )
    full = rl.simulate(scn, batch=6, keep_runs=6).dataset
    assert full.attrs["logged_runs"] == 6
    for keep in (0, 1, 3):
        lean = rl.simulate(scn, batch=6, keep_runs=keep).dataset
        assert lean.attrs["logged_runs"] == keep and lean.sizes["run_logged"] == keep
        for name in [v for v in full.data_vars if "run" in full[v].dims]:
            np.testing.assert_array_equal(lean[name].values, full[name].values, err_msg=name)
        np.testing.assert_array_equal(lean["x"].values, full["x"].values[:keep])
        np.testing.assert_array_equal(lean["y_ctrl"].values, full["y_ctrl"].values[:keep])
