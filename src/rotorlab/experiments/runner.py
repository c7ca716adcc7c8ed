"""Run a scenario: :func:`simulate` builds it (:mod:`.assemble`), flies it (:mod:`.drive`)
and wraps the logs (:mod:`.results`). The names of those modules are re-exported here."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Literal

from rotorlab.control.base import AbstractController, KernelController
from rotorlab.experiments.assemble import (
    FAMILIES,
    PERTURB_KEY,
    RNG_WORDS,
    SENSOR_KEY,
    STREAM_KEY,
    WIND_START_KEY,
    Design,
    Setup,
    block_kinds,
    build,
    build_blocks,
)
from rotorlab.experiments.drive import (
    CHUNK,
    MAX_LOG_BYTES,
    PROBE_TICKS,
    RunLogs,
    probe_user_blocks,
    run_compiled,
    run_python,
    with_kernel_controller,
)
from rotorlab.experiments.results import HOVER_SHARE_WARN, setup_warnings, to_result
from rotorlab.experiments.scenario import Scenario
from rotorlab.sim.result import SimulationResult


def simulate(
    scenario: Scenario,
    *,
    seed: int | None = None,
    batch: int | None = None,
    engine: Literal["compiled", "python"] = "compiled",
    controller: AbstractController | None = None,
    keep_runs: int | None = None,
    progress: bool = False,
    notify: Callable[[str], None] | None = None,
) -> SimulationResult:
    """Run a scenario and return its :class:`SimulationResult`.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`rotorlab.load_scenario`).
    seed, batch : int, optional
        Override the scenario's seed and batch size.
    engine : {"compiled", "python"}
        The compiled engine, or the Python loop driver (needed for ``controller``).
    controller : AbstractController, optional
        A controller written as a Python object (Python driver only), or a
        :class:`~rotorlab.control.KernelController` of the user's own compiled kernels, which
        both drivers run (the compiled engine binds them into the loop).
    keep_runs : int, optional
        Runs whose full time histories are kept (default: all for a single run, the
        scenario's ``batch.save_runs`` for a batch; 0 = metrics only). Only those runs are
        logged, so memory grows with them, not with the batch size; the result records the
        choice (``attrs["logged_runs"]``, ``attrs["log_hz"]``).
    progress : bool
        Show progress over the runs (:class:`rotorlab.progress.Progress`: a bar on a
        terminal, a line every few seconds on a pipe).
    notify : callable, optional
        Receives a line before a compilation (first run of a block combination) and after.
    """
    if seed is not None:
        scenario = scenario.with_changes(seed=seed)
    if batch is not None:
        scenario = scenario.with_changes(**{"batch.size": batch})
    s = build(scenario)
    if isinstance(controller, KernelController):
        s = with_kernel_controller(s, controller)
        if engine == "compiled":
            controller = None
    elif controller is not None and engine != "python":
        raise ValueError(
            "controller objects run through the Python driver: pass engine='python' "
            "(or give a KernelController of compiled kernels to use the compiled engine)"
        )
    bar = None
    if progress:
        from rotorlab.progress import Progress

        bar = Progress(s.batch, unit="run", desc=scenario.name)
    step = bar.update if bar is not None else None
    say = notify
    if bar is not None and notify is not None:
        shown = bar

        def say(msg: str) -> None:  # above the bar, and in its label while compiling
            shown.write(msg, file=sys.stderr)
            shown.set_description(
                f"{scenario.name} (compiling)" if msg.startswith("compiling") else scenario.name
            )

    if keep_runs is None:
        keep_runs = s.batch if s.batch == 1 else scenario.batch.save_runs
    try:
        if engine == "compiled":
            logs = run_compiled(s, progress=step, notify=say, keep=keep_runs)
        elif engine == "python":
            logs = run_python(s, controller, progress=step)
        else:
            raise ValueError(f"engine must be 'compiled' or 'python', got {engine!r}")
    finally:
        if bar is not None:
            bar.close()
    return to_result(s, logs, keep_runs=keep_runs)


__all__ = [
    "CHUNK",
    "FAMILIES",
    "HOVER_SHARE_WARN",
    "MAX_LOG_BYTES",
    "PERTURB_KEY",
    "PROBE_TICKS",
    "RNG_WORDS",
    "SENSOR_KEY",
    "STREAM_KEY",
    "WIND_START_KEY",
    "Design",
    "RunLogs",
    "Setup",
    "block_kinds",
    "build",
    "build_blocks",
    "probe_user_blocks",
    "run_compiled",
    "run_python",
    "setup_warnings",
    "simulate",
    "to_result",
    "with_kernel_controller",
]
