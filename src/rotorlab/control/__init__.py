"""Controllers. Compiled controllers are kernel pairs ``outer(t, y, r, cs, cp) -> int`` and
``inner(t, y, cs, cp, cmd) -> int`` registered as controller kinds
(:data:`rotorlab.blocks.controllers`); Python-object controllers derive from
:class:`AbstractController`. Built in: Beuchat's cascaded PID (``cascaded-pid``,
:mod:`.cascaded_pid`), LQR on the full state or the outer loop (``lqr-full``, ``lqr-outer``,
:mod:`.lqr_control`), Malkow's linear and nonlinear decoupled PID (``lpid``, ``nlpid``,
:mod:`.decoupled_pid`), Aboudonia's feedback linearisation with a disturbance observer
(``feedback-linearization``, :mod:`.feedback_linearization`), the geometric SE(3) controller
(``se3``, :mod:`.se3`), INDI under it (``indi``, :mod:`.indi`) and a rotor-command table
(``open-loop``, :mod:`.open_loop`); ``rotorlab list`` shows every registered kind."""

from rotorlab.control.base import AbstractController, KernelController

__all__ = ["AbstractController", "KernelController"]
