"""A user's blocks, written as docs/templates shows: one module, registered by name.

* controller ``test-pd-hover``: a PD on position and attitude around hover (quadrotor),
  with its own ``[controller]`` keys ``kp``, ``kd`` and ``thrust_scale`` (a gain on the whole
  command, to test the actuators' clipping);
* disturbance ``test-push``: a constant world-frame force from ``t_on_s`` on;
* reference ``test-circle``: a horizontal circle with its derivatives up to snap;
* sensing ``test-baro``: the truth, plus one measurement entry ``baro_z`` (a barometer with
  bias and seeded noise), which the controller ``test-baro-pd`` reads by name;
* plant ``test-rigid-speed``: the rigid body whose output adds its speed (a 13th entry).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from rotorlab._jit import kernel
from rotorlab.actuators.allocation import allocate, pack_allocation
from rotorlab.blocks import (
    Block,
    BlockSpec,
    BuildContext,
    LogVar,
    controllers,
    disturbances,
    references,
    sensing,
)  # fmt: skip
from rotorlab.conventions import MEASUREMENT
from rotorlab.environment.random import normal
from rotorlab.plants import PlantModel, register_plant, rigid_body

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


# ----------------------------------------------------------------- a reference kind
@kernel
def circle(t, rp, r):
    """A horizontal circle of radius rp[0] [m] at height rp[1] [m], period rp[2] [s]:
    position and its derivatives up to snap (r's 18 entries)."""
    for j in range(r.shape[0]):
        r[j] = 0.0
    w = 2.0 * np.pi / rp[2]
    c, s = np.cos(w * t), np.sin(w * t)
    R = rp[0]
    r[0], r[1], r[2] = R * c, R * s, rp[1]
    r[3], r[4] = -R * w * s, R * w * c
    r[6], r[7] = -R * w * w * c, -R * w * w * s
    r[12], r[13] = R * w**3 * s, -R * w**3 * c
    r[15], r[16] = R * w**4 * c, R * w**4 * s


class CircleSpec(BlockSpec):
    kind: str = "test-circle"
    radius_m: float = Field(default=0.5, gt=0)
    height_m: float = Field(default=1.0)
    period_s: float = Field(default=8.0, gt=0)


@references.register("test-circle", spec=CircleSpec, description="a user's circle (tests)")
def build_circle(specs: tuple[CircleSpec, ...], ctx: BuildContext) -> Block:
    if len(specs) != 1:
        raise ValueError(f"reference: test-circle is the whole reference, got {len(specs)} entries")
    c = specs[0]
    return Block(kernels={"ref": circle}, params=np.array([c.radius_m, c.height_m, c.period_s]))


# ------------------------------------------- a sensing kind that adds a measurement entry
BARO = "baro_z"


@kernel
def baro(k, y, cmd, es, ep, rng, yc):
    """The truth for the 12 entries, and a barometric altitude [m] after them: p_z plus a
    bias ep[0] and white noise of std ep[1] (the sensing block's own seeded stream)."""
    for i in range(y.shape[0]):
        yc[i] = y[i]
    yc[y.shape[0]] = y[2] + ep[0] + ep[1] * normal(rng)


class BaroSpec(BlockSpec):
    kind: str = "test-baro"
    bias_m: float = 0.0
    noise_m: float = Field(default=0.0, ge=0)


@sensing.register("test-baro", spec=BaroSpec, description="truth + a barometer (tests)")
def build_baro(spec: BaroSpec, ctx: BuildContext) -> Block:
    return Block(
        kernels={"sense": baro}, params=np.array([spec.bias_m, spec.noise_m]),
        measurement=(BARO,),
    )  # fmt: skip


# a controller that reads the barometer by name: the PD with z from the added entry
Q_M, Q_G, Q_KP, Q_KD, Q_BARO, Q_ALLOC = 0, 1, 2, 3, 4, 5


@kernel
def baro_outer(t, y, r, cs, cp):
    kp, kd = cp[Q_KP], cp[Q_KD]
    z = y[int(cp[Q_BARO])]
    ax = kp * (r[0] - y[0]) + kd * (r[3] - y[3])
    ay = kp * (r[1] - y[1]) + kd * (r[4] - y[4])
    az = kp * (r[2] - z) + kd * (r[5] - y[5])
    cs[0] = cp[Q_M] * (cp[Q_G] + az)
    cs[1] = 0.002 * (-ay / cp[Q_G] - y[6]) - 0.0004 * y[9]
    cs[2] = 0.002 * (ax / cp[Q_G] - y[7]) - 0.0004 * y[10]
    cs[3] = 0.001 * (r[9] - y[8]) - 0.0002 * y[11]
    return 0


@kernel
def baro_inner(t, y, cs, cp, cmd):
    allocate(cs[0], cs[1], cs[2], cs[3], cp, Q_ALLOC, cmd)
    return 0


class BaroPDSpec(BlockSpec):
    kind: str = "test-baro-pd"
    kp: float = Field(default=4.0, gt=0)
    kd: float = Field(default=3.0, gt=0)


@controllers.register("test-baro-pd", spec=BaroPDSpec, description="PD on the barometer (tests)")
def build_baro_pd(spec: BaroPDSpec, ctx: BuildContext) -> Block:
    if BARO not in ctx.measurement:
        raise ValueError(
            f"controller.kind: test-baro-pd reads the measurement entry {BARO!r}; "
            "give [sensors] kind = 'test-baro'"
        )
    v = ctx.vehicle
    cp = np.concatenate([
        [v.mass_kg, v.gravity_m_s2, spec.kp, spec.kd, ctx.measurement.index(BARO)],
        pack_allocation(v),
    ])  # fmt: skip
    return Block(
        kernels={"outer": baro_outer, "inner": baro_inner},
        params=cp,
        state0=np.array([v.weight_N, 0.0, 0.0, 0.0]),
        resolved=spec.model_dump(mode="python"),
    )


# ------------------------------------------ a plant whose output adds a measurement entry
@kernel
def output_with_speed(x, y):
    """The rigid body's 12 entries, then the speed ‖v_W‖ [m/s] (its own 13th entry)."""
    rigid_body.output(x, y)
    y[12] = np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])


SPEEDY = register_plant(
    PlantModel(
        name="test-rigid-speed",
        state_names=rigid_body.RIGID_BODY.state_names,
        deriv=rigid_body.deriv,
        project=rigid_body.project,
        check=rigid_body.check,
        output=output_with_speed,
        make_state=rigid_body.RIGID_BODY.make_state,
        q_WB_slice=(6, 10),
        measurement=(*MEASUREMENT, "speed_W"),
        description="the rigid body, measuring its speed too (tests)",
    )
)
