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
