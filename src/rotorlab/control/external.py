"""The ``external`` controller: the command comes from outside the loop (an RL policy, an MPC
solver, a flight-stack bridge), at the level the scenario names.

The steppable world (:class:`rotorlab.world.World`) writes the agent's command, every entry
normalised to [−1, 1], into this controller's state (:attr:`rotorlab.blocks.Block.command`);
the kernels below turn it into the rotors' thrust demands. Levels (``[controller] level``):

==================  ====  ============================================================
level               size  what the entries mean (a ∈ [−1, 1])
==================  ====  ============================================================
``rotor-thrusts``   N     f_i [N]; ``scale = "limits"``: f_i = f_min + (a + 1)/2 (f_max − f_min);
                          ``"hover"``: f_i = f_eq,i + a (f_max − f_min)/2 (a = 0 hovers)
``rotor-speeds``    N     Ω_i [rad/s] likewise over [√(f_min/b), √(f_max/b)] (``"hover"``:
                          about √(f_eq/b)); the demand is f_i = b Ω_i² (needs
                          ``vehicle.rotor_b_N_s2``)
``ctbr``            4     collective thrust f (a₀ = −1: 0 N, 0: m g, +1: Σ f_max, linear in
                          between) and body-rate references ω_ref = a₁…₃ × the rate limits
                          (``gains.max_rate_xy_deg_s``, ``max_rate_z_deg_s``), through the
                          cascaded PID's rate loop (S2 Fig. 4.4) and allocation (Fig. 4.2)
``attitude``        4     collective thrust as ``ctbr``; roll and pitch references
                          a₁, a₂ × ``gains.max_tilt_deg``, yaw reference a₃ × 180°, through the
                          cascaded PID's attitude P loop (k_att, k_yaw) and rate loop
``velocity``        4     v_ref,W = a₀…₂ × ``max_speed_m_s`` [m/s] and yaw a₃ × 180°, through
                          the cascaded PID's outer loop with zero position error (its PD on the
                          velocity error, S2 eq. 4.12)
``position``        4     the scenario's reference offset by a₀…₂ × ``max_offset_m`` [m] and its
                          yaw by a₃ × 180°, through the cascaded PID's outer loop
==================  ====  ============================================================

Entries outside [−1, 1] are clipped (the world counts them first); the kernels clip again so
a command written by other means stays in range. Flown without an agent (``rotorlab run``)
the command is 0: the hover-centred levels hover, ``position`` flies the scenario's reference
with the cascaded PID.

The command is read at the outer tick (ctbr, attitude, velocity, position) or the inner tick
(rotor levels) and held until the next one: an agent that acts at the outer rate (the
Gymnasium environments do) sees no extra delay. The cascaded PID's gains (``[controller.gains]``)
set the loops the command goes through; m, f_eq and the limits are the controller's nominal
vehicle model (a dispersed vehicle keeps them, as a real controller keeps its model).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from rotorlab._jit import helper, kernel, scratch
from rotorlab.blocks import Block, BlockError, BlockSpec, BuildContext, Command, controllers
from rotorlab.control import cascaded_pid as pid
from rotorlab.conventions import MEASUREMENT, REFERENCE
from rotorlab.references import REF_SIZE

FloatArray = NDArray[np.float64]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]

LEVELS = ("rotor-thrusts", "rotor-speeds", "ctbr", "attitude", "velocity", "position")
"""The command levels, in the order of their codes."""
L_THRUSTS, L_SPEEDS, L_CTBR, L_ATTITUDE, L_VELOCITY, L_POSITION = range(len(LEVELS))

# this block's parameters, after the cascaded PID's record (at pid.params_end(cp))
EP_LEVEL, EP_HOVER, EP_WEIGHT, EP_FMAX_TOTAL, EP_MAX_SPEED, EP_MAX_OFFSET, EP_B = range(7)
EP_ROTORS = 7  # f_min (N), f_max (N), f_eq (N) [N]
# its state: the cascaded PID's, then the command
CS_COMMAND = pid.CS_SIZE

Y_P = MEASUREMENT.index("p_W_x")
Y_ROLL, Y_PITCH, Y_YAW = (MEASUREMENT.index(n) for n in ("roll", "pitch", "yaw"))
R_P, R_V = REFERENCE.index("p_W_x"), REFERENCE.index("v_W_x")
R_A, R_YAW = REFERENCE.index("a_W_x"), REFERENCE.index("yaw")


class ExternalSpec(BlockSpec):
    """``[controller]`` of kind external: the command's level and scales."""

    kind: str = "external"
    level: Literal["rotor-thrusts", "rotor-speeds", "ctbr", "attitude", "velocity", "position"] = (
        "ctbr"
    )
    """What the outside command sets (the module's table: sizes, units, scales)."""
    scale: Literal["hover", "limits"] = "hover"
    """Rotor levels: a = 0 is the hover thrust (``hover``) or mid-range (``limits``)."""
    max_speed_m_s: Pos = 2.0
    """``velocity``: the speed a = ±1 asks for on each axis [m/s]."""
    max_offset_m: Pos = 1.0
    """``position``: the offset from the scenario's reference a = ±1 asks for per axis [m]."""
    gains: pid.CascadedPIDGains = Field(default_factory=pid.CascadedPIDGains)
    """`[controller.gains]`: the cascaded PID the command goes through (ctbr: its rate loop;
    attitude: also its attitude loop; velocity, position: also its outer loop), and the rate
    and tilt limits that scale ctbr and attitude commands."""


