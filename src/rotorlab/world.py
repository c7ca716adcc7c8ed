"""The steppable world: B vehicles of one scenario, flown in compiled code a few physics steps
at a time, with commands from outside.

::

    import rotorlab as rl
    w = rl.World("beuchat-step", num=64, seed=1)   # every vehicle reset, measured at t = 0
    while not w.observe().finished.all():
        w.step(ticks=10)                           # 10 physics steps, the GIL released
    w.result()                                     # with log=True: what `rotorlab run` gives

The vehicles' block states (plant, actuators, controller, disturbance, sensors, random
streams, and the loop's own: tick counters, held commands, the log row) stay in the compiled
loop's records between calls (:class:`rotorlab.sim.records.LoopState`); :meth:`World.step`
advances every vehicle ``ticks`` physics steps from where it is, with the same blocks, kernels
and entry point as ``rotorlab run``. A run flown in pieces of any size is therefore the run
flown whole, bit for bit (tested for 1, 10 and all steps at a time).

A pause is taken after measuring: :meth:`World.observe` returns, for each vehicle, the truth
``y``, what its controller reads ``y_ctrl`` (the sensing block's output: noisy, and the
Kalman estimates when ``[sensors]`` is enabled; the truth otherwise), the reference at the
pause's time and its status. A vehicle that tumbled, crashed or diverged keeps its status
and stays where it stopped until it is reset; one that reached the scenario's final time is
``finished``.

Commands: with ``[controller] kind = "external"`` (:mod:`rotorlab.control.external`) the
``command`` of :meth:`World.step` (B × size, every entry in [−1, 1]) is held until the next
step; entries outside [−1, 1] are clipped and counted (:attr:`World.clipped`), NaN or ±inf is
refused. Any other controller flies itself and takes no command.

Seeds and episodes: vehicle b flies with seed ``seed + b`` (Gymnasium's convention for a
vector of environments); its episode e is stream index ``first_run + e`` of that seed, i.e.
exactly run ``first_run + e`` of ``rotorlab run`` / a campaign with that seed: its
perturbation (``batch.perturb``), its disturbance and sensor streams and, when dispersions are
given (``dispersions=`` or the scenario's ``[campaign.dispersions]``), a fresh draw of every
dispersed parameter — the campaign's own draw for that seed and run (:attr:`World.draws`).
Stream index 0 is the nominal scenario; ``first_run=1`` makes every episode a draw.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab._jit import kernel
from rotorlab.experiments.assemble import Setup, build, start_of
from rotorlab.experiments.drive import RunLogs, probe_user_blocks
from rotorlab.experiments.results import to_result
from rotorlab.experiments.scenario import Scenario, ScenarioError, load_scenario
from rotorlab.interactions import world_record
from rotorlab.sim import accumulate
from rotorlab.sim.engine import _threads, compile_engine
from rotorlab.sim.records import Clock, LoopState, Params, State
from rotorlab.sim.result import SimulationResult
from rotorlab.status import Status

FloatArray = NDArray[np.float64]
MAX_VEHICLES = 1 << 20
"""The most vehicles one world holds."""


@kernel
def put_command(a: FloatArray, cs: FloatArray, lo: int, clipped: NDArray[np.int64]) -> int:
    """Write ``a`` (B, n) into ``cs[:, lo:lo + n]`` clipped to [−1, 1], counting clipped
    entries per row in ``clipped``; returns −1, or the flat index of the first entry that is
    not finite (nothing is written then)."""
    rows, n = a.shape
    for b in range(rows):
        for i in range(n):
            if not math.isfinite(a[b, i]):
                return b * n + i
    for b in range(rows):
        for i in range(n):
            v = float(a[b, i])
            if v < -1.0:
                v = -1.0
                clipped[b] += 1
            elif v > 1.0:
                v = 1.0
                clipped[b] += 1
            cs[b, lo + i] = v
    return -1


VIEW_ROWS = 16
"""Up to this many reset rows are measured one by one on views of the records (each call
~15 µs); more are copied out, measured in one call and copied back (measured: the copies
of a few rows out of 4,096 took ~1 ms)."""


class WorldError(ValueError):
    """A world cannot be made or stepped as asked (the message names the argument)."""


@dataclass(frozen=True)
class Observation:
    """What the world shows after a reset or a step (arrays over the B vehicles; float64)."""

    t_s: FloatArray
    """(B,) each vehicle's time [s] (its own: vehicles reset at different times differ)."""
    y: FloatArray
    """(B, N_Y) the truth (the plant's output, :attr:`World.truth_names`)."""
    y_ctrl: FloatArray
    """(B, N_YC) what the controller reads (:attr:`World.measurement_names`)."""
    reference: FloatArray
    """(B, 18) the reference at ``t_s`` (:data:`rotorlab.conventions.REFERENCE`)."""
    status: NDArray[np.int64]
    """(B,) 0 while flying or finished, else the stop status (:class:`rotorlab.Status`)."""
    finished: NDArray[np.bool_]
    """(B,) whether the vehicle reached the scenario's final time (its last step logged)."""

    @property
    def stopped(self) -> NDArray[np.bool_]:
        """(B,) whether the vehicle stopped (tumbled, crashed, diverged, …)."""
        return self.status != 0

    @property
    def done(self) -> NDArray[np.bool_]:
        """(B,) stopped or finished: the vehicle no longer moves until reset."""
        return self.stopped | self.finished


