"""A trained policy as a compiled controller (``kind = "mlp-policy"``), and the observation
every rotorlab environment gives its agent.

The observation (:func:`policy_observation`, float64 here, float32 to an agent), from what the
controller reads (``y_ctrl``), the reference r at the same time and the last command a:

=====  ==========  ======================================================================
index  name        meaning [unit]
=====  ==========  ======================================================================
0-2    e_p_W       r_p − p, position error in the world frame [m]
3-5    e_v_W       r_v − v, velocity error in the world frame [m/s]
6-11   R_WB[:,:2]  the first two columns of the attitude matrix (a continuous 6-D
                   rotation, z-y′-x″ Euler angles of y_ctrl) [1]
12-14  w_B         body rates [rad/s]
15     e_yaw       wrap(yaw_ref − yaw) [rad]
16-    a_prev      the command held since the last step (A entries, in [−1, 1])
16+A-  i_p_W       optional (``integral_m_s`` = L > 0): the position error's integral,
                   I_k = clip(I_{k−1} + e_p,k / f_c, ±L) with I_0 = 0 at the episode's start,
                   f_c the control rate [m s] — what lets a policy cancel a steady force
                   (wind, a mass error) without a standing error, as a PID's I term does
=====  ==========  ======================================================================

The network (an exported Stable-Baselines3 policy, :func:`rotorlab.envs.export_policy`):
o = clip((obs − μ) / √(σ² + ε), ±clip) with the ``VecNormalize`` statistics (none: μ = 0,
σ² = 1, ε = 0), hidden layers h = act(W h + b) (tanh or ReLU), the output a = W h + b (the
deterministic action, the Gaussian's mean), clipped to [−1, 1] as SB3's ``predict`` does. It
runs at the outer tick, then the command goes through the ``external`` controller's level
(:mod:`rotorlab.control.external`: the cascaded PID's loops and the allocation), so the policy
flies in the compiled loop exactly where the environment's agent acted.

Policy file (``.npz``, :data:`FORMAT`): ``format``, ``level``, ``scale``, ``max_speed_m_s``,
``max_offset_m``, ``gains`` (JSON of the cascaded PID gains it was trained through),
``activation``, ``obs_mean``, ``obs_var``, ``obs_eps``, ``clip_obs``, ``W0``, ``b0``, …, and
optionally ``control_hz`` (the rate it acted at) and ``integral_m_s`` (L above; absent or 0:
no integral entries).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from rotorlab._jit import helper, kernel, scratch
from rotorlab.blocks import Block, BlockError, BlockSpec, BuildContext, controllers
from rotorlab.control import cascaded_pid as pid
from rotorlab.control import external
from rotorlab.conventions import MEASUREMENT, REFERENCE
from rotorlab.math.rotations import wrap_pi

FloatArray = NDArray[np.float64]

FORMAT = "rotorlab-mlp-policy-1"
OBS_BASE = 16
"""Observation entries before the last command."""
OBS_NAMES = (
    "e_p_W_x", "e_p_W_y", "e_p_W_z", "e_v_W_x", "e_v_W_y", "e_v_W_z",
    "R_WB_00", "R_WB_10", "R_WB_20", "R_WB_01", "R_WB_11", "R_WB_21",
    "w_B_x", "w_B_y", "w_B_z", "e_yaw",
)  # fmt: skip
OBS_UNITS = ("m",) * 3 + ("m/s",) * 3 + ("1",) * 6 + ("rad/s",) * 3 + ("rad",)
INTEGRAL_NAMES = ("i_p_W_x", "i_p_W_y", "i_p_W_z")
"""The optional integral entries (after the last command), unit m s."""
MAX_WIDTH = 256
"""The widest layer (and observation) the compiled network takes."""
ACTIVATIONS = {"tanh": 0, "relu": 1}

Y_P, Y_V = MEASUREMENT.index("p_W_x"), MEASUREMENT.index("v_W_x")
Y_ROLL, Y_PITCH, Y_YAW = (MEASUREMENT.index(n) for n in ("roll", "pitch", "yaw"))
Y_W = MEASUREMENT.index("w_B_x")
R_P, R_V, R_YAW = REFERENCE.index("p_W_x"), REFERENCE.index("v_W_x"), REFERENCE.index("yaw")

# the network's record, after the external controller's (at external.params_end(cp))
NP_OBS, NP_ACT, NP_LAYERS, NP_ACTIVATION, NP_CLIP, NP_ILIM, NP_DT = range(7)
NP_SIZES = 7  # n_layers + 1 widths, then μ (n_obs), 1/√(σ² + ε) (n_obs), then W, b per layer


@helper
def policy_observation(yc: FloatArray, r: FloatArray, a_prev: FloatArray, out: FloatArray) -> None:
    """The observation (module table) into ``out`` (16 + len(a_prev))."""
    for i in range(3):
        out[i] = r[R_P + i] - yc[Y_P + i]
        out[3 + i] = r[R_V + i] - yc[Y_V + i]
    cr, sr = math.cos(yc[Y_ROLL]), math.sin(yc[Y_ROLL])
    cp, sp = math.cos(yc[Y_PITCH]), math.sin(yc[Y_PITCH])
    cy, sy = math.cos(yc[Y_YAW]), math.sin(yc[Y_YAW])
    # R = Rz(yaw) Ry(pitch) Rx(roll): its first and second columns
    out[6] = cy * cp
    out[7] = sy * cp
    out[8] = -sp
    out[9] = cy * sp * sr - sy * cr
    out[10] = sy * sp * sr + cy * cr
    out[11] = cp * sr
    for i in range(3):
        out[12 + i] = yc[Y_W + i]
    out[15] = wrap_pi(r[R_YAW] - yc[Y_YAW])
    for i in range(a_prev.shape[0]):
        out[OBS_BASE + i] = a_prev[i]


@helper
def integrate(integ: FloatArray, e: FloatArray, dt: float, lim: float) -> None:
    """One step of the optional integral entries (module table): I ← clip(I + e dt, ±lim)."""
    for i in range(integ.shape[0]):
        v = integ[i] + e[i] * dt
        integ[i] = -lim if v < -lim else (lim if v > lim else v)


@kernel
def observe_batch(
    ls: FloatArray,
    o_yc: int,
    o_r: int,
    cs: FloatArray,
    o_a: int,
    n_a: int,
    integ: FloatArray,
    out: FloatArray,
) -> None:
    """:func:`policy_observation` of every row of a world: y_ctrl and r from the loop state
    ``ls`` (B, ·) at offsets ``o_yc``, ``o_r``, the held command from ``cs`` (B, ·) at
    ``o_a`` (n_a entries), then the integral entries ``integ`` (B, 0 or 3) as they stand, into
    ``out`` (B, 16 + n_a [+ 3]) — the environments' observation, with the compiled policy's own
    code."""
    for b in range(ls.shape[0]):
        policy_observation(ls[b, o_yc:], ls[b, o_r:], cs[b, o_a : o_a + n_a], out[b])
        for i in range(integ.shape[1]):
            out[b, OBS_BASE + n_a + i] = integ[b, i]


@helper
def forward(cp: FloatArray, e: int, obs: FloatArray, a: FloatArray) -> None:
    """The normalised observation through the network at ``cp[e:]`` into ``a`` (clipped)."""
    n_obs, n_act = int(cp[e + NP_OBS]), int(cp[e + NP_ACT])
    n_layers = int(cp[e + NP_LAYERS])
    relu = cp[e + NP_ACTIVATION] == 1.0
    clip = cp[e + NP_CLIP]
    o = e + NP_SIZES + n_layers + 1
    h0 = scratch(MAX_WIDTH, MAX_WIDTH)
    h1 = scratch(MAX_WIDTH, MAX_WIDTH)
    for i in range(n_obs):
        v = (obs[i] - cp[o + i]) * cp[o + n_obs + i]
        h0[i] = -clip if v < -clip else (clip if v > clip else v)
    o += 2 * n_obs
    n_in = n_obs
    for layer in range(n_layers):
        n_out = int(cp[e + NP_SIZES + layer + 1])
        last = layer == n_layers - 1
        for j in range(n_out):
            s = cp[o + n_out * n_in + j]  # the bias
            row = o + j * n_in
            for i in range(n_in):
                s += cp[row + i] * h0[i]
            if not last:
                s = (s if s > 0.0 else 0.0) if relu else math.tanh(s)
            h1[j] = s
        o += n_out * n_in + n_out
        for j in range(n_out):
            h0[j] = h1[j]
        n_in = n_out
    for j in range(n_act):
        v = h0[j]
        a[j] = -1.0 if v < -1.0 else (1.0 if v > 1.0 else v)


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """Outer tick: the policy's action from the observation, held as the external command;
    with integral entries, their state (after the command) steps first (not at t = 0)."""
    e = external.params_end(cp)
    n_act = int(cp[e + NP_ACT])
    a = cs[external.CS_COMMAND : external.CS_COMMAND + n_act]
    obs = scratch(MAX_WIDTH, MAX_WIDTH)
    policy_observation(y, r, a, obs)
    lim = cp[e + NP_ILIM]
    if lim > 0.0:
        o = external.CS_COMMAND + n_act
        integ = cs[o : o + 3]
        if t > 0.0:
            integrate(integ, obs, cp[e + NP_DT], lim)
        for i in range(3):
            obs[OBS_BASE + n_act + i] = integ[i]
    forward(cp, e, obs, a)
    return external.command_outer(t, y, r, cs, cp, a)


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """Inner tick: the external controller's, on the held action."""
    return external.command_inner(t, y, cs, cp, cs[external.CS_COMMAND :], cmd)


