"""Rotor aerodynamics on the rigid body (RotorPy's lumped model), the rotors' acceleration
reaction J_r Ω̇, and the gyroscopic torque doing no work; against hand computations and,
where RotorPy is installed (the CI's slow step), against RotorPy's own ``Multirotor``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import rotorlab as rl
from rotorlab.actuators import motors
from rotorlab.plants import RIGID_BODY
from rotorlab.plants import rigid_body as rb
from rotorlab.vehicles import load_vehicle
from rotorlab.vehicles.kernel import pack_vehicle


def _vehicle(name="rotorpy-hummingbird", **changes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the RotorPy Crazyflie's inertia: a stated warning
        v = load_vehicle(name)
    return v.replace(**changes) if changes else v


def _input(v, omega, hdot=0.0):
    """The plant's input for rotor speeds ``omega``: thrusts b Ω², the speeds, H = 0, Ḣ."""
    n = v.n_rotors
    f = np.zeros(2 * n + 2)
    f[:n] = v.rotor_b_N_s2 * omega**2
    f[n : 2 * n] = omega
    f[2 * n + 1] = hdot
    return f


def _hand_wrench(v, R, vel, wind, w, omega):
    """The lumped model by hand (numpy, loops written out): force and moment in the body
    frame beyond the thrusts' own."""
    vb = R.T @ (vel - wind)
    F, M = np.zeros(3), np.zeros(3)
    for i in range(v.n_rotors):
        r = np.array([v.rotor_x_m[i], v.rotor_y_m[i], 0.0])
        vi = vb + np.cross(w, r)
        lift = v.translational_lift_kg_m * (vi[0] ** 2 + vi[1] ** 2)
        H = -omega[i] * np.array([v.rotor_drag_kg_rad, v.rotor_drag_kg_rad,
                                  v.induced_inflow_kg_rad]) * vi  # fmt: skip
        Fi = H + np.array([0.0, 0.0, lift])
        F += Fi
        M += np.cross(r, Fi) - v.flapping_kg_m_rad * omega[i] * np.cross(vi, [0.0, 0.0, 1.0])
    F += -np.linalg.norm(vb) * np.asarray(v.parasitic_drag_kg_m) * vb
    return F, M


@pytest.mark.parametrize("flap", [0.0, 2e-5])
def test_rotor_aerodynamic_forces_equal_the_formulas_at_sampled_states(flap):
    """deriv_aero's accelerations minus the same state's without aerodynamics equal the
    lumped model by hand (translational lift, rotor drag and induced inflow, flapping,
    parasitic drag) at random attitudes, velocities, winds, rates and rotor speeds;
    compiled and in Python."""
    v = _vehicle(flapping_kg_m_rad=flap)
    off = v.replace(rotor_drag_kg_rad=0.0, induced_inflow_kg_rad=0.0,
                    translational_lift_kg_m=0.0, flapping_kg_m_rad=0.0,
                    parasitic_drag_kg_m=(0.0, 0.0, 0.0))  # fmt: skip
    vp, vp0 = pack_vehicle(v), pack_vehicle(off)
    assert rb.specialise(vp)["deriv"] is rb.deriv_aero
    assert rb.specialise(vp0)["deriv"] is rb.deriv_no_drag
    J = v.J
    rng = np.random.default_rng(2)
    for _ in range(25):
        R = Rotation.random(random_state=rng)
        vel, wind, w = rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 3), rng.uniform(-4, 4, 3)
        omega = rng.uniform(300, 1400, 4)
        x = RIGID_BODY.make_state(rng.uniform(-1, 1, 3), vel, None, w, q_WB=np.roll(R.as_quat(), 1))
        d = np.concatenate([wind, np.zeros(6)])
        f = _input(v, omega)
        for deriv in (rb.deriv_aero, rb.deriv_aero.py_func):
            a, a0 = np.zeros(13), np.zeros(13)
            deriv(0.0, x, f, d, vp, a)
            deriv(0.0, x, f, d, vp0, a0)
            F, M = _hand_wrench(v, R.as_matrix(), vel, wind, w, omega)
            np.testing.assert_allclose(a[3:6] - a0[3:6], R.as_matrix() @ F / v.mass_kg,
                                       rtol=1e-9, atol=1e-12)  # fmt: skip
            np.testing.assert_allclose(a[10:13] - a0[10:13], np.linalg.solve(J, M),
                                       rtol=1e-9, atol=1e-10)  # fmt: skip


