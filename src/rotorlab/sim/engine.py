"""The closed-loop engine: one compiled loop for one vehicle, mapped over a batch.

Blocks are single-vehicle kernels. :func:`compile_engine` binds a chosen set of them into a
copy of :mod:`rotorlab.sim._loop_template` (as module globals, so numba calls them directly
and inlines what it can), caches the copy on disk and returns the module; a user's own kernel,
defined in an importable module, compiles into the loop like a built-in one:

==================  ===========================================================
block (slots)       kernel signature
==================  ===========================================================
plant               ``deriv(t, x, f, d, vp, xdot)``, ``project(x)``,
                    ``check(x, vp) -> int``, ``output(x, y)``
actuator            ``thrust(xf, nx, cmd, vp, f)``, ``deriv(xf, nx, cmd, vp, xdot)``,
                    ``limit(cmd, vp, out) -> int`` (clipped count),
                    ``output(xf, nx, cmd, vp, out)`` (logged per-rotor output)
integrator          ``"rk4"`` or ``"euler"`` (the template's ``step``);
                    the Python driver also takes ``"dop853"``
controller          ``outer(t, y, r, cs, cp) -> int`` (status, 0 = ok),
                    ``inner(t, y, cs, cp, cmd) -> int`` (number of clipped rotors)
reference           ``ref(t, rp, r)``
disturbance         ``dist(t, xf, ds, dp, rng, d)`` (built in: wind, gusts, Dryden)
fault               ``fault(t, cmd, fp, cmd_applied, eff)`` (built in: scheduled faults)
sensing             ``sense(k, y, cmd, es, ep, rng, y_ctrl)`` (built in: mocap + gyro + KF)
==================  ===========================================================

Shapes: ``x``/``xf`` the engine state (plant states, then the actuator states; ``nx`` plant
states), ``f`` (N + 1: per-rotor thrusts [N], then the rotors' angular momentum [N m s]),
``d`` (9, :data:`rotorlab.conventions.DISTURBANCE`), ``y`` (12,
:data:`rotorlab.conventions.MEASUREMENT`), ``r`` (18, :mod:`rotorlab.references`), ``cmd``
(N) [N], ``eff`` (N) rotor effectiveness λ, ``rng`` (4) uint64 xoshiro256** state; the
records ``vp, cp, rp, dp, fp, ep`` and states ``cs, ds, es`` are the blocks' own 1-D arrays.
A loop is compiled for one rotor count N, engine-state length and plant-state count nx
(``Bindings.rotors``, ``Bindings.states``, ``Bindings.plant_states``; the runner sets all
three), so the kernels' loops over rotors and states have constant trip counts and the
actuator states constant offsets; :meth:`Engine.run` refuses arrays or a clock of other sizes.

Timing (all rates are integer divisors of the physics rate; the Python layer refuses any
other choice): at physics step k (t = k h), in this order,

1. if k is an outer, inner, log or sensing tick: y = output(x) (the truth), fly-away check,
   then the sensing block turns y into what the controller reads (truth or estimate);
2. outer tick: r = ref(t), outer(...) (its outputs are held until the next outer tick);
3. inner tick: cmd = inner(...) (zero-order hold until the next inner tick); a NaN command
   stops the run; the actuator block clips it to the rotors' limits (``limit``); the fault
   block turns it into what the rotors are asked for and sets their effectiveness λ;
   a rotor clipped by the controller or by the actuators adds one inner period to the
   saturation time;
4. log tick: the state, measurement, demand, delivered thrust (λ × the actuator's) and the
   actuator's output at t are stored;
5. d = dist(t, ...) (held over the step), one integrator step, plant projection, NaN check,
   plant check (e.g. the Euler model's singularity).

A call may fly a run in pieces (``Clock.ticks``): it pauses after step 1 of a physics step
(the measurement taken, the controller next), stores what the loop holds between ticks in the
run's ``State.ls`` (:class:`rotorlab.sim.records.LoopState`) and a later call resumes there —
bit for bit the run flown whole (the steppable world, :mod:`rotorlab.world`).

Every vehicle's run depends only on its own rows of the inputs, and every run flies the one
compiled entry point ``run_rows`` (rows of a batch, from :meth:`Engine.run`'s threads), so a
result does not depend on batch size, batch position, chunking or thread count, bit for bit.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
import tempfile
import threading
import types
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab._io import WriteError, os_reason, write_whole
from rotorlab._jit import cache_root, loop_digest
from rotorlab.blocks import KernelSum
from rotorlab.conventions import N_MEAS, REFERENCE
from rotorlab.sim.records import Clock, Limits, Logs, LoopState, Params, State

FloatArray = NDArray[np.float64]

TEMPLATE = Path(__file__).with_name("_loop_template.py")
_BEGIN = "# --- BINDINGS (replaced by rotorlab.sim.engine.compile_engine) ---"
_END = "# --- END BINDINGS ---"
INTEGRATOR_CODES = {"rk4": 0, "euler": 1}
_LOCK = threading.Lock()
_LOADED: dict[str, ModuleType] = {}
_BY_KEY: dict[tuple[Any, ...], Engine] = {}

BINDING_NAMES: tuple[tuple[str, str, str], ...] = (
    ("plant", "deriv", "plant_deriv"),
    ("plant", "project", "plant_project"),
    ("plant", "check", "plant_check"),
    ("plant", "output", "plant_output"),
    ("actuator", "thrust", "act_thrust"),
    ("actuator", "deriv", "act_deriv"),
    ("actuator", "limit", "act_limit"),
    ("actuator", "output", "act_output"),
    ("controller", "outer", "ctrl_outer"),
    ("controller", "inner", "ctrl_inner"),
    ("reference", "ref", "ref_fn"),
    ("disturbance", "dist", "dist_fn"),
    ("fault", "fault", "fault_fn"),
    ("sensing", "sense", "sense_fn"),
)
"""(family, slot, name in the loop template) of every kernel the loop binds."""


class EngineError(ValueError):
    """A block cannot be bound into the compiled loop (the message says which and why)."""


@dataclass(frozen=True)
class Bindings:
    """The kernels one loop is made of: ``kernels[family][slot]``, and the integrator."""

    kernels: Mapping[str, Mapping[str, Any]]
    integrator: str = "rk4"
    effectiveness: bool = True
    """False when no rotor can lose effectiveness: the λ product is compiled out."""
    rotors: int = 0
    """The rotor count N compiled into the loop (0: read from the arrays at run time). With N
    known, the per-rotor work arrays have a constant size and every kernel loop over
    ``cmd.shape[0]`` or ``f.shape[0] − 1`` has a constant trip count that LLVM unrolls:
    measured −29 % on the RK4 step of ``beuchat-step``. A loop compiled for N refuses arrays
    of another rotor count (:meth:`Engine.run`)."""
    states: int = 0
    """The engine-state length (plant + actuator states) compiled into the loop (0: from the
    arrays): constant-length integrator stage loops. Refused like ``rotors`` when it differs."""
    plant_states: int = 0
    """The plant-state count nx compiled into the loop (0: the clock's at run time): the
    actuator states' offsets ``nx + i`` become constants (measured +8 % on the loop of
    ``beuchat-step``). Refused like ``rotors`` when the clock's differs."""

    measurement: int = N_MEAS
    """Entries of the plant's output y (its ``output`` kernel's; the 12 of
    :data:`rotorlab.conventions.MEASUREMENT` first)."""
    measurement_ctrl: int = N_MEAS
    """Entries of what the controller reads (y's, then those the sensing block adds)."""
    log_disturbance: bool = False
    """Log d at log ticks (``Logs.d``); off where no block moves air and no world adds to d
    (measured: the logging cost ~3 % of beuchat-step's batch rate), so d stays NaN there."""
    pv_state: bool = False
    """The plant's state starts with p_W, v_W and its output copies them
    (:attr:`rotorlab.blocks.Block.pv_state`): a world's vehicle paused between ticks, at a
    step the world does not observe, writes only those (compiled out otherwise)."""
    sense_speeds: bool = False
    """The sensing block reads the rotor speeds (:attr:`rotorlab.blocks.Block.reads_speeds`):
    the actuator's output is written after the plant's entries of y before every sensing
    call (compiled out otherwise)."""
    interact: Any = None
    """The world's interaction kernel (:func:`rotorlab.interactions.interact`) for a loop
    whose vehicles share a world (``run_worlds``), its output added to d at every step; None:
    none (:func:`rotorlab.sim.worlds.no_interaction`, nothing added, compiled out)."""

    def kernel(self, family: str, slot: str) -> Any:
        return self.kernels[family][slot]

    def key(self) -> tuple[Any, ...]:
        return (
            self.integrator,
            self.effectiveness,
            self.rotors,
            self.states,
            self.plant_states,
            self.measurement,
            self.measurement_ctrl,
            self.log_disturbance,
            self.sense_speeds,
            self.pv_state,
            self.interact,
            *(self.kernel(f, s) for f, s, _ in BINDING_NAMES),
        )

    def replace(self, family: str, **slots: Any) -> Bindings:
        """A copy with some slots of one family replaced."""
        new = {f: dict(k) for f, k in self.kernels.items()}
        new[family].update(slots)
        return dataclasses.replace(self, kernels=new)

    @classmethod
    def default(cls, plant: Any = None, *, integrator: str = "rk4") -> Bindings:
        """The template's own bindings (rigid body, thrust lag, cascaded PID, …), with the
        kernels of ``plant`` (a :class:`~rotorlab.plants.PlantModel`) if given."""
        from rotorlab.actuators import faults, motors
        from rotorlab.control import cascaded_pid
        from rotorlab.environment import wind
        from rotorlab.plants import RIGID_BODY
        from rotorlab.references import reference
        from rotorlab.sensors import sense

        p = plant if plant is not None else RIGID_BODY
        return cls(
            {
                "plant": {
                    "deriv": p.deriv,
                    "project": p.project,
                    "check": p.check,
                    "output": p.output,
                },
                "actuator": {
                    "thrust": motors.thrust,
                    "deriv": motors.deriv,
                    "limit": motors.limit,
                    "output": motors.no_output,
                },
                "controller": {"outer": cascaded_pid.outer, "inner": cascaded_pid.inner},
                "reference": {"ref": reference},
                "disturbance": {"dist": wind.wind_disturbance},
                "fault": {"fault": faults.apply_faults},
                "sensing": {"sense": sense},
            },
            integrator,
        )


