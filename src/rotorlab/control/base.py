"""The controller interface for blocks written as plain Python objects.

Compiled controllers are a pair of kernels (``outer``, ``inner``; see
:mod:`rotorlab.sim.engine`). A controller written as a Python object derives from
:class:`AbstractController` and runs through the Python loop driver
(``rl.simulate(..., engine="python", controller=obj)``), which calls it at the same ticks with
the same data. ``docs/templates/controller_template.py`` is a copy-and-edit starting point.
"""

from __future__ import annotations

import abc

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class AbstractController(abc.ABC):
    """A two-rate controller.

    ``outer`` runs at the outer rate with the measurement ``y`` (12) and the reference ``r``
    (18: :data:`rotorlab.conventions.REFERENCE`: 12 entries, then jerk and snap, see
    :mod:`rotorlab.references`); ``inner`` runs at the inner rate, writes the per-rotor thrust
    commands [N] and returns the number of rotors it clipped (the actuator block clips to the
    rotors' limits in any case and counts what it clipped). Return a non-zero
    :class:`rotorlab.status.Status` code from ``outer`` to stop the run.
    """

    @abc.abstractmethod
    def reset(self) -> None:
        """Put the controller in its initial state (called before every run)."""

    @abc.abstractmethod
    def outer(self, t: float, y: FloatArray, r: FloatArray) -> int:
        """Outer-loop update; returns 0 or a status code."""

    @abc.abstractmethod
    def inner(self, t: float, y: FloatArray, cmd: FloatArray) -> int:
        """Inner-loop update writing ``cmd`` (N) in place; returns the clipped-rotor count."""


class KernelController(AbstractController):
    """A compiled controller: kernel pair, parameter vector ``cp`` and initial state ``cs0``.

    Given to ``rl.simulate(..., controller=KernelController(...))`` the compiled engine binds
    the kernels into its loop (they must be top-level ``@kernel`` functions of an importable
    module). The Python driver uses it to run the built-in controllers with exactly the kernels the
    compiled driver uses, so the two drivers can be compared number for number.
    """

    def __init__(self, outer_k: object, inner_k: object, cp: FloatArray, cs0: FloatArray):
        self._outer = outer_k
        self._inner = inner_k
        self._cp = np.array(cp, dtype=float)
        self._cs0 = np.array(cs0, dtype=float)
        self.cs = self._cs0.copy()

    @property
    def outer_kernel(self) -> object:
        return self._outer

    @property
    def inner_kernel(self) -> object:
        return self._inner

    @property
    def params(self) -> FloatArray:
        return self._cp.copy()

    @property
    def initial_state(self) -> FloatArray:
        return self._cs0.copy()

    def reset(self) -> None:
        self.cs = self._cs0.copy()

    def outer(self, t: float, y: FloatArray, r: FloatArray) -> int:
        return int(self._outer(t, y, r, self.cs, self._cp))  # type: ignore[operator]

    def inner(self, t: float, y: FloatArray, cmd: FloatArray) -> int:
        return int(self._inner(t, y, self.cs, self._cp, cmd))  # type: ignore[operator]
