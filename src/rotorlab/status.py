"""Exit status of a run: why it stopped. Kernels return the integer codes; the result object
turns them into :class:`Status` members with a message."""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """Why a run stopped."""

    COMPLETE = 0
    """Reached the final time."""
    NAN_STATE = 1
    """The plant state became NaN or infinite."""
    NAN_COMMAND = 2
    """The controller produced a NaN or infinite command."""
    DIVERGED = 3
    """Fly-away: position or body rate beyond the scenario's limits."""
    EULER_SINGULAR = 4
    """The Euler-angle plant reached its singularity (cos β → 0, gimbal lock)."""
    CONTROLLER_SINGULAR = 5
    """A controller reported a singular operating point (e.g. a feedback-linearisation guard)."""
    TUMBLED = 6
    """The tilt passed ``limits.tumble_tilt_deg`` (default 90°: the thrust no longer lifts)."""
    CRASHED = 7
    """The vehicle reached the ground plane ``[world] ground_z_m``."""
    CONTROLLER_BAD_STATUS = 8
    """The controller's ``outer`` kernel returned a status that is not a code of 1–7 (a
    fraction such as 0.5, or an integer the engine does not know such as 99)."""
    PLANT_BAD_STATUS = 9
    """The plant's ``check`` kernel returned a status that is not a code of 1–7."""
    COLLIDED = 10
    """Two vehicles of one world touched (their spheres, ``[interactions.collisions]``, with
    no contact response): both stop; the world's record names the pair and the time."""

    @property
    def describe(self) -> str:
        return _DESCRIPTIONS[self]

    def __str__(self) -> str:
        """``print(res.status)`` shows ``complete``, ``tumbled``, … (``repr``: the member)."""
        return self.name.lower()


_DESCRIPTIONS = {
    Status.COMPLETE: "reached the final time",
    Status.NAN_STATE: "the plant state became NaN or infinite",
    Status.NAN_COMMAND: "the controller produced a NaN or infinite command",
    Status.DIVERGED: "diverged (fly-away): position or body rate beyond the scenario limits",
    Status.EULER_SINGULAR: (
        "the Euler-angle plant (S2 eq. 2.15) reached pitch ±90°, where T(ψ) is singular "
        "(det T = cos β); use the quaternion rigid-body plant for such manoeuvres"
    ),
    Status.CONTROLLER_SINGULAR: "the controller reported a singular operating point",
    Status.TUMBLED: "the tilt passed limits.tumble_tilt_deg",
    Status.CRASHED: "the vehicle reached the ground plane (world.ground_z_m)",
    Status.CONTROLLER_BAD_STATUS: (
        "the controller's outer kernel returned a status that is not a known integer code "
        "(a kernel returns 0 to go on, or one of the codes 1-7 of rotorlab.status.Status)"
    ),
    Status.PLANT_BAD_STATUS: (
        "the plant's check kernel returned a status that is not a known integer code "
        "(a kernel returns 0 to go on, or one of the codes 1-7 of rotorlab.status.Status)"
    ),
    Status.COLLIDED: (
        "collided with another vehicle of its world (interactions.collisions; the world's "
        "record names the pair and the time)"
    ),
}

# integer codes for kernels (numba reads module-level ints as compile-time constants)
COMPLETE = int(Status.COMPLETE)
NAN_STATE = int(Status.NAN_STATE)
NAN_COMMAND = int(Status.NAN_COMMAND)
DIVERGED = int(Status.DIVERGED)
EULER_SINGULAR = int(Status.EULER_SINGULAR)
CONTROLLER_SINGULAR = int(Status.CONTROLLER_SINGULAR)
TUMBLED = int(Status.TUMBLED)
CRASHED = int(Status.CRASHED)
CONTROLLER_BAD_STATUS = int(Status.CONTROLLER_BAD_STATUS)
PLANT_BAD_STATUS = int(Status.PLANT_BAD_STATUS)
COLLIDED = int(Status.COLLIDED)
KERNEL_STATUS_MAX = CRASHED
"""A kernel may return 0 (go on) or a code 1 … KERNEL_STATUS_MAX; the loop turns anything
else into the ``*_BAD_STATUS`` of the block that returned it."""
