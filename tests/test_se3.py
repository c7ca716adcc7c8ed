"""The ``se3`` controller (Lee, Leok & McClamroch 2010) and its flatness feed-forward
(Mellinger & Kumar 2011): the attitude error and its function against a hand computation,
the feed-forward rates against finite differences of the attitude they come from, RotorPy's
``SE3Control`` at sampled states, and closed-loop tracking of a min-snap path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import rotorlab as rl
from rotorlab.experiments import builtin_blocks  # noqa: F401  (the kinds in their order)

# isort: split
from rotorlab.control import se3


def _cs_with(rd, force=(0.0, 0.0, 1.0)):
    cs = np.zeros(se3.N_CS)
    cs[se3.CS_RD : se3.CS_RD + 9] = np.asarray(rd).ravel()
    cs[se3.CS_FW : se3.CS_FW + 3] = force
    return cs


def _y(R, w=(0.0, 0.0, 0.0)):
    """rotorlab's measurement (12) at attitude R (rotorlab's z-y'-x'' angles) and rates w."""
    y = np.zeros(12)
    yaw, pitch, roll = Rotation.from_matrix(R).as_euler("ZYX")
    y[6:9] = roll, pitch, yaw
    y[9:12] = w
    return y


def _cp(**gains):
    v = rl.load_scenario("beuchat-step").vehicle.resolve()
    spec = se3.SE3Spec(**{"k_x": (1, 1, 1), "k_v": (1, 1, 1), "k_R": (2.0, 3.0, 5.0),
                          "k_omega": (0, 0, 0), "gains_per_mass": False,
                          "gains_per_inertia": False, "feedforward": "none", **gains})  # fmt: skip
    return se3.pack_se3(spec, v), v


@pytest.mark.parametrize("compiled", [False, True])
def test_attitude_error_and_its_function_against_a_hand_computation(compiled):
    """R = exp(θ n̂) against R_d = I: e_R = ½ (R − Rᵀ)^∨ = sin θ n and Ψ = ½ tr(I − R) =
    1 − cos θ (Rodrigues), read from the moment (−k_R e_R, no rate terms at rest) and the
    logged Ψ, for angles up to 178° (Lee's case II) about random axes; the thrust f = F · R e₃."""
    inner = se3.inner if compiled else se3.inner.py_func
    cp, _v = _cp()
    rng = np.random.default_rng(4)
    for theta in (0.1, 1.0, 2.0, math.radians(178.0)):
        n = rng.standard_normal(3)
        n /= np.linalg.norm(n)
        R = Rotation.from_rotvec(theta * n).as_matrix()
        force = rng.uniform(-1, 1, 3) + np.array([0.0, 0.0, 2.0])
        cs = _cs_with(np.eye(3), force)
        inner(0.0, _y(R), cs, cp, np.zeros(4))
        e_r = -cs[se3.CS_M : se3.CS_M + 3] / np.array([2.0, 3.0, 5.0])
        np.testing.assert_allclose(e_r, math.sin(theta) * n, atol=1e-12)
        assert cs[se3.CS_PSI] == pytest.approx(1.0 - math.cos(theta), abs=1e-12)
        assert cs[se3.CS_F] == pytest.approx(force @ R[:, 2], abs=1e-12)
    # R_d not the identity: the error is that of R_dᵀ R
    Rd = Rotation.from_euler("ZYX", [0.7, -0.2, 0.3]).as_matrix()
    R = Rd @ Rotation.from_rotvec([0.0, 0.4, 0.0]).as_matrix()
    cs = _cs_with(Rd)
    inner(0.0, _y(R), cs, cp, np.zeros(4))
    np.testing.assert_allclose(-cs[se3.CS_M : se3.CS_M + 3] / [2, 3, 5], [0, math.sin(0.4), 0],
                               atol=1e-12)  # fmt: skip


def _r_at(ms_rec, t):
    from rotorlab.references.min_snap import min_snap

    r = np.zeros(18)
    min_snap.py_func(t, ms_rec, r)
    return r


