"""Stable-Baselines3 (extra [rl-train], slow step): the VecEnv under VecNormalize and
VecMonitor, a short PPO run, its export, and the exported policy in the compiled loop against
SB3's own predict."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

import rotorlab as rl
from rotorlab.control import mlp_policy
from rotorlab.world import World

pytestmark = pytest.mark.slow


def _venv(n=4, **kw):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from rotorlab.envs.sb3 import VecEnv

    return VecNormalize(VecMonitor(VecEnv("rotorlab/Hover-v0", num_envs=n, seed=0, **kw)))


def test_vec_env_api_same_step_reset_and_attributes():
    from rotorlab.envs.sb3 import VecEnv

    env = VecEnv("rotorlab/Hover-v0", num_envs=3, episode_s=0.2)
    env.seed(11)
    obs = env.reset()
    assert obs.shape == (3, 20) and obs.dtype == np.float32
    assert env.core.world.seeds.tolist() == [11, 12, 13]
    done_seen = False
    for _ in range(25):
        env.step_async(np.zeros((3, 4), dtype=np.float32))
        obs, _rew, done, infos = env.step_wait()
        if done.any():
            done_seen = True
            b = int(np.flatnonzero(done)[0])
            assert infos[b]["TimeLimit.truncated"] is True
            assert infos[b]["terminal_observation"].shape == (20,)
            assert env.core.steps[b] == 0  # reset in the same step
    assert done_seen
    assert env.get_attr("action") == ["ctbr"] * 3
    env.set_attr("reward", {"alive": 2.0})
    assert env.get_attr("reward", 0)[0]["alive"] == 2.0
    assert env.env_method("status") == ["flying"] * 3
    with pytest.raises(AttributeError, match="only 'reward' can change"):
        env.set_attr("action", "ctbr")


def test_ppo_learns_a_little_exports_and_flies_compiled(tmp_path):
    """A short PPO run through VecNormalize, exported: in the compiled loop the policy's
    actions equal SB3's predict(normalised obs, deterministic=True) to 1e-6."""
    from stable_baselines3 import PPO

    from rotorlab.envs import export_policy

    venv = _venv(4)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=4096)
    path = export_policy(model, tmp_path / "p.npz", venv)
    data = mlp_policy.load_policy(path)
    assert data["_widths"] == [20, 64, 64, 4]
    scn = rl.load_scenario("rl-hover").with_changes(
        duration_s=1.0, **{"controller.kind": "mlp-policy", "controller.file": str(path)}
    )
    w = World(scn, num=3, seed=2, first_run=1)
    ls, lay = w.loop_view()
    lo = mlp_policy.external.CS_COMMAND
    obs = np.zeros((3, 20))
    worst = 0.0
    for _ in range(60):
        mlp_policy.observe_batch(
            ls, lay.yc.start, lay.r.start, w.state.cs, lo, 4, np.zeros((3, 0)), obs
        )
        want, _ = model.predict(venv.normalize_obs(obs.astype(np.float32)), deterministic=True)
        w.step(ticks=10)
        worst = max(worst, float(np.abs(w.state.cs[:, lo : lo + 4] - want).max()))
    assert worst < 1e-6
