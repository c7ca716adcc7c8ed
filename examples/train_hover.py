"""Train a hover policy with Stable-Baselines3 PPO on rotorlab/Hover-v0 (CPU torch), with the
dispersions of ``rl-hover-gusty`` drawn per episode, and write its learning curve, its
policy file and its hyper-parameters (docs/rl.md quotes what this wrote).

    pip install -e '.[rl-train]'
    python examples/train_hover.py [--steps 4000000] [--envs 64] [--out examples/results/hover]
        [--install]   # also copy the policy to rotorlab's shipped policies (builtin:hover-attitude)

Writes into ``--out``: ``curve.csv`` (timesteps, wall time [s], mean episode return and
length over the last 100 episodes), ``curve.png``, ``policy.npz`` (the exported actor with
the VecNormalize statistics), ``vecnormalize.pkl``, ``run.json`` (hyper-parameters, steps,
wall time, machine). Training seeds are 0 … envs − 1 with episodes from stream index 1; the
held-out evaluation (the ``hover-rl-vs-pid`` campaign) starts at stream 1,000,000.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import time
from pathlib import Path

import numpy as np

HYPER = {
    "n_steps": 128,
    "batch_size": 2048,
    "n_epochs": 10,
    "learning_rate": "linear 3e-4 → 0",
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "net_arch": [64, 64],
    "activation": "tanh",
    "log_std_init": -1.5,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=4_000_000)
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--scenario", default="rl-hover-gusty")
    ap.add_argument("--action", default="attitude", help="the command level (docs/rl.md)")
    ap.add_argument("--out", default="examples/results/hover")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--install", action="store_true")
    ap.add_argument(
        "--integral-m-s",
        type=float,
        default=0.5,
        help="observe the position error's integral, clipped to ± this [m s] (0: not)",
    )
    ap.add_argument(
        "--reward",
        action="append",
        default=[],
        metavar="TERM=VALUE",
        help="override a reward weight (rotorlab.envs.REWARD), repeatable",
    )
    args = ap.parse_args()

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from rotorlab.envs import export_policy
    from rotorlab.envs.sb3 import VecEnv

    reward = {k: float(v) for k, v in (item.split("=", 1) for item in args.reward)}
    torch.set_num_threads(1)  # the physics threads take the other core
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    venv = VecEnv(
        "rotorlab/Hover-v0",
        num_envs=args.envs,
        seed=args.seed,
        scenario=args.scenario,
        action=args.action,
        reward=reward,
        integral_m_s=args.integral_m_s,
    )
    venv = VecNormalize(VecMonitor(venv), norm_obs=True, norm_reward=True, clip_obs=10.0)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=HYPER["n_steps"],
        batch_size=HYPER["batch_size"],
        n_epochs=HYPER["n_epochs"],
        learning_rate=lambda progress: 3e-4 * progress,  # progress: 1 → 0 over the run
        gamma=HYPER["gamma"],
        gae_lambda=HYPER["gae_lambda"],
        clip_range=HYPER["clip_range"],
        ent_coef=HYPER["ent_coef"],
        vf_coef=HYPER["vf_coef"],
        max_grad_norm=HYPER["max_grad_norm"],
        policy_kwargs={
            "net_arch": {"pi": HYPER["net_arch"], "vf": HYPER["net_arch"]},
            "activation_fn": torch.nn.Tanh,
            "log_std_init": HYPER["log_std_init"],
        },
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    rows: list[list[float]] = []
    t0 = time.perf_counter()

    class Curve(BaseCallback):
        def _on_rollout_end(self) -> None:
            buf = self.model.ep_info_buffer
            if buf:
                ret = float(np.mean([e["r"] for e in buf]))
                length = float(np.mean([e["l"] for e in buf]))
                rows.append([self.num_timesteps, time.perf_counter() - t0, ret, length])
                if len(rows) % 20 == 0:
                    print(
                        f"{self.num_timesteps:>9d} steps {rows[-1][1]:7.0f} s  "
                        f"return {ret:8.1f}  length {length:6.1f}",
                        flush=True,
                    )

        def _on_step(self) -> bool:
            return True

    model.learn(total_timesteps=args.steps, callback=Curve())
    wall = time.perf_counter() - t0
    with (out / "curve.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["timesteps", "wall_s", "mean_return_100", "mean_length_100"])
        w.writerows(rows)
    policy = export_policy(model, out / "policy.npz", venv)
    venv.save(str(out / "vecnormalize.pkl"))
    run = {
        "hyper_parameters": HYPER,
        "algorithm": "PPO (stable-baselines3)",
        "envs": args.envs,
        "scenario": args.scenario,
        "action": args.action,
        "reward": reward,
        "integral_m_s": args.integral_m_s,
        "steps": model.num_timesteps,
        "wall_s": round(wall, 1),
        "steps_per_s": round(model.num_timesteps / wall),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}",
        "final_mean_return_100": rows[-1][2] if rows else None,
    }
    (out / "run.json").write_text(json.dumps(run, indent=2) + "\n")
    _plot(rows, out / "curve.png", run)
    print(json.dumps(run, indent=2))
    if args.install:
        from rotorlab.control.mlp_policy import POLICIES

        POLICIES.mkdir(exist_ok=True)
        target = POLICIES / f"hover-{args.action}.npz"
        shutil.copy(policy, target)
        print(f"installed {target}")


def _plot(rows: list[list[float]], path: Path, run: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = np.array(rows) if rows else np.zeros((0, 4))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(a[:, 0] / 1e6, a[:, 2], color="C0")
    ax.set_xlabel("environment steps [millions]")
    ax.set_ylabel("mean episode return (last 100)", color="C0")
    ax2 = ax.twinx()
    ax2.plot(a[:, 0] / 1e6, a[:, 3], color="C1", lw=0.8)
    ax2.set_ylabel("mean episode length [steps]", color="C1")
    ax.set_title(
        f"PPO on rotorlab/Hover-v0 ({run['scenario']}): {run['steps']:,} steps in "
        f"{run['wall_s'] / 60:.1f} min",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