def _scenario(scenario: Scenario | str | Path, case: str | None, variant: str | None) -> Scenario:
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if scn.cases or scn.variants:
        cases = {c.name: c for c in scn.cases}
        variants = {v.name: v for v in scn.variants}
        for what, name, have in (("case", case, cases), ("variant", variant, variants)):
            if have and name is None:
                raise WorldError(
                    f"scenario: {scn.name} is a comparison; pick {what}= one of {', '.join(have)}"
                )
            if name is not None and name not in have:
                raise WorldError(
                    f"{what}: {name!r} is not one of {', '.join(have) or 'none'} ({scn.name})"
                )
        scn = scn.run_of(cases.get(case or ""), variants.get(variant or ""))
    elif case is not None or variant is not None:
        raise WorldError(f"case/variant: {scn.name} has no cases or variants")
    return scn


def _int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise WorldError(f"{name}: must be an integer, got {value!r}")
    if not lo <= int(value) <= hi:
        raise WorldError(f"{name}: must be in [{lo}, {hi}], got {value}")
    return int(value)


def _row(rec: Any, rows: Any) -> Any:
    """Rows (an index or an index array: a copy) of every array of a record."""
    return type(rec)(*(a[rows] for a in rec))


def _put(rec: Any, rows: Any, src: Any) -> None:
    """Write a record's rows (the inverse of :func:`_row`)."""
    for dst, a in zip(rec, src):
        dst[rows] = a


