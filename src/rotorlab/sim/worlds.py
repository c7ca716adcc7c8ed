"""What the loop template binds for the interactions of several vehicles in one world when a
loop has none: :func:`no_interaction` (the interactions themselves, their parameters and
records are :mod:`rotorlab.interactions`'s). It lives apart so that a loop without
interactions does not depend on that module's source (its cache key is the digest of the code
it can contain)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel

FloatArray = NDArray[np.float64]


@kernel
def no_interaction(
    t: float,
    k: int,
    ys: FloatArray,
    ycs: FloatArray,
    alive: NDArray[np.bool_],
    ip: FloatArray,
    wp: FloatArray,
    iw: FloatArray,
    st: NDArray[np.int64],
    wr: FloatArray,
    rps: FloatArray,
    wk: FloatArray | None = None,
) -> None:
    """No world: nothing is added (the interaction kernel's signature,
    :func:`rotorlab.interactions.interact`)."""
    for j in range(iw.shape[0]):
        st[j] = 0
        for i in range(iw.shape[1]):
            iw[j, i] = 0.0