# ----------------------------------------------------------------------------- files
def load_policy(path: str | Path) -> dict[str, Any]:
    """A policy file's contents, checked (one line naming the file and the entry)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise BlockError(f"controller.file: {path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise BlockError(f"controller.file: {path}: not a policy file ({exc})") from None
    fmt = str(data.get("format", ""))
    if fmt != FORMAT:
        raise BlockError(f"controller.file: {path}: format {fmt!r}, expected {FORMAT!r}")
    layers = sum(1 for k in data if k.startswith("W"))
    if layers < 1:
        raise BlockError(f"controller.file: {path}: no layers (W0, b0, …)")
    n_in = int(np.asarray(data["obs_mean"]).shape[0])
    widths = [n_in]
    for i in range(layers):
        W, b = np.asarray(data.get(f"W{i}")), np.asarray(data.get(f"b{i}"))
        if W.ndim != 2 or W.shape[1] != widths[-1] or b.shape != (W.shape[0],):
            raise BlockError(
                f"controller.file: {path}: layer {i}: W{i} {W.shape} and b{i} {b.shape} do not "
                f"follow a layer of width {widths[-1]}"
            )
        if not (np.isfinite(W).all() and np.isfinite(b).all()):
            raise BlockError(f"controller.file: {path}: layer {i} has NaN or inf weights")
        widths.append(int(W.shape[0]))
    if max(widths) > MAX_WIDTH:
        raise BlockError(f"controller.file: {path}: a layer of {max(widths)} > {MAX_WIDTH} units")
    act = str(data.get("activation", "tanh"))
    if act not in ACTIVATIONS:
        raise BlockError(f"controller.file: {path}: activation {act!r} not one of tanh, relu")
    level = str(data["level"])
    if level not in external.LEVELS:
        raise BlockError(f"controller.file: {path}: level {level!r} is not an external level")
    lim = float(data.get("integral_m_s", 0.0))
    if not (math.isfinite(lim) and lim >= 0.0):
        raise BlockError(f"controller.file: {path}: integral_m_s must be ≥ 0 [m s], got {lim}")
    data["_widths"] = widths
    return data


def write_policy(
    path: str | Path,
    weights: list[Any],
    biases: list[Any],
    *,
    level: str,
    gains: dict[str, Any],
    activation: str = "tanh",
    scale: str = "hover",
    max_speed_m_s: float = 2.0,
    max_offset_m: float = 1.0,
    obs_mean: Any = None,
    obs_var: Any = None,
    obs_eps: float = 0.0,
    clip_obs: float = math.inf,
    integral_m_s: float = 0.0,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write a policy file (the format of the module docstring) and check it loads."""
    if level not in external.LEVELS:
        raise BlockError(f"level: {level!r} is not one of {', '.join(external.LEVELS)}")
    n_obs = int(np.asarray(weights[0]).shape[1])
    data: dict[str, Any] = {
        "format": FORMAT,
        "level": level,
        "scale": scale,
        "max_speed_m_s": float(max_speed_m_s),
        "max_offset_m": float(max_offset_m),
        "gains": json.dumps(gains),
        "activation": activation,
        "obs_mean": np.zeros(n_obs) if obs_mean is None else np.asarray(obs_mean, float),
        "obs_var": np.ones(n_obs) if obs_var is None else np.asarray(obs_var, float),
        "obs_eps": float(obs_eps),
        "clip_obs": float(clip_obs),
        "integral_m_s": float(integral_m_s),
    }
    for i, (W, b) in enumerate(zip(weights, biases, strict=True)):
        data[f"W{i}"] = np.asarray(W, dtype=np.float64)
        data[f"b{i}"] = np.asarray(b, dtype=np.float64)
    for k, v in (extra or {}).items():
        data[k] = v
    path = Path(path)
    with path.open("wb") as f:
        np.savez_compressed(f, **data)
    load_policy(path)
    return path


