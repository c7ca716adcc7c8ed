"""Rotor faults as scheduled events (S3 eq. 17–20 and beyond).

Between the actuators' limits and the motors, :func:`apply_faults` turns the (clipped)
demand into what each rotor is asked for, and sets each rotor's effectiveness λ_i, from each
fault's start time on:

* ``effectiveness`` λ ∈ [0, 1] — the rotor spins at its commanded speed and *delivers*
  λ b Ω² (S3 eq. 17: Ū_i = λ U_i acts on the thrust, not on the command), so its logged rotor
  speed is the real one and its gyroscopic momentum uses it; the engine multiplies the
  actuator's thrust by λ_i;
* ``stuck`` — the rotor is asked for a fixed thrust whatever is demanded;
* ``lost`` — the rotor is asked for nothing (it spins down with its motor time constant).

The controller does not know (S3's case); the log keeps the demanded and the delivered thrust
per rotor. Faults act from the first inner-loop tick at or after their time.

Parameter vector ``fp``: ``[n, (t_s, rotor index from 0, kind code, value) × n]``.
"""

from __future__ import annotations

from typing import Annotated, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import kernel
from rotorlab.blocks import Block, BlockSpec, BuildContext, Dispersible, faults

FloatArray = NDArray[np.float64]

KIND_EFFECTIVENESS = 0
KIND_STUCK = 1
KIND_LOST = 2
KINDS = {"effectiveness": KIND_EFFECTIVENESS, "stuck": KIND_STUCK, "lost": KIND_LOST}
FAULT_COLS = 4


@kernel
def apply_faults(
    t: float, cmd: FloatArray, fp: FloatArray, out: FloatArray, eff: FloatArray
) -> None:
    """``out`` = what the rotors are asked for and ``eff`` = their effectiveness λ at ``t``."""
    for i in range(cmd.shape[0]):
        out[i] = cmd[i]
        eff[i] = 1.0
    n = int(fp[0])
    for k in range(n):
        row = 1 + FAULT_COLS * k
        if t >= fp[row]:
            i = int(fp[row + 1])
            kind = int(fp[row + 2])
            if kind == KIND_EFFECTIVENESS:
                eff[i] = fp[row + 3] * eff[i]  # S3 eq. (17), on the delivered thrust
            elif kind == KIND_STUCK:
                out[i] = fp[row + 3]
                eff[i] = 1.0
            else:
                out[i] = 0.0
                eff[i] = 1.0


@kernel
def no_faults(t: float, cmd: FloatArray, fp: FloatArray, out: FloatArray, eff: FloatArray) -> None:
    """No faults scheduled: the rotors are asked for the demand, at full effectiveness."""
    for i in range(cmd.shape[0]):
        out[i] = cmd[i]


def pack_faults(faults: list[tuple[float, int, str, float]]) -> FloatArray:
    """``fp`` from (t_s, rotor index from 0, kind, value) tuples."""
    fp = np.zeros(1 + FAULT_COLS * len(faults))
    fp[0] = len(faults)
    for k, (t, i, kind, value) in enumerate(faults):
        fp[1 + FAULT_COLS * k : 1 + FAULT_COLS * (k + 1)] = (t, i, KINDS[kind], value)
    return fp


def effectiveness_map(M: FloatArray, lam: FloatArray) -> FloatArray:
    """Ū = M diag(λ) M⁻¹ U: actuator demand → delivered actuators (S3 eq. 20 for N = 4)."""
    return np.asarray(M @ np.diag(lam) @ np.linalg.pinv(M), dtype=np.float64)


class FaultSpec(BlockSpec):
    """One ``[[faults]]`` event on a rotor (numbered from 1)."""

    rotor: Annotated[int, Field(ge=1)]
    """Which rotor, numbered from 1 (≤ the vehicle's N)."""
    t_s: Annotated[float, Field(ge=0, allow_inf_nan=False)]
    """When the fault starts [s] (it lasts to the end); at or after duration_s: a warning."""
    kind: str
    """effectiveness: delivered thrust × λ; stuck: the rotor keeps being asked for
    thrust_N; lost: no thrust (or a fault kind of your own, ``rotorlab list``)."""
    effectiveness: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] | None = None
    """λ of S3 eq. (17), for kind = effectiveness (acts on the delivered thrust)."""
    thrust_N: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None
    """The thrust a stuck rotor keeps being asked for, for kind = stuck."""
    known_to_controller: bool = False
    """True: from t_s the controller allocates on the faulty model (re-allocation)."""

    @model_validator(mode="after")
    def _value_given(self) -> Self:
        if self.known_to_controller and self.kind == "stuck":
            raise ValueError(
                "known_to_controller: re-allocation around a stuck rotor is not supported; "
                "use kind = 'lost' or 'effectiveness', or leave the fault unknown"
            )
        if self.kind == "effectiveness" and self.effectiveness is None:
            raise ValueError("kind = 'effectiveness' needs effectiveness (λ in [0, 1])")
        if self.kind == "stuck" and self.thrust_N is None:
            raise ValueError("kind = 'stuck' needs thrust_N")
        return self

    def known_effectiveness(self) -> float:
        """λ of this rotor a controller told of the fault allocates with (0: lost)."""
        return float(self.effectiveness or 0.0) if self.kind == "effectiveness" else 0.0


def build(spec: tuple[FaultSpec, ...], ctx: BuildContext) -> Block:
    """The ``[[faults]]`` list as a fault block (the lean kernel when there is none)."""
    n = ctx.vehicle.n_rotors
    for k, f in enumerate(spec):
        if f.rotor > n:
            raise ValueError(f"faults.{k}.rotor: {f.rotor} but the vehicle has {n} rotors")
    fp = pack_faults(
        [
            (
                f.t_s,
                f.rotor - 1,
                f.kind,
                (f.effectiveness if f.kind == "effectiveness" else f.thrust_N) or 0.0,
            )
            for f in spec
        ]
    )
    duration = ctx.duration_s
    late = tuple(
        f"faults.{k}: at t_s = {f.t_s:g} s, at or after the run's end (duration_s = "
        f"{duration:g} s); it never acts"
        for k, f in enumerate(spec)
        if f.t_s >= duration
    )
    return Block(
        warnings=late,
        kernels={"fault": apply_faults if spec else no_faults},
        params=fp,
        effectiveness=any(f.kind == "effectiveness" for f in spec),
        dispersible=(
            Dispersible(
                "faults.rotor",
                "1",
                1,
                n,
                description="which rotor (numbered from 1)",
                bounds_doc="[1, N] (the vehicle's rotors)",
            ),
            Dispersible("faults.t_s", "s", 0.0, 1e6, description="fault time"),
            Dispersible("faults.effectiveness", "1", 0.0, 1.0, description="λ of S3 eq. (17)"),
        ),
    )


_MEANINGS = {
    "effectiveness": "the rotor delivers λ b Ω² from t_s (S3 eq. 17)",
    "stuck": "the rotor keeps being asked for thrust_N from t_s",
    "lost": "the rotor is asked for nothing from t_s (spins down with its motor lag)",
}
for _kind in KINDS:  # one builder: the scheduled faults of any mix of these kinds
    faults.register(_kind, spec=FaultSpec, description=_MEANINGS[_kind])(build)