def test_aerodynamics_off_leaves_every_kernel_as_it_was():
    """With every aerodynamic coefficient 0 (every preset but RotorPy's), the plant binds
    deriv or deriv_no_drag as before, and deriv_aero computes the same numbers as deriv."""
    cf = load_vehicle("crazyflie")
    assert rb.specialise(pack_vehicle(cf)) == {"deriv": rb.deriv_no_drag}
    rng = np.random.default_rng(0)
    vp = pack_vehicle(cf.replace(body_drag_N_s2_m2=(1e-3, 1e-3, 2e-3)))
    assert rb.specialise(vp) == {}
    x = RIGID_BODY.make_state([0, 0, 1], rng.uniform(-2, 2, 3), [0.1, -0.2, 0.3], [1, -2, 0.5])
    f = motors.plant_input(np.array([0.07, 0.09, 0.08, 0.075]), vp)
    d = np.concatenate([rng.uniform(-1, 1, 3), np.zeros(6)])
    a, b = np.zeros(13), np.zeros(13)
    rb.deriv(0.0, x, f, d, vp, a)
    rb.deriv_aero(0.0, x, f, d, vp, b)
    np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-15)


def test_the_gyroscopic_torque_does_no_work():
    """τ_gyro · ω = 0 for any state (a peer's model had a sign pattern that would fail it):
    the rotors' gyroscopic torque −ω × h_r (h_r = −H e₃) is perpendicular to ω, so the body's
    kinetic rotational energy ½ ωᵀJω changes only through the rotor thrusts' and drag torques.
    Read from the plant: J ω̇ with and without H, dotted with ω."""
    v = load_vehicle("aboudonia").replace(motor_model="rotor-speed")
    vp = pack_vehicle(v)
    rng = np.random.default_rng(5)
    for _ in range(50):
        w = rng.uniform(-10, 10, 3)
        x = RIGID_BODY.make_state([0, 0, 5], rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3), w)
        f = motors.plant_input(rng.uniform(0, 10, 4), vp)
        f0 = f.copy()
        f[-2] = rng.uniform(-0.1, 0.1)  # H [N m s]
        a, a0 = np.zeros(13), np.zeros(13)
        rb.deriv(0.0, x, f, np.zeros(9), vp, a)
        rb.deriv(0.0, x, f0, np.zeros(9), vp, a0)
        tau_gyro = v.J @ (a[10:13] - a0[10:13])
        assert abs(tau_gyro @ w) < 1e-12 * np.linalg.norm(tau_gyro) * np.linalg.norm(w) + 1e-15
        assert np.linalg.norm(tau_gyro) > 1e-6  # a torque there is (the test has teeth)


