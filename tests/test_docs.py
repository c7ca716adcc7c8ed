"""Examples are tests: the templates run, and the conventions page mirrors the code."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

import rotorlab as rl
from rotorlab import conventions

DOCS = Path(__file__).parents[1] / "docs"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / "templates" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_controller_template_hovers():
    tmpl = _load("controller_template")
    scn = rl.load_scenario("beuchat-step").with_changes(
        duration_s=2.0,
        reference=[{"kind": "constant", "xyz_m": [0.0, 0.0, 0.3]}],
        **{"initial.rpy_deg": [5.0, -5.0, 10.0]},
    )
    res = rl.simulate(scn, engine="python", controller=tmpl.HoverPD(scn.vehicle.resolve()))
    assert res.ok
    final = res.dataset["p_W"].values[0, -1]
    assert abs(final[2] - 0.3) < 0.02
    assert np.all(np.abs(res.dataset["rpy"].values[0, -1]) < np.radians(0.5))


def test_plant_template_falls_and_lifts():
    tmpl = _load("plant_template")
    from rotorlab.vehicles import load_vehicle, pack_vehicle

    x, xdot = np.array([1.0, 0.0]), np.zeros(2)
    vp = pack_vehicle(load_vehicle("crazyflie"))
    tmpl.deriv(0.0, x, np.zeros(10), np.zeros(9), vp, xdot)
    assert xdot[1] == -9.81
    tmpl.deriv(0.0, x, np.concatenate([np.full(4, 0.1), np.zeros(6)]), np.zeros(9), vp, xdot)
    assert xdot[1] == (0.4 / 0.032 - 9.81)


def test_conventions_page_mirrors_code():
    text = (DOCS / "conventions.md").read_text()
    for name in ("scalar first", "z-y′-x″", "M_layout", "GimbalLockWarning"):
        assert name in text
    for layout in (conventions.MEASUREMENT, conventions.DISTURBANCE):
        assert len(layout) in (9, 12)
    assert "wind_W(3) m/s, F_ext_W(3) N, tau_ext_B(3) N m" in text
    assert "p_W(3), v_W(3), q_WB(4) = (w, x, y, z), w_B(3)" in text
