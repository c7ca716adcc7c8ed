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
    """Compile ``fn`` as a cached single-vehicle kernel (``numba.njit(cache=True)``)."""
    return numba.njit(cache=True)(fn)  # type: ignore[no-any-return]


def helper(fn: F) -> F:
    """Compile a small hot-path helper that numba inlines into its callers.

    Calls between compiled functions pass arrays as structures and count references; for
    the small helpers of the physics step that overhead is several times the arithmetic, so
    they are inlined at numba's IR level (``inline="always"``).
    """
    return numba.njit(cache=True, inline="always")(fn)  # type: ignore[no-any-return]


def parallel_kernel(fn: F) -> F:
    """Compile ``fn`` as a cached kernel that may use ``numba.prange``."""
    return numba.njit(cache=True, parallel=True)(fn)  # type: ignore[no-any-return]
