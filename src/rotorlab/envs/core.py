"""What every rotorlab environment shares, without Gymnasium: the task (which world, which
reference), the batch of vehicles (:class:`rotorlab.world.World`), observations, rewards,
terminations and truncations as arrays over the vehicles.

Tasks (``task=``):

* ``hover`` — hold the scenario's reference (default scenario ``rl-hover``: the Crazyflie at
  [0, 0, 1 m]) from a start perturbed per episode (``batch.perturb``: σ 0.3 m, 0.2 m/s, 10°
  roll and pitch, 20° yaw, 20°/s), 5 s episodes;
* ``track`` — fly the scenario's own reference (default ``beuchat-step``; any scenario: steps,
  sines, Malkow's helix and figure-eight ``scenario="malkow-lpid-vs-nlpid", case=...``) for its
  ``duration_s`` (or ``episode_s``);
* ``waypoints`` — a fresh set of ``waypoints`` random waypoints per episode (uniform in a box
  of ±``box_m`` about the start, z ≥ 0.3 m above the ground), each held ``hold_s`` seconds, on
  ``rl-hover``'s world.

Reward per step (every term per step, not per second; ``reward=`` overrides the weights):

    r = alive − w_p ‖e_p‖ − w_v ‖e_v‖ − w_w ‖ω_B‖ − w_yaw |e_yaw| − w_a ‖a‖² − w_da ‖a − a_prev‖²
        + w_prec exp(−(‖e_p‖ / precision_m)²)
        − crash   (once, when the vehicle stops: tumbled, crashed, diverged, …)

with the defaults of :data:`REWARD` (e_p, e_v, e_yaw, ω_B of the observation, a the command
in [−1, 1]). ``terminated`` is a stop status (rotorlab's ``tumbled``, ``crashed``,
``diverged``, …, named in the info); ``truncated`` is the end of the episode.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.control import mlp_policy
from rotorlab.envs.kernels import post_step
from rotorlab.experiments.scenario import Scenario, ScenarioError, load_scenario
from rotorlab.sim.records import LoopState
from rotorlab.status import Status
from rotorlab.world import World, WorldError

FloatArray = NDArray[np.float64]

TASKS = ("hover", "track", "waypoints")
LEVELS = ("rotor-thrusts", "rotor-speeds", "ctbr", "attitude", "velocity", "position")
REWARD = {
    "alive": 1.0,
    "position": 1.0,
    "velocity": 0.1,
    "rate": 0.05,
    "yaw": 0.1,
    "action": 0.01,
    "action_change": 0.05,
    "crash": 10.0,
    "precision": 1.0,
    "precision_m": 0.1,
}
"""Default reward weights (module docstring): alive bonus, [1/m], [s/m], [s/rad], [1/rad], the
two action terms, the one-off stop penalty, and the precision bonus with its length [m].
Every term but the stop penalty keeps a hovering vehicle's reward positive, so surviving
always pays (with a negative per-step reward a policy learns to crash early: measured, a run
with alive 1.5 and position 2.5 shortened its episodes from 360 to 130 steps)."""
SPLIT_ROWS = 1024
"""From this many environments the observation and reward pass is split across threads."""
SPLIT = True
WAYPOINT_KEY = 5
"""The spawn-key slot of the waypoints' stream (the runner uses 0-3, dispersions 4)."""
START_DISPERSIONS = {
    "initial.p_W_m": {
        "dist": "truncnormal",
        "std": 0.3,
        "low": -0.6,
        "high": 0.6,
        "mode": "offset",
    },
    "initial.v_W_m_s": {
        "dist": "truncnormal",
        "std": 0.2,
        "low": -0.5,
        "high": 0.5,
        "mode": "offset",
    },
    "initial.w_B_deg_s": {
        "dist": "truncnormal",
        "std": 20.0,
        "low": -60.0,
        "high": 60.0,
        "mode": "offset",
    },
}
"""The hover and waypoint tasks' start randomisation as dispersions, used when the world
draws dispersions (a campaign's draws replace ``batch.perturb``)."""


@dataclass
class Task:
    """One task's settings (what ``gymnasium.make`` keyword arguments set)."""

    name: str
    scenario: Scenario
    action: str
    control_hz: float
    episode_s: float
    reward: dict[str, float] = field(default_factory=lambda: dict(REWARD))
    waypoints: int = 0
    hold_s: float = 2.5
    box_m: float = 1.0
    integral_m_s: float = 0.0
    """L > 0: the observation ends with the position error's integral, clipped to ±L [m s]
    (:mod:`rotorlab.control.mlp_policy`'s table); 0: it does not."""