def test_rotor_acceleration_reaction_against_a_hand_computation_for_a_motor_step():
    """A rotor-speed motor step (τ = 0.02 s): the motor gives Ḣ = J_r Σ sign(c_i) Ω̇_i with
    Ω̇_i = (Ω_cmd − Ω_i)/τ; with ``rotor_acceleration_torque`` the plant adds Ḣ about z_B
    (J_z ω̇_z = Ḣ at rest), without it nothing; and the flight's yaw rate after a step in the
    speeds of one spin direction is J_r ΔΩ / J_z (the rotors' momentum handed to the body)."""
    v = load_vehicle("aboudonia").replace(motor_model="rotor-speed", motor_tau_s=0.02)
    on = v.replace(rotor_acceleration_torque=True)
    vp, vp_on = pack_vehicle(v), pack_vehicle(on)
    b, jr = v.rotor_b_N_s2, v.rotor_inertia_kg_m2
    omega = np.array([400.0, 420.0, 440.0, 460.0])
    cmd_omega = np.array([500.0, 420.0, 300.0, 460.0])
    xf = np.concatenate([RIGID_BODY.make_state([0, 0, 5], [0, 0, 0], [0, 0, 0], [0, 0, 0]), omega])
    f = np.zeros(10)
    motors.speed_thrust(xf, 13, b * cmd_omega**2, vp_on, f)
    sign = np.where(np.asarray(v.rotor_c_m) > 0, 1.0, -1.0)
    hdot = jr * np.sum(sign * (cmd_omega - omega) / 0.02)
    assert f[9] == pytest.approx(hdot, rel=1e-12) and hdot != 0.0
    a, a_on = np.zeros(13), np.zeros(13)
    rb.deriv_aero(0.0, xf[:13], f, np.zeros(9), vp, a)
    rb.deriv_aero(0.0, xf[:13], f, np.zeros(9), vp_on, a_on)
    assert (a_on[12] - a[12]) * v.J[2, 2] == pytest.approx(hdot, rel=1e-12)
    np.testing.assert_array_equal(a_on[:12], a[:12])
    assert rb.specialise(vp_on)["deriv"] is rb.deriv_aero
    with pytest.raises(ValueError, match="rotor_acceleration_torque: needs rotor_inertia"):
        load_vehicle("crazyflie").replace(rotor_acceleration_torque=True)
    with pytest.raises(ValueError, match=r"rotor aerodynamics .* need rotor_b_N_s2"):
        load_vehicle("dfall-template").replace(rotor_drag_kg_rad=1e-4)


@pytest.mark.slow  # needs RotorPy (the CI's slow step installs rotorlab[bench])
@pytest.mark.parametrize("name", ["rotorpy-crazyflie", "rotorpy-hummingbird"])
def test_rotorpy_multirotor_open_loop_agrees_with_the_aerodynamic_terms(name):
    """RotorPy 3.0.0's ``Multirotor._s_dot_fn`` (aero on) and rotorlab's rigid body with the
    preset built from the same parameter file give the same v̇ and ω̇ at random states,
    winds and rotor speeds (RotorPy's quaternion [x, y, z, w] → rotorlab's [w, x, y, z])."""
    pytest.importorskip("rotorpy")
    import importlib

    from rotorpy.vehicles.multirotor import Multirotor

    params = importlib.import_module(f"rotorpy.vehicles.{name.split('-')[1]}_params").quad_params
    mr = Multirotor(params, aero=True)
    v = _vehicle(name)
    vp = pack_vehicle(v)
    rng = np.random.default_rng(3)
    wmax = params["rotor_speed_max"]
    for _ in range(20):
        q = Rotation.random(random_state=rng).as_quat()
        state = {"x": rng.uniform(-1, 1, 3), "v": rng.uniform(-4, 4, 3), "q": q,
                 "w": rng.uniform(-3, 3, 3), "wind": rng.uniform(-3, 3, 3),
                 "rotor_speeds": rng.uniform(0.3, 0.9, 4) * wmax}  # fmt: skip
        s = Multirotor._pack_state(state)
        sdot = mr._s_dot_fn(0.0, s, state["rotor_speeds"])
        x = RIGID_BODY.make_state(state["x"], state["v"], None, state["w"], q_WB=np.roll(q, 1))
        a = np.zeros(13)
        d = np.concatenate([state["wind"], np.zeros(6)])
        rb.specialise(vp)["deriv"](0.0, x, _input(v, state["rotor_speeds"]), d, vp, a)
        np.testing.assert_allclose(a[3:6], sdot[3:6], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(a[10:13], sdot[10:13], rtol=1e-9, atol=1e-7)


def test_aero_vehicle_flies_and_hovers_in_place():
    """The RotorPy Hummingbird preset hovers under the se3 controller with its aerodynamics
    on (a run, not just a kernel): still air, the aerodynamic terms vanish at rest, so it
    holds the point to round-off; in a 3 m/s wind it settles with a steady tilt into it."""
    base = rl.load_scenario("beuchat-step").with_changes(
        vehicle={"preset": "rotorpy-hummingbird"},
        controller={"kind": "se3", "preset": "rotorpy-hummingbird"},
        reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, 1.0]}],
        duration_s=4.0,
        **{"initial.p_W_m": [0.0, 0.0, 1.0]},
    )
    calm = rl.simulate(base)
    assert calm.statuses == (rl.Status.COMPLETE,)
    assert np.max(np.abs(calm.dataset.p_W.values[0] - [0, 0, 1])) < 1e-6
    gust = [{"t1_s": 0.5, "t2_s": 1.0, "v1_m_s": [0.0, 0.0, 0.0], "v2_m_s": [3.0, 0.0, 0.0]}]
    windy = rl.simulate(base.with_changes(disturbance={"gusts": gust}))
    assert windy.statuses == (rl.Status.COMPLETE,)
    # the rotors' drag pushes it along +x: it leans into the wind (thrust towards −x: the
    # pitch, positive nose down, negative)
    assert windy.dataset.rpy.values[0, -1, 1] < -0.01


