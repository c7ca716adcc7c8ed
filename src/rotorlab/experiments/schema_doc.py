"""Generate ``docs/scenarios.md`` from the validated models (a test keeps the file current).

python -m rotorlab.experiments.schema_doc > docs/scenarios.md
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from rotorlab.blocks import REGISTRIES
from rotorlab.experiments import scenario as S
from rotorlab.experiments.dispersion import DispersionSpec
from rotorlab.experiments.metrics import METRICS
from rotorlab.interactions import CollisionSpec, ContactSpec, DownwashSpec
from rotorlab.vehicles.model import Vehicle

INTRO = """# Scenario files

A scenario is a TOML file validated at load: unknown keys, NaN and infinities, values outside
their bounds and rates that do not divide the physics rate are refused with one line naming
the field. Units are in the key names. The resolved scenario that `rotorlab run` writes
(`scenario.toml`) has every value explicit and re-runs to the same numbers.

Rates: `physics_hz / inner_hz`, `physics_hz / outer_hz`, `physics_hz / log_hz`,
`physics_hz / metrics_hz` (and `batch.log_hz`) must be integers; `duration_s · physics_hz`
must be a whole number of steps. Every value that is a number refuses `true`/`false`.

Metrics: the run metrics (`metrics.json`, `metrics.csv`) are accumulated inside the loop at
`rates.metrics_hz` (default: the outer-loop rate), whatever the log rate, so run 0 of a batch
has the metrics of the same scenario run alone. A run that stops before its first sample has
no metrics (null, an empty CSV cell).

Statuses: a run stops as `diverged` beyond `limits.max_distance_m` or
`limits.max_body_rate_deg_s`, `tumbled` when its tilt passes `limits.tumble_tilt_deg` (default
90°), `crashed` below `world.ground_z_m` (if set), or with the plant's or controller's own
status (`euler_singular`, `controller_singular`, `nan_state`, `nan_command`).

Settings that cannot act are reported, not silent: a fault on a rotor the vehicle lacks is
refused; wind on a plant whose drag terms are all zero for the vehicle, and a fault or gust
at or after the end of the run, are warnings in the result (`metrics.json` → `warnings`,
printed by `rotorlab run`).

