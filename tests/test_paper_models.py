"""The literal paper plants (S0 eq. 11, S3 eq. 5/7/2) against the rigid body near hover."""

from __future__ import annotations

import numpy as np
import pytest

import rotorlab as rl
from helpers import integrate
from rotorlab.plants import ABOUDONIA, MALKOW, RIGID_BODY
from rotorlab.vehicles import load_vehicle, pack_vehicle


def _open_loop(plant, vehicle, rpy, w, thrust_scale, t_end=0.5):
    vp = pack_vehicle(vehicle)
    f = rl.hover_thrusts(vehicle).thrusts_N * np.asarray(thrust_scale)
    x0 = plant.make_state([0, 0, 1], [0, 0, 0], rpy, w)
    return integrate(plant, x0, f, vp, t_end, 1e-3)


def test_malkow_difference_is_second_order():
    """S0 identifies Euler rates with body rates: the open-loop difference to the rigid body
    (same layout, diagonal J) shrinks as O(ε²) with the size ε of the attitude and rates."""
    v = load_vehicle("malkow")
    diffs = []
    for eps in (0.04, 0.02):
        scale = 1 + eps * np.array([0.3, -0.2, 0.1, -0.2])
        xm = _open_loop(MALKOW, v, [eps, -eps, 0.5 * eps], [eps, eps, -eps], scale)
        xr = _open_loop(RIGID_BODY, v, [eps, -eps, 0.5 * eps], [eps, eps, -eps], scale)
        diffs.append(np.linalg.norm(xm[[0, 2, 4]] - xr[0:3]))
    assert diffs[0] / diffs[1] == pytest.approx(4.0, rel=0.35)


def test_aboudonia_literal_plant_is_rigid_body_with_x_y_reversed_near_hover():
    """S3's mixed conventions: to first order its x, y axes point opposite to rotorlab's."""
    v = load_vehicle("aboudonia").replace(drag_areas_m2=(0.0, 0.0, 0.0))
    eps = 0.01
    scale = 1 + eps * np.array([0.3, -0.2, 0.1, -0.2])
    xa = _open_loop(ABOUDONIA, v, [eps, -eps, 0.0], [0, 0, 0], scale)
    xr = _open_loop(RIGID_BODY, v, [eps, -eps, 0.0], [0, 0, 0], scale)
    p_s3 = xa[0:3]
    p_rb = xr[0:3] * np.array([-1.0, -1.0, 1.0])
    assert np.linalg.norm(xr[0:2]) > 1e-3  # it moved
    np.testing.assert_allclose(p_s3, p_rb, atol=5e-5)


def test_aboudonia_plant_hover_trim_and_drag():
    v = load_vehicle("aboudonia")
    vp = pack_vehicle(v)
    f = np.concatenate([rl.hover_thrusts(v).thrusts_N, np.zeros(6)])  # thrusts, Ω, H, Ḣ
    x = ABOUDONIA.make_state([0, 0, 5], [0, 0, 0], [0, 0, 0.7], [0, 0, 0])
    out = np.zeros(12)
    ABOUDONIA.deriv(0.0, x, f, np.zeros(9), vp, out)
    np.testing.assert_allclose(out, 0.0, atol=1e-12)
    x[3] = 2.0  # flying at 2 m/s along x in calm air: drag −½ρ C_dx A_u v²
    ABOUDONIA.deriv(0.0, x, f, np.zeros(9), vp, out)
    exp = -0.5 * 1.2 * 0.6 * (abs(np.cos(0.7)) * 0.1 + abs(np.sin(0.7)) * 0.1) * 4.0 / 2.25
    assert out[3] == pytest.approx(exp, rel=1e-12)


def test_aboudonia_check_stops_at_its_singularity():
    x = ABOUDONIA.make_state([0, 0, 5], [0, 0, 0], [0, np.radians(89.5), 0], [0, 0, 0])
    assert ABOUDONIA.check(x, pack_vehicle(load_vehicle("aboudonia"))) == int(
        rl.Status.EULER_SINGULAR
    )


def test_malkow_plant_flies_in_the_engine():
    scn = rl.load_scenario("malkow-hover")
    lit = rl.simulate(scn.with_changes(**{"plant.model": "malkow"}))
    rb = rl.simulate(scn)
    assert lit.ok
    np.testing.assert_allclose(lit.dataset["p_W"].values, rb.dataset["p_W"].values, atol=1e-5)


def test_example_table_reproduces_docs_row():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "paper_vs_rigid.py"
    spec = importlib.util.spec_from_file_location("paper_vs_rigid", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    (m, a) = mod.rows((0.1,))
    assert m[2] == pytest.approx(0.0251, rel=0.01)  # docs/paper-models.md, ε = 0.1 rad
    assert a[2] == pytest.approx(0.00346, rel=0.01)