def integral_limit(data: dict[str, Any]) -> float:
    """A policy's integral bound L [m s] (0: it reads no integral entries)."""
    return float(data.get("integral_m_s", 0.0))


def pack_network(data: dict[str, Any], outer_hz: float) -> FloatArray:
    """The network's record (:data:`NP_SIZES` layout), acting at ``outer_hz``."""
    widths = data["_widths"]
    var = np.asarray(data["obs_var"], dtype=float)
    inv = 1.0 / np.sqrt(var + float(data["obs_eps"]))
    clip = float(data["clip_obs"])
    head = [float(widths[0]), float(widths[-1]), float(len(widths) - 1)]
    head += [float(ACTIVATIONS[str(data["activation"])]), clip if math.isfinite(clip) else 1e300]
    head += [integral_limit(data), 1.0 / outer_hz]
    parts = [np.array(head), np.array(widths, dtype=float)]
    parts += [np.asarray(data["obs_mean"], dtype=float), inv]
    for i in range(len(widths) - 1):
        parts += [np.asarray(data[f"W{i}"], dtype=float).ravel(), np.asarray(data[f"b{i}"], float)]
    return np.concatenate(parts)


def numpy_forward(data: dict[str, Any], obs: FloatArray) -> FloatArray:
    """The network in numpy (float64) for observations (…, n_obs): the reference the compiled
    kernel is tested against."""
    inv = 1.0 / np.sqrt(np.asarray(data["obs_var"], float) + float(data["obs_eps"]))
    clip = float(data["clip_obs"])
    h = np.clip((np.asarray(obs, float) - np.asarray(data["obs_mean"], float)) * inv, -clip, clip)
    n = len(data["_widths"]) - 1
    for i in range(n):
        h = h @ np.asarray(data[f"W{i}"], float).T + np.asarray(data[f"b{i}"], float)
        if i < n - 1:
            h = np.tanh(h) if str(data["activation"]) == "tanh" else np.maximum(h, 0.0)
    return np.clip(h, -1.0, 1.0)


