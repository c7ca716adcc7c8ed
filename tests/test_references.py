"""Reference signals: step toggling, sine and saw-tooth with derivatives, sums."""

from __future__ import annotations

import numpy as np
import pytest

from rotorlab.references import KINDS, evaluate


def rows(*comps):
    return np.array(comps, dtype=float)


def test_step_toggles_every_period():
    rp = rows([KINDS["step"], 5.0, 0.0, 0.5, 0.5, 0.5, np.radians(10)])
    t = np.array([0.0, 4.999, 5.0, 9.999, 10.0, 15.1])
    r = evaluate(rp, t)
    np.testing.assert_array_equal(r[:, 0], [0.5, 0.5, 0.0, 0.0, 0.5, 0.0])
    np.testing.assert_allclose(r[:, 9], np.radians(10) * np.array([1, 1, 0, 0, 1, 0]))
    assert np.all(r[:, 3:9] == 0.0)


def test_step_delay_starts_low():
    r = evaluate(rows([KINDS["step"], 2.0, 1.0, 1.0, 0, 0, 0]), np.array([0.5, 1.5, 3.5]))
    np.testing.assert_array_equal(r[:, 0], [0.0, 1.0, 0.0])


@pytest.mark.parametrize("kind", ["sine", "sawtooth"])
def test_derivatives_match_finite_differences(kind):
    rp = rows([KINDS[kind], 5.0, 0.3, 0.3, -0.2, 0.1, np.radians(3)])
    t = np.linspace(0.5, 4.0, 15)  # away from the saw-tooth's drop
    h = 1e-5
    r, rp_, rm = evaluate(rp, t), evaluate(rp, t + h), evaluate(rp, t - h)
    fd_v = (rp_ - rm) / (2 * h)
    # central differences: O(h²) truncation + ε/h round-off ≈ 1e-9
    np.testing.assert_allclose(r[:, 3:6], fd_v[:, 0:3], atol=1e-7)
    np.testing.assert_allclose(r[:, 10], fd_v[:, 9], atol=1e-7)
    np.testing.assert_allclose(r[:, 6:9], (fd_v[:, 3:6]), atol=1e-6)


def test_sine_values_and_sum_with_step():
    rp = rows(
        [KINDS["step"], 5.0, 0.0, 0.5, 0.5, 0.5, 0.0],
        [KINDS["sine"], 5.0, 0.0, 0.3, 0.3, 0.3, np.radians(3)],
        [KINDS["constant"], 1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
    )
    t = np.array([1.25])
    r = evaluate(rp, t)[0]
    assert r[0] == pytest.approx(0.5 + 0.3)
    assert r[2] == pytest.approx(0.5 + 0.3 + 1.0)
    assert r[9] == pytest.approx(np.radians(3))
    assert r[3] == pytest.approx(0.3 * 2 * np.pi / 5 * np.cos(2 * np.pi * 1.25 / 5), abs=1e-15)


def test_sawtooth_ramp_and_drop():
    r = evaluate(
        rows([KINDS["sawtooth"], 2.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, 1.0, 1.999, 2.0])
    )
    np.testing.assert_allclose(r[:, 0], [0.0, 0.5, 0.9995, 0.0])
    np.testing.assert_allclose(r[:, 3], 0.5)


def test_sine_jerk_and_snap_match_finite_differences():
    """Entries 12–17 (jerk, snap) are the derivatives of the acceleration and the jerk."""
    rp = rows([KINDS["sine"], 20.0, 15.0, 1.0, -0.5, 1.0, 0.0])
    t = np.linspace(0.0, 20.0, 11)
    h = 1e-4
    r, rp_, rm = evaluate(rp, t), evaluate(rp, t + h), evaluate(rp, t - h)
    fd = (rp_ - rm) / (2 * h)
    # O(h² w⁵) truncation ≈ 1e-8 · 0.3 for w = π/10
    np.testing.assert_allclose(r[:, 12:15], fd[:, 6:9], atol=1e-8)
    np.testing.assert_allclose(r[:, 15:18], fd[:, 12:15], atol=1e-8)
    # a sine delayed by 3/4 of its period is the cosine (S3's y_d = cos(πt/10))
    np.testing.assert_allclose(r[:, 0], np.cos(np.pi * t / 10), atol=1e-12)


def test_ramp_rises_then_holds():
    r = evaluate(
        rows([KINDS["ramp"], 4.0, 1.0, 0.0, 0.0, 2.0, 0.0]), np.array([0.5, 1.0, 3.0, 5.0, 9.0])
    )
    np.testing.assert_allclose(r[:, 2], [0.0, 0.0, 1.0, 2.0, 2.0])
    np.testing.assert_allclose(r[:, 5], [0.0, 0.0, 0.5, 0.0, 0.0])


# ------------------------------------------------------------------------ min-snap
def _min_snap(wp, times, yaw=None):
    from rotorlab.references.min_snap import min_snap_record

    wp = np.asarray(wp, dtype=float)
    yaw = np.zeros(len(wp)) if yaw is None else np.radians(yaw)
    return min_snap_record(wp, np.asarray(times, dtype=float), yaw)


def _coef(rec):
    from rotorlab.references.min_snap import N_AXES, N_COEF

    n = int(rec[0])
    return rec[1 : n + 2], rec[n + 2 :].reshape(n, N_AXES, N_COEF)


def _dt(c, m, tau, dur):
    """d^m/dt^m of the polynomial c (in τ) at τ, for a segment of duration dur."""
    return np.polyval(np.polyder(c[::-1], m), tau) / dur**m if m else np.polyval(c[::-1], tau)


WP = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.5], [1.0, 1.0, 1.0], [0.0, 1.2, 2.0], [0.0, 0.0, 1.0]]
TIMES = [0.0, 1.0, 2.5, 3.5, 5.0]
YAW = [0.0, 30.0, 60.0, 10.0, 0.0]


