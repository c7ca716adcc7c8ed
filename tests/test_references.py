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
