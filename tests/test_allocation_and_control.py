"""Hover thrusts (S2 eq. 4.1, §4.3.1), allocation, the cascaded PID and its gains."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from rotorlab.actuators.allocation import (
    TrimError,
    allocate,
    allocation_matrix,
    hover_thrusts,
    pack_allocation,
)
from rotorlab.control import cascaded_pid
from rotorlab.experiments.scenario import SCENARIO_DIR
from rotorlab.vehicles import load_vehicle

PRESETS = ["crazyflie", "dfall-template", "malkow", "aboudonia", "hexa-x", "octo-x"]


@pytest.mark.parametrize("name", PRESETS)
def test_hover_thrusts_trim_every_preset(name):
    v = load_vehicle(name)
    h = hover_thrusts(v)
    u = v.M_layout @ h.thrusts_N
    # round-off of a 4×N solve: a few ulps of m g
    np.testing.assert_allclose(u, [v.weight_N, 0, 0, 0], atol=1e-12 * max(1.0, v.weight_N))
    assert h.min_margin_N > 0
    assert h.residual_N < 1e-10 * max(1.0, v.weight_N)


@pytest.mark.parametrize("name", ["hexa-x", "octo-x"])
def test_hover_thrusts_not_pseudo_inverse_and_max_min_margin(name):
    """For N ≥ 5 the choice maximises the smallest margin (S2 §4.3.1 point 2)."""
    v = load_vehicle(name)
    h = hover_thrusts(v)
    # symmetric layouts: all rotors at m g / N, which is the max-min-margin point
    np.testing.assert_allclose(h.thrusts_N, v.weight_N / v.n_rotors, rtol=1e-9)


def test_hover_thrusts_asymmetric_limits_use_margin_not_pinv():
    """A hexa whose rotor 0 has a low limit: the pseudo-inverse overloads it, the LP does not."""
    v = load_vehicle("hexa-x")
    fmax = [3.0, 8.0, 8.0, 8.0, 8.0, 8.0]
    v2 = v.replace(thrust_max_N=fmax)
    h = hover_thrusts(v2)
    pinv = np.linalg.pinv(v2.M_layout) @ np.array([v2.weight_N, 0, 0, 0])
    margins_pinv = np.minimum(pinv, np.array(fmax) - pinv).min()
    assert h.min_margin_N > margins_pinv + 1e-6
    np.testing.assert_allclose(v2.M_layout @ h.thrusts_N, [v2.weight_N, 0, 0, 0], atol=1e-9)


def test_infeasible_trim_says_which_constraint():
    v = load_vehicle("crazyflie").replace(mass_kg=0.1)
    with pytest.raises(TrimError, match=r"total thrust available 0.6388 N is below the weight"):
        hover_thrusts(v)
    weak = load_vehicle("crazyflie").replace(thrust_max_N=[0.1597, 0.1597, 0.1597, 0.05])
    with pytest.raises(
        TrimError, match=r"0.07848 N from rotor 4, outside its limits \[0, 0.05\] N by 0.02848"
    ):
        hover_thrusts(weak)
    hexa = load_vehicle("hexa-x").replace(mass_kg=10.0)
    with pytest.raises(TrimError, match=r"total thrust available 48 N is below the weight"):
        hover_thrusts(hexa)


@pytest.mark.parametrize("name", ["crazyflie", "hexa-x", "octo-x"])
def test_allocation_round_trip(name):
    """M_layout · allocate(u) = u whenever no rotor clips (mixer round trip)."""
    v = load_vehicle(name)
    pk = pack_allocation(v)
    rng = np.random.default_rng(1)
    cmd = np.zeros(v.n_rotors)
    for _ in range(50):
        du = rng.normal(size=4) * np.array([0.05, 0.002, 0.002, 0.0005]) * v.weight_N
        u = np.array([v.weight_N, 0, 0, 0]) + du
        nclip = allocate(*u, pk, 0, cmd)
        if nclip == 0:
            np.testing.assert_allclose(v.M_layout @ cmd, u, atol=1e-12 * v.weight_N)


def test_allocation_clips_and_counts(crazyflie):
    pk = pack_allocation(crazyflie)
    cmd = np.zeros(4)
    nclip = allocate(10.0, 0.0, 0.0, 0.0, pk, 0, cmd)
    assert nclip == 4
    np.testing.assert_array_equal(cmd, 0.1597)
    nclip = allocate(-1.0, 0.0, 0.0, 0.0, pk, 0, cmd)
    assert nclip == 4 and np.all(cmd == 0.0)
    allocate(float("nan"), 0.0, 0.0, 0.0, pk, 0, cmd)
    assert np.all(np.isnan(cmd)), "a NaN demand must reach the engine's NaN check"


def test_allocation_matrix_is_inverse_for_quads(crazyflie):
    np.testing.assert_allclose(
        allocation_matrix(crazyflie) @ crazyflie.M_layout, np.eye(4), atol=1e-12
    )


def test_firmware_gain_conversion_matches_builtin_scenario():
    conv = cascaded_pid.crazyflie_firmware_rate_gains()
    data = tomllib.loads((SCENARIO_DIR / "beuchat-step.toml").read_text())
    gains = data["controller"]["gains"]
    for axis in ("roll_rate", "pitch_rate", "yaw_rate"):
        for key, value in conv[axis].items():
            assert gains[axis][key] == pytest.approx(value, rel=1e-3, abs=1e-12), (axis, key)


def test_firmware_conversion_hand_check():
    """kp 250 cmd/(deg/s) at the hover command ≈ 40925 → 2.587e-3 N m s/rad."""
    c0, c1, c2 = 5.484560e-4, 1.032633e-6, 2.130295e-11
    cmd_h = 40924.7
    assert c0 + c1 * cmd_h + c2 * cmd_h**2 == pytest.approx(0.032 * 9.81 / 4, rel=1e-4)
    k_c = c1 + 2 * c2 * cmd_h
    kp = 250 * (180 / math.pi) * 2 * k_c * 0.046 / math.sqrt(2)
    assert cascaded_pid.crazyflie_firmware_rate_gains()["roll_rate"][
        "kp_N_m_s_rad"
    ] == pytest.approx(kp, rel=1e-4)


def test_default_gain_rule_respects_time_scale_separation():
    """Defaults: slowest inner (rate) pole ≥ 5× the attitude pole (S2 §4.3.2)."""
    for name in PRESETS:
        v = load_vehicle(name)
        g = cascaded_pid.default_gains(v, inner_hz=500.0)
        w_in = g["roll_rate"]["kp_N_m_s_rad"] / v.J[0, 0]
        assert w_in >= 5.0 * g["k_att_1_s"] - 1e-9
        assert g["k_att_1_s"] >= 4.0 * math.sqrt(g["kp_xy_1_s2"]) - 1e-9


def test_outer_loop_rotates_error_into_body_yaw_frame(crazyflie):
    """At yaw 90°, an inertial +y error is a body +x error → positive pitch reference."""
    g = cascaded_pid.CascadedPIDGains(**cascaded_pid.crazyflie_firmware_rate_gains())
    cp = cascaded_pid.pack_cascaded_pid(g, crazyflie, outer_hz=200, inner_hz=500)
    cs = cascaded_pid.initial_state(crazyflie)
    y = np.zeros(12)
    y[8] = math.pi / 2
    r = np.zeros(12)
    r[1] = 0.1
    r[9] = math.pi / 2
    cascaded_pid.outer(0.0, y, r, cs, cp)
    w_ref = cs[cascaded_pid.CS_WREF : cascaded_pid.CS_WREF + 3]
    assert w_ref[1] > 0.0  # pitch up: accelerate along body x = world y
    assert abs(w_ref[0]) < 1e-12 * abs(w_ref[1]) + 1e-15
    assert w_ref[2] == 0.0


def test_inner_integrator_is_clamped(crazyflie):
    g = cascaded_pid.resolve_gains(cascaded_pid.CascadedPIDGains(), crazyflie, 500.0)
    cp = cascaded_pid.pack_cascaded_pid(g, crazyflie, outer_hz=200, inner_hz=500)
    cs = cascaded_pid.initial_state(crazyflie)
    cs[cascaded_pid.CS_WREF] = 10.0  # large persistent rate error
    cmd = np.zeros(4)
    y = np.zeros(12)
    for k in range(5000):
        cascaded_pid.inner(k / 500, y, cs, cp, cmd)
    lim = g.roll_rate.integral_limit_rad  # type: ignore[union-attr]
    assert cs[cascaded_pid.CS_IRATE] == pytest.approx(lim)
