"""Run the docs/performance.md benchmarks and print JSON (same as ``rotorlab bench --json``).

python benchmarks/run.py [--repeats 5] [--batch-size 10000] [--quick]
"""

from __future__ import annotations

import argparse
import json

from rotorlab.bench import run_benchmarks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch-size", type=int, default=10_000)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    res = run_benchmarks(repeats=args.repeats, batch_size=args.batch_size, quick=args.quick)
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
