"""S0's decoupled LPID / NLPID: gain families, tuning rule, NLPID ≡ LPID for unit gains."""

from __future__ import annotations

import math

import numpy as np
import pytest

import rotorlab as rl
import rotorlab.experiments.runner
from rotorlab.control import decoupled_pid as dp
from rotorlab.experiments.scenario import ScenarioError, scenario_from_dict
from rotorlab.status import Status


def test_fal_values_and_continuity():
    assert dp.fal(4.0, 0.5, 0.1) == pytest.approx(2.0, rel=1e-15)
    assert dp.fal(-4.0, 0.5, 0.1) == pytest.approx(-2.0, rel=1e-15)
    assert dp.fal(0.05, 0.5, 0.1) == pytest.approx(0.05 / math.sqrt(0.1), rel=1e-15)
    for alpha in (0.25, 0.5, 0.75, 1.5):
        d = 0.07
        inner = d / d ** (1.0 - alpha)  # the linear branch at |e| = δ
        outer = d**alpha  # the power branch at |e| = δ
        assert inner == pytest.approx(outer, rel=1e-14)
        # continuity: both sides of δ approach the same value
        assert dp.fal(d * (1 + 1e-12), alpha, d) == pytest.approx(dp.fal(d, alpha, d), rel=1e-10)
    assert dp.fal(-0.3, 1.0, 0.1) == -0.3 and dp.fal(0.01, 1.0, 0.1) == 0.01  # α = 1: identity


def _nl(**kw):
    return dp.NonlinearGain(**kw).pack()


def test_cosh_and_sech_gains():
    cp = _nl(family="cosh", cosh_omega=(2.0, 0.0, 1.0), cosh_e_max=0.5)
    assert dp.shaped(cp, 0, 0, 1.0, 0.3) == pytest.approx(math.cosh(0.6))
    assert dp.shaped(cp, 0, 0, 1.0, 3.0) == pytest.approx(math.cosh(1.0))  # capped at e_max
    assert dp.shaped(cp, 0, 1, 2.5, 3.0) == 2.5  # ω = 0: unit gain
    cp = _nl(family="sech", sech_a=(1.0, 2.0, 1.0), sech_b=(1.0, 0.5, 0.0), sech_c=(3.0, 3.0, 3.0))
    assert dp.shaped(cp, 0, 0, 1.0, 0.0) == 1.0  # a at e = 0
    assert dp.shaped(cp, 0, 0, 1.0, 50.0) == pytest.approx(2.0)  # a + b for large |e|
    assert dp.shaped(cp, 0, 1, 1.0, 0.2) == pytest.approx(2.0 + 0.5 * (1 - 1 / math.cosh(0.6)))
    assert dp.shaped(_nl(), 0, 2, -0.7, 5.0) == -0.7  # linear family


def test_tuning_rule_places_a_triple_pole():
    v = rl.load_vehicle("malkow").replace(motor_tau_s=[0.02] * 4)
    spec = dp.DecoupledPIDSpec()
    gains = dp.tuning_rule(spec, v, 500.0)
    w_att, w_pos = dp.bandwidths(spec, v, 500.0)
    assert w_att == pytest.approx(12.5) and w_pos == pytest.approx(2.5)
    for name, j, w in (("x", 1.0, w_pos), ("z", 1.0, w_pos), ("roll", 0.03, w_att),
                       ("yaw", 0.03, w_att)):  # fmt: skip
        g = gains[name]
        roots = np.roots([j, g.kd, g.kp, g.ki])  # J s³ + k_d s² + k_p s + k_i
        # a triple root is ill-conditioned: numerical spread ~ ε^(1/3) ≈ 6e-6 relative
        np.testing.assert_allclose(roots.real, -w, rtol=1e-4)
        assert np.max(np.abs(roots.imag)) < 1e-3 * w