@helper
def params_end(cp: FloatArray) -> int:
    """Where this block's parameter record ends in ``cp`` (a composing block appends after:
    the mlp-policy's network)."""
    return pid.params_end(cp) + EP_ROTORS + 3 * pid.rotor_count(cp)


@helper
def _unit(a: float) -> float:
    """a clipped to [−1, 1] (NaN stays NaN: the loop then stops with nan-command)."""
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@helper
def collective(cp: FloatArray, e: int, a: float) -> float:
    """The collective thrust [N] of a normalised command a: 0 N at −1, m g at 0, Σ f_max at +1,
    linear in between."""
    a = _unit(a)
    w = cp[e + EP_WEIGHT]
    return w + a * (cp[e + EP_FMAX_TOTAL] - w) if a >= 0.0 else w * (1.0 + a)


@helper
def command_outer(
    t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray, a: FloatArray
) -> int:
    """The outer tick of a command ``a`` (4) at the levels that go through the cascaded PID:
    sets the rate loop's held demand (thrust [N], body-rate references [rad/s])."""
    e = pid.params_end(cp)
    level = int(cp[e + EP_LEVEL])
    if level < L_CTBR:
        return 0
    if level == L_CTBR:
        pid.hold_demand(
            cs,
            cp,
            collective(cp, e, a[0]),
            _unit(a[1]) * cp[pid.CP_MAX_RATE_XY],
            _unit(a[2]) * cp[pid.CP_MAX_RATE_XY],
            _unit(a[3]) * cp[pid.CP_MAX_RATE_Z],
        )
        return 0
    if level == L_ATTITUDE:
        tilt = cp[pid.CP_MAX_TILT]
        pid.attitude_demand(
            cs,
            cp,
            y,
            collective(cp, e, a[0]),
            _unit(a[1]) * tilt,
            _unit(a[2]) * tilt,
            _unit(a[3]) * math.pi,
        )
        return 0
    rl = scratch(REF_SIZE, REF_SIZE)  # the reference the cascaded PID's outer loop is given
    for i in range(REF_SIZE):
        rl[i] = r[i]
    if level == L_VELOCITY:
        s = cp[e + EP_MAX_SPEED]
        for i in range(3):
            rl[R_P + i] = y[Y_P + i]  # no position error: the PD acts on the velocity error
            rl[R_V + i] = _unit(a[i]) * s
            rl[R_A + i] = 0.0
        rl[R_YAW] = _unit(a[3]) * math.pi
    else:  # position: an offset from the scenario's reference
        s = cp[e + EP_MAX_OFFSET]
        for i in range(3):
            rl[R_P + i] = r[R_P + i] + _unit(a[i]) * s
        rl[R_YAW] = r[R_YAW] + _unit(a[3]) * math.pi
    return pid.outer(t, y, rl, cs, cp)


@helper
def command_inner(
    t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, a: FloatArray, cmd: FloatArray
) -> int:
    """The inner tick of a command ``a``: rotor levels map it to thrust demands [N] (the
    actuator clips them to the limits), the others run the cascaded PID's rate loop."""
    e = pid.params_end(cp)
    level = int(cp[e + EP_LEVEL])
    if level >= L_CTBR:
        return pid.inner(t, y, cs, cp, cmd)
    n = cmd.shape[0]
    hover = cp[e + EP_HOVER] != 0.0
    o = e + EP_ROTORS
    b = cp[e + EP_B]
    for i in range(n):
        ai = _unit(a[i])
        lo, hi, eq = cp[o + i], cp[o + n + i], cp[o + 2 * n + i]
        if level == L_SPEEDS:
            lo, hi, eq = math.sqrt(lo / b), math.sqrt(hi / b), math.sqrt(eq / b)
        v = eq + ai * 0.5 * (hi - lo) if hover else lo + 0.5 * (ai + 1.0) * (hi - lo)
        if level == L_SPEEDS:
            v = b * max(v, 0.0) ** 2
        cmd[i] = v
    return 0


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """Outer tick: the held outside command (``cs[CS_COMMAND:]``) at the outer levels."""
    return command_outer(t, y, r, cs, cp, cs[CS_COMMAND : CS_COMMAND + 4])


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """Inner tick: rotor levels from the held command, else the cascaded PID's rate loop."""
    return command_inner(t, y, cs, cp, cs[CS_COMMAND:], cmd)


