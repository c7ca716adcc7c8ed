"""A user's blocks that break the kernel contract (rotorlab's tests of its boundary checks).

Selected by module path, e.g. ``kind = "rotorlab_testblocks.hostile:bad-half"``: statuses
that are not known codes, kernels that index past the arrays their block declares, builders
that return something other than a Block."""

from __future__ import annotations

import numpy as np

from rotorlab._jit import kernel
from rotorlab.actuators.allocation import allocate, pack_allocation
from rotorlab.blocks import Block, BlockSpec, controllers, disturbances


class HostileSpec(BlockSpec):
    kind: str = "bad-half"


@kernel
def half_outer(t, y, r, cs, cp):
    return 0.5


@kernel
def ninetynine_outer(t, y, r, cs, cp):
    return 99


@kernel
def write_past_state(t, y, r, cs, cp):
    cs[5] = 1.0
    return 0


@kernel
def read_past_params(t, y, r, cs, cp):
    cs[0] = cp[cp.shape[0] + 3]
    return 0


@kernel
def hover_inner(t, y, cs, cp, cmd):
    return allocate(cp[0], 0.0, 0.0, 0.0, cp, 1, cmd)


@kernel
def wide_dist(t, xf, ds, dp, rng, d):
    for i in range(9):
        d[i] = 0.0
    ds[3] = dp[0]  # the block declares a state of 2


def _controller(outer):
    def build(spec, ctx):
        v = ctx.vehicle
        return Block(
            kernels={"outer": outer, "inner": hover_inner},
            params=np.concatenate([[v.weight_N], pack_allocation(v)]),
            state0=np.zeros(2),
        )

    return build


for _kind, _outer in (("bad-half", half_outer), ("bad-99", ninetynine_outer),
                      ("bad-write", write_past_state), ("bad-read", read_past_params)):  # fmt: skip
    controllers.register(_kind, spec=HostileSpec)(_controller(_outer))


@controllers.register("bad-none", spec=HostileSpec)
def build_none(spec, ctx):
    return None


@controllers.register("bad-dict", spec=HostileSpec)
def build_dict(spec, ctx):
    return {"kernels": {}}


class WideSpec(BlockSpec):
    kind: str = "bad-wide"


@disturbances.register("bad-wide", spec=WideSpec)
def build_wide(spec, ctx):
    return Block(kernels={"dist": wide_dist}, params=np.array([1.0]), state0=np.zeros(2))
