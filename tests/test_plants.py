"""Physics of the plants (S2 eq. 2.5, 2.8, 2.15) checked against exact results."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import engine_for, integrate
from rotorlab.actuators.allocation import hover_thrusts
from rotorlab.math import euler_from_quat, quat_to_rotmat
from rotorlab.plants import EULER, RIGID_BODY
from rotorlab.plants import rigid_body as rb
from rotorlab.vehicles import load_vehicle, pack_vehicle


@pytest.fixture(scope="module")
def cf():
    return load_vehicle("crazyflie").replace(motor_tau_s=0.0)


@pytest.mark.parametrize("plant", [RIGID_BODY, EULER], ids=["rigid-body", "euler"])
def test_free_fall_is_exact(plant, cf):
    """Zero thrust: p = p0 + v0 t − ½ g t² e_z; RK4 integrates a quadratic exactly."""
    p0, v0 = np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.2, 4.0])
    x0 = plant.make_state(p0, v0, [0.1, -0.2, 0.3], [0.0, 0.0, 0.0])
    t = 2.0
    x = integrate(plant, x0, np.zeros(4), pack_vehicle(cf), t, 1e-3)
    expected = p0 + v0 * t - 0.5 * np.array([0, 0, cf.gravity_m_s2]) * t**2
    # round-off accumulated over 2000 steps of O(1e-16) relative error
    np.testing.assert_allclose(x[0:3], expected, atol=1e-11)
    np.testing.assert_allclose(x[3:6], v0 - np.array([0, 0, cf.gravity_m_s2]) * t, atol=1e-11)


@pytest.mark.parametrize("plant", [RIGID_BODY, EULER], ids=["rigid-body", "euler"])
@pytest.mark.parametrize("yaw", [0.0, 1.2])
def test_hover_trim_residual_is_round_off(plant, cf, yaw):
    vp = pack_vehicle(cf)
    f = hover_thrusts(cf).thrusts_N
    x0 = plant.make_state([0.3, 0.1, 1.0], [0, 0, 0], [0, 0, yaw], [0, 0, 0])
    xdot = engine_for(plant).derivative(
        0.0, np.concatenate([x0, f]), f, np.ones(4), np.zeros(9), vp, plant.n_states
    )
    # ẍ of order g·ε ≈ 1e-15; angular from |τ|/J ≈ 1e-18/1.6e-5
    np.testing.assert_allclose(xdot, 0.0, atol=1e-12)
    assert f.sum() == pytest.approx(cf.weight_N, rel=1e-14)


def _energy_momentum(x, J):
    R = quat_to_rotmat(x[6:10])
    w = x[10:13]
    return 0.5 * w @ J @ w, R @ (J @ w)


def test_torque_free_conservation_and_order(cf):
    """Kinetic energy and world angular momentum are conserved; drift shrinks at O(h⁴)."""
    vp = pack_vehicle(cf)
    J = cf.J
    x0 = RIGID_BODY.make_state([0, 0, 0], [0, 0, 0], [0.2, -0.1, 0.4], [3.0, -5.0, 8.0])
    E0, L0 = _energy_momentum(x0, J)
    drifts = []
    for h in (4e-3, 2e-3, 1e-3):
        x = integrate(RIGID_BODY, x0, np.zeros(4), vp, 2.0, h)
        E, L = _energy_momentum(x, J)
        drifts.append(abs(E - E0) / E0 + np.linalg.norm(L - L0) / np.linalg.norm(L0))
    assert drifts[-1] < 1e-9
    orders = np.log2(np.array(drifts[:-1]) / np.array(drifts[1:]))
    # RK4: expect 4; allow ±0.6 for the pre-asymptotic regime
    assert np.all((orders > 3.4) & (orders < 4.8)), orders


@pytest.mark.parametrize(("axis", "flips"), [(0, False), (1, True), (2, False)])
def test_intermediate_axis_flips(axis, flips):
    """Spin about the intermediate principal axis is unstable (tennis-racket theorem)."""
    v = load_vehicle("dfall-template").replace(
        inertia_kg_m2=[[1e-3, 0, 0], [0, 2e-3, 0], [0, 0, 3e-3]], motor_tau_s=0.0
    )
    w0 = np.full(3, 1e-3)
    w0[axis] = 10.0
    x0 = RIGID_BODY.make_state([0, 0, 0], [0, 0, 0], [0, 0, 0], w0)
    eng = engine_for(RIGID_BODY)
    xf = np.concatenate([x0, np.zeros(4)])
    vp = pack_vehicle(v)
    ws = [np.zeros(xf.shape[0]) for _ in range(5)]
    w_axis = []
    for k in range(8000):  # 8 s at 1 kHz
        eng.step(k * 1e-3, 1e-3, xf, np.zeros(4), np.ones(4), np.zeros(9), vp, 13, *ws,
                 np.zeros(10))  # fmt: skip
        RIGID_BODY.project(xf)
        w_axis.append(xf[10 + axis])
    w_axis = np.array(w_axis)
    if flips:
        assert w_axis.min() < -9.0  # reversed
    else:
        assert w_axis.min() > 9.9


def test_quaternion_plant_matches_euler_model_away_from_gimbal_lock(cf):
    """Same physics, two attitude representations (S2 eq. 2.15 vs quaternion)."""
    vp = pack_vehicle(cf)
    f = hover_thrusts(cf).thrusts_N * np.array([1.02, 0.99, 1.01, 0.985])
    rpy0, w0 = [0.2, -0.15, 0.7], [0.5, -0.3, 0.8]
    xq = integrate(
        RIGID_BODY, RIGID_BODY.make_state([0, 0, 1], [0.1, 0, 0], rpy0, w0), f, vp, 1.0, 1e-4
    )
    xe = integrate(EULER, EULER.make_state([0, 0, 1], [0.1, 0, 0], rpy0, w0), f, vp, 1.0, 1e-4)
    rpy_q = euler_from_quat(xq[6:10])
    assert abs(rpy_q[1]) < np.radians(80), "test must stay away from gimbal lock"
    # both are O(h⁴) ≈ 1e-16·scale accurate; agreement to 1e-9 shows identical dynamics
    np.testing.assert_allclose(xq[0:6], xe[0:6], atol=1e-9)
    np.testing.assert_allclose(rpy_q, xe[6:9], atol=1e-9)


def test_reversing_spin_flips_only_yaw_torque(cf):
    vp = pack_vehicle(cf)
    rev = pack_vehicle(cf.replace(rotor_c_m=[-c for c in cf.rotor_c_m]))
    f = np.array([0.07, 0.09, 0.08, 0.075, 0, 0, 0, 0, 0.0, 0.0])  # thrusts, Ω, H, Ḣ
    x = RIGID_BODY.make_state([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    a, b = np.zeros(13), np.zeros(13)
    rb.deriv(0.0, x, f, np.zeros(9), vp, a)
    rb.deriv(0.0, x, f, np.zeros(9), rev, b)
    tau_a, tau_b = cf.J @ a[10:13], cf.J @ b[10:13]
    np.testing.assert_allclose(tau_b[:2], tau_a[:2], atol=1e-18)
    np.testing.assert_allclose(tau_b[2], -tau_a[2], rtol=1e-12)
    np.testing.assert_array_equal(a[:10], b[:10])


def test_permuting_rotors_with_geometry_changes_nothing(cf):
    perm = [2, 0, 3, 1]
    pv = cf.replace(
        rotor_x_m=[cf.rotor_x_m[i] for i in perm],
        rotor_y_m=[cf.rotor_y_m[i] for i in perm],
        rotor_c_m=[cf.rotor_c_m[i] for i in perm],
    )
    f = np.array([0.07, 0.09, 0.08, 0.075, 0, 0, 0, 0, 0.0, 0.0])  # thrusts, Ω, H, Ḣ
    x = RIGID_BODY.make_state([0, 0, 0], [0.3, 0, 0], [0.1, 0.2, 0.3], [1, 2, 3])
    a, b = np.zeros(13), np.zeros(13)
    rb.deriv(0.0, x, f, np.zeros(9), pack_vehicle(cf), a)
    rb.deriv(0.0, x, f[[*perm, *(4 + np.array(perm)), 8, 9]], np.zeros(9), pack_vehicle(pv), b)
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


def test_doubling_thrust_doubles_thrust_acceleration(cf):
    """f ∝ Ω² ⇒ doubling the rotor speeds quadruples thrust; the plant is linear in f."""
    vp = pack_vehicle(cf)
    f = np.array([0.07, 0.09, 0.08, 0.075, 0, 0, 0, 0, 0.0, 0.0])  # thrusts, Ω, H, Ḣ
    x = RIGID_BODY.make_state([0, 0, 0], [0, 0, 0], [0.1, 0.2, 0.3], [0, 0, 0])
    a1, a4 = np.zeros(13), np.zeros(13)
    rb.deriv(0.0, x, f, np.zeros(9), vp, a1)
    rb.deriv(0.0, x, 4 * f, np.zeros(9), vp, a4)
    g = np.array([0, 0, -cf.gravity_m_s2])
    np.testing.assert_allclose(a4[3:6] - g, 4 * (a1[3:6] - g), rtol=1e-12)
    np.testing.assert_allclose(a4[10:13], 4 * a1[10:13], rtol=1e-12)


def test_body_drag_opposes_air_relative_velocity(cf):
    """S2 eq. (2.4) in sign-preserving form: drag ∝ −v|v| with v relative to the wind."""
    drag = pack_vehicle(cf.replace(body_drag_N_s2_m2=(0.01, 0.02, 0.03)))
    x = RIGID_BODY.make_state([0, 0, 0], [2.0, -1.0, 0.5], [0, 0, 0], [0, 0, 0])
    a = np.zeros(13)
    rb.deriv(0.0, x, np.zeros(10), np.zeros(9), drag, a)
    m = cf.mass_kg
    expected = np.array([-0.01 * 4.0, 0.02 * 1.0, -0.03 * 0.25]) / m + [0, 0, -cf.gravity_m_s2]
    np.testing.assert_allclose(a[3:6], expected, rtol=1e-12)
    # moving with the wind: no drag
    d = np.zeros(9)
    d[0:3] = [2.0, -1.0, 0.5]
    rb.deriv(0.0, x, np.zeros(10), d, drag, a)
    np.testing.assert_allclose(a[3:6], [0, 0, -cf.gravity_m_s2], atol=1e-15)


def test_zero_disturbance_changes_nothing_bit_for_bit(cf):
    vp = pack_vehicle(cf)
    f = np.array([0.07, 0.09, 0.08, 0.075, 0, 0, 0, 0, 0.0, 0.0])  # thrusts, Ω, H, Ḣ
    x = RIGID_BODY.make_state([0, 0, 0], [2.0, -1.0, 0.5], [0.1, 0, 0], [1, 0, 0])
    a, b = np.zeros(13), np.zeros(13)
    rb.deriv(0.0, x, f, np.zeros(9), vp, a)
    rb.deriv(0.0, x, f, np.full(9, 0.0), vp, b)
    np.testing.assert_array_equal(a, b)
    e = np.zeros(13)
    d = np.zeros(9)
    d[8] = 1e-6
    rb.deriv(0.0, x, f, d, vp, e)
    assert e[12] != a[12]


def test_derivative_without_drag_code_bound_only_without_drag(cf, step_scenario):
    """rigid_body.specialise binds deriv_no_drag only when no run has drag; it gives deriv's
    numbers there (exactly, as Python), and a scenario's loop follows its own vehicle."""
    from rotorlab.experiments import runner

    vp = pack_vehicle(cf)
    f = np.array([0.07, 0.09, 0.08, 0.075, 0, 0, 0, 0, 1e-5, 0.0])
    x = RIGID_BODY.make_state([0.1, 0, 1], [2.0, -1.0, 0.5], [0.1, -0.2, 0.3], [1, -2, 0.5])
    d = np.arange(9, dtype=float) * 0.01
    a, b = np.zeros(13), np.zeros(13)
    rb.deriv.py_func(0.0, x, f, d, vp, a)
    rb.deriv_no_drag.py_func(0.0, x, f, d, vp, b)
    np.testing.assert_array_equal(a, b)
    body = pack_vehicle(cf.replace(body_drag_N_s2_m2=(0.0, 0.0, 1e-3)))
    areas = pack_vehicle(cf.replace(drag_areas_m2=(1e-3, 0.0, 0.0)))
    assert rb.specialise(vp) == {"deriv": rb.deriv_no_drag}
    assert rb.specialise(np.stack([vp, vp])) == {"deriv": rb.deriv_no_drag}
    for other in (body, areas):
        assert rb.specialise(other) == {}
        assert rb.specialise(np.stack([vp, other])) == {}  # one run with drag: the full one
    rb.deriv.py_func(0.0, x, f, d, body, a)
    rb.deriv_no_drag.py_func(0.0, x, f, d, body, b)
    assert not np.array_equal(a, b)  # the drag it leaves out is real: never bound there
    plain = runner.build(step_scenario, batch=1)
    dragged = runner.build(
        step_scenario.with_changes(**{"vehicle.body_drag_N_s2_m2": [0.01, 0.01, 0.02]}), batch=1
    )
    assert plain.bindings.kernel("plant", "deriv") is rb.deriv_no_drag
    assert dragged.bindings.kernel("plant", "deriv") is rb.deriv
    assert plain.structure == dragged.structure  # the same loop structure, other kernels
    assert plain.bindings.key() != dragged.bindings.key()