def _import_path(name: str, fn: Any) -> tuple[str, str]:
    py = getattr(fn, "py_func", fn)
    module = getattr(py, "__module__", None)
    qual = getattr(py, "__qualname__", "")
    if not module or module == "__main__" or "<" in qual or "." in qual:
        raise EngineError(
            f"{name}: kernel {qual or fn!r} must be a top-level function of an importable "
            "module (not __main__, a notebook cell or a closure) to compile into the loop; "
            "use engine='python' for such blocks"
        )
    mod = sys.modules.get(module)
    if mod is None or getattr(mod, qual, None) is not fn:
        raise EngineError(f"{name}: {module}.{qual} does not resolve to the kernel given")
    if not hasattr(fn, "py_func"):
        raise EngineError(f"{name}: {module}.{qual} is not a compiled kernel (use @kernel)")
    return module, qual


def _source(b: Bindings) -> str:
    """The loop module's source: the template with its BINDINGS section for ``b``."""
    if not 0 <= int(b.rotors) <= 64:
        raise EngineError(f"rotors: must be in [0, 64] (0 = from the arrays), got {b.rotors}")
    if not 0 <= int(b.states) <= 4096:
        raise EngineError(f"states: must be in [0, 4096] (0 = from the arrays), got {b.states}")
    if not 0 <= int(b.plant_states) <= (int(b.states) or 4096):
        raise EngineError(
            f"plant_states: must be in [0, {int(b.states) or 4096}] (0 = from the clock; at most"
            f" states), got {b.plant_states}"
        )
    if b.integrator not in INTEGRATOR_CODES:
        raise EngineError(
            f"integrator: unknown {b.integrator!r}; choose one of {', '.join(INTEGRATOR_CODES)}"
        )
    lines = []
    sums = []
    for family, slot, name in sorted(BINDING_NAMES, key=lambda r: r[2]):
        fn = b.kernel(family, slot)
        if isinstance(fn, KernelSum):
            for m, member in enumerate(fn.kernels):
                module, qual = _import_path(f"{family}.{slot}.{m}", member)
                lines.append(f"from {module} import {qual} as {name}_{m}")
            sums.append((name, fn))
            continue
        module, qual = _import_path(f"{family}.{slot}", fn)
        lines.append(f"from {module} import {qual} as {name}")
    if b.interact is not None:
        module, qual = _import_path("world.interact", b.interact)
        lines.append(f"from {module} import {qual} as interact_fn")
    else:
        lines.append("from rotorlab.sim.worlds import no_interaction as interact_fn")
    lines += [
        "",
        f"INTEGRATOR = {INTEGRATOR_CODES[b.integrator]}",
        f"EFFECTIVENESS = {int(b.effectiveness)}",
        f"N_ROTORS = {int(b.rotors)}",
        f"N_STATES = {int(b.states)}",
        f"N_PLANT = {int(b.plant_states)}",
    ]
    if not N_MEAS <= int(b.measurement) <= int(b.measurement_ctrl) <= 4096:
        raise EngineError(
            f"measurement: 12 ≤ plant entries ({b.measurement}) ≤ controller entries "
            f"({b.measurement_ctrl}) ≤ 4096 must hold"
        )
    lines += [f"N_Y = {int(b.measurement)}", f"N_YC = {int(b.measurement_ctrl)}"]
    lines += [f"INTERACT = {int(b.interact is not None)}", f"SENSE_SPEEDS = {int(b.sense_speeds)}"]
    lines += [f"PV_STATE = {int(b.pv_state)}"]
    lines += [f"LOG_D = {int(b.log_disturbance or b.interact is not None)}"]
    for name, fn in sums:
        lines += _sum_source(name, fn)
    head, rest = TEMPLATE.read_text().split(_BEGIN, 1)
    _, tail = rest.split(_END, 1)
    return head + _BEGIN + "\n" + "\n".join(lines) + "\n" + _END + tail


