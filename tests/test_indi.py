"""The ``indi`` controller (Smeur, Chu & de Croon 2016) under SE(3)'s outer loop: its filter
against the continuous one, hover, and a step disturbance torque rejected at the angular
acceleration — against SE(3) alone and the cascaded PID, measured."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

import rotorlab as rl
from rotorlab.experiments import builtin_blocks  # noqa: F401  (the kinds in their order)

# isort: split
from rotorlab.control import indi


def test_the_filter_is_the_exact_zoh_of_the_second_order_low_pass():
    """(A_d, B_d) give scipy's zero-order-hold discretisation of ω²/(s² + 2ζωs + ω²), and a
    unit step settles at 1 with its derivative at 0."""
    w, z, dt = 2 * math.pi * 20.0, 0.707, 1 / 500
    ad, bd = indi.filter_matrices(w, z, dt)
    sys = scipy.signal.cont2discrete(
        (np.array([[0, 1], [-w * w, -2 * z * w]]), np.array([[0], [w * w]]), np.eye(2),
         np.zeros((2, 1))), dt, method="zoh")  # fmt: skip
    np.testing.assert_allclose(ad, sys[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(bd, sys[1][:, 0], rtol=1e-12, atol=1e-14)
    x = np.zeros(2)
    for _ in range(500):
        x = ad @ x + bd * 1.0
    np.testing.assert_allclose(x, [1.0, 0.0], atol=1e-9)


def _hover(ctrl, **changes):
    keys = {
        "reference": [{"kind": "constant", "xyz_m": [0.0, 0.0, 1.0]}],
        "duration_s": 3.0,
        "controller": ctrl,
        "initial.p_W_m": [0.0, 0.0, 1.0],
        "rates.log_hz": 1000.0,
        **changes,
    }
    base = rl.load_scenario("beuchat-step").with_changes(**keys)
    res = rl.simulate(base)
    assert res.statuses == (rl.Status.COMPLETE,), res.messages
    return res.dataset


def test_indi_hovers_in_place_and_rejects_a_step_torque():
    """Hover: to round-off. A constant disturbance torque (0.5, 0, 0.2) mN m from t = 0 (a
    step at the start): INDI cancels it at the angular acceleration — its yaw excursion is a
    small fraction of the cascaded PID's (measured 0.0017 vs 0.024 rad) and of SE(3)'s alone,
    and, unlike SE(3) alone (no integral: a steady roll, yaw and position error), it returns
    to the hover point; the roll peak is about the cascaded PID's (its 500 Hz rate
    integrators reject the roll torque as fast: 0.0081 vs 0.0076 rad, measured)."""
    calm = _hover({"kind": "indi"})
    assert np.max(np.abs(calm.p_W.values[0] - [0, 0, 1])) < 1e-9
    torque = {"disturbance": {"kind": "wind", "torque_B_N_m": [5e-4, 0.0, 2e-4]}}
    runs = {k: _hover({"kind": k}, **torque) for k in ("indi", "se3", "cascaded-pid")}
    yaw = {k: float(np.max(np.abs(d.rpy.values[0, :, 2]))) for k, d in runs.items()}
    end = {k: float(np.linalg.norm(d.p_W.values[0, -1] - [0, 0, 1])) for k, d in runs.items()}
    roll = {k: float(np.max(np.abs(d.rpy.values[0, :, 0]))) for k, d in runs.items()}
    assert yaw["indi"] < 0.2 * yaw["cascaded-pid"] and yaw["indi"] < 0.2 * yaw["se3"], yaw
    assert end["indi"] < 1e-3 and end["se3"] > 0.1, end
    assert abs(runs["indi"].rpy.values[0, -1, 2]) < 1e-3 < abs(runs["se3"].rpy.values[0, -1, 2])
    assert roll["indi"] < 1.5 * roll["cascaded-pid"] and roll["indi"] < 0.5 * roll["se3"], roll


def test_indi_refuses_moment_gains_and_flies_a_min_snap_path():
    """Gains in N m (gains_per_inertia = false) are refused naming the key; on the min-snap
    path of the se3 tests INDI tracks to within a few millimetres."""
    from rotorlab.bench import MIN_SNAP_PATH
    from rotorlab.experiments.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="gains_per_inertia: indi's attitude gains"):
        rl.simulate(rl.load_scenario("beuchat-step").with_changes(
            controller={"kind": "indi", "preset": "lee-2010"}, duration_s=0.1))  # fmt: skip
    ds = _hover({"kind": "indi"}, reference=[MIN_SNAP_PATH], duration_s=9.0)
    assert float(ds.metric_rmse_position_m[0]) < 0.01


TORQUE = {"disturbance": {"kind": "wind", "torque_B_N_m": [5e-4, 0.0, 2e-4]}}


def test_measured_rotor_speeds_equal_the_exact_actuator_model_and_keep_a_slow_motor_calm():
    """With the truth measured (sensors off) and the actuator model exact, f̂ = b Ω² from the
    measured speeds is the model's f̂: the same flight up to the difference between the
    model's exact lag e^(−Δt/τ) and RK4's on the rotors (h/τ = 0.2: ~3e-6 of a step's change;
    measured 1.7e-8 m on a 3e-4 m excursion). When the motors are 8× slower than the design
    assumes (τ 40 ms flown, 5 ms designed), the model's f̂ runs ahead of the rotors and the
    loop oscillates (body-rate std 4.2 rad/s after 0.5 s, roll peak 0.16 rad, measured);
    with the measured speeds it stays calm (0.013 rad/s, 0.033 rad). Not a free win: at a
    milder 4× the measured loop's peaks are ~30 % larger than the model's (0.0186 vs 0.0145
    rad roll), the model's loop beginning to ring (0.056 vs 0.0078 rad/s) — stated in
    docs/controllers.md, not asserted."""
    speeds = {"sensors.rotor_speeds": True}
    model = _hover({"kind": "indi"}, **TORQUE)
    meas = _hover({"kind": "indi", "rotor_speeds": "measured"}, **TORQUE, **speeds)
    dp = np.abs(meas.p_W.values - model.p_W.values).max()
    assert 0.0 < dp < 1e-4 * np.abs(model.p_W.values[0] - [0, 0, 1]).max(), dp
    assert np.abs(meas.rpy.values - model.rpy.values).max() < 1e-4 * np.abs(model.rpy.values).max()
    slow = {"vehicle.motor_tau_s": 0.04, "design_vehicle": {"preset": "crazyflie"}}
    wrong = _hover({"kind": "indi"}, **TORQUE, **slow)
    right = _hover({"kind": "indi", "rotor_speeds": "measured"}, **TORQUE, **speeds, **slow)
    ring = {k: float(d.w_B.values[0, 500:, 0].std()) for k, d in
            (("model", wrong), ("measured", right))}  # fmt: skip
    roll = {k: float(np.abs(d.rpy.values[0, :, 0]).max()) for k, d in
            (("model", wrong), ("measured", right))}  # fmt: skip
    assert ring["model"] > 1.0 and ring["measured"] < 0.05, ring
    assert roll["measured"] < 0.3 * roll["model"], roll


def test_rotor_speed_sensor_reads_the_actuators_speeds_with_its_noise():
    """``[sensors] rotor_speeds``: the entries rotor_speed_i are √(f_i/b) of the thrust lag
    (sensors off: the truth), the rotor-speed motor's own state, and with noise σ the
    residual's std is σ (4 rotors × 1,000 gyro samples: within 10 %)."""
    base = {"sensors.rotor_speeds": True, "rates.log_hz": 500.0}
    ds = _hover({"kind": "cascaded-pid"}, **base)
    names = [f"rotor_speed_{i}" for i in range(4)]
    yc = ds.y_ctrl.sel(measurement=names).values[0]
    b = 2.3e-8
    np.testing.assert_allclose(yc[1:], np.sqrt(ds.thrust.values[0, 1:] / b), rtol=1e-12)
    spin = _hover({"kind": "cascaded-pid"}, **base, **{"vehicle.motor_model": "rotor-speed"})
    np.testing.assert_allclose(
        spin.y_ctrl.sel(measurement=names).values[0, 1:], spin.rotor_speed.values[0, 1:],
        rtol=1e-12)  # fmt: skip
    noise = {"sensors.enabled": True, "sensors.use_estimate": False, "duration_s": 2.0,
             "sensors.rotor_speed_noise_rad_s": 50.0, "sensors.gyro_hz": 500.0}  # fmt: skip
    noisy = _hover({"kind": "cascaded-pid"}, **base, **noise)
    truth = np.sqrt(noisy.thrust.values[0, 1:] / b)
    res = noisy.y_ctrl.sel(measurement=names).values[0, 1:] - truth
    assert 45.0 < float(np.std(res)) < 55.0 and abs(float(np.mean(res))) < 5.0