class MLPPolicySpec(BlockSpec):
    """``[controller]`` of kind mlp-policy: an exported policy file."""

    kind: str = "mlp-policy"
    file: str
    """The policy file (``.npz`` from :func:`rotorlab.envs.export_policy`), relative to the
    scenario file or absolute; ``builtin:NAME`` for a policy shipped with rotorlab
    (``builtin:hover-attitude``)."""
    gains: pid.CascadedPIDGains | None = Field(default=None)
    """`[controller.gains]`: the loops the action goes through (default: those the policy was
    trained with, stored in its file)."""


POLICIES = Path(__file__).with_name("policies")
"""Where the policies shipped with rotorlab are."""


def policy_path(path: str) -> Path:
    """A policy argument's file (``builtin:NAME`` → the shipped ``NAME.npz``)."""
    if path.startswith("builtin:"):
        name = path.split(":", 1)[1]
        p = POLICIES / f"{name}.npz"
        if not p.exists():
            have = ", ".join(sorted(f.stem for f in POLICIES.glob("*.npz"))) or "none"
            raise BlockError(f"controller.file: no shipped policy {name!r} (there are: {have})")
        return p
    return Path(path)


@controllers.register(
    "mlp-policy",
    spec=MLPPolicySpec,
    description="a trained policy (exported .npz) evaluated in the compiled loop",
)
def build(spec: MLPPolicySpec, ctx: BuildContext) -> Block:
    data = load_policy(policy_path(spec.file))
    level = str(data["level"])
    n_act = int(data["_widths"][-1])
    want = external.command_size(level, ctx.vehicle.n_rotors)
    if n_act != want:
        raise BlockError(
            f"controller.file: the policy gives {n_act} actions; level {level!r} on this "
            f"vehicle takes {want}"
        )
    n_int = 3 if integral_limit(data) > 0.0 else 0
    if data["_widths"][0] != OBS_BASE + n_act + n_int:
        said_int = " + 3 integral entries" if n_int else ""
        raise BlockError(
            f"controller.file: the policy reads {data['_widths'][0]} observations; rotorlab's "
            f"observation has {OBS_BASE + n_act + n_int} (16 + the last action{said_int})"
        )
    gains = spec.gains
    if gains is None:
        gains = pid.CascadedPIDGains.model_validate(json.loads(str(data["gains"])))
    ext = external.ExternalSpec(
        level=level,  # type: ignore[arg-type]
        scale=str(data["scale"]),  # type: ignore[arg-type]
        max_speed_m_s=float(data["max_speed_m_s"]),
        max_offset_m=float(data["max_offset_m"]),
        gains=gains,
    )
    g, cp = external.pack(ext, ctx)
    cp = np.concatenate([cp, pack_network(data, ctx.rates.outer_hz)])
    names, lines = external.meaning(level, ext.scale, ctx.vehicle.n_rotors)
    said: tuple[str, ...] = ()
    trained_hz = float(data["control_hz"]) if "control_hz" in data else None
    if trained_hz is not None and abs(trained_hz - ctx.rates.outer_hz) > 1e-9 * trained_hz:
        said = (
            f"controller.file: the policy was trained acting at {trained_hz:g} Hz; this "
            f"scenario's outer loop (where it acts) runs at {ctx.rates.outer_hz:g} Hz",
        )
    return Block(
        kernels={"outer": outer, "inner": inner},
        params=cp,
        state0=np.concatenate([pid.initial_state(ctx.vehicle), np.zeros(n_act + n_int)]),
        resolved={"kind": spec.kind, "file": spec.file, "gains": g.model_dump(mode="python")},
        info={"level": level, "widths": data["_widths"], "command": (names, lines)},
        warnings=said,
    )
