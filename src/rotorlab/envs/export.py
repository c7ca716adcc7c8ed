"""Export a trained Stable-Baselines3 policy as a rotorlab policy file, which flies in the
compiled loop as ``[controller] kind = "mlp-policy"`` (:mod:`rotorlab.control.mlp_policy`).

Taken from the model: the actor of an ``ActorCriticPolicy`` (PPO, A2C) with SB3's default
``FlattenExtractor``: ``mlp_extractor.policy_net`` (Linear layers with one activation, tanh or
ReLU) and ``action_net`` (the Gaussian's mean, the deterministic action). Taken from the
environment: the observation statistics of a ``VecNormalize`` wrapper (mean, variance, ε,
clip), and the command level, scales and cascaded-PID gains of the rotorlab environment it
wraps — so the file flies the network through the same loops it was trained through.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rotorlab.control.mlp_policy import write_policy


def _rotorlab_env(env: Any) -> Any:
    """The rotorlab environment under ``env``'s wrappers (SB3 ``.venv``, Gymnasium ``.env``)."""
    seen = env
    for _ in range(32):
        if hasattr(seen, "core"):
            return seen
        seen = getattr(seen, "venv", None) or getattr(seen, "env", None)
        if seen is None:
            break
    raise ValueError("env: not a rotorlab environment (nor a wrapper of one)")


def _normaliser(env: Any) -> Any:
    """The outermost ``VecNormalize`` (normalising observations) among ``env``'s wrappers.
    SB3's wrappers forward unknown attributes to what they wrap, so ``obs_rms`` is looked up
    on each wrapper's own class and instance, never through that forwarding."""
    seen = env
    for _ in range(32):
        if seen is None:
            return None
        own = vars(seen) if hasattr(seen, "__dict__") else {}
        if "obs_rms" in own and own.get("norm_obs", False):
            return seen
        if "core" in own:
            return None
        seen = own.get("venv") or own.get("env")
    return None


def export_policy(model: Any, path: str | Path, env: Any = None) -> Path:
    """Write ``model``'s deterministic actor to ``path`` (``.npz``); ``env`` (default
    ``model.get_env()``) gives the observation normalisation and the command level."""
    import torch

    env = model.get_env() if env is None else env
    core = _rotorlab_env(env).core
    policy = model.policy
    extractor = getattr(policy, "mlp_extractor", None)
    if extractor is None or not hasattr(policy, "action_net"):
        raise ValueError(
            f"model: {type(model).__name__}'s policy is not an actor-critic MLP (PPO, A2C); "
            "export_policy takes those"
        )
    if type(policy.features_extractor).__name__ != "FlattenExtractor":
        raise ValueError("model: only SB3's default FlattenExtractor can be exported")
    weights, biases = [], []
    activation = None
    for layer in extractor.policy_net:
        if isinstance(layer, torch.nn.Linear):
            weights.append(layer.weight.detach().cpu().numpy().astype(np.float64))
            biases.append(layer.bias.detach().cpu().numpy().astype(np.float64))
        elif isinstance(layer, torch.nn.Tanh | torch.nn.ReLU):
            name = "tanh" if isinstance(layer, torch.nn.Tanh) else "relu"
            if activation not in (None, name):
                raise ValueError("model: the policy mixes activations; one is supported")
            activation = name
        else:
            raise ValueError(f"model: layer {type(layer).__name__} cannot be exported")
    head = policy.action_net
    weights.append(head.weight.detach().cpu().numpy().astype(np.float64))
    biases.append(head.bias.detach().cpu().numpy().astype(np.float64))
    norm = _normaliser(env)
    spec = core.task.scenario.controller
    stats: dict[str, Any] = {}
    if norm is not None:
        stats = {
            "obs_mean": np.asarray(norm.obs_rms.mean, dtype=np.float64),
            "obs_var": np.asarray(norm.obs_rms.var, dtype=np.float64),
            "obs_eps": float(norm.epsilon),
            "clip_obs": float(norm.clip_obs),
        }
    return write_policy(
        path,
        weights,
        biases,
        level=spec.level,
        gains=dict((core.world.setup.blocks["controller"].resolved or {})["gains"]),
        activation=activation or "tanh",
        scale=spec.scale,
        max_speed_m_s=spec.max_speed_m_s,
        max_offset_m=spec.max_offset_m,
        integral_m_s=core.task.integral_m_s,
        extra={"task": core.task.name, "control_hz": core.task.control_hz},
        **stats,
    )
