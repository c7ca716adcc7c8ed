"""Fly the built-in campaigns and tunings at full size and print their wall times and answers.

python benchmarks/builtins.py --out out/builtins [--only NAME ...]

Each is the CLI command of docs/campaigns.md / docs/tuning.md (``rotorlab run NAME`` or
``rotorlab tune NAME``) into ``OUT/NAME``; a folder left by an interrupted run is resumed.
The measured answers of this repository's machine are in those two documents.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

CAMPAIGNS = ("hexa-fault-campaign", "beuchat-robustness", "aboudonia-s2-campaign")
TUNINGS = ("beuchat-tuned", "malkow-tuned")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args()
    rows = []
    for name in (*CAMPAIGNS, *TUNINGS):
        if args.only and name not in args.only:
            continue
        out = args.out / name
        if name in CAMPAIGNS:
            cmd = ["run", name, "--out", str(out), "--quiet"]
            if (out / "campaign.json").is_file():
                cmd.append("--resume")
        else:
            cmd = ["tune", name, "--out", str(out), "--quiet"]
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "rotorlab.cli", *cmd], capture_output=True,
                             text=True)  # fmt: skip
        wall = time.perf_counter() - t0
        print(res.stdout, end="")
        if res.returncode not in (0, 1):
            print(res.stderr, file=sys.stderr)
        rows.append({"name": name, "wall_s": round(wall, 1), "exit": res.returncode})
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
