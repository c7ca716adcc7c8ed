"""The one place that decides how kernels are compiled.

Kernels are plain Python in the subset numba compiles. ``NUMBA_DISABLE_JIT=1`` (numba's own
switch) runs every kernel as ordinary Python, so any equation can be stepped through with a
debugger.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])


def kernel(fn: F) -> F:
    """Compile ``fn`` as a cached single-vehicle block kernel.

    Kernels are inlined into the compiled loop at numba's IR level (``inline="always"``):
    calls between compiled functions pass arrays as structures with reference counting, and
    for the physics step that overhead was measured at several times the arithmetic.
    """
    return numba.njit(cache=True, inline="always", error_model="numpy")(fn)  # type: ignore[return-value]


def helper(fn: F) -> F:
    """Compile a small hot-path helper that numba inlines into its callers.

    Calls between compiled functions pass arrays as structures and count references; for
    the small helpers of the physics step that overhead is several times the arithmetic, so
    they are inlined at numba's IR level (``inline="always"``).
    """
    return numba.njit(cache=True, inline="always", error_model="numpy")(fn)  # type: ignore[return-value]


def loop(fn: F) -> F:
    """Compile a loop driver (called once per run, so not inlined)."""
    return numba.njit(cache=True, error_model="numpy")(fn)  # type: ignore[return-value]


def parallel_kernel(fn: F) -> F:
    """Compile ``fn`` as a cached kernel that may use ``numba.prange``."""
    return numba.njit(cache=True, parallel=True, error_model="numpy")(fn)  # type: ignore[return-value]