Reference components (`[[reference]]`, summed): `constant` holds A; `step` is A during
[delay + 2kP, delay + (2k+1)P) and 0 otherwise (S2's toggle every P); `sine` is
A sin(2π(t − delay)/P); `ramp` rises from 0 to A over P seconds from `delay`, then holds;
`sawtooth` rises from 0 to A over each period P from `delay`, then drops back to 0.

Every block is chosen by a kind (the table of blocks below lists the built-in ones; `rotorlab
list` also shows those of installed plug-ins, and `kind = "package.module:name"` names your
own): `[plant] model`, `[vehicle] motor_model` (the actuator), each `[[reference]]` entry's
`kind`, `[sensors] kind`, `[disturbance] kind`, each `[[faults]]` entry's `kind` and
`[controller] kind`. A list's entries must be kinds of one block (the built-in reference
parts are summed by one; a reference kind of your own is the whole reference). Several
disturbances add: write `[[disturbance]]` tables instead of one `[disturbance]` (e.g. the
Dryden wind and a push), each with its own `kind` and keys and its own random stream (a
dotted key then names the entry: `disturbance.1.force_W_N`). A sensing kind may add entries
to the measurement the controller reads (`y_ctrl`, after the plant's 12; their names are the
result's `measurement` coordinate), and a controller reads them by name. The stop criterion
`limits.tumble_tilt_deg` was formerly named `limits.max_tilt_deg` (the name the
controllers' command clip still has): a file with the old name loads, with a warning.

Batches: run 0 is the nominal scenario; runs 1… are perturbed by `batch.perturb` (Gaussian
standard deviations; `mass_rel`, `inertia_rel` relative), each from its own seeded stream. A
batch logs at `batch.log_hz` (default 10 Hz) and keeps the full time histories of
`batch.save_runs` runs; metrics are computed for every run.

`[vehicle]` takes `preset = "name"` or `file = "path.toml"` (relative to the scenario file)
plus any vehicle field below as an override, or every required vehicle field inline.

Comparisons: a scenario with `[[cases]]` and/or `[[variants]]` runs every case with every
variant (each a named set of dotted-key changes, validated as a scenario of its own) and
`rotorlab run` writes `comparison.csv`, `comparison.md`, `report.md`, the figures and
`runs/<case>--<variant>/` (see `rotorlab.experiments.comparison` for the metrics).

`[controller]` and `[disturbance]` take a `kind` — a registered block (built in, from a
package's `rotorlab.blocks` entry point, or `"package.module:kind"`) — and then that kind's
own keys, listed below per kind. A comparison variant that changes `controller.kind` keeps
the keys the new kind shares with the old one and drops the others.

`extends = "NAME-or-path"` (top level of a file) starts from another scenario — a built-in
name or a path relative to this file — and merges this file's tables over it key by key;
arrays (`[[cases]]`, `[[variants]]`, `[[reference]]`, `[[faults]]`) are replaced whole. A
child can switch what its parent chose: a `[vehicle] file` replaces the parent's `preset`
(and a `preset` the parent's `file`); a `kind` in `[controller]` or `[disturbance]` other
than the parent's drops the parent's keys the new kind does not read, as a variant's
`"controller.kind"` does. To remove a parent's key, list it in `unset = ["batch.perturb",
"controller.gains.yaw_rate"]` (dotted keys, removed before this file's tables apply; a key
the parent does not have is refused). A child is a scenario of its own: without `name` it is
named after its file, and it does not inherit the parent's `description` (it says "Extends
NAME.") nor `report.title`.

Dotted keys (a variant's `set`, `[campaign.dispersions]`, `[tuning.parameters]`) follow one
rule: a missing or unset optional table on the path is created (then accepted where its other
fields have defaults — `"controller.pid.x.kp"` on an LPID gives x the defaults ki = kd = 0 —
and refused naming the missing field otherwise); list entries are addressed by their index
counted from 0, like TOML arrays (`faults.0.t_s`; `vehicle.motor_tau_s.2` is rotor 3, and
sets or disperses that rotor alone); an index past the end is refused (add the entry, e.g. a
`[[faults]]` table, to the scenario first); a number or text has no entries
(`vehicle.mass_kg.0` is refused). Rotors are numbered from 1 in faults and in messages.

Files named by `vehicle.file`, `design_vehicle.file`, `controller.file` (open loop) and
`disturbance.file` are read relative to the folder of the scenario file that names them (a
parent's from the parent's folder), wherever rotorlab is run from; an error prints the full
path it looked at.

Campaigns: a scenario with `[campaign]` flies every case × variant `campaign.runs` times
with the `[campaign.dispersions]` drawn per run (common random numbers across variants) and
writes statistics with confidence intervals, figures and the worst runs; `[batch]` does not
apply to it. See `docs/campaigns.md`.

This file is generated by `python -m rotorlab.experiments.schema_doc`.
"""

SECTIONS: list[tuple[str, type[BaseModel], str]] = [
    ("Top level", S.Scenario, ""),
    ("[plant]", S.PlantSpec, "plant."),
    ("[rates]", S.Rates, "rates."),
    ("[initial]", S.InitialState, "initial."),
    ("[[cases]], [[variants]] (a comparison's runs)", S.ChangeSet, "variants[]."),
    ("[report] (how a comparison is summarised)", S.ReportSpec, "report."),
    (
        "[campaign] (many dispersed runs per case × variant; docs/campaigns.md)",
        S.CampaignSpec,
        "campaign.",
    ),
    (
        '[campaign.dispersions] entries (`"dotted.key" = { dist = …, … }`)',
        DispersionSpec,
        "campaign.dispersions.KEY.",
    ),
    ("[tuning] (Optuna studies per variant; docs/tuning.md)", S.TuningSpec, "tuning."),
    (
        '[tuning.parameters] entries (`"dotted.key" = { low = …, high = …, log = … }`)',
        S.TuneParameter,
        "tuning.parameters.KEY.",
    ),
    ("[limits]", S.Limits, "limits."),
    ("[world]", S.World, "world."),
    ("[[vehicles]] (several vehicles in one world; docs/worlds.md)", S.ChangeSet, "vehicles[]."),
    ("[interactions.contact] (docs/worlds.md)", ContactSpec, "interactions.contact."),
    ("[interactions.collisions]", CollisionSpec, "interactions.collisions."),
    ("[interactions.downwash]", DownwashSpec, "interactions.downwash."),
    ("[batch]", S.BatchSpec, "batch."),
    ("[batch.perturb]", S.Perturbation, "batch.perturb."),
    ("[vehicle] fields", Vehicle, "vehicle."),
]
"""Tables with a fixed shape; the block tables ([controller], [disturbance]) come from the
registries (one section per registered kind, with its own sub-tables)."""
KIND_TABLES = (
    ("[reference]", "reference"),
    ("[faults]", "fault"),
    ("sensors", "sensing"),
    ("controller", "controller"),
    ("disturbance", "disturbance"),
)
"""(table as the docs write it, family) of every table whose ``kind`` selects a block; a
list's name is bracketed twice (``[[reference]]``), its keys are written ``reference[].``."""


_NUMBER_BOUNDS = (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤"))


def _num(v: Any) -> str:
    if isinstance(v, int | float) and not isinstance(v, bool) and abs(v) >= 1e5:
        return f"{v:.0e}".replace("e+0", "e").replace("e+", "e")
    return f"{v:g}" if isinstance(v, float) else str(v)


def _bounds(meta: list[Any]) -> str:
    parts = []
    for m in meta:
        if isinstance(m, FieldInfo):  # Field(...) inside Annotated keeps its constraints here
            inner = _bounds(list(m.metadata))
            if inner:
                parts.append(inner)
            continue
        for attr, sym in _NUMBER_BOUNDS:
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{sym} {_num(v)}")
        for attr, text in (
            ("min_length", "at least {} long"),
            ("max_length", "at most {} long"),
            ("pattern", "matches `{}`"),
        ):
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(text.format(v))
    return ", ".join(parts)


def _unwrap(ann: Any) -> tuple[Any, list[Any]]:
    """(type, metadata) through Annotated."""
    meta: list[Any] = []
    while typing.get_origin(ann) is typing.Annotated:
        args = typing.get_args(ann)
        ann, meta = args[0], [*meta, *args[1:]]
    return ann, meta


def _type(ann: Any) -> tuple[str, str]:
    """A readable type and the bounds hidden inside it (tuple elements, optional values)."""
    ann, meta = _unwrap(ann)
    bounds = _bounds(meta)
    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            text, b = _type(inner[0])
        else:
            text, b = " or ".join(_type(a)[0] for a in inner), ""
        return (f"{text} (optional)" if len(inner) < len(args) else text), bounds or b
    if origin is typing.Literal:
        return "one of " + ", ".join(f"`{a}`" for a in args), bounds
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            text, b = _type(args[0])
            return f"list of {_plural(text)}", bounds or b
        texts = [_type(a) for a in args]
        if all(t == texts[0] for t in texts):
            return f"{len(args)} {_plural(texts[0][0])}", bounds or texts[0][1]
        return "[" + ", ".join(t for t, _ in texts) + "]", bounds
    if origin is dict:
        return "table of key = value", bounds
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return "table", bounds
    if ann is typing.Any:
        return "any", bounds
    names = {float: "number", int: "integer", str: "text", bool: "true/false"}
    return names.get(ann, getattr(ann, "__name__", str(ann))), bounds


def _plural(text: str) -> str:
    if text.startswith("one of") or text.startswith("["):
        return f"({text})"
    return {
        "number": "numbers",
        "integer": "integers",
        "table": "tables",
        "text": "texts",
        "true/false": "true/false values",
    }.get(text, text)


def _numpy_doc(model: type[BaseModel]) -> dict[str, str]:
    """Descriptions from a numpy-style ``Parameters`` section of the class docstring."""
    out: dict[str, str] = {}
    doc = inspect.cleandoc(model.__doc__ or "")
    for m in re.finditer(r"^([\w, ]+) : [^\n]*\n((?:    [^\n]*\n?)+)", doc, re.M):
        text = " ".join(m.group(2).split())
        for name in m.group(1).split(","):
            out[name.strip()] = text
    return out


def _describe(model: type[BaseModel], name: str, f: Any, numpy: dict[str, str]) -> str:
    text = f.description or numpy.get(name, "")
    for base in model.__mro__[1:]:  # a subclass that re-declares a field (e.g. kind)
        if text:
            break
        inherited = getattr(base, "model_fields", {}).get(name)
        text = (inherited.description or "") if inherited is not None else ""
    return " ".join(text.split()).replace("|", "\\|")


def _extra(f: Any, key: str) -> str | None:
    extra = f.json_schema_extra
    return extra.get(key) if isinstance(extra, dict) else None


def _default(f: Any) -> str:
    filled = _extra(f, "doc_default")
    if filled:
        return str(filled)
    if f.is_required():
        return "required"
    if f.default_factory is not None:
        return "(table)"
    if f.default is None:
        return "unset"
    v = f.default
    if isinstance(v, tuple):
        v = list(v)
    if isinstance(v, bool):
        return f"`{str(v).lower()}`"
    if isinstance(v, str):
        return f'`"{v}"`' if v else '`""`'
    return f"`{v!r}`"


def table(model: type[BaseModel], prefix: str) -> str:
    """One Markdown table: key, type, default, bounds, meaning."""
    rows = ["| key | type | default | bounds | meaning |", "|---|---|---|---|---|"]
    numpy = _numpy_doc(model)
    for name, f in model.model_fields.items():
        text, inner = _type(f.annotation)
        text = _extra(f, "doc_type") or text
        bounds = ", ".join(b for b in (_bounds(f.metadata), inner) if b)
        rows.append(
            f"| `{prefix}{name}` | {text} | {_default(f)} | {bounds} | "
            f"{_describe(model, name, f, numpy)} |"
        )
    return "\n".join(rows)


def _all_tables() -> list[tuple[str, type[BaseModel], str]]:
    """Every table docs/scenarios.md shows, in its order: the fixed sections, then each
    built-in kind's table of ``[controller]`` / ``[disturbance]`` with the tables inside it
    (what :func:`render` renders and :func:`undocumented` checks)."""
    out = list(SECTIONS)
    for table_name, family in KIND_TABLES:
        by_spec: dict[type[BaseModel], list[str]] = {}  # kinds that share one spec: one table
        for e in REGISTRIES[family].entries():
            if e.spec is not None and e.module.startswith("rotorlab."):
                by_spec.setdefault(e.spec, []).append(f'"{e.kind}"')
        listed = table_name.startswith("[")
        key = table_name.strip("[]") + ("[]." if listed else ".")
        for spec, kinds in by_spec.items():
            out += _nested_tables(f"[{table_name}] kind = {' | '.join(kinds)}", spec, key, set())
    return out


def undocumented() -> list[str]:
    """Keys of every table in docs/scenarios.md that have no description, each named with
    its table (a test keeps this empty)."""
    missing = []
    for title, model, prefix in _all_tables():
        numpy = _numpy_doc(model)
        missing += [
            f"{title}: {prefix}{n}"
            for n, f in model.model_fields.items()
            if not _describe(model, n, f, numpy)
        ]
    return missing


def _submodels(ann: Any) -> list[type[BaseModel]]:
    """BaseModel classes inside an annotation (through Optional, tuples, Annotated)."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(ann):
        out += _submodels(arg)
    return out


def _nested_tables(
    title: str, model: type[BaseModel], prefix: str, seen: set[Any]
) -> list[tuple[str, type[BaseModel], str]]:
    """``model``'s table, then depth first the tables inside it (each model once)."""
    out = [(title, model, prefix)]
    for name, f in model.model_fields.items():
        for sub in _submodels(f.annotation):
            if sub in seen:
                continue
            seen.add(sub)
            out += _nested_tables(f"{title} → {name}", sub, f"{prefix}{name}.", seen)
    return out


def blocks_table() -> str:
    rows = ["| family | kind | description | module |", "|---|---|---|---|"]
    for family, reg in REGISTRIES.items():
        for e in reg.entries():
            if not e.module.startswith("rotorlab."):
                continue  # a user's plug-in: documented by its own package
            rows.append(f"| {family} | `{e.kind}` | {e.description} | `{e.module}` |")
    return "\n".join(rows)


DISPERSIBLE_FROM = ("beuchat-step", "aboudonia-s2", "hexa-rotor-loss")
"""Built-in scenarios whose blocks' declarations make the dispersible table (every family)."""


def dispersible_table() -> str:
    """What the built-in blocks let a campaign disperse (each block declares its own)."""
    from rotorlab.experiments.runner import build_blocks

    rows = [
        "| key | unit | bounds | per rotor / joint | declared by | meaning |",
        "|---|---|---|---|---|---|",
    ]
    seen: set[str] = set()
    for name in DISPERSIBLE_FROM:
        scn = S.load_scenario(name)
        blocks = build_blocks(scn, scn.vehicle.resolve())
        for family, block in blocks.items():
            for d in block.dispersible:
                if d.name in seen:
                    continue
                seen.add(d.name)
                bounds = d.bounds_doc or f"[{_num(d.lower)}, {_num(d.upper)}]"
                shape = "per rotor" if d.per_rotor else "joint" if d.joint else ""
                rows.append(
                    f"| `{d.name}` | {d.unit} | {bounds} | {shape} | {family} | {d.description} |"
                )
    return "\n".join(rows)


def metrics_table() -> str:
    rows = ["| metric | unit | meaning |", "|---|---|---|"]
    rows += [f"| `{m.name}` | {m.unit} | {m.meaning} |" for m in METRICS.values()]
    return "\n".join(rows)


def render() -> str:
    out = [INTRO, "## Registered blocks", "", blocks_table(), ""]
    out += ["## Metrics (`report.primary_metric` takes any of them)", "", metrics_table(), ""]
    out += [
        "## Dispersible parameters (`[campaign.dispersions]` keys)",
        "",
        "List entries take their index: `faults.0.t_s`, `disturbance.gusts.1.t1_s`.",
        "",
        dispersible_table(),
        "",
    ]
    for title, model, prefix in _all_tables():
        out += [f"## {title}", "", table(model, prefix), ""]
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    print(render(), end="")
