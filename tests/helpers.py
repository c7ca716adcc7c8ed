"""Helpers of the tests: open-loop integration with the engine's own step kernel, and the
check that a command failed in one line."""

from __future__ import annotations

import numpy as np

from rotorlab.plants import PlantModel
from rotorlab.sim.engine import Bindings, compile_engine


def engine_for(plant: PlantModel, integrator: str = "rk4"):
    return compile_engine(Bindings.default(plant, integrator=integrator)).module


def integrate(plant, x0, thrust, vp, t_end, h, *, integrator="rk4", d=None, project=True):
    """Integrate plant + (instant) motors with constant rotor thrusts; returns the state."""
    eng = engine_for(plant, integrator)
    n = len(thrust)
    xf = np.concatenate([np.asarray(x0, dtype=float), np.asarray(thrust, dtype=float)])
    cmd = np.asarray(thrust, dtype=float)
    d = np.zeros(9) if d is None else np.asarray(d, dtype=float)
    ws = [np.zeros(xf.shape[0]) for _ in range(5)]
    eff = np.ones(n)
    fb = np.zeros(2 * n + 2)
    steps = round(t_end / h)
    for k in range(steps):
        eng.step(k * h, h, xf, cmd, eff, d, vp, plant.n_states, *ws, fb)
        if project:
            plant.project(xf)
    return xf


def assert_drivers_agree(compiled, python, names=("x",), atol=1e-12):
    """The compiled loop and the Python driver (the same template run as Python, with the same
    compiled kernels) fly the same numbers to round-off. Not bit for bit: the compiled loop is
    specialised for the rotor count and fuses multiply-adds (``rotorlab._jit.FASTMATH``) where
    its inlined code allows, which the kernels compiled on their own cannot match in the last
    bits (measured: 7e-18 on ``beuchat-step`` over 6 s)."""
    for name in names:
        np.testing.assert_allclose(
            compiled.dataset[name].values, python.dataset[name].values, rtol=0, atol=atol,
            err_msg=name,
        )  # fmt: skip


def one_line_error(res, *needles):
    """A CLI result that failed as a user error must: exit 2, one line ``error: …`` holding
    every needle, no traceback."""
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output
    assert "Traceback" not in res.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]
