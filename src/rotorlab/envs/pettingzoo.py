"""A PettingZoo ``ParallelEnv`` over one world of several vehicles (``[[vehicles]]``): one
agent per vehicle, named as the scenario names them (``pip install pettingzoo``).

Every agent is what a single-vehicle environment's agent is (:mod:`rotorlab.envs.core`): its
own action at the task's level (``action=``, e.g. ``"attitude"``), its own observation of its
own vehicle and reference (16 + A entries, float32) and its own reward, computed by the same
compiled pass; the vehicles share the world and its interactions (contact, collisions,
downwash, formations: a follower's reference is where its leader puts it). An agent whose
vehicle stops (crashed, collided, …) is terminated and leaves ``agents`` (its vehicle stays
where it stopped, out of the interactions); all are truncated at the episode's end. A reset
restarts the whole world (its next episode; ``seed=`` its episode 0 with that seed), with a
fresh draw of ``dispersions=`` (a ``[campaign.dispersions]`` table of the base scenario's keys:
every vehicle flies the world's draw; the scenario's own table by default) per episode.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv as _ParallelEnv

from rotorlab.envs.core import Core, make_task
from rotorlab.experiments.scenario import Scenario
from rotorlab.world import WorldError


class ParallelEnv(_ParallelEnv):
    """``ParallelEnv(scenario, task="hover", action="attitude", seed=None, **task_kwargs)``:
    the agents are the world's vehicles (``possible_agents``, in ``[[vehicles]]`` order)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "rotorlab_world_v0", "render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str | Path,
        *,
        task: str = "hover",
        action: str = "attitude",
        seed: int | None = None,
        dispersions: dict[str, Any] | None = None,
        **task_kwargs: Any,
    ) -> None:
        t = make_task(task, scenario=scenario, action=action, **task_kwargs)
        self.core = Core(t, 1, seed=seed, dispersions=dispersions)
        if self.core.world.m < 2:
            self.core.world.close()
            raise WorldError(
                f"scenario: {t.scenario.name} has one vehicle; a ParallelEnv needs a world of "
                "several ([[vehicles]]); use gymnasium.make('rotorlab/Hover-v0', ...)"
            )
        self.possible_agents = list(self.core.world.vehicle_names)
        self.agents: list[str] = []
        bound = self.core.obs_bound
        self._obs_space = spaces.Box(-bound, bound, dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (self.core.n_act,), dtype=np.float32)
        self._index = {a: j for j, a in enumerate(self.possible_agents)}
        self._zero = np.zeros(self.core.n_act)

    def _action(self, name: str, x: Any) -> np.ndarray:
        """Agent ``name``'s action as floats of the action space's shape, or refused naming
        the agent (entries outside [−1, 1] are clipped and counted, as for one vehicle)."""
        try:
            a = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise WorldError(f"actions[{name!r}]: must be numbers, got {x!r:.60}") from None
        if a.shape != self._zero.shape:
            raise WorldError(
                f"actions[{name!r}]: shape must be {self._zero.shape} (the {self.core.n_act} "
                f"entries of its action level), got {a.shape}"
            )
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise WorldError(f"actions[{name!r}][{bad[0]}]: {a[bad[0]]} is not finite")
        return a

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def _obs(self, obs: Any) -> dict[str, Any]:
        return {a: obs[self._index[a]].astype(np.float32) for a in self.agents}

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        del options  # none are understood (PettingZoo's API test passes some: accepted, unused)
        obs = self.core.reset(None, seed=seed)
        self.agents = list(self.possible_agents)
        return self._obs(obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise WorldError("step: every agent is done; call reset()")
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise WorldError(f"actions: unknown agents {sorted(unknown)}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise WorldError(f"actions: no action for {missing}")
        a = np.stack(
            [
                self._action(name, actions[name]) if name in self.agents else self._zero
                for name in self.possible_agents
            ]
        )
        obs, rew, term, trunc = self.core.step(a)
        live = list(self.agents)
        out = (
            {n: obs[self._index[n]].astype(np.float32) for n in live},
            {n: float(rew[self._index[n]]) for n in live},
            {n: bool(term[self._index[n]]) for n in live},
            {n: bool(trunc[self._index[n]]) for n in live},
            {
                n: (
                    {"status": self.core.status_name(self._index[n])}
                    if term[self._index[n]]
                    else {}
                )
                for n in live
            },
        )
        self.agents = [n for n in live if not (term[self._index[n]] or trunc[self._index[n]])]
        return out

    def close(self) -> None:
        self.core.world.close()
