"""Micro-benchmark of one RK4 step of ``beuchat-step``'s physics (docs/engine.md, "Where the
time goes"): what the bound kernels cost against the same physics written with scalars only.

    python benchmarks/step_micro.py [--steps 100000] [--rounds 20]

Three variants, compiled into one process and timed in turn (order reversed every other
round), each integrating the Crazyflie (quaternion rigid body + four thrust lags, constant
commands slightly above hover, no disturbance) for ``--steps`` chained steps:

* ``bound, run-time sizes``: the loop module's ``step`` kernel with workspaces whose lengths
  numba only knows at run time (the loop before ``Bindings.rotors``/``states``);
* ``bound, constant sizes``: the same kernel with workspaces of compile-time length (heap
  arrays);
* ``bound, stack``: the same with every work array and the state on the stack
  (``rotorlab._jit.scratch``: LLVM knows they alias nothing; the loop keeps its work arrays
  there, the state in a heap copy);
* ``scalars only``: the same equations written by hand for this vehicle, the state in tuples,
  no arrays between stages and no drag code — a bound on what the scalar code per vehicle can
  reach, not a replacement (it knows nothing of blocks).

All three must end in the same state to round-off (printed). Report the medians and the
median of per-round ratios to the first variant.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numba
import numpy as np

import rotorlab as rl
from rotorlab._jit import FASTMATH, scratch
from rotorlab.experiments import runner
from rotorlab.sim.engine import compile_engine
from rotorlab.vehicles.kernel import R_C, R_TAU, R_X, R_Y, VP_G, VP_J, VP_JINV, VP_MASS, VP_ROTORS

OPTS: dict[str, Any] = {"fastmath": set(FASTMATH), "error_model": "numpy"}
N = 4  # rotors of the Crazyflie
NX = 13 + N
N1 = 2 * N + 2  # the plant input: thrusts, speeds, H, Ḣ


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=20)
    a = ap.parse_args()

    s = runner.build(rl.load_scenario("beuchat-step"))
    step = compile_engine(s.bindings).module.step
    project = s.bindings.kernels["plant"]["project"]
    vp = np.ascontiguousarray(s.params.vp[0])
    x0 = np.ascontiguousarray(s.state0.xf[0]).copy()
    cmd = np.full(N, 1.001 * s.vehicle.weight_N / N)
    h = s.clock.h

    @numba.njit(inline="always", **OPTS)
    def fly(steps: int, h: float, xf: Any, c: Any, eff: Any, d: Any, vp: Any, k1: Any, k2: Any,
            k3: Any, k4: Any, xt: Any, fb: Any) -> float:  # fmt: skip
        """The chained steps every variant times (inlined: the variants differ only in how
        their arrays are allocated, which the inlined loop sees)."""
        for k in range(steps):
            step(k * h, h, xf, c, eff, d, vp, 13, k1, k2, k3, k4, xt, fb)
            project(xf)
        return float(xf[2])

    @numba.njit(**OPTS)
    def bound_runtime(steps: int, xf: Any, cmd: Any, vp: Any, h: float) -> float:
        n, nr = xf.shape[0], cmd.shape[0]
        k1, k2, k3, k4, xt = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        eff, d, fb = np.ones(nr), np.zeros(9), np.zeros(nr + 1)
        return fly(steps, h, xf, cmd, eff, d, vp, k1, k2, k3, k4, xt, fb)

    @numba.njit(**OPTS)
    def bound_constant(steps: int, xf: Any, cmd: Any, vp: Any, h: float) -> float:
        k1, k2, k3, k4, xt = np.zeros(NX), np.zeros(NX), np.zeros(NX), np.zeros(NX), np.zeros(NX)
        c, eff, d, fb = np.zeros(N), np.ones(N), np.zeros(9), np.zeros(N1)
        for i in range(N):
            c[i] = cmd[i]
        return fly(steps, h, xf, c, eff, d, vp, k1, k2, k3, k4, xt, fb)

    @numba.njit(**OPTS)
    def bound_stack(steps: int, xf0: Any, cmd: Any, vp: Any, h: float) -> float:
        k1, k2, k3, k4 = scratch(NX, NX), scratch(NX, NX), scratch(NX, NX), scratch(NX, NX)
        xt, xf, c, eff = scratch(NX, NX), scratch(NX, NX), scratch(N, N), scratch(N, N)
        d, fb = scratch(9, 9), scratch(N1, N1)
        for i in range(NX):
            xf[i] = xf0[i]
        for i in range(N):
            c[i] = cmd[i]
            eff[i] = 1.0
        return fly(steps, h, xf, c, eff, d, vp, k1, k2, k3, k4, xt, fb)

    variants = {
        "bound, run-time sizes": bound_runtime,
        "bound, constant sizes": bound_constant,
        "bound, stack": bound_stack,
        "scalars only": scalars_only,
    }
    finals = {k: f(a.steps, x0.copy(), cmd, vp, h) for k, f in variants.items()}
    print("final z [m]:", {k: f"{v:.12g}" for k, v in finals.items()})
    times: dict[str, list[float]] = {k: [] for k in variants}
    for r in range(a.rounds):
        items = list(variants.items())
        for k, f in items if r % 2 == 0 else reversed(items):
            t = time.perf_counter()
            f(a.steps, x0.copy(), cmd, vp, h)
            times[k].append((time.perf_counter() - t) / a.steps * 1e9)
    first = times["bound, run-time sizes"]
    for k, v in times.items():
        ratio = statistics.median(x / y for x, y in zip(v, first))
        print(f"{k:>22}: median {statistics.median(v):.0f} ns/step, ratio to the first {ratio:.3f}")


@numba.njit(inline="always", **OPTS)
def _rhs(x: Any, c: Any, vp: Any) -> Any:
    """ẋ of the quaternion rigid body (S2 eq. 2.5, 2.8, 2.16) and N thrust lags, no drag."""
    qw, qx, qy, qz, wx, wy, wz = x[6], x[7], x[8], x[9], x[10], x[11], x[12]
    a = (x[13], x[14], x[15], x[16])
    ft = a[0] + a[1] + a[2] + a[3]
    y0, x0, c0 = VP_ROTORS + R_Y * N, VP_ROTORS + R_X * N, VP_ROTORS + R_C * N
    tx = a[0] * vp[y0] + a[1] * vp[y0 + 1] + a[2] * vp[y0 + 2] + a[3] * vp[y0 + 3]
    ty = -(a[0] * vp[x0] + a[1] * vp[x0 + 1] + a[2] * vp[x0 + 2] + a[3] * vp[x0 + 3])
    tz = a[0] * vp[c0] + a[1] * vp[c0 + 1] + a[2] * vp[c0 + 2] + a[3] * vp[c0 + 3]
    m = vp[VP_MASS]
    r02, r12 = 2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    j, ji = VP_J, VP_JINV
    hx = vp[j] * wx + vp[j + 1] * wy + vp[j + 2] * wz
    hy = vp[j + 3] * wx + vp[j + 4] * wy + vp[j + 5] * wz
    hz = vp[j + 6] * wx + vp[j + 7] * wy + vp[j + 8] * wz
    rx, ry, rz = tx - (wy * hz - wz * hy), ty - (wz * hx - wx * hz), tz - (wx * hy - wy * hx)
    tau = VP_ROTORS + R_TAU * N
    return (
        x[3], x[4], x[5], r02 * ft / m, r12 * ft / m, r22 * ft / m - vp[VP_G],
        0.5 * (-qx * wx - qy * wy - qz * wz), 0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy - qx * wz + qz * wx), 0.5 * (qw * wz + qx * wy - qy * wx),
        vp[ji] * rx + vp[ji + 1] * ry + vp[ji + 2] * rz,
        vp[ji + 3] * rx + vp[ji + 4] * ry + vp[ji + 5] * rz,
        vp[ji + 6] * rx + vp[ji + 7] * ry + vp[ji + 8] * rz,
        (c[0] - a[0]) / vp[tau], (c[1] - a[1]) / vp[tau + 1],
        (c[2] - a[2]) / vp[tau + 2], (c[3] - a[3]) / vp[tau + 3],
    )  # fmt: skip


@numba.njit(inline="always", **OPTS)
def _axpy(x: Any, k: Any, c: float) -> Any:
    """x + c k for 17-tuples."""
    return (
        x[0] + c * k[0], x[1] + c * k[1], x[2] + c * k[2], x[3] + c * k[3], x[4] + c * k[4],
        x[5] + c * k[5], x[6] + c * k[6], x[7] + c * k[7], x[8] + c * k[8], x[9] + c * k[9],
        x[10] + c * k[10], x[11] + c * k[11], x[12] + c * k[12], x[13] + c * k[13],
        x[14] + c * k[14], x[15] + c * k[15], x[16] + c * k[16],
    )  # fmt: skip


@numba.njit(inline="always", **OPTS)
def _sum4(a: Any, b: Any, c: Any, d: Any) -> Any:
    """k1 + 2 k2 + 2 k3 + k4 for 17-tuples."""
    return (
        a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0], a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1],
        a[2] + 2.0 * b[2] + 2.0 * c[2] + d[2], a[3] + 2.0 * b[3] + 2.0 * c[3] + d[3],
        a[4] + 2.0 * b[4] + 2.0 * c[4] + d[4], a[5] + 2.0 * b[5] + 2.0 * c[5] + d[5],
        a[6] + 2.0 * b[6] + 2.0 * c[6] + d[6], a[7] + 2.0 * b[7] + 2.0 * c[7] + d[7],
        a[8] + 2.0 * b[8] + 2.0 * c[8] + d[8], a[9] + 2.0 * b[9] + 2.0 * c[9] + d[9],
        a[10] + 2.0 * b[10] + 2.0 * c[10] + d[10], a[11] + 2.0 * b[11] + 2.0 * c[11] + d[11],
        a[12] + 2.0 * b[12] + 2.0 * c[12] + d[12], a[13] + 2.0 * b[13] + 2.0 * c[13] + d[13],
        a[14] + 2.0 * b[14] + 2.0 * c[14] + d[14], a[15] + 2.0 * b[15] + 2.0 * c[15] + d[15],
        a[16] + 2.0 * b[16] + 2.0 * c[16] + d[16],
    )  # fmt: skip


@numba.njit(**OPTS)
def scalars_only(steps: int, xf: Any, cmd: Any, vp: Any, h: float) -> float:
    """RK4 on 17-tuples with ``_rhs``, then the quaternion renormalised (the plant's policy)."""
    x = (
        xf[0], xf[1], xf[2], xf[3], xf[4], xf[5], xf[6], xf[7], xf[8], xf[9], xf[10], xf[11],
        xf[12], xf[13], xf[14], xf[15], xf[16],
    )  # fmt: skip
    for _ in range(steps):
        k1 = _rhs(x, cmd, vp)
        k2 = _rhs(_axpy(x, k1, 0.5 * h), cmd, vp)
        k3 = _rhs(_axpy(x, k2, 0.5 * h), cmd, vp)
        k4 = _rhs(_axpy(x, k3, h), cmd, vp)
        x = _axpy(x, _sum4(k1, k2, k3, k4), h / 6.0)
        q = np.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        x = (
            x[0], x[1], x[2], x[3], x[4], x[5], x[6] / q, x[7] / q, x[8] / q, x[9] / q, x[10],
            x[11], x[12], x[13], x[14], x[15], x[16],
        )  # fmt: skip
    return float(x[2])


if __name__ == "__main__":
    main()
