"""Gymnasium environments on the steppable world: :class:`VectorEnv` (a
``gymnasium.vector.VectorEnv`` of ``num_envs`` vehicles flown in one compiled batch) and
:class:`Env` (one vehicle, a ``gymnasium.Env``), both the same :class:`~rotorlab.envs.core.Core`;
sub-environment i of a vector seeded ``s`` is the single environment seeded ``s + i`` (tested
against Gymnasium's ``SyncVectorEnv``).

Autoreset (``autoreset_mode=``): ``"next-step"`` (the default: Gymnasium's own default for its
vector environments, so wrappers and the ``SyncVectorEnv`` of single environments behave the
same) resets a finished sub-environment on the next ``step`` call, which returns its first
observation with reward 0 and the action ignored; ``"same-step"`` resets it within the step
that ended its episode and puts the last observation in ``infos["final_obs"]`` (with
``infos["_final_obs"]`` the mask) — what Stable-Baselines3 and most PPO code expect.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from rotorlab.envs.core import Core, make_task, single_agent
from rotorlab.experiments.scenario import Scenario
from rotorlab.sim.records import LoopState
from rotorlab.world import WorldError

AUTORESET = {"next-step": AutoresetMode.NEXT_STEP, "same-step": AutoresetMode.SAME_STEP}
RENDER_FPS = 30


def _spaces(core: Core) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-core.obs_bound, core.obs_bound, dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(core.n_act,), dtype=np.float32)
    return obs, act


def _seed(seed: Any) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or int(seed) < 0:
        raise WorldError(f"seed: must be a non-negative integer or None, got {seed!r}")
    return int(seed)


def _options(options: Any) -> None:
    if options:
        raise WorldError(
            f"options: rotorlab environments take no reset options, got {sorted(options)}"
        )


class _OnCore:
    """What both environment classes do with their core: frames, closing, the closed check."""

    core: Core
    _renderer: Any

    def _frames(self) -> Any:
        if self._renderer is None:
            from rotorlab.envs.render import Renderer

            self._renderer = Renderer(self.core)
        return self._renderer

    def _shutdown(self) -> None:
        self.core.world.close()
        if self._renderer is not None:
            self._renderer.close()

    def _check(self, what: str) -> None:
        if self.core.world._closed:
            raise WorldError(f"{type(self).__name__}.{what}: the environment is closed")


class VectorEnv(_OnCore, gym.vector.VectorEnv):
    """``num_envs`` vehicles of one task in one compiled batch (module docstring).

    Keyword arguments (also through ``gymnasium.make_vec(id, num_envs=..., ...)``):
    ``scenario`` (a built-in name, a file or a :class:`~rotorlab.Scenario`), ``action`` (the
    command level, :mod:`rotorlab.control.external`), ``dispersions`` (a
    ``[campaign.dispersions]`` table drawn per episode), ``seed``, ``control_hz`` (the agent's
    rate [Hz], default 100), ``episode_s``, ``reward`` (weights,
    :data:`rotorlab.envs.core.REWARD`), ``case``/``variant`` (a comparison's run),
    ``autoreset_mode``, ``render_mode`` (``"rgb_array"``: the first vehicle), ``threads``.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium's own convention)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": RENDER_FPS,
    }

    def __init__(
        self,
        task: str = "hover",
        num_envs: int = 1,
        *,
        scenario: Scenario | str | Path | None = None,
        action: str = "ctbr",
        dispersions: dict[str, Any] | None = None,
        seed: int | None = None,
        autoreset_mode: str = "next-step",
        render_mode: str | None = None,
        threads: int | None = None,
        **task_kwargs: Any,
    ) -> None:
        if autoreset_mode not in AUTORESET:
            raise WorldError(
                f"autoreset_mode: {autoreset_mode!r} is not one of {', '.join(AUTORESET)}"
            )
        if render_mode not in (None, "rgb_array"):
            raise WorldError(f"render_mode: {render_mode!r}; rotorlab renders 'rgb_array'")
        t = make_task(task, scenario=scenario, action=action, **task_kwargs)
        self.core = single_agent(
            Core(t, num_envs, seed=_seed(seed), dispersions=dispersions, threads=threads)
        )
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.core)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**type(self).metadata, "autoreset_mode": AUTORESET[autoreset_mode]}
        self.render_mode = render_mode
        self._autoreset = np.zeros(num_envs, dtype=np.bool_)
        self._renderer: Any = None
        self._closed_world = False

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-environment (``seed``: sub-environment i gets ``seed + i``)."""
        self._check("reset")
        _options(options)
        if isinstance(seed, list | tuple):
            if len(seed) != self.num_envs:
                raise WorldError(f"seed: a list needs {self.num_envs} entries, got {len(seed)}")
            rows = np.array([i for i, s in enumerate(seed) if s is not None], dtype=np.int64)
            others = np.array([i for i, s in enumerate(seed) if s is None], dtype=np.int64)
            self.core.reset(others)
            obs = self.core.reset(rows, seed=[_seed(seed[i]) for i in rows])
        else:
            obs = self.core.reset(None, seed=_seed(seed))
        self._autoreset[:] = False
        if self._renderer is not None:
            self._renderer.clear()
        return obs.astype(np.float32), self._info(np.arange(self.num_envs))

    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        self._check("step")
        core = self.core
        mode = self.metadata["autoreset_mode"]
        again = self._autoreset.copy()
        obs, rew, term, trunc = core.step(actions)
        rew, term, trunc = rew.copy(), term.copy(), trunc.copy()
        infos = self._info()
        if mode == AutoresetMode.NEXT_STEP and again.any():
            rows = np.flatnonzero(again)
            obs = core.reset(rows)
            rew[rows], term[rows], trunc[rows] = 0.0, False, False
            infos = self._info(rows)
        if mode == AutoresetMode.NEXT_STEP and term.any():  # why each one stopped
            st = np.full(self.num_envs, None, dtype=object)
            for b in np.flatnonzero(term):
                st[b] = core.status_name(int(b))
            infos.update(status=st, _status=term.copy())
        elif mode == AutoresetMode.SAME_STEP:
            done = term | trunc
            if done.any():
                rows = np.flatnonzero(done)
                final = obs[rows].astype(np.float32)
                status = [core.status_name(int(b)) for b in rows]
                obs = core.reset(rows)
                infos = self._info(rows)
                fo = np.full(self.num_envs, None, dtype=object)
                st = np.full(self.num_envs, None, dtype=object)
                for k, b in enumerate(rows):
                    fo[b] = final[k]
                    st[b] = status[k]
                mask = done.copy()
                infos.update(
                    final_obs=fo,
                    _final_obs=mask,
                    final_info={"status": st, "_status": mask.copy()},
                    _final_info=mask.copy(),
                )
        self._autoreset = (term | trunc) if mode == AutoresetMode.NEXT_STEP else self._autoreset
        if self._renderer is not None:
            self._renderer.record()
        return obs.astype(np.float32), rew, term, trunc, infos

    def _info(self, reset: NDArray[np.int64] | None = None) -> dict[str, Any]:
        """Per step: t_s, episode, clipped; for the sub-environments just reset, with
        dispersions, ``draws`` (each its episode's dispersed values, masked by ``_draws``)."""
        w = self.core.world
        yes = np.ones(self.num_envs, dtype=np.bool_)
        info: dict[str, Any] = {
            "t_s": w.state.ls[:, LoopState.K] * w.h,
            "_t_s": yes,
            "episode": w.episode.copy(),
            "_episode": yes.copy(),
            "clipped": w.clipped.copy(),
            "_clipped": yes.copy(),
        }
        if reset is not None and w.dispersed:
            draws = np.full(self.num_envs, None, dtype=object)
            mask = np.zeros(self.num_envs, dtype=np.bool_)
            for b in reset:
                draws[b] = dict(w.draws[b])
                mask[b] = True
            info["draws"], info["_draws"] = draws, mask
        return info

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """``rgb_array``: a frame of the first vehicle (arms in rotor colours, reference,
        trail)."""
        self._check("render")
        if self.render_mode != "rgb_array":
            return None
        return (self._frames().frame(0),)

    def close_extras(self, **kwargs: Any) -> None:
        self._shutdown()

    # SB3-style access for wrappers that ask
    @property
    def world(self) -> Any:
        """The :class:`rotorlab.world.World` the vehicles fly in."""
        return self.core.world


class Env(_OnCore, gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """One vehicle of a task (a ``gymnasium.Env``; passes ``check_env``). Keyword arguments
    as :class:`VectorEnv`'s."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}  # noqa: RUF012

    def __init__(
        self,
        task: str = "hover",
        *,
        scenario: Scenario | str | Path | None = None,
        action: str = "ctbr",
        dispersions: dict[str, Any] | None = None,
        seed: int | None = None,
        render_mode: str | None = None,
        threads: int | None = None,
        **task_kwargs: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise WorldError(f"render_mode: {render_mode!r}; rotorlab renders 'rgb_array'")
        t = make_task(task, scenario=scenario, action=action, **task_kwargs)
        self.core = single_agent(
            Core(t, 1, seed=_seed(seed), dispersions=dispersions, threads=threads)
        )
        self.observation_space, self.action_space = _spaces(self.core)  # type: ignore[assignment]
        self.render_mode = render_mode
        self._renderer: Any = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        self._check("reset")
        seed = _seed(seed)
        _options(options)
        super().reset(seed=seed)
        obs = self.core.reset(None, seed=seed)
        if self._renderer is not None:
            self._renderer.clear()
        info = self._info()
        if self.core.world.dispersed:
            info["draws"] = dict(self.core.world.draws[0])
        return obs[0].astype(np.float32), info

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        self._check("step")
        a = np.asarray(action)
        if a.shape != (self.core.n_act,):
            raise WorldError(
                f"action: shape must be ({self.core.n_act},) ({self.core.task.action} entries),"
                f" got {a.shape}"
            )
        obs, rew, term, trunc = self.core.step(a.reshape(1, -1))
        info = self._info()
        if term[0]:
            info["status"] = self.core.status_name(0)
        if self._renderer is not None:
            self._renderer.record()
        return obs[0].astype(np.float32), float(rew[0]), bool(term[0]), bool(trunc[0]), info

    def _info(self) -> dict[str, Any]:
        w = self.core.world
        return {
            "t_s": float(w.state.ls[0, LoopState.K] * w.h),
            "episode": int(w.episode[0]),
            "clipped": int(w.clipped[0]),
        }

    def render(self) -> NDArray[np.uint8] | None:
        self._check("render")
        if self.render_mode != "rgb_array":
            return None
        return self._frames().frame(0)

    def close(self) -> None:
        self._shutdown()
