"""Dispersions: random changes of a scenario's parameters, one draw per campaign run.

A campaign's ``[campaign.dispersions]`` table maps a dotted scenario key to a distribution::

    "vehicle.mass_kg"      = { dist = "normal", std = 0.05, mode = "relative" }
    "vehicle.motor_tau_s"  = { dist = "uniform", low = 0.01, high = 0.03 }   # per rotor
    "faults.0.rotor"       = { dist = "choice", values = [1, 2, 3, 4, 5, 6] }
    "faults.0.t_s"         = { dist = "uniform", low = 2.0, high = 8.0 }

Which keys may be dispersed is declared by the blocks themselves
(:attr:`rotorlab.blocks.Block.dispersible`: name, unit, bounds, per rotor or not);
:func:`check_dispersions` refuses a key no block of the scenario declares. List entries are
addressed by index (``faults.0.t_s``) and match the declaration without the index
(``faults.t_s``).

How a draw x becomes the run's value v, per ``mode`` (nominal: the cell's value):

* ``absolute``: v = x;  ``offset``: v = nominal + x;
* ``relative``: v = nominal · (1 + x);  ``scale``: v = nominal · x.

A per-rotor parameter (or a vector such as ``initial.p_W_m``) gets one independent draw per
component; a *joint* one (``vehicle.inertia_kg_m2``) one draw for the whole value, so a
relative inertia dispersion scales J and keeps it symmetric and physical.

Physical bounds: every value must stay within the declaring block's [lower, upper]. A
normal dispersion is *truncated* there (drawn from the normal conditioned on the bounds, by
inverse CDF; the resolved table says ``truncated``); a uniform, log-uniform or choice
dispersion whose support leaves the bounds is refused, since its author named the range.

Randomness: run r's draw of key k comes from
``SeedSequence(seed, spawn_key=(r, DISPERSION_KEY, crc32(k)))`` — the same for every variant
and case of a campaign (common random numbers), independent of the chunking, the worker and
the other keys. Run 0 of every cell is the nominal scenario (no draw).
"""

from __future__ import annotations

import copy
import math
import zlib
from collections.abc import Mapping, Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, model_validator
from scipy import stats

from rotorlab.blocks import Dispersible
from rotorlab.vehicles.model import StrictModel

DISPERSION_KEY = 4
"""The spawn-key slot of dispersion streams (the runner's streams use 0-3)."""

Finite = Annotated[float, Field(allow_inf_nan=False)]
Mode = Literal["absolute", "offset", "relative", "scale"]


class DispersionSpec(StrictModel):
    """One entry of ``[campaign.dispersions]``: a distribution and how it applies."""

    dist: Literal["normal", "truncnormal", "uniform", "loguniform", "choice"]
    """The distribution: normal (mean, std), truncnormal (mean, std, low, high),
    uniform (low, high), loguniform (low, high > 0), choice (values, optional weights)."""
    mode: Mode = "absolute"
    """How a draw x sets the value v: absolute v = x, offset v = nominal + x,
    relative v = nominal (1 + x), scale v = nominal x."""
    mean: Finite = 0.0
    """normal/truncnormal: mean of x."""
    std: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """normal/truncnormal: standard deviation of x."""
    low: Finite | None = None
    """uniform/loguniform/truncnormal: lower end of x."""
    high: Finite | None = None
    """uniform/loguniform/truncnormal: upper end of x."""
    values: tuple[Any, ...] = ()
    """choice: the values x takes (numbers, or any value the key accepts)."""
    weights: tuple[Annotated[float, Field(ge=0, allow_inf_nan=False)], ...] = ()
    """choice: relative probabilities (default: equal)."""

    @model_validator(mode="after")
    def _complete(self) -> DispersionSpec:
        d = self.dist
        if d in ("uniform", "loguniform", "truncnormal"):
            if self.low is None or self.high is None:
                raise ValueError(f"dist = {d!r} needs low and high")
            if not self.high > self.low:
                raise ValueError(f"high = {self.high:g} must be > low = {self.low:g}")
        if d == "loguniform" and self.low is not None and self.low <= 0:
            raise ValueError(f"dist = 'loguniform' needs low > 0, got {self.low:g}")
        if d in ("normal", "truncnormal") and self.std <= 0:
            raise ValueError(f"dist = {d!r} needs std > 0")
        if d == "choice":
            if not self.values:
                raise ValueError("dist = 'choice' needs values")
            if self.weights and (len(self.weights) != len(self.values) or sum(self.weights) <= 0):
                raise ValueError("weights: one per value, not all zero")
            if self.mode != "absolute" and not all(_is_number(v) for v in self.values):
                raise ValueError(f"mode = {self.mode!r} needs numeric values")
        elif self.values or self.weights:
            raise ValueError(f"values/weights belong to dist = 'choice', not {d!r}")
        return self


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _same_kind(v: Any, nominal: Any) -> bool:
    """A choice value of the kind of the key's value: a number for a number, a list for a
    list (vector or table list), a text for a text (anything where there is no nominal)."""
    if nominal is None:
        return True
    if _is_number(nominal):
        return _is_number(v)
    if isinstance(nominal, list | tuple):
        return isinstance(v, list | tuple)
    return isinstance(v, type(nominal))


