"""The environments' per-step work over all vehicles in one compiled call (the command is
written by :func:`rotorlab.world.put_command`): the observation, reward, termination and
truncation after a step (the reward of :mod:`rotorlab.envs.core`; the
observation is :func:`rotorlab.control.mlp_policy.policy_observation`, the compiled policy's
own code). Measured on one environment: the same work in numpy took ~60 µs a step, here ~2.
It releases the GIL, so a large batch is split across the world's threads."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import loop
from rotorlab.control.mlp_policy import OBS_BASE, integrate, policy_observation

FloatArray = NDArray[np.float64]

# reward weights, in the order of rotorlab.envs.core.REWARD
W_ALIVE, W_POS, W_VEL, W_RATE, W_YAW, W_ACT, W_DACT, W_CRASH, W_PREC, W_PREC_M = range(10)


@loop
def post_step(
    ls: FloatArray,
    cs: FloatArray,
    o_yc: int,
    o_r: int,
    o_a: int,
    n_a: int,
    k_status: int,
    prev: FloatArray,
    integ: FloatArray,
    dt: float,
    lim: float,
    was_stopped: NDArray[np.bool_],
    weights: FloatArray,
    steps: NDArray[np.int64],
    episode_steps: int,
    obs: FloatArray,
    rew: FloatArray,
    term: NDArray[np.bool_],
    trunc: NDArray[np.bool_],
) -> None:
    """After a step: every row's observation, reward (stop penalty once, on the step that
    stopped it), terminated (a stop status), truncated (the episode's length reached); the
    held command becomes ``prev``; ``steps`` counts the row's steps; the integral entries
    ``integ`` (B, 0 or 3) step by the new error (dt, bound lim) as the compiled policy's do."""
    for b in range(ls.shape[0]):
        a = cs[b, o_a : o_a + n_a]
        o = obs[b]
        policy_observation(ls[b, o_yc:], ls[b, o_r:], a, o)
        if integ.shape[1] > 0:
            integrate(integ[b], o, dt, lim)
            for i in range(integ.shape[1]):
                o[OBS_BASE + n_a + i] = integ[b, i]
        ep = math.sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2])
        ev = math.sqrt(o[3] * o[3] + o[4] * o[4] + o[5] * o[5])
        ew = math.sqrt(o[12] * o[12] + o[13] * o[13] + o[14] * o[14])
        aa = 0.0
        da = 0.0
        for i in range(n_a):
            aa += a[i] * a[i]
            d = a[i] - prev[b, i]
            da += d * d
            prev[b, i] = a[i]
        r = (
            weights[W_ALIVE]
            - weights[W_POS] * ep
            - weights[W_VEL] * ev
            - weights[W_RATE] * ew
            - weights[W_YAW] * abs(o[15])
            - weights[W_ACT] * aa
            - weights[W_DACT] * da
            + weights[W_PREC] * math.exp(-((ep / weights[W_PREC_M]) ** 2))
        )
        stopped = ls[b, k_status] != 0.0
        if stopped and not was_stopped[b]:
            r -= weights[W_CRASH]
        rew[b] = r
        steps[b] += 1
        term[b] = stopped
        trunc[b] = (not stopped) and steps[b] >= episode_steps
