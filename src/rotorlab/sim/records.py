"""The typed records the compiled loop takes (NamedTuples of arrays and scalars).

One vehicle's loop ``run_vehicle(params, state, clock, limits, logs, ticks)`` reads rows; the entry
point ``run_rows(params, state, clock, limits, logs, status, start, stop)`` takes the same
records with a leading run axis on every array (and an extra ``status`` array). The fields
are the blocks' own records, untouched by the engine.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from rotorlab.conventions import N_DIST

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
    disturbance and sensing states, the disturbance's and sensing's random streams, and the
    loop's own state between calls (``ls``, :class:`LoopState`; zeros: a run not yet
    started)."""

    xf: FloatArray
    cs: FloatArray
    ds: FloatArray
    es: FloatArray
    rng_d: UIntArray
    rng_s: UIntArray
    ls: FloatArray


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
    ticks: int = -1
    """How far one call flies: −1 to the run's end (``rotorlab run``); n ≥ 0 pauses a run
    n physics steps later, after measuring there (the steppable world,
    :class:`rotorlab.world.World`): a later call resumes it from that point, so a run flown
    in pieces of any size is the run flown whole, bit for bit."""


class Limits(NamedTuple):
    """When a run stops, and the hover thrusts the effort metric is measured from.

    Diverged: position norm > ``max_distance`` [m] or body-rate norm > ``max_rate`` [rad/s];
    tumbled: cos(roll) cos(pitch) (the body z axis's vertical component) < ``min_tilt_cos``;
    crashed: p_z < ``ground_z`` [m] (−inf: no ground). ``hover`` (N,) [N]. ``tilt_clear``
    [rad]: :func:`rotorlab.math.rotations.clear_angle` of ``min_tilt_cos``, made once (a
    world's vehicles resume at every step: an acos per call was 1.7 % of a 16-vehicle world).
    """

    max_distance: float
    max_rate: float
    min_tilt_cos: float
    ground_z: float
    hover: FloatArray
    tilt_clear: float


class Logs(NamedTuple):
    """Log buffers (n_log, ·) per run, filled at log ticks; ``stats`` (3) = [stop time [s],
    saturation time [s], steps done]; ``acc`` the metric accumulators
    (:data:`rotorlab.sim.accumulate.ACC_NAMES`), filled at metric ticks; ``d`` (n_log, 9) the
    disturbance input of the step that starts at each log time (wind, force, torque:
    :data:`rotorlab.conventions.DISTURBANCE`; NaN at the last sample, whose step is none, and
    everywhere in loops that do not log it: no block moves air and no world adds to d)."""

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
    d: FloatArray


class LoopState:
    """The layout of a run's loop state ``State.ls`` (owned by the loop template; read by
    name, never by offset outside this class): what ``run_vehicle`` holds between ticks,
    stored when a call pauses or ends and restored when the next call resumes.

    ``[k, log row j, status, phase, done, saturation time [s], last clipped count, the six
    rate counters (outer, inner, log, sensing a, sensing b, metrics: k mod each rate's
    ratio), cmd (N) [N], cmd_applied (N) [N], λ (N), y (N_Y), y_ctrl (N_YC), r (18),
    iw (9)]``: k the next physics step, phase 1 when step k's measurement is taken (a pause:
    the controller ticks next), done 1 once the run's last step is logged, status the stop
    status (0 while flying), r the reference at a pause the caller observes, iw what the
    vehicle's world adds to its disturbance input d at the next step
    (:data:`rotorlab.conventions.DISTURBANCE` layout: wind, force, torque; written by the
    world's interactions from the other vehicles and the ground, :mod:`rotorlab.interactions`;
    read only by loops compiled with interactions). A world's vehicle works on its y,
    y_ctrl and rotor records here in place (``run_vehicle``'s ``in_place``).
    """

    K, J, STATUS, PHASE, DONE, SAT, CLIP, N_OUTER, N_INNER, N_LOG, N_SA, N_SB, N_METRIC = range(13)
    HEAD = 13

    def __init__(self, n_rotors: int, n_y: int, n_yc: int, n_ref: int) -> None:
        self.n_rotors, self.n_y, self.n_yc, self.n_ref = n_rotors, n_y, n_yc, n_ref
        o = self.HEAD
        self.cmd = slice(o, o + n_rotors)
        self.cmd_applied = slice(o + n_rotors, o + 2 * n_rotors)
        self.eff = slice(o + 2 * n_rotors, o + 3 * n_rotors)
        o += 3 * n_rotors
        self.y = slice(o, o + n_y)
        self.yc = slice(o + n_y, o + n_y + n_yc)
        self.r = slice(o + n_y + n_yc, o + n_y + n_yc + n_ref)
        o += n_y + n_yc + n_ref
        self.iw = slice(o, o + N_DIST)
        self.size = o + N_DIST

    def zeros(self, rows: int) -> FloatArray:
        """The loop state of ``rows`` runs not yet started."""
        return np.zeros((rows, self.size))
