"""The ``min-snap`` reference kind: piecewise polynomials through waypoints at given times that
minimise the integrated squared snap (Mellinger & Kumar, ICRA 2011, §IV: "Trajectory
generation", the quadratic program of eq. 11 with the waypoint and continuity constraints),
for the position and the yaw.

``[[reference]] kind = "min-snap"``, ``waypoints_m = [[x, y, z], …]`` (≥ 2), ``times_s = […]``
(one per waypoint, strictly increasing), optional ``yaw_deg = […]`` (one per waypoint; default
0). Before the first time the reference holds the first waypoint, after the last the last
(every derivative 0 there).

The problem, per axis (x, y, z, yaw), with n segments of durations T_k: polynomials of degree 7
in the segment's own time τ = (t − t_k)/T_k ∈ [0, 1], p_k(τ) = Σᵢ c_{k,i} τⁱ, minimising
Σ_k ∫ (d⁴p/dt⁴)² dt = Σ_k c_kᵀ H c_k / T_k⁷ (H_ij = i!/(i−4)! · j!/(j−4)! / (i + j − 7), i, j ≥ 4)
subject to: each segment starts and ends at its waypoints; velocity, acceleration, jerk and
snap continuous at every interior waypoint (d^m p/dt^m = T^−m d^m p/dτ^m); velocity,
acceleration and jerk zero at the first and last waypoint (rest to rest). An equality-
constrained quadratic program, solved exactly through its KKT system (one linear solve with
scipy; no QP solver). Its optimum is also continuous in the 5th and 6th derivatives at the
interior waypoints (the Euler–Lagrange condition of the snap integral: a spline of degree 7
is C⁶ at its knots), which the tests use as a check of optimality.

Deviation (stated): M&K 2011 also optimise the segment times (their §IV-B, gradient descent on
the times); here the times are the user's (``times_s``), as the issue and most tools do.

Parameter record: ``[n, t_0 … t_n, coefficients]`` with the coefficients of segment k, axis a
(x, y, z, yaw), power i at ``n + 2 + 32 k + 8 a + i``.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import kernel
from rotorlab.blocks import Block, BlockSpec, BuildContext, references
from rotorlab.conventions import N_REF

FloatArray = NDArray[np.float64]
DEGREE = 7
N_COEF = DEGREE + 1  # per segment and axis
N_AXES = 4  # x, y, z, yaw
SEG = N_COEF * N_AXES  # record entries per segment
MAX_WAYPOINTS = 1000
_FACT = [math.factorial(i) for i in range(N_COEF)]


def _deriv_factors(m: int) -> FloatArray:
    """d^m τⁱ/dτ^m = i!/(i−m)! τ^(i−m): the factor of each power i (0 below m)."""
    return np.array([_FACT[i] / _FACT[i - m] if i >= m else 0.0 for i in range(N_COEF)])


def _row(m: int, tau: float, dur: float) -> FloatArray:
    """The row that maps a segment's coefficients to d^m p/dt^m at τ (segment duration dur)."""
    f = _deriv_factors(m)
    powers = np.array([tau ** (i - m) if i >= m else 0.0 for i in range(N_COEF)])
    return f * powers / dur**m


def _snap_cost(dur: float) -> FloatArray:
    """H / T⁷: ∫₀ᵀ (d⁴p/dt⁴)² dt = cᵀ (H / T⁷) c for one segment of duration T."""
    h = np.zeros((N_COEF, N_COEF))
    f = _deriv_factors(4)
    for i in range(4, N_COEF):
        for j in range(4, N_COEF):
            h[i, j] = f[i] * f[j] / (i + j - 7)
    return h / dur**7


