"""The typed records the compiled loop takes (NamedTuples of arrays and scalars).

One vehicle's loop ``run_vehicle(params, state, clock, limits, logs)`` reads rows; the entry
point ``run_rows(params, state, clock, limits, logs, status, start, stop)`` takes the same
records with a leading run axis on every array (and an extra ``status`` array). The fields
are the blocks' own records, untouched by the engine.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
UIntArray = NDArray[np.uint64]


class Params(NamedTuple):
    """Parameter records: vehicle (plant + actuators), controller, reference, disturbance,
    fault and sensing blocks (1-D each; (B, ·) for a batch)."""

    vp: FloatArray
    cp: FloatArray
    rp: FloatArray
    dp: FloatArray
    fp: FloatArray
    ep: FloatArray


class State(NamedTuple):
    """Block states, changed in place: engine state (plant then actuator states), controller,
    disturbance and sensing states, and the disturbance's and sensing's random streams."""

    xf: FloatArray
    cs: FloatArray
    ds: FloatArray
    es: FloatArray
    rng_d: UIntArray
    rng_s: UIntArray


class Clock(NamedTuple):
    """Physics step [s], number of steps, plant state size and the rate ratios (physics steps
    per inner, outer, log, first and second sensing tick, metric tick)."""

    h: float
    n_steps: int
    nx: int
    r_inner: int
    r_outer: int
    r_log: int
    r_sa: int
    r_sb: int
    r_metric: int


class Limits(NamedTuple):
    """When a run stops, and the hover thrusts the effort metric is measured from.

    Diverged: position norm > ``max_distance`` [m] or body-rate norm > ``max_rate`` [rad/s];
    tumbled: cos(roll) cos(pitch) (the body z axis's vertical component) < ``min_tilt_cos``;
    crashed: p_z < ``ground_z`` [m] (−inf: no ground). ``hover`` (N,) [N].
    """

    max_distance: float
    max_rate: float
    min_tilt_cos: float
    ground_z: float
    hover: FloatArray


class Logs(NamedTuple):
    """Log buffers (n_log, ·) per run, filled at log ticks; ``stats`` (3) = [stop time [s],
    saturation time [s], steps done]; ``acc`` the metric accumulators
    (:data:`rotorlab.sim.accumulate.ACC_NAMES`), filled at metric ticks."""

    x: FloatArray
    y: FloatArray
    yc: FloatArray
    cmd: FloatArray
    f: FloatArray
    sat: FloatArray
    cs: FloatArray
    act: FloatArray
    stats: FloatArray
    acc: FloatArray
