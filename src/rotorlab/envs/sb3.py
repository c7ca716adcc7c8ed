"""Stable-Baselines3 on rotorlab's compiled world (extra ``[rl-train]``).

SB3 cannot take a Gymnasium ``VectorEnv`` (SB3 issue #1745); :class:`VecEnv` is a subclass of
SB3's own ``VecEnv`` on the same :class:`~rotorlab.envs.core.Core` as the Gymnasium classes:
``num_envs`` vehicles in one batch, same-step reset with ``infos[i]["terminal_observation"]``
and ``infos[i]["TimeLimit.truncated"]``, seeding by :meth:`seed` (env i gets ``seed + i`` at
the next reset), ``get_attr``/``set_attr``/``env_method`` on the environment's settings. It
works under ``VecNormalize`` and ``VecMonitor``::

    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
    from rotorlab.envs.sb3 import VecEnv
    venv = VecNormalize(VecMonitor(VecEnv("rotorlab/Hover-v0", num_envs=16, seed=0)))
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

try:
    from stable_baselines3.common.vec_env import VecEnv as _SB3VecEnv
except ImportError as exc:  # pragma: no cover - the extra is missing
    raise ImportError(
        "rotorlab.envs.sb3 needs stable-baselines3 (pip install 'rotorlab[rl-train]')"
    ) from exc

from rotorlab.envs import IDS
from rotorlab.envs.core import Core, make_task, single_agent
from rotorlab.envs.gym_env import _seed, _spaces
from rotorlab.world import WorldError


class VecEnv(_SB3VecEnv):
    """``num_envs`` vehicles of a registered task (``"rotorlab/Hover-v0"``, …, or a task name)
    with the Gymnasium environments' keyword arguments."""

    reset_infos: list[dict[str, Any]]

    def __init__(
        self,
        env_id: str = "rotorlab/Hover-v0",
        num_envs: int = 1,
        *,
        seed: int | None = None,
        dispersions: dict[str, Any] | None = None,
        threads: int | None = None,
        **task_kwargs: Any,
    ) -> None:
        task = IDS.get(env_id, env_id)
        t = make_task(task, **task_kwargs)
        self.env_id = env_id
        self.core = single_agent(
            Core(t, num_envs, seed=_seed(seed), dispersions=dispersions, threads=threads)
        )
        obs, act = _spaces(self.core)
        self.render_mode = None
        super().__init__(num_envs, obs, act)
        self._actions: NDArray[np.float32] | None = None
        self._seed_next: int | None = None

    # ------------------------------------------------------------------ SB3 API
    def reset(self) -> NDArray[np.float32]:
        seed = self._seed_next
        self._seed_next = None
        obs = self.core.reset(None, seed=seed)
        self.reset_infos = [self._reset_info(b) for b in range(self.num_envs)]
        return obs.astype(np.float32)

    def _reset_info(self, b: int) -> dict[str, Any]:
        """What SB3 keeps of a reset: the episode's dispersed values (``draws``), if any."""
        w = self.core.world
        return {"draws": dict(w.draws[b])} if w.dispersed else {}

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        if seed is None:
            seed = int(np.random.default_rng().integers(0, np.iinfo(np.uint32).max))
        self._seed_next = _seed(seed)
        return [int(seed) + i for i in range(self.num_envs)]

    def step_async(self, actions: Any) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[Any, Any, NDArray[np.bool_], list[dict[str, Any]]]:
        if self._actions is None:
            raise WorldError("VecEnv.step_wait: call step_async first")
        core = self.core
        obs, rew, term, trunc = core.step(self._actions)
        self._actions = None
        obs = obs.astype(np.float32)
        rew = rew.astype(np.float32)
        done = term | trunc
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            rows = np.flatnonzero(done)
            for b in rows:
                info = infos[b]
                info["terminal_observation"] = obs[b].copy()
                info["TimeLimit.truncated"] = bool(trunc[b])
                if term[b]:
                    info["status"] = core.status_name(int(b))
            obs = core.reset(rows).astype(np.float32)
            for b in rows:
                self.reset_infos[b] = self._reset_info(int(b))
        return obs, rew, done.copy(), infos

    def close(self) -> None:
        self.core.world.close()

    # ------------------------------------------------------------------ attributes
    def _indices(self, indices: int | Iterable[int] | None) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: int | Iterable[int] | None = None) -> list[Any]:
        """The environments' settings (``task``, ``action``, ``control_hz``, ``episode_s``,
        ``reward``, ``render_mode``), the same for every index."""
        value = getattr(self, attr_name) if attr_name == "render_mode" else None
        if attr_name != "render_mode":
            if not hasattr(self.core.task, attr_name):
                raise AttributeError(f"rotorlab VecEnv has no attribute {attr_name!r}")
            value = getattr(self.core.task, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(
        self, attr_name: str, value: Any, indices: int | Iterable[int] | None = None
    ) -> None:
        """Set ``reward`` weights (a dict of terms) for all environments; other settings
        shape the compiled world and are fixed at construction."""
        if attr_name != "reward":
            raise AttributeError(f"set_attr: only 'reward' can change, not {attr_name!r}")
        if self._indices(indices) != list(range(self.num_envs)):
            raise AttributeError("set_attr: the environments share one reward; set all")
        from rotorlab.envs.core import REWARD

        weights = {**self.core.task.reward, **dict(value)}
        unknown = set(weights) - set(REWARD)
        if unknown:
            raise WorldError(f"reward: unknown terms {sorted(unknown)}")
        self.core.task.reward = weights
        self.core._weights[:] = [weights[k] for k in REWARD]

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: int | Iterable[int] | None = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """``status`` (each vehicle's status by name) or ``episode`` (its episode index)."""
        rows = self._indices(indices)
        if method_name == "status":
            return [self.core.status_name(b) for b in rows]
        if method_name == "episode":
            return [int(self.core.world.episode[b]) for b in rows]
        raise AttributeError(f"env_method: no method {method_name!r} (status, episode)")

    def env_is_wrapped(
        self, wrapper_class: type, indices: int | Iterable[int] | None = None
    ) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[NDArray[np.uint8] | None]:
        return [None for _ in range(self.num_envs)]
