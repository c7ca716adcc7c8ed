"""Gymnasium and Stable-Baselines3 environments on rotorlab's compiled world (extra ``[rl]``;
``[rl-train]`` adds Stable-Baselines3 and CPU torch). Importing this module registers:

==========================  ==================================================================
id                          task
==========================  ==================================================================
``rotorlab/Hover-v0``       hold the reference from a perturbed start (``rl-hover``)
``rotorlab/Track-v0``       fly the scenario's own reference (``beuchat-step`` by default)
``rotorlab/Waypoints-v0``   random waypoints per episode, each held ``hold_s`` seconds
==========================  ==================================================================

each with ``entry_point`` (:class:`Env`) and ``vector_entry_point`` (:class:`VectorEnv`), and
the keyword arguments ``scenario=``, ``action=``, ``dispersions=``, ``seed=`` (and
``control_hz``, ``episode_s``, ``reward``, ``case``, ``variant``, ``autoreset_mode``):

    import gymnasium as gym, rotorlab.envs
    envs = gym.make_vec("rotorlab/Track-v0", num_envs=1024, scenario="aboudonia-s2",
                        action="ctbr")

Stable-Baselines3: :class:`rotorlab.envs.sb3.VecEnv`. A trained policy flies in the compiled
loop as ``[controller] kind = "mlp-policy"`` after :func:`export_policy`. See docs/rl.md.
"""

from __future__ import annotations

from typing import Any

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the extra is missing
    raise ImportError(
        "rotorlab.envs needs gymnasium (pip install 'rotorlab[rl]'); "
        "Stable-Baselines3 training also needs 'rotorlab[rl-train]'"
    ) from exc

from rotorlab.envs.core import REWARD, TASKS, Core, make_task
from rotorlab.envs.gym_env import Env, VectorEnv

IDS = {
    "rotorlab/Hover-v0": "hover",
    "rotorlab/Track-v0": "track",
    "rotorlab/Waypoints-v0": "waypoints",
}


def _entry(task: str, vector: bool) -> Any:
    def make(**kwargs: Any) -> Any:
        return VectorEnv(task, **kwargs) if vector else Env(task, **kwargs)

    make.__name__ = f"make_{task}{'_vector' if vector else ''}"
    return make


for _id, _task in IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point=_entry(_task, False),
            vector_entry_point=_entry(_task, True),
            kwargs={},
        )


def export_policy(model: Any, path: Any, env: Any = None) -> Any:
    """Write a trained Stable-Baselines3 policy as a rotorlab policy file (see
    :func:`rotorlab.envs.export.export_policy`)."""
    from rotorlab.envs.export import export_policy as export

    return export(model, path, env)


__all__ = ["IDS", "REWARD", "TASKS", "Core", "Env", "VectorEnv", "export_policy", "make_task"]
