"""Evaluate a hover policy file on held-out episodes, in the compiled loop (mlp-policy).

    python examples/evaluate_hover.py [POLICY|pid] [--episodes 1000] [--seed 1000]
        [--scenario rl-hover-gusty]

``pid`` evaluates the scenario's cascaded PID (the course's gains) on the same episodes.

Each episode is a vehicle of a rotorlab World with the scenario's dispersions drawn per
episode: vehicle b flies seed ``seed + b`` from stream index 1 (training used seeds 0 … 63,
so no episode here shares a stream with training). Prints, with a Wilson 95 % interval, the
share of episodes whose position-error RMS over t ≥ 2 s is at most 0.1 m and the share that
never stopped (tumbled, crashed, diverged), and the RMS distribution (median, 90th, 99th
percentile); writes them as JSON next to the policy (``evaluation.json``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import rotorlab as rl
from rotorlab.world import World


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("policy", nargs="?", default="examples/results/hover/policy.npz")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--scenario", default="rl-hover-gusty")
    ap.add_argument("--after-s", type=float, default=2.0)
    ap.add_argument("--out", default=None, help="folder of the JSON (default: the policy's)")
    args = ap.parse_args()
    shipped = args.policy.startswith("builtin:") or args.policy == "pid"
    path = args.policy if shipped else str(Path(args.policy).resolve())
    if args.policy == "pid":
        scn = rl.load_scenario(args.scenario).with_changes(**{"controller.kind": "cascaded-pid"})
    else:
        scn = rl.load_scenario(args.scenario).with_changes(
            **{"controller.kind": "mlp-policy", "controller.file": path}
        )
    w = World(scn, num=args.episodes, seed=args.seed, first_run=1)
    ticks = round(scn.rates.physics_hz / scn.rates.outer_hz)
    sq = np.zeros(args.episodes)
    count = np.zeros(args.episodes)
    while True:
        o = w.step(ticks=ticks)
        if (o.done | (o.t_s >= scn.duration_s - 1e-9)).all():
            break
        late = (o.t_s >= args.after_s) & ~o.stopped
        e2 = np.sum((o.y[:, :3] - o.reference[:, :3]) ** 2, axis=1)
        sq += np.where(late, e2, 0.0)
        count += late
    stopped = w.observe().stopped
    rms = np.sqrt(sq / np.maximum(count, 1))
    rms[stopped] = np.inf
    n = args.episodes
    ok = int(np.sum(rms <= 0.1))
    names = [x for x in w.status_names() if x not in ("flying", "finished")]
    stops = {str(k): int(v) for k, v in zip(*np.unique(names, return_counts=True))} if names else {}
    alive = int(np.sum(~stopped))
    res = {
        "policy": args.policy,
        "scenario": args.scenario,
        "episodes": n,
        "seeds": [args.seed, args.seed + n - 1],
        "rms_after_s": args.after_s,
        "share_rms_le_0p1_m": ok / n,
        "share_rms_le_0p1_m_ci95": wilson(ok, n),
        "share_never_stopped": alive / n,
        "share_never_stopped_ci95": wilson(alive, n),
        "rms_m_median": float(np.median(rms)),
        "rms_m_p90": float(np.percentile(rms, 90)),
        "rms_m_p99": float(np.percentile(rms, 99)),
        "stops": stops,
    }
    name = "evaluation-pid.json" if args.policy == "pid" else "evaluation.json"
    out = Path(args.out) / name if args.out else Path(args.policy).with_name(name)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
