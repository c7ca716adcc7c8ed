"""Controllers. Compiled controllers are kernel pairs ``outer(t, y, r, cs, cp) -> int`` and
``inner(t, y, cs, cp, cmd) -> int``; Python-object controllers derive from
:class:`AbstractController`. Built in: Beuchat's cascaded PID (:mod:`.cascaded_pid`)."""

from rotorlab.control.base import AbstractController, KernelController

__all__ = ["AbstractController", "KernelController"]