def test_min_snap_hits_its_waypoints_is_continuous_to_snap_and_optimal():
    """At every waypoint the position (and yaw) is the waypoint's; velocity … snap are
    continuous at the interior knots and zero to jerk at both ends (the constraints); the
    5th and 6th derivatives, not constrained, are continuous too — the Euler–Lagrange
    condition of the snap integral, so a check that the solve found the optimum; and a
    feasible perturbation (a polynomial that vanishes to snap at every knot) costs more."""
    rec = _min_snap(WP, TIMES, YAW)
    times, coef = _coef(rec)
    dur = np.diff(times)
    values = np.column_stack([np.asarray(WP), np.radians(YAW)])
    for k in range(len(dur)):
        for a in range(4):
            assert _dt(coef[k, a], 0, 0.0, dur[k]) == pytest.approx(values[k, a], abs=1e-12)
            assert _dt(coef[k, a], 0, 1.0, dur[k]) == pytest.approx(values[k + 1, a], abs=1e-12)
    for k in range(len(dur) - 1):
        for a in range(4):
            for m in range(1, 7):
                left = _dt(coef[k, a], m, 1.0, dur[k])
                right = _dt(coef[k + 1, a], m, 0.0, dur[k + 1])
                scale = max(1.0, abs(left))
                assert abs(left - right) < 1e-7 * scale, (k, a, m, left, right)
    for a in range(4):
        for m in (1, 2, 3):
            assert abs(_dt(coef[0, a], m, 0.0, dur[0])) < 1e-9
            assert abs(_dt(coef[-1, a], m, 1.0, dur[-1])) < 1e-9

    # optimality, directly: every feasible direction δ (A δ = 0) raises the cost, and the
    # cost's gradient 2 Q c has no component along them (the KKT condition)
    import scipy.linalg

    from rotorlab.references.min_snap import constraints, snap_cost

    a, b = constraints(values[:, 0], dur)
    q = snap_cost(dur)
    c = coef[:, 0].ravel()
    np.testing.assert_allclose(a @ c, b, atol=1e-9)
    null = scipy.linalg.null_space(a)
    assert null.shape[1] == 2 * len(dur) - 2  # 8 n unknowns, 6 n + 2 constraints
    assert np.max(np.abs(null.T @ (2.0 * q @ c))) < 1e-8 * np.max(np.abs(q @ c))
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = null @ rng.standard_normal(null.shape[1])
        assert (c + 1e-3 * d) @ q @ (c + 1e-3 * d) > c @ q @ c