def test_flatness_rates_are_the_derivatives_of_the_attitude_they_come_from():
    """flat_rates: Ω = (R_ffᵀ Ṙ_ff)^∨ and its derivative Ω̇, against central differences of
    R_ff (attitude_from of the reference's a + g e₃ and yaw) along a min-snap path with yaw,
    compiled and in Python."""
    from rotorlab.references.min_snap import min_snap_record

    rec = min_snap_record(
        np.array([[0, 0, 1], [1.5, 0, 1.5], [1.5, 1.5, 1.0], [0, 1.0, 2.0]]),
        np.array([0.0, 1.2, 2.4, 3.6]),
        np.radians([0.0, 50.0, 120.0, 30.0]),
    )
    g = 9.81

    def R_ff(t):
        r = _r_at(rec, t)
        out = np.zeros(9)
        assert se3.attitude_from.py_func((r[6], r[7], r[8] + g), r[9], out, 0)
        return out.reshape(3, 3)

    def omega(t, h=1e-5):
        R, Rd = R_ff(t), (R_ff(t + h) - R_ff(t - h)) / (2 * h)
        W = R.T @ Rd
        return np.array([W[2, 1], W[0, 2], W[1, 0]])

    for t in (0.4, 1.0, 1.9, 2.7, 3.3):
        out, out_c = np.zeros(6), np.zeros(6)
        se3.flat_rates.py_func(_r_at(rec, t), g, out)
        se3.flat_rates(_r_at(rec, t), g, out_c)
        np.testing.assert_allclose(out_c, out, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[:3], omega(t), rtol=1e-6, atol=1e-7)
        h = 1e-4
        np.testing.assert_allclose(out[3:], (omega(t + h) - omega(t - h)) / (2 * h),
                                   rtol=1e-4, atol=1e-5)  # fmt: skip
        assert np.max(np.abs(out[:3])) > 0.05  # the path turns: a check with teeth


