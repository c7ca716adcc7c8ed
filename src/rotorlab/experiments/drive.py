"""Fly a :class:`~rotorlab.experiments.assemble.Setup`: the compiled engine or the Python
driver, into raw log records (:class:`RunLogs`).

One loop template serves both drivers:

* ``run_compiled``: the generated loop, its one entry point run over the batch's rows by
  numba's thread count of threads; large batches run in chunks so a progress bar can move;
* ``run_python``: the same template's ``run_vehicle`` run as Python, with the same compiled
  kernels, and any block given as a Python object (a controller written as an
  :class:`rotorlab.control.AbstractController`) or the adaptive DOP853 step bound in. It
  agrees with the compiled driver to round-off (the compiled loop fuses multiply-adds
  across inlined kernels).

A user's kernels are probed first (:func:`probe_user_blocks`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.blocks import (
    Block,
)
from rotorlab.control.base import AbstractController, KernelController
from rotorlab.conventions import N_DIST
from rotorlab.experiments.assemble import Setup, block_kinds
from rotorlab.experiments.scenario import ScenarioError
from rotorlab.sim import accumulate
from rotorlab.sim.engine import BINDING_NAMES, Engine, compile_engine
from rotorlab.sim.integrators import solve_reference
from rotorlab.sim.records import Logs

FloatArray = NDArray[np.float64]

CHUNK = 2000
"""Runs per compiled call in a large batch (for the progress bar; numbers do not depend on it)."""
MAX_LOG_BYTES = 4 * 1024**3
"""Refuse a run whose logs would exceed this many bytes in memory."""


@dataclass
class RunLogs:
    """Raw log records of a batch (the drivers fill them)."""

    logs: Logs
    status: NDArray[np.int64]
    xf_final: FloatArray

    @property
    def logged(self) -> int:
        """How many runs (the first ones) have time histories; the others have metrics,
        status and final state only."""
        return int(self.logs.x.shape[0])

    @classmethod
    def empty(
        cls, s: Setup, size: int, *, logged: int | None = None, n_log: int | None = None
    ) -> RunLogs:
        """Buffers for ``size`` runs, the first ``logged`` (default all) with ``n_log`` (default
        the setup's) log rows. Refused when the logs would exceed :data:`MAX_LOG_BYTES`."""
        nxf = s.state0.xf.shape[1]
        n = s.n_rotors
        nl = s.n_log if n_log is None else n_log
        k = size if logged is None else logged
        n_act = n if s.blocks["actuator"].logs else 0
        n_y, n_yc = s.bindings.measurement, s.bindings.measurement_ctrl
        per_sample = nxf + n_y + n_yc + 2 * n + 1 + len(s.controller.logs) + n_act + N_DIST
        log_bytes = k * nl * per_sample * 8
        if log_bytes > MAX_LOG_BYTES:
            single = s.batch == 1
            raise ScenarioError(
                f"{'rates' if single else 'batch'}.log_hz: the logs of {k} run(s) would take "
                f"{log_bytes / 1024**3:.1f} GiB (bound {MAX_LOG_BYTES / 1024**3:.0f} GiB); "
                + (
                    "lower rates.log_hz or duration_s"
                    if single
                    else "lower batch.log_hz, batch.save_runs or duration_s"
                )
            )
        return cls(
            logs=Logs(
                x=np.full((k, nl, nxf), np.nan),
                y=np.full((k, nl, n_y), np.nan),
                yc=np.full((k, nl, n_yc), np.nan),
                cmd=np.full((k, nl, n), np.nan),
                f=np.full((k, nl, n), np.nan),
                sat=np.full((k, nl), np.nan),
                cs=np.full((k, nl, len(s.controller.logs)), np.nan),
                act=np.full((k, nl, n_act), np.nan),
                stats=np.zeros((size, 3)),
                acc=accumulate.empty(size),
                d=np.full((k, nl, N_DIST), np.nan),
            ),
            status=np.zeros(size, dtype=np.int64),
            xf_final=np.zeros((size, nxf)),
        )


def _slice(rec: Any, lo: int, hi: int, copy: bool = False) -> Any:
    return type(rec)(*((a[lo:hi].copy() if copy else a[lo:hi]) for a in rec))


def _chunks(lo: int, hi: int, chunk: int) -> list[tuple[int, int]]:
    """[lo, hi) in chunks of ``chunk`` runs (every chunk runs the loop's one entry point)."""
    return [(a, min(a + chunk, hi)) for a in range(lo, hi, chunk)]


PROBE_TICKS = 3
"""The user-block probe flies until every rate's tick came this many times (or the run ends)."""
_PROBED: set[tuple[Any, ...]] = set()


def _is_rotorlab(fn: Any) -> bool:
    module = getattr(getattr(fn, "py_func", fn), "__module__", "") or ""
    return module == "rotorlab" or module.startswith("rotorlab.")


class _ProbeFailure(Exception):
    pass


def probe_user_blocks(s: Setup) -> None:
    """Fly the first ticks of run 0 with every kernel that is not rotorlab's own run as
    Python (its ``py_func``), where numpy checks every index: a kernel that reads or writes
    past the end of its ``state0``, ``params`` or another array — which compiled code does
    silently — is refused with a :class:`ScenarioError` naming the block, the kernel and the
    sizes, before the compiled loop flies. Once per process for each loop and set of block
    array sizes; the compiled loop then runs unchecked at full speed. The probe's cost is
    that of a few ticks in Python (~10-100 ms); it covers the first ``PROBE_TICKS`` ticks of
    every rate, not events later in the run."""
    user = [
        (f, slot, name)
        for f, slot, name in BINDING_NAMES
        if not _is_rotorlab(s.bindings.kernel(f, slot))
    ]
    if not user:
        return
    shapes = tuple(a.shape[1:] for rec in (s.params, s.state0) for a in rec)
    key = (s.bindings.key(), shapes)
    if key in _PROBED:
        return
    kinds = block_kinds(s.scenario, s.vehicle)
    sizes = {
        "controller": (s.params.cp, s.state0.cs),
        "disturbance": (s.params.dp, s.state0.ds),
        "sensing": (s.params.ep, s.state0.es),
        "reference": (s.params.rp, None),
        "fault": (s.params.fp, None),
        "plant": (s.params.vp, s.state0.xf),
        "actuator": (s.params.vp, s.state0.xf),
    }

    def guarded(family: str, slot: str, fn: Any) -> Any:
        py = getattr(fn, "py_func", fn)

        def call(*args: Any) -> Any:
            try:
                return py(*args)
            except Exception as exc:
                par, st = sizes[family]
                have = f"params has {par.shape[1]} entries" + (
                    f", its state {st.shape[1]}" if st is not None else ""
                )
                raise _ProbeFailure(
                    f"{family} {kinds[family]!r}: kernel {slot} ({py.__module__}."
                    f"{py.__qualname__}) failed in its first-call probe: "
                    f"{type(exc).__name__}: {exc} ({have}; a kernel must stay within the "
                    "sizes its block declares)"
                ) from None

        return call

    c = s.clock
    every = max(c.r_outer, c.r_inner, c.r_log, c.r_metric, min(c.r_sa, c.r_sb))
    clock = c._replace(n_steps=min(c.n_steps, PROBE_TICKS * every))
    logs = RunLogs.empty(s, 1)
    engine = compile_engine(s.bindings)
    overrides = {name: guarded(f, slot, s.bindings.kernel(f, slot)) for f, slot, name in user}
    try:
        engine.run_python(
            _slice(s.params, 0, 1, copy=True),
            _slice(s.state0, 0, 1, copy=True),
            clock,
            s.limits,
            logs.logs,
            logs.status,
            overrides=overrides,
        )
    except _ProbeFailure as exc:
        raise ScenarioError(str(exc)) from None
    _PROBED.add(key)


def run_compiled(
    s: Setup,
    *,
    progress: Callable[[int], None] | None = None,
    chunk: int = CHUNK,
    notify: Callable[[str], None] | None = None,
    keep: int | None = None,
) -> RunLogs:
    """Run every vehicle of the setup through the compiled engine.

    ``keep``: how many runs (the first) keep their time histories (default all); the others
    are flown with a log of one row (t = 0) in a buffer reused chunk by chunk, so a batch's
    memory does not grow with its size beyond its metrics. Their numbers are the same: the
    log rate changes no result (tested). ``notify`` receives one line before a compilation
    (the first run of a block combination) and one with its measured time after.
    """
    if s.scenario.plant.integrator == "dop853":
        raise ScenarioError(
            "plant.integrator: dop853 is the adaptive reference path of the Python driver; "
            "use engine='python' (CLI --engine python) or rk4/euler"
        )
    logged = s.batch if keep is None else max(0, min(keep, s.batch))
    out = RunLogs.empty(s, s.batch, logged=logged)
    engine = compile_engine(s.bindings)
    probe_user_blocks(s)  # a user's kernel that indexes past its arrays: refused here
    if notify is not None and engine.needs_compile():
        notify(
            "compiling the closed loop for these blocks (first run only; ~10-30 s, then cached)..."
        )
        t0 = time.perf_counter()
        # one run of zero steps compiles the loop's one entry point
        probe = RunLogs.empty(s, 1)
        engine.run(
            _slice(s.params, 0, 1),
            _slice(s.state0, 0, 1, copy=True),
            s.clock._replace(n_steps=0),
            s.limits,
            probe.logs,
            probe.status,
        )
        notify(f"compiled in {time.perf_counter() - t0:.1f} s")
    tail = _chunks(logged, s.batch, chunk)  # runs flown with a one-row log in ``scratch``
    if tail:
        scratch = RunLogs.empty(s, 0, logged=max(b - a for a, b in tail), n_log=1)
        unlogged = s.clock._replace(r_log=s.clock.n_steps + 1)  # one log tick, at t = 0
    for lo, hi in _chunks(0, logged, chunk) + tail:
        state = _slice(s.state0, lo, hi, copy=True)
        if hi <= logged:
            clock, logs = s.clock, _slice(out.logs, lo, hi)
        else:
            part = _slice(scratch.logs, 0, hi - lo)
            clock = unlogged
            logs = part._replace(stats=out.logs.stats[lo:hi], acc=out.logs.acc[lo:hi])
        engine.run(_slice(s.params, lo, hi), state, clock, s.limits, logs, out.status[lo:hi])
        out.xf_final[lo:hi] = state.xf
        if progress is not None:
            progress(hi - lo)
    return out


def _object_controller(obj: AbstractController) -> dict[str, Any]:
    """Template bindings that call a controller written as a Python object."""

    def ctrl_outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
        return int(obj.outer(t, y, r))

    def ctrl_inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
        return int(obj.inner(t, y, cmd))

    return {"ctrl_outer": ctrl_outer, "ctrl_inner": ctrl_inner}


def run_python(
    s: Setup,
    controller: AbstractController | None = None,
    *,
    progress: Callable[[int], None] | None = None,
) -> RunLogs:
    """The Python driver: the loop template's ``run_vehicle`` as Python, same kernels."""
    out = RunLogs.empty(s, s.batch)
    engine: Engine = compile_engine(s.bindings)
    overrides: dict[str, Any] = {}
    if s.scenario.plant.integrator == "dop853":
        module = engine.module

        def step(
            t: float,
            h: float,
            xf: FloatArray,
            cmd: FloatArray,
            eff: FloatArray,
            d: FloatArray,
            vp: FloatArray,
            nx: int,
            *work: FloatArray,
        ) -> None:
            xf[:] = solve_reference(module, t, t + h, xf, cmd, d, vp, nx, eff=eff)

        overrides["step"] = step
    per_run = None
    if controller is not None and not isinstance(controller, KernelController):
        obj = controller

        def per_run(b: int) -> dict[str, Any]:
            obj.reset()
            return _object_controller(obj)

    state = _slice(s.state0, 0, s.batch, copy=True)
    engine.run_python(
        s.params,
        state,
        s.clock,
        s.limits,
        out.logs,
        out.status,
        overrides=overrides,
        per_run=per_run,
        progress=progress,
    )
    out.xf_final[:] = state.xf
    return out


def with_kernel_controller(s: Setup, controller: KernelController) -> Setup:
    """The setup with a compiled controller of the user's bound into the loop."""
    block = Block(
        kernels={"outer": controller.outer_kernel, "inner": controller.inner_kernel},
        params=controller.params,
        state0=controller.initial_state,
        resolved={"kind": "user-kernel-controller"},
    )
    blocks = {**s.blocks, "controller": block}
    return replace(
        s,
        blocks=blocks,
        bindings=s.bindings.replace(
            "controller", outer=controller.outer_kernel, inner=controller.inner_kernel
        ),
        params=s.params._replace(cp=np.tile(controller.params, (s.batch, 1))),
        state0=s.state0._replace(cs=np.tile(controller.initial_state, (s.batch, 1))),
    )
