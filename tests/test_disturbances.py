"""Wind (constant, 1−cos gusts, Dryden), S3 drag, rotor faults (S3 eq. 9–20)."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import quad
from scipy.signal import welch
from scipy.stats import chi2, kstest, norm

import rotorlab as rl
from helpers import assert_drivers_agree
from rotorlab.actuators.faults import apply_faults, effectiveness_map, pack_faults
from rotorlab.cli import main
from rotorlab.environment import random as rnd
from rotorlab.environment import wind as W
from rotorlab.environment.random import normal, normals
from rotorlab.experiments.scenario import ScenarioError
from rotorlab.plants import RIGID_BODY
from rotorlab.plants import rigid_body as rb
from rotorlab.vehicles import load_vehicle, pack_vehicle


def _stream(seed=0):
    return np.random.SeedSequence(seed).generate_state(4, np.uint64)


def test_rng_is_reproducible_and_standard_normal():
    a, b = _stream(5), _stream(5)
    x = np.array([normal(a) for _ in range(20000)])
    np.testing.assert_array_equal(x, normals(b, 20000))  # Python calls = the compiled loop
    np.testing.assert_array_equal(a, b)  # and the streams advanced alike
    # mean and std of 20000 N(0,1) draws: standard errors 0.007 and 0.005; 5 σ bounds
    assert abs(x.mean()) < 0.035 and abs(x.std() - 1.0) < 0.025


def test_ziggurat_layers_have_equal_areas():
    # Marsaglia & Tsang 2000: every layer, the base with its tail included, has the
    # area v under f(x) = exp(-x²/2); the top one closes at x = 0 only if r is right
    x, fx, v = rnd._ZX, rnd._ZF, rnd.ZIGGURAT_V  # the tables the generator reads
    assert len(x) == rnd.ZIGGURAT_LAYERS + 1 and x[1] == rnd.ZIGGURAT_R
    f = np.exp(-0.5 * x**2)
    tail = quad(lambda s: np.exp(-s * s / 2), rnd.ZIGGURAT_R, np.inf, epsabs=0, epsrel=1e-13)[0]
    assert v == pytest.approx(rnd.ZIGGURAT_R * f[1] + tail, rel=1e-12)
    areas = x[1:-1] * (f[2:] - f[1:-1])  # layers 1 … 255, the top one with f(0) = 1
    np.testing.assert_allclose(areas, v, rtol=1e-12)
    assert x[0] * f[1] == pytest.approx(v, rel=1e-15) and x[-1] == 0.0
    assert np.all(np.diff(x) < 0) and fx[0] == 0.0


@numba.njit
def _tail_draws(s, n):
    out = np.empty(n)
    for k in range(n):
        out[k] = rnd._normal_slow(s, 0, 0.0, 1.0)  # layer 0 beyond r: the tail
    return out


def test_ziggurat_normals_follow_the_normal_law_in_the_body_wedges_and_tail():
    n = 4_000_000
    x = normals(_stream(11), n)
    # binned chi-square over [-4, 4] in 320 bins (at least 14 draws expected per bin): a wedge
    # test gone wrong (always or never accepting) moves ~1 % of the mass at the layer edges and
    # fails this with p ~ 1e-64 / 1e-43 (tried)
    edges = np.linspace(-4.0, 4.0, 321)
    counts, _ = np.histogram(x, edges)
    expected = n * np.diff(norm.cdf(edges))
    assert chi2.sf(np.sum((counts - expected) ** 2 / expected), len(counts) - 1) > 1e-4
    # the tail beyond r (drawn by its own method): how many (5 σ) and how they spread
    r = rnd.ZIGGURAT_R
    tail = np.abs(x[np.abs(x) > r])
    p = 2 * norm.sf(r)
    assert abs(tail.size - n * p) < 5 * np.sqrt(n * p)
    assert kstest(tail, lambda t: 1 - norm.sf(t) / norm.sf(r)).pvalue > 1e-4
    # the tail sampler alone (200,000 draws: a tail that skipped its rejection test, r plus an
    # exponential, fails this with p ~ 1e-231)
    t = _tail_draws(_stream(3), 200_000)
    assert t.min() > r and kstest(t, lambda s: 1 - norm.sf(s) / norm.sf(r)).pvalue > 1e-4
    # both signs alike, consecutive draws uncorrelated (5 σ)
    assert abs(np.mean(x > 0) - 0.5) < 5 * 0.5 / np.sqrt(n)
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 5 / np.sqrt(n)


def test_gust_has_exact_one_minus_cosine_shape():
    dp = W.pack_wind(gusts=[(2.0, 6.0, (-10.0, -10.0, -5.0), (-12.0, -12.0, -8.0)),
                            (8.0, 9.0, (-12.0, -12.0, -8.0), (-10.0, -10.0, -5.0))])  # fmt: skip
    d = np.zeros(9)
    for t in (0.0, 1.99, 2.0, 3.0, 4.0, 5.5, 6.0, 7.0, 8.5, 9.5):
        W.wind_disturbance(t, np.zeros(1), np.zeros(6), dp, _stream(), d)
        for axis, (v1, v2) in enumerate(((-10, -12), (-10, -12), (-5, -8))):
            if t < 2.0:
                exp = v1
            elif t <= 6.0:
                exp = (v1 + v2) / 2 - (v2 - v1) / 2 * np.cos(np.pi * (t - 2.0) / 4.0)
            elif t < 8.0:
                exp = v2
            elif t <= 9.0:
                exp = (v2 + v1) / 2 - (v1 - v2) / 2 * np.cos(np.pi * (t - 8.0) / 1.0)
            else:
                exp = v1
            assert d[axis] == pytest.approx(exp, abs=1e-12), (t, axis)


def test_dryden_parameters_standard_and_paper_forms():
    std = W.dryden_parameters(15.0, 5.0, 10.0)
    h_ft = 5.0 / 0.3048
    den = 0.177 + 0.000823 * h_ft
    assert std.sigma_m_s[2] == pytest.approx(1.5)
    assert std.sigma_m_s[0] == pytest.approx(1.5 / den**0.4)
    assert std.scale_length_m[2] == pytest.approx(5.0)
    assert std.scale_length_m[0] == pytest.approx(h_ft / den**1.2 * 0.3048)
    lit = W.dryden_parameters(15.0, 5.0, 10.0, form="paper")
    den_m = 0.177 + 0.000823 * 5.0
    assert lit.scale_length_m[0] == pytest.approx(5.0 / den_m**1.2)
    assert lit.sigma_m_s[0] == pytest.approx(1.5 / den_m**0.4)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((15.0, 5.0, 0.1), r"airspeed_m_s: must be ≥ 0.5 m/s"),
        ((-1.0, 5.0, 5.0), r"w20_m_s: must be finite and ≥ 0"),
        ((15.0, 0.0, 5.0), r"altitude_m: must be > 0"),
    ],
)
def test_dryden_bad_inputs(args, message):
    with pytest.raises(ValueError, match=message):
        W.dryden_parameters(*args)
    with pytest.raises(ValueError, match="form must be 'standard' or 'paper'"):
        W.dryden_parameters(15.0, 5.0, 5.0, form="metric")


def _dryden_samples(seconds: float, rate: float = 100.0, seed: int = 0):
    p = W.dryden_parameters(15.0, 5.0, 10.0)
    dp = W.pack_wind(dryden=p, h=1 / rate)
    ds = W.stationary_start(dp, np.random.default_rng(seed))
    return p, W.sample_wind(dp, ds, _stream(seed), 1 / rate, round(seconds * rate))


def test_dryden_realised_std_equals_sigma():
    """Long seeded run: realised std within a statistical bound of σ (not σ/√π)."""
    p, x = _dryden_samples(4000.0)
    for axis in range(3):
        T = p.scale_length_m[axis] / p.airspeed_m_s  # correlation time
        n_eff = 4000.0 / (2.0 * T)
        bound = 4.0 / np.sqrt(2.0 * n_eff)  # 4 standard errors of a std estimate
        assert x[:, axis].std() / p.sigma_m_s[axis] == pytest.approx(1.0, abs=bound), axis
        assert x[:, axis].std() > 1.5 * p.sigma_m_s[axis] / np.sqrt(np.pi)


@pytest.mark.slow
def test_dryden_spectrum_matches_forming_filters():
    p, x = _dryden_samples(20000.0, rate=50.0, seed=3)
    for axis in range(3):
        f, pxx = welch(x[:, axis], fs=50.0, nperseg=4096)
        w = 2 * np.pi * f
        band = (w > 0.2) & (w < 5.0)  # well below Nyquist (aliasing) and above 1/record
        model = W.dryden_psd(axis, p, w[band])
        ratio = (pxx[band] / (2 * np.pi)) / model
        assert np.median(ratio) == pytest.approx(1.0, abs=0.1), axis


def test_s3_inertial_drag_hand_computed():
    v = load_vehicle("aboudonia")
    vp = pack_vehicle(v)
    x = RIGID_BODY.make_state([0, 0, 5], [3.0, -2.0, 1.0], [0, 0, 0], [0, 0, 0])
    a = np.zeros(13)
    wind = np.zeros(9)
    wind[0:3] = [1.0, 0.0, 0.0]
    rb.deriv(0.0, x, np.zeros(10), wind, vp, a)
    rel = np.array([2.0, -2.0, 1.0])
    F = -0.5 * 1.2 * np.array([0.6 * 0.1, 0.6 * 0.1, 1.0 * 0.2]) * rel * np.abs(rel)
    np.testing.assert_allclose(a[3:6], F / 2.25 + [0, 0, -9.81], rtol=1e-12)


def test_s3_eq20_is_m_diag_lambda_m_inverse():
    """S3 eq. (20): Ū = M diag(λ, 1, 1, 1) M⁻¹ U (printed matrix; atol: pinv round-off)."""
    v = load_vehicle("aboudonia")
    lam, la, b, d = 0.6, 0.2, 2.55e-5, 0.64e-6
    printed = np.array([
        [(3 + lam) / 4, 0, (1 - lam) / (2 * la), (b - b * lam) / (4 * d)],
        [0, 1, 0, 0],
        [(la - la * lam) / 4, 0, (1 + lam) / 2, b * la * (-1 + lam) / (4 * d)],
        [(d - d * lam) / (4 * b), 0, d * (-1 + lam) / (2 * b * la), (3 + lam) / 4],
    ])  # fmt: skip
    np.testing.assert_allclose(effectiveness_map(v.M_layout, np.array([lam, 1, 1, 1])), printed,
                               rtol=1e-12, atol=1e-12)  # fmt: skip


def test_fault_kernel_applies_from_its_time():
    fp = pack_faults([(1.0, 0, "effectiveness", 0.6), (2.0, 2, "stuck", 0.3), (3.0, 1, "lost", 0)])
    cmd = np.array([1.0, 1.0, 1.0, 1.0])
    out, eff = np.zeros(4), np.zeros(4)
    apply_faults(0.5, cmd, fp, out, eff)
    np.testing.assert_array_equal(out, cmd)
    np.testing.assert_array_equal(eff, 1.0)
    # effectiveness acts on the delivered thrust (λ), not on what the rotor is asked for
    apply_faults(2.5, cmd, fp, out, eff)
    np.testing.assert_array_equal(out, [1.0, 1.0, 0.3, 1.0])
    np.testing.assert_array_equal(eff, [0.6, 1.0, 1.0, 1.0])
    apply_faults(3.0, cmd, fp, out, eff)
    np.testing.assert_array_equal(out, [1.0, 0.0, 0.3, 1.0])
    np.testing.assert_array_equal(eff, [0.6, 1.0, 1.0, 1.0])


def test_fault_in_flight_logs_demanded_and_delivered(step_scenario):
    scn = step_scenario.with_changes(
        duration_s=3.0, reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, 0.5]}],
        faults=[{"rotor": 2, "t_s": 1.0, "kind": "effectiveness", "effectiveness": 0.8}],
        **{"vehicle.motor_tau_s": 0.0},
    )  # fmt: skip
    res = rl.simulate(scn)
    ds = res.dataset
    after = ds["time"].values > 1.01
    np.testing.assert_allclose(ds["thrust"].values[0, after, 1],
                               0.8 * ds["thrust_cmd"].values[0, after, 1], rtol=1e-12)  # fmt: skip
    np.testing.assert_array_equal(ds["thrust"].values[0, ~after, 0],
                                  ds["thrust_cmd"].values[0, ~after, 0])  # fmt: skip
    assert res.ok  # a 20 % loss on a quad is survivable with the unaware cascaded PID


def test_zero_wind_changes_nothing_bit_for_bit(step_scenario):
    scn = step_scenario.with_changes(duration_s=2.0)
    calm = rl.simulate(scn)
    zero = rl.simulate(scn.with_changes(disturbance={
        "wind_W_m_s": [0.0, 0.0, 0.0],
        "gusts": [{"t1_s": 0.5, "t2_s": 1.0, "v1_m_s": [0, 0, 0], "v2_m_s": [0, 0, 0]}],
        "dryden": {"w20_m_s": 0.0, "altitude_m": 1.0},
    }))  # fmt: skip
    np.testing.assert_array_equal(calm.dataset["x"].values, zero.dataset["x"].values)


def test_gust_scenario_deterministic_batch_vs_single_and_drivers():
    scn = rl.load_scenario("beuchat-gust").with_changes(duration_s=4.0)
    a = rl.simulate(scn, batch=3, keep_runs=3)
    b = rl.simulate(scn, batch=5, keep_runs=5)
    np.testing.assert_array_equal(a.dataset["x"].values, b.dataset["x"].values[:3])
    c = rl.simulate(scn.with_changes(duration_s=1.0), engine="python")
    d = rl.simulate(scn.with_changes(duration_s=1.0))
    assert_drivers_agree(d, c)
    e = rl.simulate(scn.with_changes(duration_s=1.0), seed=9)
    assert not np.array_equal(e.dataset["x"].values, d.dataset["x"].values)
    assert a.ok


def test_hexa_rotor_loss_without_reallocation_is_reported():
    res = rl.simulate(rl.load_scenario("hexa-rotor-loss"))
    assert res.status == rl.Status.TUMBLED  # it flips over before it flies away
    ds = res.dataset
    # the lost rotor spins down with its motor time constant (0.03 s): ~0 after 10 τ
    late = (ds["time"].values > 5.3) & np.isfinite(ds["thrust"].values[0, :, 0])
    assert np.all(ds["thrust"].values[0, late, 0] < 1e-3)
    assert np.nanmax(ds["thrust_cmd"].values[0, late, 0]) > 5.0  # the unaware PID keeps asking


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"faults": [{"rotor": 1, "t_s": 1.0, "kind": "effectiveness", "effectiveness": 1.5}]},
         r"effectiveness: Input should be less than or equal to 1"),
        ({"faults": [{"rotor": 1, "t_s": 1.0, "kind": "effectiveness"}]},
         r"needs effectiveness"),
        ({"faults": [{"rotor": 1, "t_s": 1.0, "kind": "broken"}]},
         r"faults.0: unknown fault kind 'broken'; choose one of effectiveness, stuck, lost"),
        ({"vehicle.drag_areas_m2": [-0.1, 0.1, 0.2]},
         r"drag_areas_m2.0: Input should be greater than or equal to 0"),
        ({"disturbance": {"gusts": [{"t1_s": 3.0, "t2_s": 2.0, "v1_m_s": [0, 0, 0],
                                     "v2_m_s": [1, 0, 0]}]}}, r"t2_s = 2 must be > t1_s = 3"),
        ({"disturbance": {"dryden": {"w20_m_s": 5.0, "altitude_m": 2.0, "airspeed_m_s": 0.1}}},
         r"airspeed_m_s: Input should be greater than or equal to 0.5"),
        ({"disturbance": {"turbulence": {}}}, r"disturbance.turbulence: unknown key"),
    ],
)  # fmt: skip
def test_bad_disturbance_and_fault_inputs(step_scenario, change, message):
    with pytest.raises(ScenarioError, match=message):
        scn = step_scenario.with_changes(**change)
        rl.simulate(scn.with_changes(duration_s=0.1))


def test_fault_on_missing_rotor(step_scenario):
    scn = step_scenario.with_changes(faults=[{"rotor": 5, "t_s": 1.0, "kind": "lost"}])
    with pytest.raises(ScenarioError, match=r"faults.0.rotor: 5 but the vehicle has 4 rotors"):
        rl.simulate(scn)


def test_cli_wind_json():
    out = CliRunner().invoke(main, ["wind", "--model", "dryden", "--w20", "15", "--altitude-m",
                                    "5", "--airspeed-m-s", "10", "--duration-s", "600",
                                    "--seed", "2", "--json"])  # fmt: skip
    assert out.exit_code == 0, out.output
    import json

    d = json.loads(out.output)
    assert len(d["std_m_s"]) == 3 and d["sigma_m_s"][2] == pytest.approx(1.5)
    assert d["scale_length_m"][2] == pytest.approx(5.0)
    out = CliRunner().invoke(main, ["wind", "--model", "gale", "--w20", "1", "--altitude-m", "1",
                                    "--airspeed-m-s", "1"])  # fmt: skip
    assert out.exit_code == 2 and "gale" in out.output


# ------------------------------------------------------------- rotor-speed motors (S0, S3)
def test_gyroscopic_torque_hand_derived_against_s0_eq6():
    """S0 eq. (6)–(7): roll gets +θ̇ (J_r/I_x) Ω_r, pitch −φ̇ (J_r/I_y) Ω_r, Ω_r = Ω2+Ω4−Ω1−Ω3."""
    from rotorlab.actuators import motors

    v = load_vehicle("malkow").replace(motor_model="rotor-speed", motor_tau_s=0.02)
    vp = pack_vehicle(v)
    omega = np.array([1.0, 2.0, 3.0, 4.0])
    x = RIGID_BODY.make_state([0, 0, 0], [0, 0, 0], [0, 0, 0], [0.3, -0.2, 0.5])
    xf = np.concatenate([x, omega])
    f = np.zeros(10)  # thrusts, speeds, H, Ḣ
    motors.speed_thrust(xf, 13, np.zeros(4), vp, f)
    np.testing.assert_allclose(f[:4], 1.0 * omega**2)  # b = 1 (S0 Table I)
    np.testing.assert_array_equal(f[4:8], omega)
    omega_r = omega[1] + omega[3] - omega[0] - omega[2]
    assert f[8] == pytest.approx(0.01 * omega_r)
    a, a0 = np.zeros(13), np.zeros(13)
    rb.deriv(0.0, x, f, np.zeros(9), vp, a)
    f0 = f.copy()
    f0[8] = 0.0
    rb.deriv(0.0, x, f0, np.zeros(9), vp, a0)  # same thrusts, H = 0
    p, q = 0.3, -0.2
    np.testing.assert_allclose(a[10] - a0[10], q * 0.01 / 0.03 * omega_r, rtol=1e-12)
    np.testing.assert_allclose(a[11] - a0[11], -p * 0.01 / 0.03 * omega_r, rtol=1e-12)
    assert a[12] == pytest.approx(a0[12], abs=1e-15)


def test_doubling_rotor_speeds_quadruples_thrust():
    from rotorlab.actuators import motors

    vp = pack_vehicle(load_vehicle("aboudonia").replace(motor_model="rotor-speed"))
    f1, f2 = np.zeros(10), np.zeros(10)
    xf = np.concatenate([np.zeros(13), [300.0, 310.0, 320.0, 330.0]])
    motors.speed_thrust(xf, 13, np.zeros(4), vp, f1)
    xf[13:] *= 2
    motors.speed_thrust(xf, 13, np.zeros(4), vp, f2)
    np.testing.assert_allclose(f2[:4], 4 * f1[:4], rtol=1e-14)


def test_speed_commands_are_clipped_to_limits():
    from rotorlab.actuators import motors

    v = load_vehicle("aboudonia").replace(
        motor_model="rotor-speed", motor_tau_s=0.0, omega_min_rad_s=100.0, omega_max_rad_s=600.0
    )
    vp = pack_vehicle(v)
    f = np.zeros(10)
    motors.speed_thrust(np.zeros(17), 13, np.array([100.0, 0.0, 5.518, -1.0]), vp, f)
    b = 2.55e-5
    np.testing.assert_allclose(f[:4], [b * 600**2, b * 100**2, 5.518, b * 100**2], rtol=1e-12)


def test_rotor_speed_hover_and_flight():
    res = rl.simulate(rl.load_scenario("malkow-hover"))
    assert res.ok
    omega = res.dataset["rotor_speed"].values[0]
    # hover speed √(m g / (4 b)) = √(5·9.81/4) = 3.502 rad/s at the start (S0 eq. 2)
    np.testing.assert_allclose(omega[0], np.sqrt(5 * 9.81 / 4), rtol=1e-9)
    assert res.dataset["p_W"].values[0, -1, 2] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize(
    ("changes", "message", "at_build"),
    [
        ({"motor_model": "rotor-speed", "rotor_b_N_s2": None},
         r"vehicle.motor_model: 'rotor-speed' needs vehicle.rotor_b_N_s2", True),
        ({"omega_min_rad_s": 700.0, "omega_max_rad_s": 600.0},
         r"rotor 1: omega_min_rad_s = 700 must be < omega_max_rad_s = 600", False),
        ({"motor_model": "jet"},
         r"vehicle.motor_model: unknown actuator kind 'jet'; choose one of thrust, rotor-speed, "
         r"thrust-command", True),
    ],
)  # fmt: skip
def test_bad_rotor_speed_inputs(changes, message, at_build):
    """The vehicle's own checks at load; the actuator kind's (the registry decides which kinds
    there are, the actuator's builder what it needs) when the scenario is built."""
    from pydantic import ValidationError

    from rotorlab.experiments.runner import build

    if not at_build:
        with pytest.raises(ValidationError, match=message):
            load_vehicle("aboudonia").replace(**changes)
        return
    scn = rl.load_scenario("hexa-rotor-loss").with_changes(  # hexa-x: no rotor_b_N_s2
        **{f"vehicle.{k}": v for k, v in changes.items() if v is not None}
    )
    with pytest.raises(ScenarioError, match=message):
        build(scn)


# ---------------------------------------------------------------- re-allocation (known faults)
def test_reallocation_record_balances_the_faulty_model():
    from rotorlab.actuators.allocation import pack_reallocation

    v = load_vehicle("octo-x")
    lam = np.array([0.0, 1, 1, 1, 0.5, 1, 1, 1])
    tail = pack_reallocation(v, 3.0, lam)
    assert tail[0] == 3.0
    n = v.n_rotors
    f_eq = tail[2 : 2 + n]
    np.testing.assert_allclose((v.M_layout * lam) @ f_eq, [v.weight_N, 0, 0, 0], atol=1e-9)
    assert f_eq[0] == 0.0
    assert np.all(f_eq >= -1e-12) and np.all(f_eq <= 8.0 + 1e-12)


def test_known_fault_switches_allocation_and_keeps_the_hexa_flying():
    unknown = rl.simulate(rl.load_scenario("hexa-rotor-loss"))
    known = rl.simulate(rl.load_scenario("hexa-rotor-loss-realloc"))
    assert unknown.status == rl.Status.TUMBLED
    assert known.ok
    ds = known.dataset
    after = ds["time"].values > 5.1
    assert np.nanmax(np.abs(ds["thrust_cmd"].values[0, after, 0])) < 1e-12  # pinv round-off only
    # zero thrust margin after the loss (PNPNPN hexa): clipped the whole time, degraded but
    # bounded tracking of the 0.5 m step (measured: x overshoots to 0.73 m, z climbs 0.5 m)
    assert ds["saturation_time"].item() > 9.5
    err = ds["p_W"].values[0] - ds["p_ref_W"].values
    assert np.nanmax(np.linalg.norm(err, axis=1)) < 1.0


@pytest.mark.parametrize(
    ("faults", "message"),
    [
        ([{"rotor": 1, "t_s": 1.0, "kind": "stuck", "thrust_N": 1.0, "known_to_controller": True}],
         r"re-allocation around a stuck rotor is not supported"),
        ([{"rotor": 1, "t_s": 1.0, "kind": "lost", "known_to_controller": True},
          {"rotor": 2, "t_s": 2.0, "kind": "lost", "known_to_controller": True}],
         r"must share one t_s \(got \[1.0, 2.0\]\)"),
    ],
)  # fmt: skip
def test_known_fault_inputs(step_scenario, faults, message):
    with pytest.raises(ScenarioError, match=message):
        step_scenario.with_changes(faults=faults)


def test_crazyflie_command_map_quantises_thrust():
    """SEED-NOTES thrust map: delivered thrust is F(cmd) of an integer cmd in 0…65535."""
    from rotorlab.actuators import motors

    v = load_vehicle("crazyflie").replace(motor_model="thrust-command", motor_tau_s=0.0)
    vp = pack_vehicle(v)
    f = np.zeros(10)
    motors.command_thrust(np.zeros(17), 13, np.array([0.0785, 0.05, 1.0, -1.0]), vp, f)
    c0, c1, c2 = 5.484560e-4, 1.032633e-6, 2.130295e-11
    cmd = (-c1 + np.sqrt(c1 * c1 + 4 * c2 * (f[:4] - c0))) / (2 * c2)
    np.testing.assert_allclose(cmd, np.round(cmd), atol=1e-6)  # integer commands
    assert abs(f[0] - 0.0785) < c1 + 2 * c2 * 65535  # within one command step
    assert f[2] == pytest.approx(c0 + c1 * 65535 + c2 * 65535**2)  # clipped at cmd_max
    assert f[3] == pytest.approx(c0)  # clipped at cmd 0
    from rotorlab.experiments.runner import build

    no_map = rl.load_scenario("beuchat-step").with_changes(
        **{"vehicle.preset": "dfall-template", "vehicle.motor_model": "thrust-command"}
    )
    with pytest.raises(ScenarioError, match=r"'thrust-command' needs vehicle\.thrust_map_N"):
        build(no_map)