def constraints(values: FloatArray, durations: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The equality constraints A c = b on one axis's coefficients (8 n, segment after
    segment) through ``values`` (n + 1) with segment ``durations`` (n) (module text)."""
    n = len(durations)
    rows: list[FloatArray] = []
    rhs: list[float] = []

    def put(k: int, row: FloatArray, value: float, nxt: FloatArray | None = None) -> None:
        a = np.zeros(N_COEF * n)
        a[N_COEF * k : N_COEF * (k + 1)] = row
        if nxt is not None:  # minus the same derivative at the start of segment k + 1
            a[N_COEF * (k + 1) : N_COEF * (k + 2)] = -nxt
        rows.append(a)
        rhs.append(value)

    for k in range(n):  # each segment from its waypoint to the next
        put(k, _row(0, 0.0, durations[k]), values[k])
        put(k, _row(0, 1.0, durations[k]), values[k + 1])
    for k in range(n - 1):  # velocity … snap continuous at the interior waypoints
        for m in range(1, 5):
            put(k, _row(m, 1.0, durations[k]), 0.0, _row(m, 0.0, durations[k + 1]))
    for m in range(1, 4):  # at rest at both ends
        put(0, _row(m, 0.0, durations[0]), 0.0)
        put(n - 1, _row(m, 1.0, durations[n - 1]), 0.0)
    return np.array(rows), np.array(rhs)


def snap_cost(durations: FloatArray) -> FloatArray:
    """Q of the cost cᵀ Q c = Σ_k ∫ (d⁴p/dt⁴)² dt over the segments (block diagonal)."""
    return np.asarray(scipy.linalg.block_diag(*(_snap_cost(d) for d in durations)))


def solve_axis(values: FloatArray, durations: FloatArray) -> FloatArray:
    """The minimum-snap coefficients (n, 8) of one axis: min cᵀ Q c subject to A c = b
    (:func:`constraints`, :func:`snap_cost`), through its KKT system
    [2Q Aᵀ; A 0] [c; λ] = [0; b]."""
    a, b = constraints(values, durations)
    q = snap_cost(durations)
    nv, nc = q.shape[0], a.shape[0]
    kkt = np.block([[2.0 * q, a.T], [a, np.zeros((nc, nc))]])
    sol = scipy.linalg.solve(kkt, np.concatenate([np.zeros(nv), b]))
    return sol[:nv].reshape(len(durations), N_COEF)


def min_snap_record(waypoints: FloatArray, times: FloatArray, yaw: FloatArray) -> FloatArray:
    """The kernel's parameter record for waypoints (n + 1, 3) [m], times (n + 1) [s] and yaw
    (n + 1) [rad]."""
    times = np.asarray(times, dtype=float)
    durations = np.diff(times)
    n = len(durations)
    values = np.column_stack([np.asarray(waypoints, dtype=float), np.asarray(yaw, dtype=float)])
    coef = np.zeros((n, N_AXES, N_COEF))
    for a in range(N_AXES):
        if np.all(values[:, a] == values[0, a]):  # a constant: exactly, without a solve
            coef[:, a, 0] = values[0, a]
        else:
            coef[:, a, :] = solve_axis(values[:, a], durations)
    return np.concatenate([[float(n)], times, coef.ravel()])


@kernel
def min_snap(t: float, rp: FloatArray, r: FloatArray) -> None:
    """The piecewise polynomial of ``rp`` (:func:`min_snap_record`) at time ``t`` into ``r``:
    position, velocity, acceleration, yaw and its two rates, jerk and snap (the 18 entries)."""
    for j in range(r.shape[0]):
        r[j] = 0.0
    n = int(rp[0])
    t0 = rp[1]
    tn = rp[1 + n]
    moving = True
    if t <= t0:
        k, tau, moving = 0, 0.0, False
    elif t >= tn:
        k, tau, moving = n - 1, 1.0, False
    else:
        lo, hi = 0, n - 1  # the segment: t_k ≤ t < t_{k+1}, by bisection
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if rp[1 + mid] <= t:
                lo = mid
            else:
                hi = mid - 1
        k = lo
        tau = (t - rp[1 + k]) / (rp[2 + k] - rp[1 + k])
    dur = rp[2 + k] - rp[1 + k]
    base = n + 2 + SEG * k
    full = r.shape[0] >= N_REF
    for a in range(N_AXES):
        o = base + N_COEF * a
        # Horner for the value and each derivative m = 0 … 4 in τ (powers i ≥ m), then / T^m
        d0 = d1 = d2 = d3 = d4 = 0.0
        for i in range(DEGREE, -1, -1):
            c = rp[o + i]
            d0 = d0 * tau + c
            if i >= 1:
                d1 = d1 * tau + c * i
            if i >= 2:
                d2 = d2 * tau + c * (i * (i - 1))
            if i >= 3:
                d3 = d3 * tau + c * (i * (i - 1) * (i - 2))
            if i >= 4:
                d4 = d4 * tau + c * (i * (i - 1) * (i - 2) * (i - 3))
        if not moving:  # held: at rest
            d1 = d2 = d3 = d4 = 0.0
        if a < 3:
            r[a] = d0
            r[3 + a] = d1 / dur
            r[6 + a] = d2 / (dur * dur)
            if full:
                r[12 + a] = d3 / (dur * dur * dur)
                r[15 + a] = d4 / (dur * dur * dur * dur)
        else:
            r[9] = d0
            r[10] = d1 / dur
            r[11] = d2 / (dur * dur)


Finite = Annotated[float, Field(allow_inf_nan=False)]


class MinSnapSpec(BlockSpec):
    """``[[reference]] kind = "min-snap"``: the whole reference (module text)."""

    kind: str = "min-snap"
    waypoints_m: tuple[tuple[Finite, Finite, Finite], ...]
    """The waypoints [x, y, z] [m], at least two."""
    times_s: tuple[Finite, ...]
    """When each waypoint is reached [s], strictly increasing, from ≥ 0."""
    yaw_deg: tuple[Finite, ...] | None = None
    """The yaw at each waypoint [deg] (unset: 0 throughout)."""

    @model_validator(mode="after")
    def _check(self) -> MinSnapSpec:
        n = len(self.waypoints_m)
        if n < 2:
            raise ValueError(f"waypoints_m: at least 2 waypoints, got {n}")
        if n > MAX_WAYPOINTS:
            raise ValueError(f"waypoints_m: at most {MAX_WAYPOINTS} waypoints, got {n}")
        if len(self.times_s) != n:
            raise ValueError(f"times_s: one per waypoint ({n}), got {len(self.times_s)}")
        if self.times_s[0] < 0.0:
            raise ValueError(f"times_s[0]: must be ≥ 0 s, got {self.times_s[0]}")
        for i in range(1, n):
            if not self.times_s[i] > self.times_s[i - 1]:
                raise ValueError(
                    f"times_s[{i}]: must be after times_s[{i - 1}] = {self.times_s[i - 1]} s, "
                    f"got {self.times_s[i]} s"
                )
        if self.yaw_deg is not None and len(self.yaw_deg) != n:
            raise ValueError(f"yaw_deg: one per waypoint ({n}), got {len(self.yaw_deg)}")
        return self

    def yaw_rad(self) -> FloatArray:
        if self.yaw_deg is None:
            return np.zeros(len(self.waypoints_m))
        return np.radians(np.asarray(self.yaw_deg, dtype=float))


@references.register(
    "min-snap",
    spec=MinSnapSpec,
    description="minimum-snap polynomials through waypoints at times (Mellinger & Kumar 2011)",
)
def build(specs: tuple[MinSnapSpec, ...], ctx: BuildContext) -> Block:
    """The whole reference: one ``min-snap`` entry."""
    if len(specs) != 1:
        raise ValueError(f"reference: min-snap is the whole reference, got {len(specs)} entries")
    s = specs[0]
    rec = min_snap_record(
        np.asarray(s.waypoints_m, dtype=float), np.asarray(s.times_s), s.yaw_rad()
    )
    return Block(kernels={"ref": min_snap}, params=rec)


__all__ = ["MinSnapSpec", "constraints", "min_snap", "min_snap_record", "snap_cost", "solve_axis"]