def command_size(level: str, n_rotors: int) -> int:
    """Entries of a command at ``level`` (N for the rotor levels, else 4)."""
    return n_rotors if LEVELS.index(level) < L_CTBR else 4


def meaning(level: str, scale: str, n_rotors: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and one-line meanings of a command's entries (the module's table)."""
    if level in ("rotor-thrusts", "rotor-speeds"):
        unit = "f_i [N]" if level == "rotor-thrusts" else "Ω_i [rad/s]"
        what = (
            f"{unit}: −1 min, 0 hover, +1 hover + half the range"
            if scale == "hover"
            else f"{unit}: −1 min, 0 mid-range, +1 max"
        )
        stem = "f" if level == "rotor-thrusts" else "omega"
        return tuple(f"{stem}_{i + 1}" for i in range(n_rotors)), (what,) * n_rotors
    thrust = "collective thrust [N]: −1 → 0, 0 → m g, +1 → Σ f_max"
    if level == "ctbr":
        return ("f_total", "w_B_x", "w_B_y", "w_B_z"), (
            thrust,
            "roll-rate reference: ±1 → ± max_rate_xy [rad/s]",
            "pitch-rate reference: ±1 → ± max_rate_xy [rad/s]",
            "yaw-rate reference: ±1 → ± max_rate_z [rad/s]",
        )
    if level == "attitude":
        return ("f_total", "roll", "pitch", "yaw"), (
            thrust,
            "roll reference: ±1 → ± max_tilt [rad]",
            "pitch reference: ±1 → ± max_tilt [rad]",
            "yaw reference: ±1 → ± π [rad]",
        )
    if level == "velocity":
        return ("v_W_x", "v_W_y", "v_W_z", "yaw"), (
            *(f"v_W_{c} reference: ±1 → ± max_speed_m_s [m/s]" for c in "xyz"),
            "yaw reference: ±1 → ± π [rad]",
        )
    return ("dp_W_x", "dp_W_y", "dp_W_z", "dyaw"), (
        *(f"offset of p_W_{c} from the reference: ±1 → ± max_offset_m [m]" for c in "xyz"),
        "offset of the yaw reference: ±1 → ± π [rad]",
    )


def pack(spec: ExternalSpec, ctx: BuildContext) -> tuple[pid.CascadedPIDGains, FloatArray]:
    """The resolved gains and ``cp``: the cascaded PID's record, then this block's."""
    vehicle = ctx.vehicle
    g, cp = pid.design(spec.gains, ctx)
    b = vehicle.rotor_b_N_s2
    if spec.level == "rotor-speeds" and b is None:
        raise BlockError(
            "controller.level: 'rotor-speeds' needs vehicle.rotor_b_N_s2 (Ω from f = b Ω²)"
        )
    from rotorlab.analysis.trim import hover_thrusts

    fmin = np.asarray(vehicle.thrust_min_N, dtype=float)
    fmax = np.asarray(vehicle.thrust_max_N, dtype=float)
    own = np.concatenate(
        [
            [
                float(LEVELS.index(spec.level)),
                1.0 if spec.scale == "hover" else 0.0,
                vehicle.weight_N,
                float(fmax.sum()),
                spec.max_speed_m_s,
                spec.max_offset_m,
                b if b is not None else 0.0,
            ],
            fmin,
            fmax,
            hover_thrusts(vehicle).thrusts_N,
        ]
    )
    return g, np.concatenate([cp, own])


@controllers.register(
    "external",
    spec=ExternalSpec,
    description="a command from outside (RL policy, MPC, bridge) at a chosen level",
)
def build(spec: ExternalSpec, ctx: BuildContext) -> Block:
    g, cp = pack(spec, ctx)
    n = ctx.vehicle.n_rotors
    size = command_size(spec.level, n)
    names, lines = meaning(spec.level, spec.scale, n)
    state0 = np.concatenate([pid.initial_state(ctx.vehicle), np.zeros(size)])
    return Block(
        kernels={"outer": outer, "inner": inner},
        params=cp,
        state0=state0,
        resolved={
            "kind": spec.kind,
            "level": spec.level,
            "scale": spec.scale,
            "max_speed_m_s": spec.max_speed_m_s,
            "max_offset_m": spec.max_offset_m,
            "gains": g.model_dump(mode="python"),
        },
        command=Command(
            slot=(CS_COMMAND, CS_COMMAND + size), names=names, meaning=lines, level=spec.level
        ),
    )
