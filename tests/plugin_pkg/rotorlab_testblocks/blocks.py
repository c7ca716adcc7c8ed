"""A user's blocks, written as docs/templates shows: one module, registered by name.

* controller ``test-pd-hover``: a PD on position and attitude around hover (quadrotor),
  with its own ``[controller]`` keys ``kp``, ``kd`` and ``thrust_scale`` (a gain on the whole
  command, to test the actuators' clipping);
* disturbance ``test-push``: a constant world-frame force from ``t_on_s`` on.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from rotorlab._jit import kernel
from rotorlab.actuators.allocation import allocate, pack_allocation
from rotorlab.blocks import Block, BlockSpec, BuildContext, LogVar, controllers, disturbances

# controller parameter record: [m, g, kp, kd, scale, allocation record...]
P_M, P_G, P_KP, P_KD, P_SCALE, P_ALLOC = 0, 1, 2, 3, 4, 5


@kernel
def pd_outer(t, y, r, cs, cp):
    """Total thrust and small-angle torques from the position/attitude errors (held in cs)."""
    kp, kd = cp[P_KP], cp[P_KD]
    ax = kp * (r[0] - y[0]) + kd * (r[3] - y[3])
    ay = kp * (r[1] - y[1]) + kd * (r[4] - y[4])
    az = kp * (r[2] - y[2]) + kd * (r[5] - y[5])
    cs[0] = cp[P_M] * (cp[P_G] + az)
    pitch_ref = ax / cp[P_G]
    roll_ref = -ay / cp[P_G]
    cs[1] = 0.002 * (roll_ref - y[6]) - 0.0004 * y[9]
    cs[2] = 0.002 * (pitch_ref - y[7]) - 0.0004 * y[10]
    cs[3] = 0.001 * (r[9] - y[8]) - 0.0002 * y[11]
    return 0


@kernel
def pd_inner(t, y, cs, cp, cmd):
    """Allocation of the held demand, scaled by thrust_scale (no clipping here on purpose)."""
    allocate(cs[0], cs[1], cs[2], cs[3], cp, P_ALLOC, cmd)
    for i in range(cmd.shape[0]):
        cmd[i] = cp[P_SCALE] * cmd[i]
    return 0


class PDSpec(BlockSpec):
    kind: str = "test-pd-hover"
    kp: float = Field(default=4.0, gt=0)
    kd: float = Field(default=3.0, gt=0)
    thrust_scale: float = Field(default=1.0, gt=0)


@controllers.register("test-pd-hover", spec=PDSpec, description="a user's PD (tests)")
def build_pd(spec: PDSpec, ctx: BuildContext) -> Block:
    v = ctx.vehicle
    cp = np.concatenate(
        [[v.mass_kg, v.gravity_m_s2, spec.kp, spec.kd, spec.thrust_scale], pack_allocation(v)]
    )
    return Block(
        kernels={"outer": pd_outer, "inner": pd_inner},
        params=cp,
        state0=np.array([v.weight_N, 0.0, 0.0, 0.0]),
        logs=(LogVar("f_total", "N"),),
        resolved=spec.model_dump(mode="python"),
    )


@kernel
def push(t, xf, ds, dp, rng, d):
    for i in range(9):
        d[i] = 0.0
    if t >= dp[0]:
        d[3] = dp[1]
        d[4] = dp[2]
        d[5] = dp[3]


class PushSpec(BlockSpec):
    kind: str = "test-push"
    t_on_s: float = Field(default=0.0, ge=0)
    force_W_N: tuple[float, float, float] = (0.0, 0.0, 0.0)


@disturbances.register("test-push", spec=PushSpec, description="a user's constant push (tests)")
def build_push(spec: PushSpec, ctx: BuildContext) -> Block:
    return Block(kernels={"dist": push}, params=np.array([spec.t_on_s, *spec.force_W_N]))