def _load(scenario: Scenario | str | Path, case: str | None, variant: str | None) -> Scenario:
    """The task's scenario; of a comparison, the chosen (default: the first) case and variant
    (the environment replaces the controller, so a variant matters only for its other keys)."""
    from rotorlab.world import _scenario

    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if scn.cases and case is None:
        case = scn.cases[0].name
    if scn.variants and variant is None:
        variant = scn.variants[0].name
    return _scenario(scn, case, variant)


def make_task(
    task: str,
    *,
    scenario: Scenario | str | Path | None = None,
    action: str = "ctbr",
    control_hz: float = 100.0,
    episode_s: float | None = None,
    reward: dict[str, float] | None = None,
    waypoints: int = 4,
    hold_s: float = 2.5,
    box_m: float = 1.0,
    case: str | None = None,
    variant: str | None = None,
    integral_m_s: float = 0.0,
) -> Task:
    """The task's world scenario: ``scenario`` with the external controller at ``action``'s
    level (its cascaded-PID gains kept), the outer rate at ``control_hz`` and the episode's
    length as ``duration_s``. Bad arguments raise :class:`WorldError` naming them."""
    if task not in TASKS:
        raise WorldError(f"task: {task!r} is not one of {', '.join(TASKS)}")
    if action not in LEVELS:
        raise WorldError(f"action: {action!r} is not one of {', '.join(LEVELS)}")
    if not (isinstance(control_hz, int | float) and math.isfinite(control_hz) and control_hz > 0):
        raise WorldError(f"control_hz: must be a positive number [Hz], got {control_hz!r}")
    weights = dict(REWARD)
    for k, v in (reward or {}).items():
        if k not in REWARD:
            raise WorldError(f"reward: unknown term {k!r} (terms: {', '.join(REWARD)})")
        if not (isinstance(v, int | float) and math.isfinite(v)):
            raise WorldError(f"reward.{k}: must be a finite number, got {v!r}")
        weights[k] = float(v)
    if weights["precision_m"] <= 0:
        raise WorldError(f"reward.precision_m: must be > 0 [m], got {weights['precision_m']}")
    ok = isinstance(integral_m_s, int | float) and not isinstance(integral_m_s, bool)
    if not (ok and math.isfinite(integral_m_s) and 0 <= integral_m_s <= 100):
        raise WorldError(f"integral_m_s: must be a number in [0, 100] [m s], got {integral_m_s!r}")
    default = "beuchat-step" if task == "track" else "rl-hover"
    scn = _load(default if scenario is None else scenario, case, variant)
    if episode_s is None:
        episode_s = {"hover": 5.0, "track": scn.duration_s}.get(task, waypoints * hold_s)
    if not (isinstance(episode_s, int | float) and math.isfinite(episode_s) and episode_s > 0):
        raise WorldError(f"episode_s: must be a positive number [s], got {episode_s!r}")
    if task == "waypoints":
        if not (isinstance(waypoints, int) and 1 <= waypoints <= 64):
            raise WorldError(f"waypoints: must be an integer in [1, 64], got {waypoints!r}")
        if not (isinstance(box_m, int | float) and 0 < box_m <= 100):
            raise WorldError(f"box_m: must be in (0, 100] m, got {box_m!r}")
        if not (isinstance(hold_s, int | float) and hold_s > 0):
            raise WorldError(f"hold_s: must be positive [s], got {hold_s!r}")
    changes: dict[str, Any] = {
        "duration_s": float(episode_s),
        "rates.outer_hz": float(control_hz),
        "batch.size": 1,
    }
    if scn.controller.kind != "external" or getattr(scn.controller, "level", None) != action:
        changes["controller.kind"] = "external"
        changes["controller.level"] = action
    if task == "waypoints":  # one constant and a held step per later waypoint (reset fills)
        changes["reference"] = [{"kind": "constant", "xyz_m": list(scn.initial.p_W_m)}] + [
            {"kind": "step", "period_s": 1e9, "delay_s": hold_s * (i + 1)}
            for i in range(waypoints - 1)
        ]
    try:
        world_scn = scn.with_changes(**changes)
    except ScenarioError as exc:
        raise WorldError(f"scenario: {scn.name} cannot serve the {task} task: {exc}") from None
    return Task(
        task,
        world_scn,
        action,
        float(control_hz),
        float(episode_s),
        weights,
        waypoints if task == "waypoints" else 0,
        float(hold_s),
        float(box_m),
        float(integral_m_s),
    )