def test_plants_that_declare_pv_state_copy_p_and_v_into_their_output():
    """``pv_state``: the state starts with p_W, v_W and the output's first six entries are
    those (a world's vehicle paused between ticks gives the interactions just them). Checked
    at random states of every registered plant that declares it; the others are not asked."""
    import rotorlab as rl
    from rotorlab.blocks import BuildContext
    from rotorlab.blocks import plants as registry
    from rotorlab.conventions import MEASUREMENT
    from rotorlab.experiments.scenario import Rates

    vehicle = rl.load_scenario("beuchat-step").vehicle.resolve()
    ctx = BuildContext(vehicle=vehicle, rates=Rates())
    rng = np.random.default_rng(4)
    declared = []
    for kind in registry.kinds():
        block = registry.build(None, ctx, kind=kind)
        if not block.pv_state:
            continue
        declared.append(kind)
        n = len(block.state_names)
        for _ in range(20):
            x = rng.normal(size=n)
            if block.q_WB_slice is not None:
                q = x[block.q_WB_slice[0] : block.q_WB_slice[1]]
                q /= np.linalg.norm(q)
            y = np.zeros(len(block.measurement or MEASUREMENT))
            block.kernels["output"](x, y)
            np.testing.assert_array_equal(y[:6], x[:6])
    assert {"rigid-body", "euler", "aboudonia"} <= set(declared)