@pytest.mark.slow  # needs RotorPy (the CI's slow step installs rotorlab[bench])
def test_se3_equals_rotorpys_se3control_at_sampled_states():
    """With the rotorpy-crazyflie preset on RotorPy's own Crazyflie (its parameter file), the
    thrust and moment equal RotorPy 3.0.0's ``SE3Control.update`` at random states and flat
    outputs (RotorPy's quaternion → rotorlab's angles → the same R)."""
    pytest.importorskip("rotorpy")
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.crazyflie_params import quad_params

    ctrl = SE3Control(quad_params)
    v = rl.load_scenario("beuchat-step").vehicle.resolve()
    J = np.diag([quad_params["Ixx"], quad_params["Iyy"], quad_params["Izz"]])
    v = v.model_copy(update={"mass_kg": quad_params["mass"], "inertia_kg_m2": J.tolist(),
                             "gravity_m_s2": 9.81})  # fmt: skip
    cp = se3.pack_se3(se3.SE3Spec(preset="rotorpy-crazyflie"), v)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = Rotation.random(random_state=rng)
        state = {"x": rng.uniform(-1, 1, 3), "v": rng.uniform(-1, 1, 3), "q": q.as_quat(),
                 "w": rng.uniform(-3, 3, 3)}  # fmt: skip
        flat = {"x": rng.uniform(-1, 1, 3), "x_dot": rng.uniform(-1, 1, 3),
                "x_ddot": rng.uniform(-2, 2, 3), "x_dddot": np.zeros(3), "x_ddddot": np.zeros(3),
                "yaw": rng.uniform(-3, 3), "yaw_dot": rng.uniform(-1, 1)}  # fmt: skip
        want = ctrl.update(0.0, state, flat)
        y = _y(q.as_matrix(), state["w"])
        y[0:3], y[3:6] = state["x"], state["v"]
        r = np.zeros(18)
        r[0:3], r[3:6], r[6:9] = flat["x"], flat["x_dot"], flat["x_ddot"]
        r[9], r[10] = flat["yaw"], flat["yaw_dot"]
        cs = se3.initial_state(v)
        se3.outer(0.0, y, r, cs, cp)
        se3.inner(0.0, y, cs, cp, np.zeros(4))
        assert cs[se3.CS_F] == pytest.approx(want["cmd_thrust"], rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(cs[se3.CS_M : se3.CS_M + 3], want["cmd_moment"],
                                   rtol=1e-10, atol=1e-15)  # fmt: skip


def test_se3_with_flatness_feedforward_tracks_a_min_snap_path():
    """Closed loop on the Crazyflie: SE(3) with the flatness feed-forward tracks a min-snap
    path with yaw to millimetres, several times better than without it and than the
    cascaded PID (measured: 0.6 mm, 29 mm, 55 mm position RMS)."""
    ref = [{"kind": "min-snap", "waypoints_m": [[0, 0, 1], [1, 0, 1.5], [1, 1, 1], [0, 1, 2],
                                                [0, 0, 1]],
            "times_s": [0, 2, 4, 6, 8], "yaw_deg": [0, 30, 60, 10, 0]}]  # fmt: skip
    base = rl.load_scenario("beuchat-step").with_changes(
        reference=ref, duration_s=10.0, **{"initial.p_W_m": [0, 0, 1]}
    )
    rms = {}
    for name, ctrl in (
        ("flatness", {"kind": "se3"}),
        ("yaw-rate", {"kind": "se3", "feedforward": "yaw-rate"}),
        ("pid", {"kind": "cascaded-pid"}),
    ):
        res = rl.simulate(base.with_changes(controller=ctrl))
        assert res.statuses == (rl.Status.COMPLETE,)
        rms[name] = float(res.dataset.metric_rmse_position_m[0])
    assert rms["flatness"] < 0.005
    assert rms["flatness"] < 0.2 * rms["yaw-rate"] and rms["flatness"] < 0.2 * rms["pid"]


def _lee(case: int, **changes):
    scn = rl.load_scenario("lee-2010")
    return scn.with_changes(cases=[], variants=[], **{**scn.cases[case - 1].set, **changes})


def test_lee_case_2_turns_upright_from_upside_down():
    """Lee et al.'s case II (178° attitude error): Ψ starts at 1 − cos 178°, falls without
    rising while the vehicle turns (to Ψ < 0.1), passes 1 before 1.0 s (the paper reports
    ~0.88 s: measured 0.97 s), and the vehicle ends upright near the origin; with rotors that
    only push, the thrust f = F · R e₃ < 0 is clipped, the moments with it, and it falls."""
    res = rl.simulate(_lee(2))
    assert res.statuses == (rl.Status.COMPLETE,)
    ds = res.dataset
    t, psi = ds.time.values, ds.controller_state.values[0, :, 4]
    assert psi[0] == pytest.approx(1.0 - math.cos(math.radians(178.0)), abs=1e-9)
    turning = slice(0, int(np.argmax(psi < 0.1)))
    assert np.all(np.diff(psi[turning]) <= 1e-12)
    assert 0.8 < t[np.argmax(psi < 1.0)] < 1.0
    assert np.all(np.abs(np.degrees(ds.rpy.values[0, -1, :2])) < 10.0)
    assert np.linalg.norm(ds.p_W.values[0, -1]) < 0.3
    pushed = rl.simulate(_lee(2, **{"vehicle.thrust_min_N": 0.0, "vehicle.thrust_max_N": 50.0}))
    assert pushed.statuses == (rl.Status.DIVERGED,)
    assert np.nanmax(pushed.dataset.thrust.values) == 0.0  # never a newton of thrust


def test_lee_case_1_tracks_the_spiral_with_ideal_rotors_only():
    """Case I converges on the spiral (position error 4 cm at 10 s from 0.6 m at the start)
    with rotor thrusts in the thousands of newtons (the yaw at π rad/s through c = 0.8 mm);
    with 0-50 N rotors it diverges."""
    res = rl.simulate(_lee(1))
    assert res.statuses == (rl.Status.COMPLETE,)
    ds = res.dataset
    e = np.linalg.norm(ds.p_ref_W.values - ds.p_W.values[0], axis=1)
    assert e[0] == pytest.approx(0.6, abs=1e-9) and e[-1] < 0.06
    assert np.nanmax(np.abs(ds.thrust.values)) > 1000.0
    real = rl.simulate(_lee(1, **{"vehicle.thrust_min_N": 0.0, "vehicle.thrust_max_N": 50.0}))
    assert real.statuses == (rl.Status.DIVERGED,)
