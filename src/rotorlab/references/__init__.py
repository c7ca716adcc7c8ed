"""Reference signals: constant, step, sine, saw-tooth, and sums of them (S2 §3, the reference
generator of the Simulink template; defaults from the course exercise files, docs/sources.md).

Each component acts on [x, y, z, yaw] with its own amplitudes and gives the position and yaw
with their time derivatives. The kernel :func:`reference` evaluates the sum into the
``REF_SIZE`` = 18-entry reference vector
``r = [p_W(3), v_W(3), a_W(3), yaw, yaw_rate, yaw_acc, jerk_W(3), snap_W(3)]``
(the jerk and snap feed the derivative feed-forward of the feedback-linearising controller,
S3 eq. 53 with full feed-forward; the other controllers read the first 12 entries).

Parameter record: the components one after the other, ``REF_COLS`` entries each::

    [kind, period_s, delay_s, A_x, A_y, A_z, A_yaw] × n

* ``constant``: value A (period and delay unused).
* ``step``: A during [delay + 2kP, delay + (2k+1)P), 0 otherwise and before ``delay`` —
  S2's step toggling between 0 and a set-point every period P. Its derivatives are 0 (the
  jumps are not differentiated).
* ``sine``: A sin(2π (t − delay)/P), derivatives analytic (a cosine is a sine delayed by ¾ P).
* ``ramp``: A · clip((t − delay)/P, 0, 1): rises from 0 to A over P seconds from ``delay``,
  then holds (climbs and descents); derivative A/P on the ramp.
* ``sawtooth``: A · frac((t − delay)/P) for t ≥ delay (ramp 0 → A over each period, then
  drop), derivative A/P on the ramp, 0 before ``delay``.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from rotorlab._jit import kernel
from rotorlab.blocks import Block, BlockSpec, BuildContext, reference_samples, references
from rotorlab.conventions import N_REF

FloatArray = NDArray[np.float64]

KIND_CONSTANT = 0
KIND_STEP = 1
KIND_SINE = 2
KIND_SAWTOOTH = 3
KIND_RAMP = 4
KINDS = {
    "constant": KIND_CONSTANT,
    "step": KIND_STEP,
    "sine": KIND_SINE,
    "sawtooth": KIND_SAWTOOTH,
    "ramp": KIND_RAMP,
}
REF_COLS = 7
REF_SIZE = N_REF


@kernel
def reference(t: float, rp: FloatArray, r: FloatArray) -> None:
    """Sum of the components in ``rp`` (n · REF_COLS) at time ``t`` into ``r`` (``REF_SIZE``)."""
    for j in range(r.shape[0]):
        r[j] = 0.0
    for k in range(rp.shape[0] // REF_COLS):
        row = k * REF_COLS
        kind = int(rp[row])
        period = rp[row + 1]
        tau = t - rp[row + 2]
        val = 0.0
        der = 0.0
        acc = 0.0
        jerk = 0.0
        snap = 0.0
        if kind == KIND_CONSTANT:
            val = 1.0
        elif kind == KIND_STEP:
            if tau >= 0.0:
                phase = math.floor(tau / period)
                if phase % 2.0 == 0.0:
                    val = 1.0
        elif kind == KIND_SINE:
            w = 2.0 * math.pi / period
            val = math.sin(w * tau)
            der = w * math.cos(w * tau)
            acc = -w * w * val
            jerk = -w * w * der
            snap = w * w * w * w * val
        elif kind == KIND_SAWTOOTH:
            if tau >= 0.0:
                s = tau / period
                val = s - math.floor(s)
                der = 1.0 / period
        elif kind == KIND_RAMP:
            if tau >= period:
                val = 1.0
            elif tau > 0.0:
                val = tau / period
                der = 1.0 / period
        for axis in range(3):
            amp = rp[row + 3 + axis]
            r[axis] += amp * val
            r[3 + axis] += amp * der
            r[6 + axis] += amp * acc
            if r.shape[0] >= REF_SIZE:
                r[12 + axis] += amp * jerk
                r[15 + axis] += amp * snap
        amp = rp[row + 6]
        r[9] += amp * val
        r[10] += amp * der
        r[11] += amp * acc


FOLLOW_PERIOD_S = 1e6
"""A followed reference (a formation's follower, :func:`follow_write`) is a constant then a
ramp of this period [s], which stays in its linear part for 11 days of flight."""
FOLLOW_LEAD_S = 1e-9
"""The held ramp starts this much before its update, so its velocity acts at the update's
own outer tick (a ramp is 0 at its start): the position it adds there is v · 1e-9 s."""


@kernel
def follow_write(
    rp: FloatArray, row: int, p: FloatArray, yaw: float, v: FloatArray, t: float
) -> None:
    """Set a followed reference (a constant at component ``row``, a ramp of period
    :data:`FOLLOW_PERIOD_S` after it): position ``p`` and ``yaw`` at time ``t``, moving on at
    velocity ``v`` (r = p + v (t' − t) for t' ≥ t)."""
    o = row * REF_COLS
    for i in range(3):
        rp[o + 3 + i] = p[i]
        rp[o + REF_COLS + 3 + i] = v[i] * FOLLOW_PERIOD_S
    rp[o + 6] = yaw
    rp[o + REF_COLS + 2] = t - FOLLOW_LEAD_S


def evaluate(rp: FloatArray, t: FloatArray) -> FloatArray:
    """Reference vectors of the built-in parts ``rp`` at times ``t`` (T,) → (T, REF_SIZE),
    through :func:`rotorlab.blocks.reference_samples` (the kernel's own code)."""
    return reference_samples(reference, rp, t)


class ReferenceComponent(BlockSpec):
    """One ``[[reference]]`` part of a built-in kind (summed with the others)."""

    kind: str
    """constant: A; step: A on [delay + 2kP, delay + (2k+1)P), else 0; sine:
    A sin(2π(t − delay)/P); ramp: 0 → A over P from delay, then A; sawtooth: 0 → A over each
    period P from delay, then back to 0. Or a reference kind of your own (``rotorlab list``,
    ``"package.module:kind"``), which is then the whole reference."""
    period_s: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1.0
    """P [s] of step, sine, ramp and sawtooth."""
    delay_s: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """Start time [s] of the component: step, ramp and sawtooth are 0 before it; a sine is
    shifted by it (sin(2π(t − delay)/P) at every t: a cosine is a sine delayed by ¾ P);
    constant ignores it."""
    xyz_m: tuple[
        Annotated[float, Field(allow_inf_nan=False)],
        Annotated[float, Field(allow_inf_nan=False)],
        Annotated[float, Field(allow_inf_nan=False)],
    ] = (0.0, 0.0, 0.0)
    """Amplitude A of x, y, z [m]."""
    yaw_deg: Annotated[float, Field(allow_inf_nan=False)] = 0.0
    """Amplitude A of the yaw [deg]."""


def reference_rows(components: tuple[ReferenceComponent, ...]) -> FloatArray:
    """The parameter record of the components (n · REF_COLS); a zero constant if none."""
    rows = [
        [KINDS[c.kind], c.period_s, c.delay_s, *c.xyz_m, math.radians(c.yaw_deg)]
        for c in components
    ]
    if not rows:
        rows = [[KINDS["constant"], 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    return np.array(rows, dtype=float).ravel()


def build(spec: tuple[ReferenceComponent, ...], ctx: BuildContext) -> Block:
    """The built-in parts of ``[[reference]]`` summed by one kernel (any mix of the kinds)."""
    return Block(kernels={"ref": reference}, params=reference_rows(spec))


_MEANINGS = {
    "constant": "A (a set-point)",
    "step": "A on [delay + 2kP, delay + (2k+1)P), else 0 (S2's toggling step)",
    "sine": "A sin(2π(t − delay)/P), derivatives analytic",
    "sawtooth": "0 → A over each period P from delay, then back to 0",
    "ramp": "0 → A over P from delay, then A",
}
for _kind in KINDS:
    references.register(_kind, spec=ReferenceComponent, description=_MEANINGS[_kind])(build)


__all__ = [
    "KINDS",
    "REF_COLS",
    "REF_SIZE",
    "ReferenceComponent",
    "evaluate",
    "reference",
    "reference_rows",
]