def test_min_snap_kernel_derivatives_match_finite_differences_and_hold_outside():
    """The kernel's velocity, acceleration, jerk, snap and yaw rates are the finite
    differences of its own position and yaw; before the first and after the last time it
    holds the end waypoints with every derivative 0; compiled equals Python."""
    from rotorlab.references.min_snap import min_snap

    rec = _min_snap(WP, TIMES, YAW)

    def r_at(t, compiled=False):
        r = np.zeros(18)
        (min_snap if compiled else min_snap.py_func)(t, rec, r)
        return r

    h = 1e-5
    for t in (0.3, 1.7, 2.9, 4.2):
        fd = (r_at(t + h) - r_at(t - h)) / (2 * h)
        np.testing.assert_allclose(fd[0:3], r_at(t)[3:6], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(fd[3:6], r_at(t)[6:9], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(fd[6:9], r_at(t)[12:15], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(fd[12:15], r_at(t)[15:18], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(fd[9:11], r_at(t)[10:12], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(r_at(t, True), r_at(t), rtol=0, atol=1e-12)
    for t, wp in ((-1.0, WP[0]), (0.0, WP[0]), (5.0, WP[-1]), (9.0, WP[-1])):
        r = r_at(t)
        np.testing.assert_allclose(r[0:3], wp, atol=1e-12)
        assert np.all(r[3:9] == 0.0) and np.all(r[10:18] == 0.0)


def test_min_snap_of_two_waypoints_is_the_rest_to_rest_septic():
    """Two waypoints: the unique degree-7 rest-to-rest polynomial, 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷
    of the distance (its closed form)."""
    rec = _min_snap([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]], [1.0, 3.0])
    _, coef = _coef(rec)
    np.testing.assert_allclose(coef[0, 0], 2.0 * np.array([0, 0, 0, 0, 35, -84, 70, -20]),
                               atol=1e-9)  # fmt: skip
    np.testing.assert_array_equal(coef[0, 1], np.zeros(8))
    np.testing.assert_array_equal(coef[0, 2], [1.0] + [0.0] * 7)


@pytest.mark.parametrize(
    ("entry", "needle"),
    [
        ({"waypoints_m": [[0, 0, 1]], "times_s": [0]}, "waypoints_m: at least 2 waypoints, got 1"),
        ({"waypoints_m": [[0, 0, 1], [1, 0, 1], [2, 0, 1]], "times_s": [0, 2, 1]},
         "times_s[2]: must be after times_s[1] = 2.0 s, got 1.0 s"),
        ({"waypoints_m": [[0, 0, 1], [1, 0, 1]], "times_s": [0, 0]}, "times_s[1]: must be after"),
        ({"waypoints_m": [[0, 0, 1], [float("nan"), 0, 1]], "times_s": [0, 1]},
         "reference.0.waypoints_m.1.0: Input should be a finite number"),
        ({"waypoints_m": [[0, 0, 1], [1, 0, 1]], "times_s": [0, 1, 2]},
         "times_s: one per waypoint (2), got 3"),
        ({"waypoints_m": [[0, 0, 1], [1, 0, 1]], "times_s": [-1, 1]}, "times_s[0]: must be ≥ 0"),
        ({"waypoints_m": [[0, 0, 1], [1, 0, 1]], "times_s": [0, 1], "yaw_deg": [0]},
         "yaw_deg: one per waypoint (2), got 1"),
    ],
)  # fmt: skip
def test_bad_min_snap_waypoints_are_refused_naming_the_entry(entry, needle):
    import rotorlab as rl
    from rotorlab.experiments.scenario import ScenarioError

    with pytest.raises(ScenarioError) as err:
        rl.load_scenario("beuchat-step").with_changes(reference=[{"kind": "min-snap", **entry}])
    assert needle in str(err.value) and "reference.0" in str(err.value)
    assert "\n" not in str(err.value)


def test_malkow_min_snap_paths_pass_through_s0s_curves():
    """The built-in malkow-min-snap: its two min-snap references pass through S0's helix and
    figure-eight at every sample time (the waypoints are the curves rounded to 0.1 mm) and are
    at rest at both ends, where S0's curves move: the rest condition pulls the path off the
    curve between the samples, most in the first and last segments (0.65 m on the helix,
    0.75 m on the figure-eight),
    decaying by about half per segment (measured), so that the middle third keeps within
    6 cm (helix 2.4 cm, figure-eight 5.1 cm)."""
    import rotorlab as rl
    from rotorlab.experiments.runner import build

    scn = rl.load_scenario("malkow-min-snap")
    curves = {
        "helix-min-snap": lambda t: np.column_stack(
            [2 * np.sin(2 * np.pi * t / 10), 2 * np.cos(2 * np.pi * t / 10) - 2, 1 + 4 * t / 30]
        ),
        "figure-eight-min-snap": lambda t: np.column_stack(
            [2 * np.sin(2 * np.pi * t / 12), np.sin(2 * np.pi * t / 6), 4 - 2 * t / 24]
        ),
    }
    for case in scn.cases:
        one = scn.run_of(case, scn.variants[0])
        block = build(one).blocks["reference"]
        ref = one.reference[0]
        times = np.asarray(ref.times_s)
        r = np.array([_ref(block, t) for t in times])
        np.testing.assert_allclose(r[:, :3], curves[case.name](times), atol=6e-5)
        assert np.all(r[[0, -1], 3:9] == 0.0)
        n = len(times) - 1
        fine = np.linspace(times[n // 3], times[n - n // 3], 301)  # the middle third
        between = np.array([_ref(block, t)[:3] for t in fine])
        gap = np.max(np.linalg.norm(between - curves[case.name](fine), axis=1))
        assert gap < 0.06, gap
        ends = np.linspace(times[0], times[-1], 601)
        near = np.array([_ref(block, t)[:3] for t in ends])
        assert np.max(np.linalg.norm(near - curves[case.name](ends), axis=1)) < 0.8


def _ref(block, t):
    r = np.zeros(18)
    block.kernels["ref"].py_func(t, block.params, r)
    return r
