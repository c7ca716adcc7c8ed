"""Per-vehicle random streams inside kernels: xoshiro256** with Box–Muller normals.

Each vehicle carries its own 4-word state (seeded from ``numpy.random.SeedSequence`` per
vehicle and per block, see :mod:`rotorlab.experiments.runner`), so draws never depend on
thread count or batch position. xoshiro256** (Blackman & Vigna 2018) is written out here
because numba's own generator is one global stream per thread.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import helper

U64 = NDArray[np.uint64]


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
def uniform(s: U64) -> float:
    """Uniform on (0, 1): the top 53 bits, offset by half an ulp so 0 never occurs."""
    return (float(next_u64(s) >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@helper
def normal(s: U64) -> float:
    """Standard normal by Box–Muller (one of the pair; simple and exactly reproducible)."""
    u1 = uniform(s)
    u2 = uniform(s)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