def test_measured_rotor_speeds_are_refused_without_a_sensor_naming_it():
    from rotorlab.experiments.scenario import ScenarioError

    with pytest.raises(
        ScenarioError, match=r"rotor_speeds = \"measured\".*\[sensors\] rotor_speeds"
    ):
        _hover({"kind": "indi", "rotor_speeds": "measured"})
    with pytest.raises(ScenarioError, match="rotor_b_N_s2"):
        _hover({"kind": "cascaded-pid"}, **{"sensors.rotor_speeds": True,
                                            "vehicle.rotor_b_N_s2": None})  # fmt: skip


def test_linear_indi_cancels_a_constant_force_that_se3_and_the_pid_leave_standing():
    """``outer = "indi"`` (INDI on the linear acceleration): a constant force (30, 0, −20) mN
    from t = 0 on the hovering Crazyflie (its weight 0.31 N) is cancelled through the
    filtered acceleration — back at the point to 0.2 mm at 4 s with a 43 mm peak (measured),
    where SE(3)'s outer loop (no integral) settles 0.15 m away and the cascaded PID's slow
    integrators are still 64 mm off at 4 s. A hover without force stays put to round-off."""
    force = {"disturbance": {"kind": "wind", "force_W_N": [0.03, 0.0, -0.02]}, "duration_s": 4.0}
    calm = _hover({"kind": "indi", "outer": "indi"})
    assert np.max(np.abs(calm.p_W.values[0] - [0, 0, 1])) < 1e-9
    err = {}
    for name, ctrl in (("lin", {"kind": "indi", "outer": "indi"}), ("se3", {"kind": "se3"}),
                       ("pid", {"kind": "cascaded-pid"})):  # fmt: skip
        ds = _hover(ctrl, **force)
        e = np.linalg.norm(ds.p_W.values[0] - [0, 0, 1], axis=1)
        err[name] = (float(e.max()), float(e[-1]))
    assert err["lin"][1] < 1e-3 and err["se3"][1] > 0.1 and err["pid"][1] > 0.03, err
    assert err["lin"][0] < 0.3 * err["se3"][0] and err["lin"][0] < 0.75 * err["pid"][0], err


