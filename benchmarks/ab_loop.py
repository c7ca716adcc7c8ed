"""A/B of loop templates and kernels in one process, interleaved (how the numbers of
docs/engine.md "Where the time goes" were measured).

These machines change speed by 2x from one minute to the next, so two commands run one after
the other do not compare two loops. This script compiles every variant into the same process,
checks that each flies the whole run, then times them in turn (order reversed every other
round) and reports, besides medians, the median of the per-round ratios to the first variant.

    python benchmarks/ab_loop.py beuchat-step VARIANT [VARIANT ...] [--batch 1] [--duration 10]
        [--rounds 100] [--world M]

A VARIANT is a loop template file (e.g. ``src/rotorlab/sim/_loop_template.py``, or a copy you
edited), optionally followed by kernel replacements ``,family.slot=module:function`` (or
``,interact=module:function``, a world's interaction kernel; the
module importable, e.g. a copy of ``rotorlab/plants/rigid_body.py`` on ``PYTHONPATH``). The
scenario is a built-in name or file; ``realistic`` and ``fl`` are the two P6 scenarios of
``rotorlab bench``. Each new variant compiles its loop once (~10 s), into
``$ROTORLAB_CACHE_DIR``.

``--world M``: instead of the scenario's batch, ``--batch`` worlds of the bench's M-vehicle
world (:func:`rotorlab.bench.world_scenario`, every interaction on) through ``run_worlds`` (the
scenario argument is then ignored).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np


def _scenario(name: str, duration: float) -> Any:
    import rotorlab as rl
    from rotorlab import bench

    if name in ("realistic", "fl"):
        return bench.realistic_scenarios(False)[name].with_changes(duration_s=duration)
    return rl.load_scenario(name).with_changes(duration_s=duration)


def _same(a: Any, b: Any) -> bool:
    """Whether two runs' logs and statuses are equal bit for bit (NaN equal to NaN)."""
    return bool(np.array_equal(a.status, b.status)) and all(
        np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True) for x, y in zip(a.logs, b.logs)
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--batch", type=int, default=1)
    ap.add_argument("--duration", type=float, default=10.0, help="[s] of simulated time")
    ap.add_argument("--rounds", type=int, default=100)
    ap.add_argument("--world", type=int, default=0, help="M: worlds of M vehicles instead")
    a = ap.parse_args()

    from rotorlab.experiments import drive, runner
    from rotorlab.sim import engine as E

    if a.world:
        from rotorlab import bench
        from rotorlab.experiments import worlds as W

        ws = W.build_world(bench.world_scenario(a.world, a.duration), batch=a.batch)
        s, s0, rows = ws.setups[0], ws.state0, ws.rows

        def fly(eng: Any, state: Any, out: Any) -> None:
            wr = W.ia.world_record(ws.m, ws.worlds)
            eng.run_worlds(ws.params, state, s.clock, ws.limits, out.logs, out.status,
                           ws.wp, ws.ip, wr, ws.hover, ws.m, every=ws.every)  # fmt: skip
    else:
        s = runner.build(_scenario(a.scenario, a.duration), batch=a.batch)
        s0, rows = s.state0, s.batch

        def fly(eng: Any, state: Any, out: Any) -> None:
            eng.run(s.params, state, s.clock, s.limits, out.logs, out.status)

    bindings = ws.bindings if a.world else s.bindings
    loops = []
    for spec in a.variants:
        template, *swaps = spec.split(",")
        b = bindings
        for swap in swaps:
            slot, target = swap.split("=")
            module, fn = target.split(":")
            kernel = getattr(importlib.import_module(module), fn)
            if slot == "interact":  # a world's interaction kernel (--world)
                b = dataclasses.replace(b, interact=kernel)
                continue
            family, name = slot.split(".")
            b = b.replace(family, **{name: kernel})
        E.TEMPLATE = Path(template)
        E._BY_KEY.clear()  # a new template under the same bindings: compile it
        eng = E.compile_engine(b)
        out = runner.RunLogs.empty(s, rows)
        t0 = time.perf_counter()
        fly(eng, drive._slice(s0, 0, rows, copy=True), out)
        steps = out.logs.stats[:, 2]
        same = "" if not loops else (
            ", same logs bit for bit as the first" if _same(out, loops[0][1])
            else ", logs DIFFER from the first")  # fmt: skip
        print(f"{spec}: first run {time.perf_counter() - t0:.1f} s, status {set(out.status)}, "
              f"steps {int(steps.min())}..{int(steps.max())} of {s.clock.n_steps}"
              f"{same}")  # fmt: skip
        loops.append((eng, out))
    rates: list[list[float]] = [[] for _ in loops]
    for r in range(a.rounds):
        order = range(len(loops)) if r % 2 == 0 else reversed(range(len(loops)))
        for i in order:
            eng, out = loops[i]
            state = drive._slice(s0, 0, rows, copy=True)
            t = time.perf_counter()
            fly(eng, state, out)
            rates[i].append(rows * s.clock.n_steps / (time.perf_counter() - t))
    for spec, r in zip(a.variants, rates):
        ratio = statistics.median(x / y for x, y in zip(r, rates[0]))
        print(f"{spec[-50:]:>50}: median {statistics.median(r) / 1e6:.3f} M, "
              f"p90 {np.percentile(r, 90) / 1e6:.3f} M vehicle-steps/s; "
              f"ratio to the first {ratio:.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