def single_agent(core: Core) -> Core:
    """``core`` if its vehicles are independent; a world of several vehicles is refused
    (it is multi-agent: :class:`rotorlab.envs.pettingzoo.ParallelEnv`)."""
    if core.world.m > 1:
        core.world.close()
        raise WorldError(
            f"scenario: {core.task.scenario.name} is a world of {core.world.m} vehicles, a "
            "multi-agent environment: use rotorlab.envs.pettingzoo.ParallelEnv"
        )
    return core


class Core:
    """A batch of ``num`` environments of one task: arrays in, arrays out (float64)."""

    def __init__(
        self,
        task: Task,
        num: int,
        *,
        seed: int | None = None,
        dispersions: dict[str, Any] | None = None,
        threads: int | None = None,
    ) -> None:
        self.task = task
        scn = task.scenario
        ratio = scn.rates.physics_hz / task.control_hz
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise WorldError(
                f"control_hz: physics_hz / control_hz = {ratio:g} must be an integer ≥ 1"
            )
        self.ticks = round(ratio)
        table = dispersions
        if table is None and scn.campaign is not None:
            table = dict(scn.campaign.dispersions)
        if table and task.name in ("hover", "waypoints"):
            table = {**START_DISPERSIONS, **table}
        self.world = World(
            scn,
            num,
            seed=seed,
            dispersions=table if table is not None else {},
            first_run=1,
            threads=threads,
        )
        w = self.world
        spec = w.command_spec
        if spec is None:  # make_task always sets the external controller
            raise WorldError("action: the task's controller takes no command")
        names = w.measurement_names
        for need in ("p_W_x", "v_W_x", "roll", "pitch", "yaw", "w_B_x"):
            if need not in names:
                raise WorldError(
                    f"scenario: {scn.name}'s plant does not measure {need!r}, which the "
                    "observation needs"
                )
        self.num = num = num * w.m
        """Agents: the vehicles of every world (rows b m + j of a world of m vehicles)."""
        self.n_act = spec.size
        self.n_int = 3 if task.integral_m_s > 0 else 0
        self.n_obs = mlp_policy.OBS_BASE + self.n_act + self.n_int
        self.obs_names = (
            *mlp_policy.OBS_NAMES,
            *(f"a_prev_{n}" for n in spec.names),
            *mlp_policy.INTEGRAL_NAMES[: self.n_int],
        )
        lim = scn.limits
        reach = lim.max_distance_m + 1e3  # the reference may lie beyond the divergence bound
        rate = math.radians(lim.max_body_rate_deg_s)
        self.obs_bound = np.array(
            [reach] * 3
            + [1e3] * 3
            + [1.0] * 6
            + [rate] * 3
            + [math.pi]
            + [1.0] * self.n_act
            + [task.integral_m_s] * self.n_int,
            dtype=np.float32,
        )
        """|entry| bounds of the observation space (a run stops before p or ω pass its limits;
        speeds are bounded at 1 km/s)."""
        _, lay = w.loop_view()
        self._o_yc, self._o_r = lay.yc.start, lay.r.start
        self._o_a = spec.slot[0]
        self._obs = np.zeros((num, self.n_obs))
        self._prev = np.zeros((num, self.n_act))
        self._integ = np.zeros((num, self.n_int))
        self.episode_steps = round(task.episode_s * task.control_hz)
        self.steps = np.zeros(num, dtype=np.int64)
        self._rew = np.zeros(num)
        self._term = np.zeros(num, dtype=np.bool_)
        self._trunc = np.zeros(num, dtype=np.bool_)
        self._was = np.zeros(num, dtype=np.bool_)
        self._weights = np.array([task.reward[k] for k in REWARD], dtype=float)
        self._fresh = np.ones(num, dtype=np.bool_)  # still in the world's first episode
        if task.waypoints:  # the world's first reset drew none: this episode's waypoints
            w.reset(prepare=self._prepare, next_episode=False)

    # ------------------------------------------------------------------ arrays
    def observation(self) -> FloatArray:
        """(num, n_obs) the observation of every vehicle (module table of
        :mod:`rotorlab.control.mlp_policy`)."""
        ls, _ = self.world.loop_view()
        mlp_policy.observe_batch(
            ls,
            self._o_yc,
            self._o_r,
            self.world.state.cs,
            self._o_a,
            self.n_act,
            self._integ,
            self._obs,
        )
        return self._obs

    def reset(self, rows: NDArray[np.int64] | None, seed: Any = None) -> FloatArray:
        """Reset ``rows`` (None: all) and return every vehicle's observation."""
        sel = np.arange(self.num) if rows is None else rows
        if sel.size == 0:
            return self.observation()
        fresh = self._fresh[sel].all() and seed is None  # the world's own first episode
        m = self.world.m
        if m > 1 and rows is not None:  # a world restarts whole: its vehicles' rows
            worlds = np.unique(sel // m)
            if not np.array_equal(np.sort(sel), self.world.world_rows(worlds)):
                raise WorldError("reset: a world of several vehicles restarts whole")
            mask: Any = worlds
        else:
            mask = None if rows is None else sel
        self.world.reset(mask=mask, seed=seed, prepare=self._prepare, next_episode=not fresh)
        self._fresh[sel] = False
        self._prev[sel] = 0.0
        self._integ[sel] = 0.0
        self.steps[sel] = 0
        return self.observation()

    def _prepare(self, rows: NDArray[np.int64]) -> None:
        """Before a reset row's t = 0 measurement: a zero command, the episode's waypoints."""
        self.world.state.cs[rows, self._o_a : self._o_a + self.n_act] = 0.0
        if self.task.waypoints:
            self._waypoints(rows)

    def step(
        self, action: Any
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
        """Hold ``action`` (num, n_act) for one control period; returns observation, reward,
        terminated, truncated (the core's own buffers: copy to keep them)."""
        w = self.world
        w._check_open("step")
        ls = w.state.ls
        np.not_equal(ls[:, LoopState.STATUS], 0.0, out=self._was)
        w.write_command(action, "action", "envs")
        w.advance(self.ticks)
        pool = w._pool
        if pool is None or self.num < SPLIT_ROWS or not SPLIT:
            self._post(0, self.num)
        else:  # the observation and reward pass across the world's threads
            k = pool._max_workers
            bounds = [int(v) for v in np.linspace(0, self.num, k + 1)]
            parts = [pool.submit(self._post, a, b) for a, b in itertools.pairwise(bounds)]
            for f in parts:
                f.result()
        return self._obs, self._rew, self._term, self._trunc

    def _post(self, lo: int, hi: int) -> None:
        """:func:`rotorlab.envs.kernels.post_step` on rows lo … hi − 1."""
        w = self.world
        r = slice(lo, hi)
        post_step(
            w.state.ls[r],
            w.state.cs[r],
            self._o_yc,
            self._o_r,
            self._o_a,
            self.n_act,
            LoopState.STATUS,
            self._prev[r],
            self._integ[r],
            1.0 / self.task.control_hz,
            self.task.integral_m_s,
            self._was[r],
            self._weights,
            self.steps[r],
            self.episode_steps,
            self._obs[r],
            self._rew[r],
            self._term[r],
            self._trunc[r],
        )

    def status_name(self, b: int) -> str:
        s = int(self.world.state.ls[b, LoopState.STATUS])
        return Status(s).name.lower() if s else "flying"

    # ------------------------------------------------------------------ waypoints
    def _waypoints(self, rows: NDArray[np.int64]) -> None:
        """Draw each row's waypoints for its episode and write its reference."""
        from rotorlab.references import ReferenceComponent, reference_rows

        t = self.task
        w = self.world
        start = np.asarray(t.scenario.initial.p_W_m, dtype=float)
        ground = t.scenario.world.ground_z_m
        for b in rows:
            rng = np.random.default_rng(
                np.random.SeedSequence(
                    int(w.seeds[b]), spawn_key=(int(w.run_index()[b]), WAYPOINT_KEY)
                )
            )
            pts = start + rng.uniform(-t.box_m, t.box_m, size=(t.waypoints, 3))
            if ground is not None:
                pts[:, 2] = np.maximum(pts[:, 2], ground + 0.3)
            comps = [ReferenceComponent(kind="constant", xyz_m=tuple(pts[0]))]
            comps += [
                ReferenceComponent(
                    kind="step",
                    period_s=1e9,
                    delay_s=t.hold_s * (i + 1),
                    xyz_m=tuple(pts[i + 1] - pts[i]),
                )
                for i in range(t.waypoints - 1)
            ]
            w.params.rp[b] = reference_rows(tuple(comps))