@pytest.mark.slow  # three Hummingbird loops with rotor aerodynamics compile (~1 min)
def test_indi_vs_drag_the_linear_loop_cancels_rotor_drag_and_the_angular_one_does_not():
    """The built-in ``indi-vs-drag`` at 4 m/s (RotorPy's Hummingbird, its rotor drag on, no
    controller models it): INDI on the linear acceleration cuts SE(3)'s RMS error by 71 %
    (0.147 → 0.042 m, measured; asserted > 60 %); INDI on the angular acceleration alone
    changes it by < 3 %; without the aerodynamics SE(3) alone tracks to 4 mm and the linear
    INDI to 63 mm (its 20 Hz filters' lag: asserted worse than SE(3) there)."""
    import copy

    base = rl.load_scenario("indi-vs-drag")
    case = next(c for c in base.cases if c.name == "4ms")
    off = {"vehicle.rotor_drag_kg_rad": 0.0, "vehicle.induced_inflow_kg_rad": 0.0,
           "vehicle.translational_lift_kg_m": 0.0,
           "vehicle.parasitic_drag_kg_m": [0.0, 0.0, 0.0]}  # fmt: skip
    rms = {}
    for var in base.variants:
        for aero, extra in (("on", {}), ("off", off)):
            if var.name == "indi-angular" and aero == "off":
                continue
            ch = {**case.set, **copy.deepcopy(var.set), **extra}
            res = rl.simulate(base.with_changes(cases=[], variants=[], **ch))
            assert res.statuses == (rl.Status.COMPLETE,), (var.name, aero, res.messages)
            rms[var.name, aero] = float(res.dataset.metric_rmse_position_m[0])
    assert rms["indi", "on"] < 0.4 * rms["se3", "on"], rms
    assert abs(rms["indi-angular", "on"] / rms["se3", "on"] - 1.0) < 0.03, rms
    assert rms["se3", "off"] < 0.01 < rms["indi", "off"], rms