@pytest.mark.slow  # needs RotorPy (the CI's slow step installs rotorlab[bench])
def test_se3_on_the_aerodynamic_hummingbird_agrees_with_rotorpy_in_closed_loop():
    """RotorPy 3.0.0's SE3Control flying its Multirotor (aero on, Hummingbird), and rotorlab's
    se3 (preset rotorpy-hummingbird, RotorPy's yaw-rate form) flying the rotorpy-hummingbird
    vehicle, on the same circle (1 m radius, 4 s period, flat outputs from rotorlab's own
    reference kernel for both), control at 100 Hz with the rotor-speed command held between,
    from the same start. RotorPy integrates each 10 ms hold with solve_ivp (RK45, here at
    rtol 1e-10), rotorlab with RK4 at 1 kHz (local error ~h⁵ per step, the motor lag of
    5 ms resolved by 5 steps): over 5 s the paths agree to 1e-5 m (measured 2.6e-8 m; the
    bound leaves room for the two integrators' errors, which a stable closed loop does not
    amplify)."""
    pytest.importorskip("rotorpy")
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    from rotorlab.references import ReferenceComponent as C
    from rotorlab.references import evaluate, reference_rows

    ref = [C(kind="sine", period_s=4.0, delay_s=3.0, xyz_m=(1.0, 0.0, 0.0)),
           C(kind="sine", period_s=4.0, xyz_m=(0.0, 1.0, 0.0)),
           C(kind="constant", xyz_m=(0.0, 0.0, 1.0))]  # fmt: skip
    rp = reference_rows(tuple(ref))
    v0 = [0.0, np.pi / 2.0, 0.0]
    scn = rl.load_scenario("beuchat-step").with_changes(
        vehicle={"preset": "rotorpy-hummingbird"},
        controller={"kind": "se3", "preset": "rotorpy-hummingbird"},
        reference=[r.model_dump() for r in ref],
        duration_s=5.0,
        rates={"physics_hz": 1000.0, "inner_hz": 100.0, "outer_hz": 100.0, "log_hz": 100.0},
        **{"initial.p_W_m": [1.0, 0.0, 1.0], "initial.v_W_m_s": v0},
    )
    ours = rl.simulate(scn).dataset
    hover = float(np.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"])))
    state = {"x": np.array([1.0, 0.0, 1.0]), "v": np.array(v0), "q": np.array([0, 0, 0, 1.0]),
             "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hover)}  # fmt: skip
    mr = Multirotor(quad_params, initial_state=state, aero=True,
                    integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})  # fmt: skip
    ctrl = SE3Control(quad_params)
    dt, path = 0.01, []
    for k in range(500):
        t = k * dt
        path.append(state["x"].copy())
        r = evaluate(rp, np.array([t]))[0]
        flat = {"x": r[0:3], "x_dot": r[3:6], "x_ddot": r[6:9], "x_dddot": r[12:15],
                "x_ddddot": r[15:18], "yaw": r[9], "yaw_dot": r[10]}  # fmt: skip
        state = mr.step(state, ctrl.update(t, state, flat), dt)
    path = np.array(path)
    p = ours.p_W.values[0][: len(path)]
    err = np.max(np.linalg.norm(p - path, axis=1))
    assert err < 1e-5, err
    moved = np.max(np.linalg.norm(path - path[0], axis=1))
    assert moved > 1.5  # the circle was flown
