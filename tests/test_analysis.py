"""Trim, linearisation, LQR (S2 ch. 4, App. A; S0 eq. 12–17), LQR flight, linear validity."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
from click.testing import CliRunner

import rotorlab as rl
from helpers import assert_drivers_agree
from rotorlab.analysis import linearize as L
from rotorlab.analysis.lqr import (
    PRESETS,
    LQRError,
    continuous_eigenvalues,
    lqr,
    rate_loop_eigenvalues,
    time_scale_separation,
    zoh,
)
from rotorlab.analysis.trim import trim
from rotorlab.cli import main
from rotorlab.control.cascaded_pid import CascadedPIDGains, resolve_gains
from rotorlab.plants import EULER, RIGID_BODY
from rotorlab.vehicles import load_vehicle, pack_vehicle

PRESET_NAMES = ["crazyflie", "dfall-template", "malkow", "aboudonia", "hexa-x", "octo-x"]
JAC_TOL = 1e-8  # central differences, δ = 1e-6: O(δ²)·|f'''| + ε/δ ≈ 2e-10 relative


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_trim_rotor_speeds(name):
    v = load_vehicle(name)
    t = trim(v)
    if v.rotor_b_N_s2 is None:
        assert t.rotor_speeds_rad_s is None
    else:
        np.testing.assert_allclose(v.rotor_b_N_s2 * t.rotor_speeds_rad_s**2, t.thrusts_N)
    assert set(t.to_dict()) >= {"thrusts_N", "min_margin_N", "rotor_speeds_rad_s"}


@pytest.mark.parametrize("name", ["crazyflie", "hexa-x"])
@pytest.mark.parametrize("yaw", [0.0, 0.7])
@pytest.mark.parametrize("inputs", ["rotors", "actuators"])
def test_numerical_jacobians_equal_s2_analytic(name, yaw, inputs):
    v = load_vehicle(name)
    ana = L.hover_model(v, yaw_rad=yaw, inputs=inputs)
    for plant in (EULER, RIGID_BODY):
        num = L.linearize(v, plant=plant, yaw_rad=yaw, inputs=inputs)
        np.testing.assert_allclose(num.A, ana.A, atol=JAC_TOL * 10)
        np.testing.assert_allclose(num.B, ana.B, atol=JAC_TOL * np.abs(ana.B).max())


def test_s2_hover_structure(crazyflie):
    m = L.hover_model(crazyflie)
    g = crazyflie.gravity_m_s2
    assert m.A[3, 7] == g and m.A[4, 6] == -g  # p̈x = g β, p̈y = −g γ (S2 eq. 4.8)
    np.testing.assert_allclose(m.B[5], 1 / crazyflie.mass_kg)  # corrected row (erratum)
    assert m.controllable


def test_linear_model_linearised_returns_itself():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(5, 5)), rng.normal(size=(5, 2))
    Aj, Bj = L.jacobians(lambda z, u: A @ z + B @ u, rng.normal(size=5), rng.normal(size=2))
    np.testing.assert_allclose(Aj, A, atol=1e-9)
    np.testing.assert_allclose(Bj, B, atol=1e-9)


def test_linear_vs_nonlinear_error_is_second_order(crazyflie):
    """‖f(x0 + δ, u0) − A δ‖ = O(δ²) for the Euler plant (S2 eq. 4.3)."""
    lin = L.linearize(crazyflie, plant=EULER)
    vp = pack_vehicle(crazyflie)
    f0 = rl.hover_thrusts(crazyflie).thrusts_N
    direction = np.array([0.1, -0.2, 0.3, 0.5, 0.1, -0.4, 1.0, -0.7, 0.5, 0.8, -0.6, 0.9])
    errs = []
    for s in (0.04, 0.02, 0.01):
        x = s * direction
        out = np.zeros(12)
        EULER.deriv(0.0, x, np.concatenate([f0, np.zeros(6)]), np.zeros(9), vp, out)
        errs.append(np.linalg.norm(out - lin.A @ x))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.1)


def test_cascaded_and_decoupled_models(crazyflie):
    outer = L.outer_model(crazyflie)
    full = L.hover_model(crazyflie, inputs="actuators")
    np.testing.assert_array_equal(outer.A, full.A[:9, :9])  # S2: A_outer = upper blocks
    np.testing.assert_array_equal(outer.B[6:9, 1:4], np.eye(3))
    inner = L.inner_model(crazyflie)
    np.testing.assert_allclose(inner.B, crazyflie.J_inv)
    dec = L.decoupled_models(crazyflie)
    idx = [0, 3, 7]  # x, ẋ, pitch within the outer state order
    np.testing.assert_array_equal(dec["x"].A, outer.A[np.ix_(idx, idx)])
    idy = [1, 4, 6]
    np.testing.assert_array_equal(dec["y"].A, outer.A[np.ix_(idy, idy)])
    assert dec["z"].B[1, 0] == 1 / crazyflie.mass_kg
    for m in dec.values():
        assert m.controllable


def test_statespace_conversion_and_names(crazyflie):
    sys = L.outer_model(crazyflie).to_statespace()
    assert isinstance(sys, control.StateSpace)
    assert sys.state_labels[0] == "p_W_x" and sys.input_labels[0] == "f_total"
    d = L.outer_model(crazyflie).to_dict()
    assert set(d) >= {"states", "inputs", "A", "B", "eigenvalues", "controllable"}


def test_malkow_transfer_functions():
    v = load_vehicle("malkow")
    tfs = L.malkow_transfer_functions(v)
    z = tfs["z/du_z"]
    np.testing.assert_allclose(z.num[0][0], [1 / 5.0])
    np.testing.assert_allclose(z.den[0][0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(tfs["roll/u_roll"].num[0][0], [1 / 0.03])
    # the same double integrators as the linear model of S0 eq. (16) for z
    ss = L.decoupled_models(v)["z"].to_statespace()
    tf_z = control.ss2tf(ss)[0, 0]
    np.testing.assert_allclose(
        np.polyval(tf_z.num[0][0], 2j) / np.polyval(tf_z.den[0][0], 2j), (1 / 5.0) / (2j) ** 2
    )


def test_scalar_lqr_closed_form():
    """ẋ = a x + b u, cost q x² + r u²: P = r(a + √(a² + b² q / r))/b², K = b P / r."""
    a, b, q, r = 0.7, 2.0, 3.0, 0.5
    m = L.LinearModel(np.array([[a]]), np.array([[b]]), ("x",), ("u",))
    res = lqr(m, [q], [r])
    P = r * (a + math.sqrt(a * a + b * b * q / r)) / b**2
    assert res.P[0, 0] == pytest.approx(P, rel=1e-12)
    assert res.K[0, 0] == pytest.approx(b * P / r, rel=1e-12)


@pytest.mark.parametrize("preset", list(PRESETS))
def test_course_designs_match_python_control(preset):
    p = PRESETS[preset]
    v = load_vehicle(p["vehicle"])
    model = L.hover_model(v, inputs="actuators") if p["model"] == "full" else L.outer_model(v)
    Q, R = np.diag(p["q"]), np.diag(p["r"])
    res = lqr(model, p["q"], p["r"], rate_hz=p["rate_hz"])
    if p["rate_hz"] is None:
        K, _, _ = control.lqr(model.A, model.B, Q, R)
        assert np.all(res.closed_loop_eigenvalues.real < 0)
    else:
        Ad, Bd = zoh(model.A, model.B, 1 / p["rate_hz"])
        sysd = control.c2d(model.to_statespace(), 1 / p["rate_hz"], "zoh")
        np.testing.assert_allclose(Ad, sysd.A, atol=1e-12)
        np.testing.assert_allclose(Bd, sysd.B, atol=1e-15)
        K, _, _ = control.dlqr(sysd.A, sysd.B, Q, R)
        assert np.all(np.abs(res.closed_loop_eigenvalues) < 1)
    np.testing.assert_allclose(res.K, K, rtol=1e-8, atol=1e-10)
    assert res.riccati_residual < 1e-10


def test_bad_lqr_weights_are_refused(crazyflie):
    m = L.outer_model(crazyflie)
    with pytest.raises(LQRError, match=r"q: 2 weights given, the model has 9 states"):
        lqr(m, [1, 1], [1, 1, 1, 1])
    with pytest.raises(LQRError, match=r"r: R must be positive definite"):
        lqr(m, [1] * 9, [1, 0, 1, 1])


def test_time_scale_separation():
    sep = time_scale_separation([-50.0, -60 + 3j, -60 - 3j], [-1.0, -2.0 + 1j, -2.0 - 1j])
    assert sep["slowest_inner_rad_s"] == 50.0 and sep["fastest_outer_rad_s"] == 2.0
    assert sep["ratio"] == 25.0
    cf = load_vehicle("crazyflie")
    gains = resolve_gains(CascadedPIDGains(), cf, 500.0)
    eig = rate_loop_eigenvalues(cf, gains)
    assert eig.shape == (6,) and np.all(eig.real < 0)
    design = lqr(L.outer_model(cf), [1] * 9, [4, 1, 1, 0.5], rate_hz=200.0)
    s_plane = continuous_eigenvalues(design)
    np.testing.assert_allclose(np.exp(s_plane / 200.0), design.closed_loop_eigenvalues)


@pytest.mark.parametrize(
    "controller",
    [
        {"kind": "lqr-outer", "lqr": {"preset": "crazyflie-outer"}},
        {"kind": "lqr-full", "lqr": {"q": [1, 1, 1, 0, 0, 0, 5, 5, 1, 0, 0, 0],
                                     "r": [5, 50, 50, 25], "design": "continuous"}},
    ],
    ids=["outer", "full"],
)  # fmt: skip
def test_lqr_flies_the_step(step_scenario, controller):
    if controller["kind"] == "lqr-outer":  # its inner loop: the cascaded PID's rate gains
        controller = {**controller, "gains": step_scenario.controller.gains.model_dump()}
    scn = step_scenario.with_changes(duration_s=5.0, controller=controller)
    res = rl.simulate(scn)
    assert res.ok, res.message
    p = res.dataset["p_W"].sel(time=4.9, method="nearest").values[0]
    np.testing.assert_allclose(p, 0.5, atol=0.02)
    assert res.scenario["controller"]["lqr"]["q"]
    py = rl.simulate(scn.with_changes(duration_s=1.0), engine="python")
    cc = rl.simulate(scn.with_changes(duration_s=1.0))
    assert_drivers_agree(cc, py)


def test_lqr_batch(step_scenario):
    gains = step_scenario.controller.gains.model_dump()
    scn = step_scenario.with_changes(
        duration_s=2.0,
        controller={"kind": "lqr-outer", "lqr": {"preset": "crazyflie-outer"}, "gains": gains},
    )
    res = rl.simulate(scn, batch=4)
    assert res.ok and res.n_runs == 4


def test_lqr_scenario_needs_weights(step_scenario):
    from rotorlab.experiments.scenario import ScenarioError

    with pytest.raises(ScenarioError, match=r"needs a \[controller.lqr\] table"):
        step_scenario.with_changes(controller={"kind": "lqr-full"})
    with pytest.raises(ScenarioError, match=r"is a design for the outer model, not for lqr-full"):
        rl.simulate(step_scenario.with_changes(
            controller={"kind": "lqr-full", "lqr": {"preset": "crazyflie-outer"}}
        ))  # fmt: skip


def test_validity_divergence_is_second_order_then_breaks():
    from rotorlab.experiments import validity

    rows, _ = validity.run("crazyflie", kind="position", sizes=(0.05, 0.1, 2.0), duration_s=3.0)
    assert rows[1].max_divergence_m / rows[0].max_divergence_m == pytest.approx(4.0, rel=0.1)
    assert rows[2].relative_divergence > 1.0  # 2 m: saturation, the linear prediction fails
    assert rows[2].saturation_time_s > 0.5
    # each row says whether the linear model holds; a failed prediction is never "holds"
    assert rows[0].verdict == "holds" and rows[2].verdict == "fails"


def test_cli_analysis_json():
    runner = CliRunner()
    out = runner.invoke(main, ["trim", "--vehicle", "aboudonia", "--json"])
    d = json.loads(out.output)
    assert out.exit_code == 0 and len(d["thrusts_N"]) == 4 and d["rotor_speeds_rad_s"][0] > 400
    out = runner.invoke(main, ["linearize", "--vehicle", "crazyflie", "--inputs", "actuators",
                               "--yaw-deg", "30", "--json"])  # fmt: skip
    d = json.loads(out.output)
    assert out.exit_code == 0 and d["inputs"] == ["f_total", "tau_x", "tau_y", "tau_z"]
    assert d["controllable"] is True and len(d["A"]) == 12
    out = runner.invoke(main, ["lqr", "--vehicle", "crazyflie", "--model", "outer",
                               "--q", "1,1,1,0,0,0,1,1,1", "--r", "4,1,1,0.5",
                               "--rate-hz", "200", "--json"])  # fmt: skip
    d = json.loads(out.output)
    assert out.exit_code == 0 and d["rate_hz"] == 200.0 and len(d["K"]) == 4
    assert d["time_scale_separation"]["ratio"] > 0
    out = runner.invoke(main, ["lqr", "--preset", "template-full", "--json"])
    assert out.exit_code == 0 and json.loads(out.output)["rate_hz"] is None
    out = runner.invoke(main, ["lqr", "--vehicle", "crazyflie", "--model", "full",
                               "--q", "1,2", "--r", "1"])  # fmt: skip
    assert out.exit_code == 2 and "q: 2 weights given" in out.output
    out = runner.invoke(main, ["trim", "--vehicle", "nope"])
    assert out.exit_code == 2 and out.output.startswith("error: unknown vehicle preset")