def test_indi_under_the_cascaded_pids_outer_loop_keeps_its_step_and_rejects_a_torque():
    """``outer = "cascaded-pid"``: Beuchat's position, attitude and yaw loops (the course
    gains of beuchat-step) with INDI in place of the body-rate PIDs (ν = k (ω_ref − ω), k the
    PID's rate k_p / J_ii). The 1 m step is the cascaded PID's (RMS 0.2843 vs 0.2837 m,
    measured: within 1 %); the torque step's roll and yaw peaks fall 3× and 20× (0.0034 vs
    0.0100 rad, 0.0050 vs 0.101 rad, measured). SE(3)'s keys with it, and its rate gain
    without it, are refused naming the key; a PID table switched to indi keeps its gains,
    ignored with a warning."""
    from rotorlab.experiments.scenario import ScenarioError

    base = rl.load_scenario("beuchat-step")
    gains = base.controller.gains.model_dump(mode="json", exclude_none=True)
    pid = {"kind": "cascaded-pid", "gains": gains}
    both = {"kind": "indi", "outer": "cascaded-pid", "gains": gains}
    step = {}
    for name, c in (("pid", pid), ("indi", both)):
        res = rl.simulate(base.with_changes(controller=c))
        assert res.statuses == (rl.Status.COMPLETE,)
        step[name] = float(res.dataset.metric_rmse_position_m[0])
    assert step["indi"] == pytest.approx(step["pid"], rel=0.01), step
    peaks = {}
    for name, c in (("pid", pid), ("indi", both)):
        rpy = _hover(c, **TORQUE).rpy.values[0]
        peaks[name] = (float(np.abs(rpy[:, 0]).max()), float(np.abs(rpy[:, 2]).max()))
    assert peaks["indi"][0] < 0.5 * peaks["pid"][0] and peaks["indi"][1] < 0.1 * peaks["pid"][1]
    with pytest.raises(ScenarioError, match="k_x: outer = 'cascaded-pid' flies the cascaded"):
        _hover({**both, "k_x": [1.0, 1.0, 1.0]})
    with pytest.raises(ScenarioError, match="rate_gain_1_s: read only with outer = 'cascaded"):
        _hover({"kind": "indi", "rate_gain_1_s": [100.0, 100.0, 10.0]})
    # a PID table switched to indi keeps its gains: said and ignored, not refused
    switched = rl.simulate(base.with_changes(**{"controller.kind": "indi", "duration_s": 0.2}))
    assert any("controller.gains: read only with outer" in w for w in switched.warnings)
