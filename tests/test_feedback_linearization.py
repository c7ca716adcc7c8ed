"""S3's feedback linearisation with dynamic extension and disturbance observer."""

from __future__ import annotations

import math

import numpy as np
import pytest

import rotorlab as rl
import rotorlab.experiments.runner
from rotorlab.control import feedback_linearization as fl
from rotorlab.experiments.scenario import ScenarioError
from rotorlab.status import Status

M, G = 2.25, 9.81
IX, IY, IZ = 41.3e-3, 42.2e-3, 75.9e-3
PSI_O = math.radians(50.0)


def nominal_f(X: np.ndarray, u: np.ndarray) -> np.ndarray:
    """S3 eq. (24) with zero disturbances, written out independently of the kernels.

    X = [x, y, z, ẋ, ẏ, ż, φ, θ, ψ, p, q, r, U1, U̇1], u = [Ü1, U2, U3, U4].
    """
    ph, th = X[6], X[7]
    p, q, r, U1 = X[9], X[10], X[11], X[12]
    c, s = math.cos(PSI_O), math.sin(PSI_O)
    return np.array([
        X[3], X[4], X[5],
        -math.sin(th) * U1 / M,
        math.sin(ph) * math.cos(th) * U1 / M,
        math.cos(ph) * math.cos(th) * U1 / M - G,
        c * p - s * q, s * p + c * q, r,
        u[1] / IX, u[2] / IY, u[3] / IZ,
        X[13], u[0],
    ])  # fmt: skip


def w_of(X: np.ndarray) -> np.ndarray:
    w = np.empty(14)
    att = fl._attitude_terms(X[:12], math.cos(PSI_O), math.sin(PSI_O))
    fl.transformed_state(X[:12], att, X[12], X[13], M, G, w)
    return w


