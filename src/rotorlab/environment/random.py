"""Per-vehicle random streams inside kernels: xoshiro256** with ziggurat normals.

Each vehicle carries its own 4-word state (seeded from ``numpy.random.SeedSequence`` per
vehicle and per block, see :mod:`rotorlab.experiments.runner`), so draws never depend on
thread count or batch position. xoshiro256** (Blackman & Vigna 2018) is written out here
because numba's own generator is one global stream per thread.

Normals come from the ziggurat method (Marsaglia & Tsang 2000, "The Ziggurat Method for
Generating Random Variables", J. Statistical Software 5(8)) with 256 layers, the method
numpy's own ``Generator.standard_normal`` uses. Of each 64-bit draw the low 8 bits pick the
layer, bit 8 the sign and the top 53 bits the abscissa: disjoint bits, so layer and value are
independent (Doornik 2005 showed the bias when they share bits). About 98 % of draws return
after one draw, a table lookup, a multiply and a compare; the rest take the wedge or tail
test (:func:`_normal_slow`, inlined too: as a call it slowed the common path as well, 16 vs
3.3 ns per draw in a loop of draws, and the P6 realistic batch gained ×1.29 instead of ×1.84).
Before, this module drew one Box–Muller normal per call (a log, a sqrt and a cos, ~30-45 ns;
the Dryden update's six per step were 22 % of the FL + DOB loop). The ziggurat draws other
numbers for the same seed (same distribution): every turbulent or noisy run changed with it
once, and campaign and tuning fingerprints (which hash this file) refuse to resume a folder
made with the old draws.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import helper, kernel

U64 = NDArray[np.uint64]

ZIGGURAT_LAYERS = 256
ZIGGURAT_R = 3.6541528853610088
"""Where the tail starts for 256 layers (Marsaglia & Tsang 2000)."""


def _ziggurat_tables(n: int, r: float) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The layers' right edges ``x`` (n + 1 entries, ``x[n] = 0``) and heights ``f(x)`` for
    f(x) = exp(-x²/2), and the common layer area v (Marsaglia & Tsang 2000).

    Layer i ≥ 1 is the rectangle [0, x[i]] × [f(x[i]), f(x[i+1])] of area v, so
    f(x[i+1]) = f(x[i]) + v / x[i]. Layer 0 is the base [0, r] × [0, f(r)] plus the tail beyond
    r, area v = r f(r) + ∫_r^∞ f; ``x[0] = v / f(r)`` is its width as a rectangle. With r to 17
    digits the top layer's area matches v to 1.4e-13 (relative); ``x[n] = 0`` closes it."""

    def f(x: float) -> float:
        return math.exp(-0.5 * x * x)

    v = r * f(r) + math.sqrt(math.pi / 2.0) * math.erfc(r / math.sqrt(2.0))
    x = np.zeros(n + 1)
    x[0], x[1] = v / f(r), r
    for i in range(1, n - 1):
        x[i + 1] = math.sqrt(-2.0 * math.log(f(x[i]) + v / x[i]))
    fx = np.array([f(xi) for xi in x])
    fx[0] = 0.0  # the base layer has no wedge (its overhang is the tail)
    return x, fx, v


_ZX, _ZF, ZIGGURAT_V = _ziggurat_tables(ZIGGURAT_LAYERS, ZIGGURAT_R)
_ZW = _ZX * 2.0**-53  # abscissa per unit of the 53-bit integer
_ZX.flags.writeable = _ZF.flags.writeable = _ZW.flags.writeable = False
_POINT, _TAIL_A, _TAIL_B, _WEDGE = 0, 1, 2, 3  # what _normal_slow's next draw is for


@helper
def _rotl(x: np.uint64, k: int) -> np.uint64:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@helper
def next_u64(s: U64) -> np.uint64:
    """Next 64-bit output of xoshiro256** and the state update, in place."""
    result = _rotl(s[1] * np.uint64(5), 7) * np.uint64(9)
    t = s[1] << np.uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return result


@helper
def _unit(r: np.uint64) -> float:
    """Uniform on (0, 1) from a draw: its top 53 bits, offset by half an ulp so 0 never occurs."""
    return (float(np.int64(r >> np.uint64(11))) + 0.5) * (1.0 / 9007199254740992.0)


@helper
def uniform(s: U64) -> float:
    """Uniform on (0, 1) (:func:`_unit` of the next draw)."""
    return _unit(next_u64(s))


@helper
def _point(r: np.uint64) -> tuple[int, float, float]:
    """A ziggurat point from one draw: layer (low 8 bits), abscissa in [0, x[layer]) (top 53
    bits) and sign (bit 8, as ±1.0: multiplied, not branched on)."""
    i = int(np.int64(r & np.uint64(255)))  # int64 (numba: int() of a uint64 stays uint64)
    x = float(np.int64(r >> np.uint64(11))) * _ZW[i]
    return i, x, 1.0 - 2.0 * float(np.int64((r >> np.uint64(8)) & np.uint64(1)))


@helper
def normal(s: U64) -> float:
    """Standard normal by the ziggurat (module docstring): one draw; the layer's inner
    rectangle accepts ~98 % of them, the rest go to :func:`_normal_slow`."""
    i, x, sign = _point(next_u64(s))
    if x < _ZX[i + 1]:
        return sign * x
    return _normal_slow(s, i, x, sign)


@helper
def _normal_slow(s: U64, i: int, x: float, sign: float) -> float:
    """The ziggurat's rare paths (Marsaglia & Tsang 2000) for a point of layer i
    outside its inner rectangle: in the base layer (i = 0) it stands for the tail beyond r,
    drawn by Marsaglia's method (a = -ln(u1)/r, b = -ln(u2) until 2b > a², then r + a); in a
    wedge it is kept where a uniform height falls under the curve, else a new point is drawn.

    Written as one loop with one draw per pass (``stage`` says what the draw is for) so that
    each inlined copy holds one xoshiro step, not four: the draws and their order are those of
    the textbook nesting."""
    a = 0.0
    stage = _TAIL_A if i == 0 else _WEDGE
    while True:
        r = next_u64(s)
        if stage == _POINT:  # a new point, tested as in normal()
            i, x, sign = _point(r)
            if x < _ZX[i + 1]:
                return sign * x
            stage = _TAIL_A if i == 0 else _WEDGE
            continue
        u = _unit(r)
        if stage == _TAIL_A:
            a = -math.log(u) / ZIGGURAT_R
            stage = _TAIL_B
        elif stage == _TAIL_B:
            if -2.0 * math.log(u) > a * a:
                return sign * (ZIGGURAT_R + a)
            stage = _TAIL_A
        else:
            if _ZF[i] + u * (_ZF[i + 1] - _ZF[i]) < math.exp(-0.5 * x * x):
                return sign * x
            stage = _POINT


@kernel
def normals(s: U64, n: int) -> NDArray[np.float64]:
    """``n`` consecutive standard normals of stream ``s`` (advanced in place): for tests and
    for looking at the generator from Python."""
    out = np.empty(n)
    for k in range(n):
        out[k] = normal(s)
    return out
