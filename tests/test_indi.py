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
