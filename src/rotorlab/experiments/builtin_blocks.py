"""Import every built-in block module, so that each registers itself.

The registries (:mod:`rotorlab.blocks`) fill as block modules are imported; the scenario
layer imports this module before it validates a ``kind``. A user's blocks register from their
own package (entry points, or ``kind = "package.module:name"``).
"""

from rotorlab import plants  # noqa: F401
from rotorlab.actuators import faults, motors  # noqa: F401
from rotorlab.control import (  # noqa: F401
    cascaded_pid,
    decoupled_pid,
    external,
    feedback_linearization,
    indi,
    lqr_control,
    mlp_policy,
    open_loop,
    se3,
)
from rotorlab.environment import wind  # noqa: F401
from rotorlab.references import min_snap, reference  # noqa: F401
from rotorlab.sensors import sense  # noqa: F401