def malkow_scenario(**changes):
    base = {
        "duration_s": 8.0,
        "vehicle": {"preset": "malkow", "motor_model": "rotor-speed", "motor_tau_s": 0.02},
        "plant": {"model": "malkow"},
        "rates": {"physics_hz": 1000.0, "inner_hz": 500.0, "outer_hz": 100.0, "log_hz": 100.0},
        "initial": {"p_W_m": [0.0, 0.0, 1.0]},
        "reference": [
            {"kind": "sine", "period_s": 8.0, "xyz_m": [1.0, 0.5, 0.0]},
            {"kind": "constant", "xyz_m": [0.0, 0.0, 1.0], "yaw_deg": 20.0},
            {"kind": "ramp", "period_s": 8.0, "xyz_m": [0.0, 0.0, 1.0]},
        ],
        "controller": {"kind": "lpid"},
    }
    scn = scenario_from_dict(base)
    return scn.with_changes(**changes) if changes else scn


@pytest.mark.parametrize(
    "unit",
    [
        {"family": "fal", "fal_alpha": [1.0, 1.0, 1.0]},
        {"family": "cosh", "cosh_omega": [0.0, 0.0, 0.0]},
        {"family": "sech", "sech_a": [1.0, 1.0, 1.0], "sech_b": [0.0, 0.0, 0.0]},
    ],
)
def test_nlpid_with_unit_gains_is_the_lpid(unit):
    lpid = rl.simulate(malkow_scenario())
    changes = {"controller.kind": "nlpid"}
    for group in ("position", "attitude"):
        for k, v in unit.items():
            changes[f"controller.pid.nonlinear.{group}.{k}"] = v
    nlpid = rl.simulate(malkow_scenario(**changes))
    assert lpid.status == nlpid.status == Status.COMPLETE
    # to round-off: the compiled code fuses multiply-adds (rotorlab._jit.FASTMATH), and the two
    # controllers' code fuses differently (cosh: ~1e-14 over 8 s; fal, sech: no bit)
    np.testing.assert_allclose(lpid.dataset.x.values, nlpid.dataset.x.values, rtol=0, atol=1e-12)


def test_nonlinear_gain_changes_the_flight():
    """The gains act: the default fal on the position loops changes the trajectory."""
    lpid = rl.simulate(malkow_scenario())
    nl = rl.simulate(
        malkow_scenario(
            **{"controller.kind": "nlpid", "controller.pid.nonlinear.position.family": "fal"}
        )
    )
    diff = np.max(np.abs(lpid.dataset.p_W.values - nl.dataset.p_W.values))
    assert diff > 1e-3


def test_lpid_integral_action_removes_a_constant_force_offset():
    """A constant 5 N side force at hover: the I terms drive the x error to zero."""
    scn = malkow_scenario(
        reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, 1.0]}],
        duration_s=20.0,
        **{"disturbance.force_W_N": [5.0, 0.0, 0.0]},
    )
    res = rl.simulate(scn)
    x = res.dataset.p_W.values[0, :, 0]
    assert res.status == Status.COMPLETE
    assert np.max(np.abs(x)) > 0.02  # the force does push the vehicle (peak ≈ 4 cm)
    assert abs(x[-1]) < 2e-3  # triple pole at 2.5 rad/s: e^(-2.5·15) leaves nothing


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"controller.pid.bandwidth_ratio": 0.5}, "bandwidth_ratio"),
        ({"controller.pid.nonlinear.position.family": "tanh"}, "family"),
        ({"controller.pid.nonlinear.position.fal_delta": 0.0}, "fal_delta"),
        ({"controller.pid.x": {"kp": -1.0}}, "controller.pid.x.kp"),
        ({"controller.pid.roll": {"kp": 1.0, "extra": 2}}, "extra"),
        (
            {
                "vehicle.preset": "hexa-x",
                "vehicle.motor_model": "thrust",
                "plant.model": "rigid-body",
            },
            "quadrotors",
        ),
    ],
)
def test_bad_pid_inputs(changes, message):
    with pytest.raises(ScenarioError, match=message):
        rl.experiments.runner.build(malkow_scenario(**changes))