def declaration_name(key: str) -> str:
    """The declared name a dotted key matches: list indices dropped (``faults.0.t_s`` →
    ``faults.t_s``)."""
    return ".".join(p for p in key.split(".") if not p.isdigit())


class DottedKeyError(ValueError):
    """A dotted key that does not address a settable place; the message names the key and
    the reason (one line)."""


def _where(parts: Sequence[str], k: int) -> str:
    return ".".join(parts[:k]) or "the scenario"


def get_dotted(data: Mapping[str, Any], key: str) -> Any:
    """The value at a dotted key (list entries by index); None where it is missing."""
    cur: Any = data
    for p in key.split("."):
        if isinstance(cur, Mapping):
            cur = cur.get(p)
        elif isinstance(cur, list | tuple) and p.isdigit() and int(p) < len(cur):
            cur = cur[int(p)]
        else:
            return None
        if cur is None:
            return None
    return cur


def set_dotted_any(data: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted key in a scenario mapping.

    The one rule for every place that takes dotted keys (``with_changes``, a variant's
    ``set``, ``[campaign.dispersions]``, ``[tuning.parameters]``):

    * a table that is missing or unset (an optional table such as ``controller.pid.x``) is
      created; the scenario's validation then accepts it where the table's other fields
      have defaults and refuses it naming the missing field otherwise;
    * a list entry is addressed by its index counted from 0 (``faults.0.t_s``,
      ``vehicle.motor_tau_s.2`` = rotor 3); an index past the end is refused (lists are
      not grown: add the entry, e.g. a ``[[faults]]`` table, to the scenario);
    * a number or text has no entries: ``vehicle.mass_kg.0`` is refused, except that a
      scalar standing for every rotor (``motor_tau_s = 0.02``) is spread to one entry per
      rotor by :meth:`Scenario.with_changes` before its entry is set.

    Refusals raise :class:`DottedKeyError` naming the key and the reason.
    """
    if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
        raise DottedKeyError(f"{key!r}: not a dotted key (names joined by '.', none empty)")
    parts = key.split(".")
    cur: Any = data
    for k, p in enumerate(parts):
        slot: int | str = p
        if isinstance(cur, list):
            if not p.isdigit():
                raise DottedKeyError(
                    f"{key}: {_where(parts, k)} is a list; {p!r} is not an index "
                    f"(entries by number from 0, e.g. {_where(parts, k)}.0)"
                )
            slot = int(p)
            if slot >= len(cur):
                raise DottedKeyError(
                    f"{key}: {_where(parts, k)} has {len(cur)} "
                    f"entr{'y' if len(cur) == 1 else 'ies'} (indices from 0), no entry {slot}"
                    + ("; add the entry to the scenario first" if slot == len(cur) else "")
                )
        elif not isinstance(cur, dict):
            raise DottedKeyError(
                f"{key}: {_where(parts, k)} is {_kind_of(cur)} ({cur!r}), it has no entry {p!r}"
            )
        if k == len(parts) - 1:
            cur[slot] = value
            return
        nxt = cur.get(slot) if isinstance(cur, dict) else cur[slot]
        if nxt is None:  # missing or an unset optional table: create it
            nxt = cur[slot] = {}
        elif isinstance(nxt, tuple):  # a model dump keeps tuples: make it settable
            nxt = cur[slot] = list(nxt)
        cur = nxt


def _kind_of(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if _is_number(value):
        return "a number"
    return "text" if isinstance(value, str) else type(value).__name__


def _stream(seed: int, run: int, key: str) -> np.random.Generator:
    return np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(run, DISPERSION_KEY, zlib.crc32(key.encode())))
    )


class Dispersion:
    """A validated dispersion of one key: its spec, its declaration and the cell's nominal."""

    def __init__(
        self, key: str, spec: DispersionSpec, decl: Dispersible, nominal: Any, n_rotors: int
    ) -> None:
        self.key, self.spec, self.decl = key, spec, decl
        if nominal is None and spec.mode != "absolute":
            raise ValueError(f"has no nominal value in this scenario (mode {spec.mode!r})")
        one_entry = key.split(".")[-1].isdigit()  # e.g. vehicle.motor_tau_s.2: one rotor's
        if decl.per_rotor and not one_entry and (nominal is None or _is_number(nominal)):
            self.shape: tuple[int, ...] = (n_rotors,)
            nom = np.full(n_rotors, np.nan if nominal is None else float(nominal))
        elif nominal is None or _is_number(nominal):
            self.shape = ()
            nom = np.array(np.nan if nominal is None else float(nominal))
        else:
            try:
                nom = np.asarray(nominal, dtype=float)
            except (TypeError, ValueError):
                raise ValueError("is not numeric: only choice (absolute) can set it") from None
            self.shape = nom.shape
        self.nominal = nom
        self.truncated = False
        lo, hi = decl.lower, decl.upper
        if spec.dist == "choice" and not all(_is_number(v) for v in spec.values):
            odd = [v for v in spec.values if not _same_kind(v, nominal)]
            if odd:
                raise ValueError(
                    f"choice value {odd[0]!r} is not of the kind of {decl.name}'s value "
                    f"{nominal!r} ({decl.unit})"
                )
            return  # other values (lists, texts): the scenario's own validation bounds them
        # the value's range for the distribution's support, per component
        sup = self._support()
        vals = self._values(np.asarray(sup[0]), np.asarray(sup[1]))
        vmin, vmax = np.minimum(*vals), np.maximum(*vals)
        outside = bool(np.any(vmin < lo - 1e-12 * abs(lo)) or np.any(vmax > hi + 1e-12 * abs(hi)))
        if not outside:
            return
        if spec.dist in ("normal", "truncnormal"):
            self.truncated = True
            return
        raise ValueError(
            f"{spec.dist} support gives values in [{float(np.min(vmin)):.6g}, "
            f"{float(np.max(vmax)):.6g}] {decl.unit}, outside the bounds [{lo:g}, {hi:g}] "
            f"{decl.unit} of {decl.name}"
        )

    def _support(self) -> tuple[float, float]:
        s = self.spec
        if s.dist == "normal":
            return (-math.inf, math.inf)
        if s.dist == "choice":
            nums = [float(v) for v in s.values]
            return (min(nums), max(nums))
        assert s.low is not None and s.high is not None
        return (s.low, s.high)

    def _values(self, x_lo: Any, x_hi: Any) -> tuple[Any, Any]:
        """The values the draw bounds give (per component, broadcast over the nominal)."""
        with np.errstate(invalid="ignore"):
            return tuple(self._apply(np.asarray(x, dtype=float)) for x in (x_lo, x_hi))

    def _apply(self, x: Any) -> Any:
        m, nom = self.spec.mode, self.nominal
        if m == "absolute":
            return x + 0.0 * np.nan_to_num(nom)
        if m == "offset":
            return nom + x
        if m == "relative":
            return nom * (1.0 + x)
        return nom * x

    def _x_bounds(self) -> tuple[Any, Any]:
        """Bounds on x that keep every component of the value inside the declaration."""
        lo, hi = self.decl.lower, self.decl.upper
        m, nom = self.spec.mode, self.nominal
        if m == "absolute":
            a, b = np.full(nom.shape, lo), np.full(nom.shape, hi)
        elif m == "offset":
            a, b = lo - nom, hi - nom
        else:  # relative: nom (1 + x); scale: nom x  (nom > 0 for declared positive params)
            with np.errstate(divide="ignore", invalid="ignore"):
                a, b = lo / nom, hi / nom
            a, b = np.minimum(a, b), np.maximum(a, b)
            if m == "relative":
                a, b = a - 1.0, b - 1.0
        if self.spec.dist == "truncnormal":
            assert self.spec.low is not None and self.spec.high is not None
            a, b = np.maximum(a, self.spec.low), np.minimum(b, self.spec.high)
        return a, b

    def draw(self, seed: int, run: int) -> Any:
        """The value of run ``run`` (a float, a list, or the chosen value)."""
        s = self.spec
        rng = _stream(seed, run, self.key)
        n = 1 if self.decl.joint or self.shape == () else int(np.prod(self.shape))
        if s.dist == "choice":
            p = np.asarray(s.weights, dtype=float) / sum(s.weights) if s.weights else None
            idx = rng.choice(len(s.values), size=n, p=p)
            if not all(_is_number(v) for v in s.values):
                return s.values[int(idx[0])]
            x = np.array([float(s.values[i]) for i in idx])
        elif s.dist == "uniform":
            assert s.low is not None and s.high is not None
            x = rng.uniform(s.low, s.high, size=n)
        elif s.dist == "loguniform":
            assert s.low is not None and s.high is not None
            x = np.exp(rng.uniform(math.log(s.low), math.log(s.high), size=n))
        elif s.dist == "normal" and not self.truncated:
            x = s.mean + s.std * rng.standard_normal(n)
        else:  # normal conditioned on the bounds, or truncnormal: inverse CDF of one uniform
            a, b = self._x_bounds()
            if self.decl.joint:  # one draw for every component: the tightest bounds
                a, b = np.array([np.max(a)]), np.array([np.min(b)])
            a = np.broadcast_to(a, self.shape).ravel()[:n] if self.shape else np.array([a])
            b = np.broadcast_to(b, self.shape).ravel()[:n] if self.shape else np.array([b])
            u = rng.uniform(size=n)
            x = stats.truncnorm.ppf(u, (a - s.mean) / s.std, (b - s.mean) / s.std, s.mean, s.std)
        x = (
            x.reshape(())
            if self.shape == ()
            else (np.full(self.shape, x[0]) if n == 1 else x.reshape(self.shape))
        )
        v = np.clip(self._apply(x), self.decl.lower, self.decl.upper)
        if self.shape == ():
            return round(float(v)) if _int_choice(s) else float(v)
        return v.tolist()

    def extremes(self) -> list[Any]:
        """The values at the two ends of the distribution's support (after truncation at the
        declared bounds), every component at once: a campaign validates the scenario at both
        before anything flies, so a dispersion that could make a run non-physical is refused."""
        s = self.spec
        if s.dist == "choice":
            if not all(_is_number(v) for v in s.values):
                return [s.values[0], s.values[-1]]
            nums = sorted(float(v) for v in s.values)
            ends = [np.full(self.shape, nums[0]), np.full(self.shape, nums[-1])]
        elif s.dist in ("normal", "truncnormal"):
            a, b = (
                self._x_bounds()
                if self.truncated or s.dist == "truncnormal"
                else (np.full(self.shape, -np.inf), np.full(self.shape, np.inf))
            )
            if self.decl.joint:
                a, b = np.full(self.shape, np.max(a)), np.full(self.shape, np.min(b))
            ends = [np.asarray(a, dtype=float), np.asarray(b, dtype=float)]
        else:
            assert s.low is not None and s.high is not None
            ends = [np.full(self.shape, s.low), np.full(self.shape, s.high)]
        out = []
        for x in ends:
            with np.errstate(invalid="ignore"):
                v = np.clip(
                    self._apply(np.asarray(x, dtype=float)), self.decl.lower, self.decl.upper
                )
            if self.shape == ():
                out.append(round(float(v)) if _int_choice(s) else float(v))
            else:
                out.append(v.tolist())
        return out

    def describe(self) -> dict[str, Any]:
        """The resolved entry (for the campaign's report and ``campaign.json``)."""
        out: dict[str, Any] = {"key": self.key, "unit": self.decl.unit}
        out.update(self.spec.model_dump(exclude_defaults=True))
        out["bounds"] = [self.decl.lower, self.decl.upper]
        if self.truncated:
            out["truncated"] = True
        return out


def _int_choice(spec: DispersionSpec) -> bool:
    """A choice among integers (e.g. a rotor number) gives an integer."""
    return spec.dist == "choice" and all(
        isinstance(v, int) and not isinstance(v, bool) for v in spec.values
    )


def check_dispersions(
    specs: Mapping[str, DispersionSpec],
    declared: Sequence[Dispersible],
    nominal_data: Mapping[str, Any],
    n_rotors: int,
) -> list[Dispersion]:
    """Validate every dispersion against the blocks' declarations and the cell's nominal
    values; errors name ``campaign.dispersions.<key>`` and the bound."""
    by_name = {d.name: d for d in declared}
    out = []
    for key, spec in specs.items():
        where = f"campaign.dispersions.{key}"
        decl = by_name.get(declaration_name(key))
        if decl is None:
            raise ValueError(
                f"{where}: no block of this scenario declares it dispersible; "
                f"dispersible: {', '.join(sorted(by_name))}"
            )
        if "." in key and key.split(".")[0] == "faults" and not key.split(".")[1].isdigit():
            raise ValueError(f"{where}: name the fault by index, e.g. faults.0.{key[7:]}")
        try:
            nominal = get_dotted(nominal_data, key)
            if nominal is None:
                nominal = decl.default
            if decl.apply is None:  # the key must address a place of this scenario
                set_dotted_any(copy.deepcopy(dict(nominal_data)), key, nominal)
            elif key != decl.name:
                raise ValueError(f"{decl.name} is dispersed as a whole; give {decl.name}")
            out.append(Dispersion(key, spec, decl, nominal, n_rotors))
        except ValueError as exc:
            raise ValueError(f"{where}: {str(exc).removeprefix(key + ': ')}") from None
    return out


__all__ = [
    "DISPERSION_KEY",
    "Dispersion",
    "DispersionSpec",
    "DottedKeyError",
    "check_dispersions",
    "declaration_name",
    "get_dotted",
    "set_dotted_any",
]