class World:
    """B vehicles of one scenario, steppable (see the module docstring).

    Parameters
    ----------
    scenario : Scenario, built-in name or path
        Any scenario; a comparison needs ``case=``/``variant=`` (one of its runs).
    num : int
        Vehicles B (1 … 2²⁰), each an independent run of the scenario.
    seed : int, optional
        Vehicle b's seed is ``seed + b`` (default: the scenario's ``seed``).
    dispersions : dict, optional
        A ``[campaign.dispersions]`` table drawn at every reset (default: the scenario's own
        table if it has ``[campaign]``; ``{}``: none).
    first_run : int
        The stream index of every vehicle's first episode (0: the nominal scenario).
    log : bool
        Keep every vehicle's time histories (what :meth:`result` returns); without, each
        vehicle keeps one log row and its metrics.
    threads : int, optional
        Threads across vehicles (default numba's thread count), as ``Engine.run``.
    """

    def __init__(
        self,
        scenario: Scenario | str | Path,
        num: int = 1,
        *,
        seed: int | None = None,
        dispersions: dict[str, Any] | None = None,
        first_run: int = 0,
        log: bool = False,
        threads: int | None = None,
        case: str | None = None,
        variant: str | None = None,
    ) -> None:
        self._closed = True
        self._pool: ThreadPoolExecutor | None = None
        num = _int("num", num, 1, MAX_VEHICLES)
        self.first_run = _int("first_run", first_run, 0, 2**31 - 2**21)
        if threads is not None:
            threads = _int("threads", threads, 1, 1024)
        scn = _scenario(scenario, case, variant)
        seed = scn.seed if seed is None else _int("seed", seed, 0, 2**63 - 1 - MAX_VEHICLES)
        table = dispersions
        if table is None and scn.campaign is not None:
            table = dict(scn.campaign.dispersions)
        self._plan = None
        self._ws: Any = None
        """A world scenario's :class:`rotorlab.experiments.worlds.WorldSetup` (None: B
        independent vehicles)."""
        if scn.is_world:
            from rotorlab.experiments.worlds import build_world

            self._ws = build_world(scn.with_changes(**{"batch.size": 1}), batch=1)
            base = self._ws.setups[0]
            self._designs = [st.vehicle for st in self._ws.setups]  # the nominal vehicles
            self._drawn: dict[int, tuple[int, int, Any]] = {}  # world → (run, seed, setup)
        if table:
            from rotorlab.experiments.campaign_plan import plan_campaign
            from rotorlab.experiments.scenario import scenario_from_dict

            data = scn.model_dump(mode="json")
            data["campaign"] = {
                "runs": 2,
                "dispersions": {
                    k: v.model_dump(mode="json") if hasattr(v, "model_dump") else v
                    for k, v in table.items()
                },
            }
            for key in ("cases", "variants", "tuning"):
                data.pop(key, None)
            self._plan = plan_campaign(scenario_from_dict(data, origin=f"{scn.name} (world)"))
            cell = self._plan.cells[0]
            if self._ws is None:
                base = build(self._plan.run_scenario(0, 0), batch=1, design=cell.design)
        elif self._ws is None:
            base = build(scn.with_changes(**{"batch.size": 1}), batch=1)
        ws = self._ws
        self.scenario = base.scenario if ws is None else ws.scenario
        self.num = num
        self.log = bool(log)
        self.threads = threads
        self._engine = compile_engine(base.bindings if ws is None else ws.bindings)
        probe_user_blocks(base)
        self._key = base.bindings.key()
        self._layout: LoopState = base.loop_layout
        self.m = 1 if ws is None else ws.m
        """Vehicles per world: rows b m … b m + m − 1 are world b's (1: independent)."""
        rows = num * self.m

        def tile(rec: Any) -> Any:
            return type(rec)(*(np.tile(a[: self.m], (num,) + (1,) * (a.ndim - 1)) for a in rec))

        self.params: Params = tile(base.params if ws is None else ws.params)
        self.state: State = tile(base.state0 if ws is None else ws.state0)
        if ws is not None:
            self._wp = ws.wp
            self._ip = np.tile(ws.ip, (num, 1))
            self._hv = np.tile(ws.hover, (num, 1))
            self._wr = world_record(self.m, num)
        n_log = None if self.log else 1
        self._raw = RunLogs.empty(base, rows, n_log=n_log)
        self.clock: Clock = (
            base.clock if self.log else base.clock._replace(r_log=base.clock.n_steps + 1)
        )
        self.setup: Setup = replace(base, params=self.params, state0=self.state)
        if ws is not None:  # a world's limits (no ground check when contact is on)
            self.setup = replace(self.setup, limits=ws.limits)
        ctrl = base.blocks["controller"]
        self.command_spec = ctrl.command
        """The controller's :class:`rotorlab.blocks.Command` (None: it takes no command)."""
        self.measurement_names: tuple[str, ...] = base.measurement
        self.truth_names: tuple[str, ...] = self.measurement_names[: self._layout.n_y]
        self.world_seeds = seed + np.arange(num, dtype=np.int64)
        """(B,) each world's seed (= :attr:`seeds` for independent vehicles)."""
        self.seeds = self._row_seeds(self.world_seeds)
        """(rows,) each vehicle's seed (in a world: vehicle m of world b flies
        :func:`rotorlab.experiments.worlds.vehicle_seed` of the world's seed + b)."""
        self.episode = np.zeros(rows, dtype=np.int64)
        """(B,) each vehicle's episode (0 after a seeded reset)."""
        self.clipped = np.zeros(rows, dtype=np.int64)
        """(B,) command entries clipped to [−1, 1] since each vehicle's reset."""
        self.draws: list[dict[str, Any]] = [{} for _ in range(rows)]
        """Each vehicle's dispersed values this episode (empty without dispersions)."""
        self._closed = False
        self.reset(seed=seed)  # a seed: every vehicle's episode 0

    # ------------------------------------------------------------------ properties
    @property
    def h(self) -> float:
        """The physics step [s]."""
        return float(self.clock.h)

    @property
    def n_steps(self) -> int:
        """Physics steps in an episode (the scenario's ``duration_s``)."""
        return int(self.clock.n_steps)

    @property
    def dispersed(self) -> bool:
        """Whether every reset draws the dispersions anew (:attr:`draws`)."""
        return self._plan is not None

    @property
    def command_size(self) -> int:
        """Entries of one vehicle's command (0: the controller takes none)."""
        return 0 if self.command_spec is None else self.command_spec.size

    def run_index(self) -> NDArray[np.int64]:
        """(B,) the stream index each vehicle's episode flies (``first_run + episode``)."""
        return self.first_run + self.episode

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise WorldError(f"World.{what}: the world is closed")

    def _row_seeds(self, world_seeds: Any) -> NDArray[np.int64]:
        """Each row's seed from its world's (vehicle 0 the world's own)."""
        if self.m == 1:
            return np.asarray(world_seeds, dtype=np.int64)
        from rotorlab.experiments.worlds import vehicle_seed

        return np.array(
            [vehicle_seed(int(w), j) for w in world_seeds for j in range(self.m)], dtype=np.int64
        )

    def world_rows(self, worlds: NDArray[np.int64]) -> NDArray[np.int64]:
        """The rows of worlds ``worlds`` (their vehicles, world by world)."""
        return (worlds[:, None] * self.m + np.arange(self.m)).ravel() if self.m > 1 else worlds

    @property
    def vehicle_names(self) -> tuple[str, ...]:
        """The names of a world's vehicles (``("vehicle",)`` for independent vehicles)."""
        return ("vehicle",) if self._ws is None else tuple(self._ws.names)

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        mask: Any = None,
        seed: Any = None,
        prepare: Callable[[NDArray[np.int64]], None] | None = None,
        *,
        next_episode: bool = True,
    ) -> Observation:
        """Restart the vehicles of ``mask`` ((B,) bools or indices; default all) at t = 0.

        ``seed``: an integer gives vehicle b the seed ``seed + b``, a sequence gives each
        reset vehicle (in index order) its own; their episode counters become 0. Without, each
        starts its next episode (a new stream index: new wind, noise and draws), or the same
        one again with ``next_episode=False``. ``prepare(rows)`` is called after the rows are
        reset and before their t = 0 measurement (e.g. to write a command or a reference of
        the episode's own). Returns :meth:`observe` (the reset vehicles measured at t = 0).
        """
        self._check_open("reset")
        worlds = self._rows(mask)
        rows = self.world_rows(worlds)
        if seed is not None:
            if np.ndim(seed) == 0:
                s0 = _int("seed", seed, 0, 2**63 - 1 - MAX_VEHICLES)
                self.world_seeds[worlds] = s0 + worlds
                self.seeds[rows] = self._row_seeds(s0 + worlds)
            else:
                given = list(seed)
                if len(given) != worlds.size:
                    what = "worlds" if self.m > 1 else "vehicles"
                    raise WorldError(
                        f"seed: {len(given)} seeds for {worlds.size} {what} being reset"
                    )
                checked = [_int("seed", v, 0, 2**63 - 1) for v in given]
                self.world_seeds[worlds] = checked
                self.seeds[rows] = self._row_seeds(checked)
            self.episode[rows] = 0
        elif next_episode:
            self.episode[rows] += 1
        if rows.size:
            self._reset_rows(rows)
        if self._ws is not None:
            self._wr[worlds] = world_record(self.m, worlds.size)
        if prepare is not None:
            prepare(rows)
        self._measure(rows)
        return self.observe()

    def _rows(self, mask: Any) -> NDArray[np.int64]:
        if mask is None:
            return np.arange(self.num)
        m = np.asarray(mask)
        if m.dtype == np.bool_:
            if m.shape != (self.num,):
                raise WorldError(f"mask: a bool mask must have shape ({self.num},), got {m.shape}")
            return np.flatnonzero(m)
        if m.dtype.kind not in "iu" or m.ndim != 1:
            raise WorldError("mask: give (B,) bools or a 1-D array of vehicle indices")
        if m.size and (m.min() < 0 or m.max() >= self.num):
            raise WorldError(f"mask: vehicle indices must be in [0, {self.num - 1}]")
        return np.unique(m.astype(np.int64))

    def _start(self, b: int) -> tuple[Params, State]:
        """Vehicle b's parameter and state rows at the start of its episode."""
        run = int(self.first_run + self.episode[b])
        seed = int(self.seeds[b])
        if self._ws is not None and self._plan is None:  # vehicle b % m: its own setup
            self.draws[b] = {}
            return start_of(self._ws.setups[b % self.m], run, seed)
        if self._ws is not None:  # a dispersed world: drawn once per world and episode
            from rotorlab.experiments.worlds import build_world

            w, j = divmod(b, self.m)
            seed_w = int(self.world_seeds[w])
            got = self._drawn.get(w)
            if got is None or got[:2] != (run, seed_w):
                assert self._plan is not None
                scn, draws = self._plan.run(0, run, seed=seed_w)
                drawn = build_world(scn, batch=1, designs=self._designs)
                self._check_loop(run, seed_w, drawn.bindings, drawn.clock)
                got = (run, seed_w, (drawn, draws))
                self._drawn[w] = got
            drawn, draws = got[2]
            self.draws[b] = draws
            self._ip[b] = drawn.ip[j]  # its interaction parameters (mass, weight) as drawn
            self._hv[b] = drawn.hover[j]
            return _row(drawn.params, j), _row(drawn.state0, j)
        if self._plan is None:
            self.draws[b] = {}
            return start_of(self.setup, run, seed)
        scn, draws = self._plan.run(0, run, seed=seed)
        one = build(scn, batch=1, design=self._plan.cells[0].design)
        self._check_loop(run, seed, one.bindings, one.clock)
        self.draws[b] = draws
        return _row(one.params, 0), _row(one.state0, 0)

    def _check_loop(self, run: int, seed: int, bindings: Any, clock: Clock) -> None:
        """Refuse a dispersed episode whose blocks or clock are not those of the world's one
        compiled loop (the log rate aside)."""
        key = self._key if self._ws is None else self._ws.bindings.key()
        want = self.setup.clock if self._ws is None else self._ws.clock
        if bindings.key() != key or clock._replace(r_log=want.r_log) != want:
            raise ScenarioError(
                f"dispersions: run {run} (seed {seed}) draws values that change the compiled "
                "loop or its clock (e.g. drag switched on or off, or duration_s); a world "
                "flies one loop: disperse these within one structure"
            )

    def _reset_rows(self, rows: NDArray[np.int64]) -> None:
        """Every reset row's records at t = 0, written field by field for all rows at once."""
        starts = [self._start(int(b)) for b in rows]

        def fit(a: Any, width: int) -> Any:  # a world pads its vehicles' records (worlds.py)
            return a if a.shape[-1] == width else np.pad(a, (0, width - a.shape[-1]))

        for k, field in enumerate(self.params):
            field[rows] = np.stack([fit(p[k], field.shape[-1]) for p, _ in starts])
        for k, column in enumerate(self.state):
            column[rows] = np.stack([fit(st[k], column.shape[-1]) for _, st in starts])
        logs = self._raw.logs
        for a in (logs.x, logs.y, logs.yc, logs.cmd, logs.f, logs.sat, logs.cs, logs.act, logs.d):
            a[rows] = np.nan
        logs.stats[rows] = 0.0
        logs.acc[rows] = accumulate.empty(1)[0]
        self._raw.status[rows] = 0
        self.clipped[rows] = 0

    def _measure(self, rows: NDArray[np.int64]) -> None:
        """Take the measurement at t = 0 of freshly reset ``rows`` (a call of zero steps)."""
        if rows.size == 0:
            return
        if rows.size == self.num * self.m:
            self._run(self.params, self.state, self._raw, 0)
            return
        if rows.size <= VIEW_ROWS:  # views, row by row: no copies of the records
            for b in rows.tolist():
                sl = slice(b, b + 1)
                one = RunLogs(
                    _row(self._raw.logs, sl), self._raw.status[sl], self._raw.xf_final[sl]
                )
                self._run(_row(self.params, sl), _row(self.state, sl), one, 0)
            return
        p, s, logs = _row(self.params, rows), _row(self.state, rows), _row(self._raw.logs, rows)
        raw = RunLogs(logs, self._raw.status[rows], self._raw.xf_final[rows])
        self._run(p, s, raw, 0)
        _put(self.state, rows, s)
        _put(self._raw.logs, rows, logs)
        self._raw.status[rows] = raw.status

    def _run(self, p: Params, s: State, raw: RunLogs, ticks: int) -> None:
        n = int(s.xf.shape[0])
        k = 1 if n <= 1 else min(n, self.threads or _threads())
        if k > 1 and self._pool is None:  # kept: starting threads per call costs ~0.7 ms
            self._pool = ThreadPoolExecutor(k, thread_name_prefix="rotorlab-world")
        if self._ws is not None and ticks != 0:  # the whole batch of worlds, in lockstep
            self._engine.run_worlds(
                p,
                s,
                self.clock._replace(ticks=ticks),
                self.setup.limits,
                raw.logs,
                raw.status,
                self._wp,
                self._ip,
                self._wr,
                self._hv,
                self.m,
                every=self._ws.every,
                threads=self.threads,  # the engine takes at most one thread per world
                pool=self._pool,
            )
            return
        self._engine.run(
            p,
            s,
            self.clock._replace(ticks=ticks),
            self.setup.limits,
            raw.logs,
            raw.status,
            threads=k,
            pool=self._pool if k > 1 else None,
        )

    # ------------------------------------------------------------------ step
    def step(self, command: Any = None, ticks: int = 1, *, observe: bool = True) -> Any:
        """Advance every vehicle ``ticks`` physics steps (stopped and finished ones stay) with
        ``command`` held (external controllers: (B, size) or, for B = 1, (size,)); returns
        :meth:`observe` (None with ``observe=False``: code that reads the loop state itself,
        :meth:`loop_view`, saves the copies)."""
        self._check_open("step")
        ticks = _int("ticks", ticks, 0, 2**31 - 1)
        self.set_command(command)
        self._run(self.params, self.state, self._raw, ticks)
        return self.observe() if observe else None

    def advance(self, ticks: int) -> None:
        """:meth:`step` without a command or an observation, for code that has checked
        ``ticks`` and written the command itself (the environments: ~10 µs less a step)."""
        self._run(self.params, self.state, self._raw, ticks)

    def set_command(self, command: Any) -> None:
        """Write ``command`` (normalised to [−1, 1]) into each vehicle's external controller:
        NaN/±inf refused, entries outside [−1, 1] clipped and counted in :attr:`clipped`."""
        spec = self.command_spec
        if spec is None:
            if command is not None:
                kind = self.setup.blocks["controller"].resolved or {}
                raise WorldError(
                    f"command: this scenario's controller ({kind.get('kind', '?')!r}) flies "
                    'itself and takes no command; set [controller] kind = "external"'
                )
            return
        if command is None:
            return  # the command held from the last step
        a = np.asarray(command)
        want = (self.num * self.m, spec.size)
        if a.shape == (spec.size,) and self.num * self.m == 1:
            a = a.reshape(want)
        self.write_command(a, "command", "vehicles")

    def write_command(self, a: Any, name: str = "command", who: str = "vehicles") -> None:
        """Write ``a`` ((B, size), normalised to [−1, 1]) into each vehicle's external
        controller: a float array of that shape or refused (messages name ``name``), NaN/±inf
        refused naming the entry, entries outside [−1, 1] clipped and counted in
        :attr:`clipped` (compiled, one pass)."""
        spec = self.command_spec
        assert spec is not None
        a = np.asarray(a)
        if a.dtype not in (np.float32, np.float64):
            if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
                raise WorldError(f"{name}: must be a float array, got dtype {a.dtype}")
            a = a.astype(np.float64)
        want = (self.num * self.m, spec.size)
        if a.shape != want:
            raise WorldError(
                f"{name}: shape must be {want} ({want[0]} {who} × {spec.level} entries), "
                f"got {a.shape}"
            )
        bad = int(put_command(a, self.state.cs, spec.slot[0], self.clipped))
        if bad >= 0:
            b, i = divmod(bad, spec.size)
            raise WorldError(
                f"{name}[{b}, {i}] ({spec.names[i]}): {a[b, i]} is not finite; commands are "
                "normalised to [−1, 1]"
            )

    def command(self) -> FloatArray:
        """(B, size) the command each vehicle holds."""
        spec = self.command_spec
        if spec is None:
            return np.zeros((self.num * self.m, 0))
        return self.state.cs[:, spec.slot[0] : spec.slot[1]].copy()

    # ------------------------------------------------------------------ observe
    def observe(self) -> Observation:
        """Each vehicle at its last pause (see :class:`Observation`)."""
        self._check_open("observe")
        ls, lay = self.state.ls, self._layout
        return Observation(
            t_s=ls[:, LoopState.K] * self.clock.h,
            y=ls[:, lay.y].copy(),
            y_ctrl=ls[:, lay.yc].copy(),
            reference=ls[:, lay.r].copy(),
            status=ls[:, LoopState.STATUS].astype(np.int64),
            finished=ls[:, LoopState.DONE] != 0.0,
        )

    def loop_view(self) -> tuple[FloatArray, LoopState]:
        """The loop state (B, size) — read only — and its layout, for code that builds its
        own observations without copies (the Gymnasium environments)."""
        return self.state.ls, self._layout

    def status_names(self) -> list[str]:
        """Each vehicle's status by name ("flying", "finished", or the stop status)."""
        o = self.observe()
        return [
            Status(int(s)).name.lower() if s else ("finished" if f else "flying")
            for s, f in zip(o.status, o.finished)
        ]

    # ------------------------------------------------------------------ result
    def result(self) -> SimulationResult:
        """The vehicles' runs so far as a :class:`SimulationResult` (``log=True`` worlds),
        the same as ``rotorlab run`` gives for those runs once they are done."""
        self._check_open("result")
        if not self.log:
            raise WorldError("result: this world keeps no time histories; make it with log=True")
        raw = RunLogs(self._raw.logs, self._raw.status.copy(), self.state.xf.copy())
        if self._ws is not None:  # a WorldResult: the vehicles and the worlds' records
            from rotorlab.experiments.worlds import world_result

            ws = replace(self._ws, worlds=self.num, ip=self._ip, hover=self._hv)
            return world_result(ws, raw, self._wr.copy())  # type: ignore[return-value]
        return to_result(self.setup, raw)

    def close(self) -> None:
        """Stop the world's threads; any later call raises :class:`WorldError`."""
        self._closed = True
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else f"{self.num} vehicles"
        return f"World({self.scenario.name!r}, {state}, h = {self.h:g} s)"


__all__ = ["MAX_VEHICLES", "Observation", "World", "WorldError"]