def ab_of(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.empty(4), np.empty(16)  # β row-major in 16 entries
    c, s = math.cos(PSI_O), math.sin(PSI_O)
    fl.alpha_beta(fl._attitude_terms(X[:12], c, s), X[12], X[13], M, IX, IY, IZ, c, s, a, b)
    return a, b.reshape(4, 4)


def random_states(n: int, seed: int = 1) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        X = rng.normal(size=14)
        X[6:8] = rng.uniform(-0.6, 0.6, 2)  # |φ|, |θ| < 34°
        X[9:12] = rng.uniform(-2, 2, 3)
        X[12] = M * G * rng.uniform(0.5, 1.5)
        X[13] = rng.uniform(-5, 5)
        out.append(X)
    return out


@pytest.mark.parametrize("X", random_states(8))
def test_w_derivative_is_the_chain_with_alpha_beta(X):
    """ẇ = L_f w: w2…w4 are the successive Lie derivatives, and ẇ4 = α_x + β_x u (eq. 36–38)."""
    rng = np.random.default_rng(7)
    u = np.array([rng.normal() * 20, *(rng.normal(size=3) * 0.2)])
    f = nominal_f(X, u)
    eps = 1e-6
    wdot = (w_of(X + eps * f) - w_of(X - eps * f)) / (2 * eps)
    w = w_of(X)
    a, b = ab_of(X)
    pred = np.empty(14)
    for ax in range(3):
        k = 4 * ax
        pred[k : k + 3] = w[k + 1 : k + 4]
        pred[k + 3] = a[ax] + b[ax] @ u
    pred[12] = w[13]
    pred[13] = a[3] + b[3] @ u
    # central difference: O(eps² |f|³) truncation + 1e-16/eps round-off, values O(100)
    np.testing.assert_allclose(wdot, pred, rtol=1e-6, atol=1e-6)


def test_alpha_x_erratum_matters():
    """The printed α_x (U1 instead of U̇1 in the second term) fails the same check."""
    X = random_states(1, seed=3)[0]
    a, _ = ab_of(X)
    qn = math.sin(PSI_O) * X[9] + math.cos(PSI_O) * X[10]
    printed = qn**2 * math.sin(X[7]) * X[12] / M - 2 * qn * math.cos(X[7]) * X[12] / M
    assert abs(printed - a[0]) > 1.0


@pytest.mark.parametrize("X", random_states(5, seed=5))
def test_det_beta(X):
    """|β| = cθ U1² / (m³ I_x I_y I_z), S3 eq. (44)."""
    _, b = ab_of(X)
    expected = math.cos(X[7]) * X[12] ** 2 / (M**3 * IX * IY * IZ)
    assert np.linalg.det(b) == pytest.approx(expected, rel=1e-10)


def test_paper_gains_place_the_poles():
    """k = 625, 500, 150, 20 is (s + 5)⁴; k_ψ = 1, 2 is (s + 1)² (S3 eq. 75)."""
    A, B, _, _ = fl.linear_model()
    K = fl.gain_matrix((625.0, 500.0, 150.0, 20.0), (1.0, 2.0))
    char = np.poly(A - B @ K)
    expected = np.polymul(np.poly([-5.0] * 12), np.poly([-1.0, -1.0]))
    np.testing.assert_allclose(char, expected, rtol=1e-9)
    assert fl.gains_from_poles((-5.0,) * 4) == pytest.approx((625.0, 500.0, 150.0, 20.0))


def test_placed_distinct_poles():
    A, B, _, _ = fl.linear_model()
    kx = fl.gains_from_poles((-1.0, -2.0, -3.0, -4.0))
    kp = fl.gains_from_poles((-0.5, -3.0))
    eig = np.sort(np.linalg.eigvals(A - B @ fl.gain_matrix(kx, kp)).real)
    expected = np.sort([-1.0, -2.0, -3.0, -4.0] * 3 + [-0.5, -3.0])
    np.testing.assert_allclose(eig, expected, atol=1e-8)


def test_compensation_gain_removes_the_dc_effect():
    """With K_d of eq. (72) a constant d leaves the outputs unchanged (the reason for K_d)."""
    A, B, B_d, C = fl.linear_model()
    K = fl.gain_matrix((625.0, 500.0, 150.0, 20.0), (1.0, 2.0))
    Kd = fl.compensation_gain(K)
    Acl_inv = np.linalg.inv(A - B @ K)
    np.testing.assert_allclose(C @ Acl_inv @ (B_d - B @ Kd), 0.0, atol=1e-12)
    # without compensation a constant disturbance does shift the outputs
    assert np.max(np.abs(C @ Acl_inv @ B_d)) > 1e-3
    # by hand for one chain: steady state w3 = −d2, w4 = −d3, so K_d,x = [k2, k3, 1]
    np.testing.assert_allclose(Kd[0, 0:3], [150.0, 20.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(Kd[3, 9:11], [2.0, 1.0], rtol=1e-12)
    # the reference path keeps unit DC gain: y = r with B_r = diag(k0)
    Br = np.diag([625.0, 625.0, 625.0, 1.0])
    np.testing.assert_allclose(-C @ Acl_inv @ B @ Br, np.eye(4), atol=1e-12)


# ------------------------------------------------------------------ closed loop in the engine
def s3_scenario(**changes):
    base = {
        "name": "fl-test",
        "duration_s": 30.0,
        "vehicle": {"preset": "aboudonia", "motor_model": "rotor-speed",
                    "drag_areas_m2": [0.0, 0.0, 0.0]},
        "plant": {"model": "aboudonia"},
        "rates": {"physics_hz": 1000.0, "inner_hz": 1000.0, "outer_hz": 1000.0, "log_hz": 100.0},
        "initial": {"p_W_m": [0.0, 1.0, 5.0], "rpy_deg": [0.0, 0.0, 50.0]},
        "reference": [
            {"kind": "sine", "period_s": 20.0, "xyz_m": [1.0, 0.0, 1.0]},
            {"kind": "sine", "period_s": 20.0, "delay_s": 15.0, "xyz_m": [0.0, 1.0, 0.0]},
            {"kind": "constant", "xyz_m": [0.0, 0.0, 5.0], "yaw_deg": 50.0},
        ],
        "controller": {"kind": "feedback-linearization"},
    }  # fmt: skip
    scn = rl.experiments.scenario.scenario_from_dict(base)
    return scn.with_changes(**changes) if changes else scn


def rms_after(res, t0, axis=0):
    ds = res.dataset
    t = ds.time.values
    e = (ds.p_ref_W - ds.p_W.isel(run_logged=0)).values[:, axis]
    return float(np.sqrt(np.mean(e[t >= t0] ** 2)))


def test_printed_reference_lag_matches_the_linear_closed_loop():
    """As printed (B_r r only) the output is G(s) r with G = k0 / (s⁴ + k3 s³ + … + k0): on a
    unit sine of ω = π/10 the steady RMS error is |1 − G(jω)|/√2 = 0.1765 m (analytic)."""
    res = rl.simulate(s3_scenario())
    assert res.status == Status.COMPLETE
    wj = 1j * math.pi / 10
    G = 625.0 / (wj**4 + 20 * wj**3 + 150 * wj**2 + 500 * wj + 625)
    expected = abs(1 - G) / math.sqrt(2)
    # 1 % covers the ignored dynamics the DOB leaves and the 10 s of sine averaged (not whole)
    for axis in range(3):
        assert rms_after(res, 10.0, axis) == pytest.approx(expected, rel=0.01)


@pytest.mark.slow  # compiles the rigid-body loop with this controller (~30 s)
def test_rigid_body_plant_through_the_s3_view():
    """On rotorlab's quaternion rigid body (x, y of S3 negated, x-y′-z″ attitude) the same
    controller gives the same closed loop: the printed lag to 1 % and tiny errors with full
    feed-forward."""
    wj = 1j * math.pi / 10
    G = 625.0 / (wj**4 + 20 * wj**3 + 150 * wj**2 + 500 * wj + 625)
    res = rl.simulate(s3_scenario(**{"plant.model": "rigid-body"}))
    assert res.status == Status.COMPLETE
    for axis in range(3):
        assert rms_after(res, 10.0, axis) == pytest.approx(abs(1 - G) / math.sqrt(2), rel=0.01)
    ff = rl.simulate(
        s3_scenario(**{"plant.model": "rigid-body", "controller.fl.feedforward": "full"})
    )
    for axis in range(3):
        assert rms_after(ff, 10.0, axis) < 2e-3


def test_s3_view_inverts_the_mirror():
    """S3's eq. (5) holds in the view: ẍ_S3 = −sθ U1/m for the rigid body's thrust axis."""
    from rotorlab.math.rotations import rotmat_from_euler

    rng = np.random.default_rng(4)
    for _ in range(5):
        y = rng.normal(size=12)
        y[6:9] = rng.uniform(-0.7, 0.7, 3)
        r = rng.normal(size=18)
        ys, rs = np.empty(12), np.empty(18)
        fl.s3_view(y, r, ys, rs, np.empty((3, 3)), np.empty(3))
        thrust_axis_W = rotmat_from_euler(y[6:9])[:, 2]  # ẍ_W ∝ R_WB e3
        ph, th = ys[6], ys[7]
        s3_axis = np.array(
            [-math.sin(th), math.sin(ph) * math.cos(th), math.cos(ph) * math.cos(th)]
        )
        np.testing.assert_allclose(s3_axis * [-1, -1, 1], thrust_axis_W, atol=1e-12)
        np.testing.assert_array_equal(ys[[0, 1, 3, 4]], -y[[0, 1, 3, 4]])
        np.testing.assert_array_equal(rs[[0, 1, 15, 16]], -r[[0, 1, 15, 16]])
        assert rs[9] == r[9] and ys[9] == y[9]


def test_full_feedforward_removes_the_lag():
    res = rl.simulate(s3_scenario(**{"controller.fl.feedforward": "full"}))
    assert res.status == Status.COMPLETE
    for axis in range(3):
        assert rms_after(res, 10.0, axis) < 2e-3  # vs 0.18 m as printed


def test_observer_estimates_a_constant_force_and_removes_its_offset():
    """A constant 0.9 N force along x: d̂_x2 → F/m within a few 1/L_d (0.1 s), and the DOB
    removes the steady position offset that the plain state feedback keeps."""
    F = 0.9
    changes = {
        "reference": [{"kind": "constant", "xyz_m": [0.0, 1.0, 5.0], "yaw_deg": 50.0}],
        "disturbance.force_W_N": [F, 0.0, 0.0],
        "duration_s": 10.0,
    }
    with_dob = rl.simulate(s3_scenario(**changes))
    without = rl.simulate(s3_scenario(**changes, **{"controller.fl.dob": False}))
    ds = with_dob.dataset
    cs = ds.controller_state.isel(run_logged=0)
    t = ds.time.values
    dhat = cs.sel(controller_state_name="dhat_x2").values
    # 5 observer time constants: e^-5 = 0.7 % left; the loop's own transients add < 2 %
    assert dhat[np.searchsorted(t, 0.5)] == pytest.approx(F / M, rel=0.03)
    assert dhat[-1] == pytest.approx(F / M, rel=1e-3)
    x_with = float(ds.p_W.isel(run_logged=0).values[-1, 0])
    x_without = float(without.dataset.p_W.isel(run_logged=0).values[-1, 0])
    # without K_d d̂: offset = (k2/k0) F/m = 0.096 m (steady state of the x chain)
    assert x_without == pytest.approx(150.0 / 625.0 * F / M, rel=0.02)
    assert abs(x_with) < 1e-3


def test_guard_stops_at_steep_pitch():
    res = rl.simulate(s3_scenario(**{"initial.rpy_deg": [0.0, 88.0, 50.0]}))
    assert res.status == Status.CONTROLLER_SINGULAR
    assert "singular" in res.messages[0]


def test_guard_stops_when_thrust_collapses():
    """The kernel refuses U1 below min_thrust_ratio · m g instead of dividing by ~0."""
    scn = s3_scenario()
    built = rl.experiments.runner.build(scn).controller
    cs = built.state0.copy()
    cs[fl.CS_U1] = 0.01 * M * G
    y = np.zeros(12)
    y[2], y[8] = 5.0, PSI_O
    r = np.zeros(18)
    assert fl.outer(0.0, y, r, cs, built.params) == int(Status.CONTROLLER_SINGULAR)
    cs[fl.CS_U1] = M * G
    assert fl.outer(0.0, y, r, cs, built.params) == 0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"plant.model": "malkow"}, "needs body rates"),
        ({"controller.fl.observer_gain_1_s": [1.0, 2.0]}, "give 1 or 11 values"),
        ({"controller.fl.k_xyz": [625.0, -1.0, 150.0, 20.0]}, "k_xyz.1"),
        ({"controller.fl.poles_xyz_rad_s": [-1.0, 2.0, -3.0, -4.0]}, "less than 0"),
        ({"controller.fl.min_cos_theta": 1.5}, "min_cos_theta"),
        ({"controller.fl.feedforward": "some"}, "feedforward"),
        ({"vehicle.preset": "hexa-x", "vehicle.motor_model": "thrust"}, "quadrotors"),
    ],
)
def test_bad_fl_inputs(changes, message):
    with pytest.raises(ScenarioError, match=message):
        scn = s3_scenario(**changes)
        rl.experiments.runner.build(scn)
