"""Print the table of docs/paper-models.md: literal paper plants vs the rigid body, open loop.

python examples/paper_vs_rigid.py
"""

from __future__ import annotations

import numpy as np

import rotorlab as rl
from rotorlab.plants import ABOUDONIA, MALKOW, RIGID_BODY
from rotorlab.sim.engine import Bindings, compile_engine
from rotorlab.vehicles import load_vehicle, pack_vehicle


def integrate(plant, x0, f, vp, t_end, h):
    eng = compile_engine(Bindings.default(plant)).module
    eff = np.ones(len(f))
    xf = np.concatenate([x0, f])
    ws = [np.zeros(xf.shape[0]) for _ in range(5)]
    fb = np.zeros(2 * len(f) + 2)  # the plant's input: thrusts, speeds, H, Ḣ
    for k in range(round(t_end / h)):
        eng.step(k * h, h, xf, f, eff, np.zeros(9), vp, plant.n_states, *ws, fb)
        plant.project(xf)
    return xf


def rows(eps_values=(0.01, 0.05, 0.1, 0.2, 0.4)):
    out = []
    for eps in eps_values:
        for name, plant, veh, idx in (
            ("malkow", MALKOW, load_vehicle("malkow"), [0, 2, 4]),
            ("aboudonia", ABOUDONIA, load_vehicle("aboudonia").replace(drag_areas_m2=(0, 0, 0)),
             [0, 1, 2]),
        ):  # fmt: skip
            vp, f = pack_vehicle(veh), rl.hover_thrusts(veh).thrusts_N
            rpy = [eps, -eps, 0.0]
            w = [eps, eps, -eps] if name == "malkow" else [0.0, 0.0, 0.0]
            xa = integrate(plant, plant.make_state([0, 0, 1], [0, 0, 0], rpy, w), f, vp, 1.0, 1e-3)
            xr = integrate(RIGID_BODY, RIGID_BODY.make_state([0, 0, 1], [0, 0, 0], rpy, w), f, vp,
                           1.0, 1e-3)  # fmt: skip
            pr = xr[0:3] * (np.array([-1.0, -1.0, 1.0]) if name == "aboudonia" else 1.0)
            out.append((name, eps, float(np.linalg.norm(xa[idx] - pr)),
                        float(np.linalg.norm(xr[0:3] - [0, 0, 1]))))  # fmt: skip
    return out


if __name__ == "__main__":
    for name, eps, diff, moved in rows():
        print(
            f"| {name} | {eps:.2f} rad ({np.degrees(eps):.1f} deg) | {diff:.3g} m | {moved:.3g} m |"
        )
