"""Integrators: order of convergence against DOP853, quaternion renormalisation, P4 accuracy."""

from __future__ import annotations

import numpy as np
import pytest

import rotorlab as rl
from helpers import engine_for, integrate
from rotorlab.actuators.allocation import hover_thrusts
from rotorlab.plants import RIGID_BODY
from rotorlab.sim.integrators import solve_reference
from rotorlab.vehicles import load_vehicle, pack_vehicle


@pytest.fixture(scope="module")
def setup():
    v = load_vehicle("crazyflie").replace(motor_tau_s=0.0)
    vp = pack_vehicle(v)
    f = hover_thrusts(v).thrusts_N * np.array([1.01, 0.995, 1.003, 0.99])
    x0 = RIGID_BODY.make_state([0, 0, 1], [0.2, -0.1, 0.0], [0.1, -0.2, 0.3], [2.0, -1.0, 3.0])
    eng = engine_for(RIGID_BODY)
    ref = solve_reference(eng, 0.0, 0.5, np.concatenate([x0, f]), f, np.zeros(9), vp, 13)
    return vp, f, x0, ref


@pytest.mark.parametrize(("integrator", "order", "steps"), [
    ("rk4", 4, (2e-2, 1e-2, 5e-3)),
    ("euler", 1, (1e-3, 5e-4, 2.5e-4)),
])  # fmt: skip
def test_order_of_convergence(setup, integrator, order, steps):
    """Fitted slope of log(error) vs log(h) over halved steps equals the order."""
    vp, f, x0, ref = setup
    errs = []
    for h in steps:
        x = integrate(RIGID_BODY, x0, f, vp, 0.5, h, integrator=integrator)
        x[6:10] *= np.sign(x[6]) * np.sign(ref[6])
        errs.append(np.linalg.norm(x[:13] - ref[:13]))
    slope = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert slope == pytest.approx(order, abs=0.25), (errs, slope)


def test_quaternion_stays_unit_and_projection_is_round_off(setup):
    vp, f, x0, _ = setup
    unprojected = integrate(RIGID_BODY, x0, f, vp, 0.5, 1e-3, project=False)
    projected = integrate(RIGID_BODY, x0, f, vp, 0.5, 1e-3, project=True)
    # RK4 alone drifts ‖q‖ by O(h⁴) per step; the projection is a correction of that size
    drift = abs(np.linalg.norm(unprojected[6:10]) - 1.0)
    assert drift < 1e-9
    assert np.linalg.norm(projected[6:10]) == pytest.approx(1.0, abs=2e-16 * 8)
    assert np.max(np.abs(projected[:13] - unprojected[:13])) < 1e-8


def test_rk4_close_to_adaptive_reference_in_closed_loop(step_scenario):
    """PERFORMANCE.md P4 (shortened to 1 s here; the 10 s version is marked slow)."""
    scn = step_scenario.with_changes(duration_s=1.0)
    fixed = rl.simulate(scn, engine="python")
    adaptive = rl.simulate(scn.with_changes(**{"plant.integrator": "dop853"}), engine="python")
    err = np.nanmax(np.abs(fixed.dataset["p_W"].values - adaptive.dataset["p_W"].values))
    assert err < 1e-6


@pytest.mark.slow
def test_p4_rk4_within_1e_6_m_of_dop853_over_10_s(step_scenario):
    scn = step_scenario.with_changes(duration_s=10.0)
    fixed = rl.simulate(scn, engine="python")
    adaptive = rl.simulate(scn.with_changes(**{"plant.integrator": "dop853"}), engine="python")
    err = np.nanmax(np.abs(fixed.dataset["p_W"].values - adaptive.dataset["p_W"].values))
    assert err < 1e-6, err


def test_compiled_engine_refuses_dop853(step_scenario):
    with pytest.raises(ValueError, match="dop853 is the adaptive reference path"):
        rl.simulate(step_scenario.with_changes(**{"plant.integrator": "dop853"}))


def test_bench_reference_loop_is_rk4_of_a_spring():
    """The bench's yardstick (rotorlab.bench.reference_loop) integrates p̈ = −4 p correctly:
    compiled equals its Python, and both match cos/sin at t = 1 s to RK4's accuracy."""
    import math

    from rotorlab.bench import reference_loop

    got = reference_loop(1000, 1e-3)
    assert got == pytest.approx(reference_loop.py_func(1000, 1e-3), abs=1e-13)
    s0 = 1.0 - 0.5 + 0.25  # the initial positions, at rest
    assert got == pytest.approx(s0 * (math.cos(2.0) - 2.0 * math.sin(2.0)), abs=1e-10)