def _sum_source(name: str, fn: KernelSum) -> list[str]:
    """The loop's ``name`` as the sum of its members ``name_0`` … (``dist(t, xf, ds, dp, rng,
    d)``; :class:`rotorlab.blocks.KernelSum`): member 0 writes d, each other one its share of
    the work vector at the end of ``ds``, added into d. Slicing costs a little per step, only
    in loops with several disturbances."""
    if name != "dist_fn":
        raise EngineError(f"{name}: only the disturbance slot can sum several kernels")
    p, st = fn.params, fn.states
    work = f"ds[{st[-1]}:{st[-1]} + N_DIST]"
    body = [
        "",
        "",
        "@helper",
        f"def {name}(t, xf, ds, dp, rng, d):  # noqa: ANN001, ANN202",
        f'    """The sum of {len(fn.kernels)} disturbance kernels (rotorlab.blocks.KernelSum)."""',
        f"    {name}_0(t, xf, ds[{st[0]}:{st[1]}], dp[{p[0]}:{p[1]}], rng[0:4], d)",
        f"    w = {work}",
    ]
    for m in range(1, len(fn.kernels)):
        body += [
            "    for i in range(N_DIST):",
            "        w[i] = 0.0",
            f"    {name}_{m}(t, xf, ds[{st[m]}:{st[m + 1]}], dp[{p[m]}:{p[m + 1]}], "
            f"rng[{4 * m}:{4 * m + 4}], w)",
            "    for i in range(N_DIST):",
            "        d[i] += w[i]",
        ]
    return body


def kernel_members(fn: Any) -> tuple[Any, ...]:
    """The kernels a binding is made of (several for a :class:`~rotorlab.blocks.KernelSum`)."""
    return tuple(fn.kernels) if isinstance(fn, KernelSum) else (fn,)


def _user_files(b: Bindings) -> list[Path]:
    files = []
    for family, slot, _ in BINDING_NAMES:
        for fn in kernel_members(b.kernel(family, slot)):
            mod = sys.modules.get(getattr(getattr(fn, "py_func", fn), "__module__", "") or "")
            f = getattr(mod, "__file__", None)
            if f:
                files.append(Path(f))
    return files


def _imported_modules(source: str) -> list[str]:
    """The modules a generated loop's source imports (its template's and its kernels')."""
    import ast

    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.append(node.module)
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names]
    return out


def cache_dir() -> Path:
    """Where generated loops live: ``$ROTORLAB_CACHE_DIR/engines`` or ``~/.cache/rotorlab``."""
    return cache_root() / "engines"


@dataclass
class Engine:
    """A bound loop: the compiled module, and the Python driver over the same source."""

    bindings: Bindings
    module: ModuleType

    def check_sizes(self, s: State, c: Clock, lg: Logs) -> None:
        """Refuse arrays of another rotor count or state length, or a clock of another plant
        state count, than the loop is compiled for (its kernels have those sizes built in)."""
        n, nxf, nx = self.bindings.rotors, self.bindings.states, self.bindings.plant_states
        if n and lg.cmd.shape[-1] != n:
            raise EngineError(
                f"rotors: this loop is compiled for {n} rotors, the run has {lg.cmd.shape[-1]}"
            )
        if nxf and s.xf.shape[-1] != nxf:
            raise EngineError(
                f"states: this loop is compiled for {nxf} engine states, the run has "
                f"{s.xf.shape[-1]}"
            )
        if nx and c.nx != nx:
            raise EngineError(
                f"plant_states: this loop is compiled for {nx} plant states, the clock has "
                f"nx = {c.nx}"
            )
        # the loop writes its state between calls into s.ls unchecked (compiled code has no
        # bounds checks): a record of another size is refused here
        b = self.bindings
        want = LoopState(
            int(lg.cmd.shape[-1]), b.measurement, b.measurement_ctrl, len(REFERENCE)
        ).size
        if s.ls.shape[-1] != want:
            raise EngineError(
                f"ls: the loop state of this loop has {want} entries "
                "(rotorlab.sim.records.LoopState), the run's has "
                f"{s.ls.shape[-1]}"
            )

    # ----------------------------------------------------------- compiled
    def needs_compile(self) -> bool:
        """Whether the loop's one entry point (``run_rows``, for any batch size) must still be
        compiled (not yet compiled in this process, and no numba cache file for it on disk)."""
        fn = self.module.run_rows
        if getattr(fn, "signatures", None):
            return False
        if not hasattr(fn, "signatures"):  # NUMBA_DISABLE_JIT: plain Python
            return False
        cache = Path(self.module.__file__ or ".").parent / "__pycache__"
        return not any(cache.glob(f"{self.module.__name__}.run_rows-*.nbi"))

    def run(
        self,
        p: Params,
        s: State,
        c: Clock,
        lim: Limits,
        lg: Logs,
        status: NDArray[np.int64],
        *,
        threads: int | None = None,
        pool: ThreadPoolExecutor | None = None,
    ) -> None:
        """Run every row of the batch records in place.

        All rows run the one compiled entry point ``run_rows`` (it releases the GIL): one row
        or one thread calls it once; otherwise ``threads`` threads (default: numba's thread
        count, ``NUMBA_NUM_THREADS`` or :func:`numba.set_num_threads`) take blocks of rows in
        turn until none is left, so runs that stop early do not leave a thread idle. Each
        row depends only on its own inputs: the numbers do not depend on threads or blocks.
        ``pool``: threads kept by the caller (the steppable world calls this every few
        physics steps; starting threads per call was measured at ~0.7 ms, 10x a step of 64
        vehicles). An interruption (Ctrl-C) or a failed block stops the threads at their next
        block (a block runs to its end) and is raised here.
        """
        self.check_sizes(s, c, lg)
        n = int(s.xf.shape[0])
        if threads is not None and int(threads) < 1:
            raise EngineError(f"threads: must be at least 1, got {threads}")
        # one row needs no thread count (asking numba for it starts its threading layer)
        k = 1 if n <= 1 else min(n, int(threads) if threads is not None else _threads())
        entry = self.module.run_rows
        if k == 1:
            entry(p, s, c, lim, lg, status, 0, n)
            return
        # blocks small enough to balance early stops, large enough that the ~10 µs of a
        # call from Python stays negligible (a 2 s run of beuchat-step takes ~0.4 ms)
        block = max(1, min(256, n // (8 * k)))
        _fan_out(
            n, block, k, lambda lo, hi: entry(p, s, c, lim, lg, status, lo, hi), pool, "engine"
        )

    def run_worlds(
        self,
        p: Params,
        s: State,
        c: Clock,
        lim: Limits,
        lg: Logs,
        status: NDArray[np.int64],
        wp: FloatArray,
        ip: FloatArray,
        wr: FloatArray,
        hv: FloatArray,
        m: int,
        *,
        every: int = 1,
        threads: int | None = None,
        pool: ThreadPoolExecutor | None = None,
        python: bool = False,
    ) -> None:
        """Run every world of ``m`` vehicles in the batch records in place (``run_worlds``
        of the template: rows w m … w m + m − 1 are world w's vehicles, in lockstep with
        their interactions, evaluated every ``every`` physics steps and held between).
        Worlds go to threads in blocks as :meth:`run` sends rows; ``python``: through the
        Python driver (:meth:`python_worlds`), in this thread."""
        if every < 1:
            raise EngineError(f"every: must be ≥ 1 physics step, got {every}")
        self.check_sizes(s, c, lg)
        n = int(s.xf.shape[0])
        if m < 1 or n % m:
            raise EngineError(f"vehicles: {n} rows are not worlds of {m} vehicles")
        if self.bindings.interact is None:
            raise EngineError("vehicles: this loop is compiled without a world's interactions")
        worlds = n // m
        if wr.shape[0] != worlds or ip.shape[0] != n or hv.shape != (n, lg.cmd.shape[-1]):
            raise EngineError(
                f"world records: {wr.shape[0]} world rows, {ip.shape[0]} vehicle rows and "
                f"hover thrusts {hv.shape} for {worlds} worlds of {m}"
            )
        k = 1 if worlds <= 1 else min(worlds, int(threads) if threads is not None else _threads())
        entry = self.module.run_worlds
        if python:
            entry, k = self.python_worlds(), 1
        if k == 1:
            entry(p, s, c, lim, lg, status, wp, ip, wr, hv, m, every, 0, worlds)
            return
        block = max(1, min(64, worlds // (8 * k)))
        _fan_out(
            worlds,
            block,
            k,
            lambda lo, hi: entry(p, s, c, lim, lg, status, wp, ip, wr, hv, m, every, lo, hi),
            pool,
            "worlds",
        )

    # ----------------------------------------------------------- Python driver
    def python_loop(self, overrides: Mapping[str, Any] | None = None) -> Callable[..., int]:
        """The loop template run as Python (``run_vehicle``'s Python function) with the same
        compiled kernels, and ``overrides`` (template names → Python callables) bound."""
        py = self.module.run_vehicle.py_func
        namespace = dict(py.__globals__)  # the compiled kernels, bound as in the loop
        members: dict[str, dict[str, Any]] = {}  # a sum's members overridden: its Python sum
        for name, fn in (overrides or {}).items():
            if name not in namespace:
                raise EngineError(f"python driver: no binding named {name!r}")
            namespace[name] = fn
            head, _, index = name.rpartition("_")
            if index.isdigit() and head in namespace and hasattr(namespace[head], "py_func"):
                members.setdefault(head, {})[name] = fn
        for head, fns in members.items():
            if head in (overrides or {}):
                continue
            summed = namespace[head].py_func
            ns = {**summed.__globals__, **fns}
            namespace[head] = types.FunctionType(summed.__code__, ns, summed.__name__)
        return types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__)

    def python_worlds(self) -> Callable[..., None]:
        """The template's world driver run as Python (``run_worlds`` and the loop it calls,
        ``run_vehicle``, as Python functions) with the same compiled kernels: the Python
        driver of a world."""
        ns = dict(self.module.run_vehicle.py_func.__globals__)
        for name in ("run_vehicle", "row_run", "world_row", "run_worlds"):
            f = getattr(self.module, name).py_func
            ns[name] = types.FunctionType(f.__code__, ns, f.__name__, f.__defaults__)
        return ns["run_worlds"]

    def run_python(
        self,
        p: Params,
        s: State,
        c: Clock,
        lim: Limits,
        lg: Logs,
        status: NDArray[np.int64],
        *,
        overrides: Mapping[str, Any] | None = None,
        per_run: Callable[[int], Mapping[str, Any]] | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> None:
        """The Python driver: the template's loop as Python, row by row.

        ``per_run(b)`` gives extra overrides for run b (e.g. a fresh controller object).
        """
        self.check_sizes(s, c, lg)
        base = dict(overrides or {})
        loop = None if per_run is not None else self.python_loop(base)
        for b in range(s.xf.shape[0]):
            fn = loop if loop is not None else self.python_loop({**base, **per_run(b)})  # type: ignore[misc]
            status[b] = fn(_row(p, b), _row(s, b), c, lim, _row(lg, b), c.ticks)
            if progress is not None:
                progress(1)


def _fan_out(
    n: int,
    block: int,
    k: int,
    call: Callable[[int, int], None],
    pool: ThreadPoolExecutor | None,
    name: str,
) -> None:
    """``call(lo, hi)`` over blocks of ``block`` items of 0 … n − 1 on ``k`` threads (the
    caller's ``pool`` or threads of its own), each thread taking the next block until none
    is left. An interruption (Ctrl-C) or a failed block stops the threads at their next block
    (a block runs to its end) and is raised here."""
    starts = iter(range(0, n, block))
    lock = threading.Lock()
    stop = threading.Event()  # set when the caller is interrupted or a block failed

    def worker() -> None:
        while not stop.is_set():
            with lock:
                lo = next(starts, None)
            if lo is None:
                return
            call(lo, min(n, lo + block))

    def fly(executor: ThreadPoolExecutor) -> None:
        futures = [executor.submit(worker) for _ in range(k)]
        try:
            wait(futures, return_when=FIRST_EXCEPTION)
        finally:  # all done, a block failed, or Ctrl-C: no thread takes a new block
            stop.set()
        for f in futures:
            f.result()  # raises a failed block's error

    if pool is not None:
        fly(pool)
        return
    with ThreadPoolExecutor(k, thread_name_prefix=f"rotorlab-{name}") as own:
        fly(own)


def _threads() -> int:
    """numba's thread count for this thread (``NUMBA_NUM_THREADS``, ``set_num_threads``)."""
    import numba

    return int(numba.get_num_threads())


def _row(rec: Any, b: int) -> Any:
    return type(rec)(*(a[b] for a in rec))


_DIGESTS: dict[tuple[Any, ...], str] = {}


def _digest(bindings: Bindings, source: str) -> str:
    """:func:`rotorlab._jit.loop_digest` of a generated loop, once per process for a given
    source and user kernel files (as they are on disk): it parses and hashes every file of the
    loop's import closure (~0.1 s), and a campaign's plan asks for it before the loop compiles.
    rotorlab's own files count as unchanged within a process (as ``sources_digest`` does)."""
    user = _user_files(bindings)
    key = (source, *((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in user))
    with _LOCK:
        if key in _DIGESTS:
            return _DIGESTS[key]
    digest = loop_digest(source, _imported_modules(source), user)
    with _LOCK:
        _DIGESTS[key] = digest
    return digest


def code_digest(bindings: Bindings) -> str:
    """The digest that names the compiled loop of ``bindings`` (without compiling it): it
    changes exactly when code the loop can contain changes (:func:`rotorlab._jit.loop_digest`),
    so stored numbers (campaign chunks, tuning trials) carry it and a resume refuses to mix
    numbers from other code, even where the change is in the last bits."""
    return _digest(bindings, _source(bindings))


def _write_loop(folder: Path, name: str, source: str) -> Path:
    """The generated loop's file in ``folder`` (written whole, once; :func:`write_whole`)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        write_whole(path, source)
    return path


_TEMPORARY: list[Path] = []


def _temporary_folder() -> Path:
    """This process's folder of loops when the cache folder cannot take them (removed at
    exit)."""
    if not _TEMPORARY:
        import atexit
        import shutil

        folder = Path(tempfile.mkdtemp(prefix="rotorlab-loops-"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        _TEMPORARY.append(folder)
    return _TEMPORARY[0]


def compile_engine(bindings: Bindings) -> Engine:
    """The loop for ``bindings`` (generated once, then loaded from the disk cache).

    The module has ``run_rows`` (the entry point: rows of a batch, the GIL released),
    ``run_vehicle`` (one vehicle, what ``run_rows`` calls), ``step`` (one integrator step) and
    ``derivative``; numba compiles them on first call and caches the machine code next to the
    generated file. The file's name hashes its source, numba's version and every rotorlab
    source file in the import closure of its kernels and template
    (:func:`rotorlab._jit.loop_digest`, the one invalidation path): an edit of code the loop
    can contain gives a new loop; an edit elsewhere (CLI, runner, campaigns) keeps it.
    """
    key = bindings.key()
    with _LOCK:
        if key in _BY_KEY:
            return _BY_KEY[key]
    source = _source(bindings)
    name = f"rotorlab_loop_{_digest(bindings, source)}"
    with _LOCK:
        if name not in _LOADED:
            try:
                path = _write_loop(cache_dir(), name, source)
            except (OSError, WriteError) as exc:  # a full or read-only cache folder: uncached
                import warnings

                from rotorlab._jit import CacheWarning

                reason = exc.reason if isinstance(exc, WriteError) else os_reason(exc)
                warnings.warn(
                    f"rotorlab: cannot write into the cache folder {cache_dir()} "
                    f"({reason}); compiling in a temporary folder, uncached",
                    CacheWarning,
                    stacklevel=2,
                )
                path = _write_loop(_temporary_folder(), name, source)
            spec = importlib.util.spec_from_file_location(name, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
            _LOADED[name] = module
        engine = Engine(bindings, _LOADED[name])
        _BY_KEY[key] = engine
        return engine


__all__ = [
    "BINDING_NAMES",
    "Bindings",
    "Engine",
    "EngineError",
    "cache_dir",
    "code_digest",
    "compile_engine",
]
