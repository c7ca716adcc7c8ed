"""Result folders: written whole into a staging folder, then renamed into place.

Every command that writes a folder (``rotorlab run``, ``rotorlab validity``) goes through
:func:`staged_output`:

* before any simulation, the location is checked: ``--out`` must be a folder (or not exist),
  its parent creatable and writable, and a non-empty folder must be an earlier rotorlab
  result (it holds :data:`MARKER`) holding only what that run wrote (the marker lists it):
  a user's file or a result nested in it is never deleted — the run is refused with one line
  listing those entries; anything else is refused with one line. A ``--out`` that is a
  symbolic link replaces the result it points to (the link stays);
* the files are written into ``<out>.partial-<pid>`` beside it; only when all are written is
  the previous result (if any) moved aside and the new folder renamed to ``<out>``, then the
  old one removed. An interrupted run (Ctrl-C, an error) removes its staging folder and leaves
  the previous result untouched; a killed one leaves at most ``<out>.partial-<pid>``, which
  the next run into ``<out>`` removes once that process is gone. A finished folder holds only
  the files of its own run.

:func:`write_run` writes a single run's files: ``scenario.toml``, ``log.nc``,
``metrics.json``, ``metrics.csv`` (the figures are drawn by the caller, :mod:`rotorlab.viz`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rotorlab._io import WriteError, os_reason, write_whole
from rotorlab.experiments.metrics import per_run_columns, summary
from rotorlab.experiments.scenario import ScenarioError, dumps_toml
from rotorlab.sim.result import SimulationResult

MARKER = ".rotorlab-result"
"""The file every finished rotorlab result folder holds (JSON: what wrote it)."""


class OutputError(ScenarioError):
    """An output location was refused (the message names ``--out`` and the reason)."""


NAME_MAX = 255
"""The longest file name most file systems take (bytes)."""


def sibling(out: Path, tag: str, pid: str) -> Path:
    """``<out>.<tag>-<pid>`` beside ``out``; where that name would pass :data:`NAME_MAX`
    (a legal long ``--out``), ``out``'s name is shortened and a hash of it keeps it unique."""
    suffix = f".{tag}-{pid}"
    name = out.name + suffix
    if len(name.encode()) <= NAME_MAX:
        return out.parent / name
    digest = hashlib.sha256(out.name.encode()).hexdigest()[:12]
    keep = out.name.encode()[: NAME_MAX - len(suffix) - 30].decode(errors="ignore")
    return out.parent / f"{keep}~{digest}{suffix}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def check_names(out: Path) -> None:
    """Refuse a path with a name longer than a file system takes (:data:`NAME_MAX`)."""
    for part in out.parts:
        if len(part.encode()) > NAME_MAX:
            raise OutputError(
                f"--out: the name {part[:40]}… is {len(part.encode())} bytes long; a file "
                f"system takes at most {NAME_MAX}"
            )


def check_output(out: Path) -> None:
    """Refuse an output location that cannot take a result (before anything runs; its names
    were checked by :func:`check_names` first)."""
    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:
        raise OutputError(
            f"--out: {out} is the current folder or one above it; the result folder is "
            "replaced whole, so give a folder of its own (e.g. out/run1)"
        )
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out: {out} exists and is not a folder")
    for parent in out.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"--out: {parent} is a file, not a folder")
            break
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise OutputError(
            f"--out: {out} is not empty and is not a rotorlab result folder; "
            "give a new or empty folder (an earlier rotorlab result is replaced)"
        )
    foreign = foreign_entries(out)
    if foreign:
        shown = ", ".join(foreign[:5]) + (
            f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
        )
        raise OutputError(
            f"--out: {out} is an earlier result that also holds entries rotorlab did not write "
            f"({shown}); replacing it would delete them: move them out or give another folder"
        )


def foreign_entries(out: Path) -> list[str]:
    """The entries of an earlier result folder that its run did not write (a user's notes, a
    result nested in it), by the list of names its marker records. A marker of an older
    rotorlab without that list: only nested results (folders holding a marker) count."""
    if not out.is_dir() or not (out / MARKER).is_file():
        return []
    try:
        meta = json.loads((out / MARKER).read_text())
    except (OSError, ValueError):
        meta = {}
    written = meta.get("files") if isinstance(meta, dict) else None
    names = sorted(p.name for p in out.iterdir() if p.name != MARKER)
    if isinstance(written, list):
        return [n if not (out / n).is_dir() else f"{n}/" for n in names if n not in written]
    return [f"{n}/" for n in names if (out / n / MARKER).is_file()]


@contextlib.contextmanager
def staged_output(out: Path, *, what: str) -> Iterator[Path]:
    """Yield a fresh staging folder; on normal exit it replaces ``out`` (module docstring).

    ``what`` is recorded in the marker (e.g. ``"run beuchat-step"``).
    """
    out = Path(out)
    check_names(out)
    if out.is_symlink():  # replace the result the link points to; the link stays as it was
        try:
            out = out.resolve(strict=False)
        except (RuntimeError, OSError) as exc:  # a loop of links
            raise OutputError(
                f"--out: {out} is a symbolic link that cannot be followed ({exc})"
            ) from None
    check_output(out)
    for stale in out.parent.glob(sibling(out, "partial", "*").name) if out.parent.exists() else ():
        pid = stale.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)
    stage = sibling(out, "partial", str(os.getpid()))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if stage.exists():
            shutil.rmtree(stage)
        stage.mkdir()
        (stage / MARKER).write_text(json.dumps({"written_by": what}) + "\n")
    except OSError as exc:
        shutil.rmtree(stage, ignore_errors=True)
        raise OutputError(f"--out: cannot write into {out.parent}: {exc.strerror or exc}") from None
    try:
        yield stage
    except (OSError, WriteError) as exc:  # a full disk, a read-only folder, ... in any writer
        shutil.rmtree(stage, ignore_errors=True)
        reason = exc.reason if isinstance(exc, WriteError) else os_reason(exc)
        raise OutputError(
            f"--out: could not write the result {out}: {reason}; nothing partial was left"
            + (" and the earlier result is untouched" if out.exists() else "")
        ) from None
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = sibling(out, "old", str(os.getpid()))
    try:
        files = sorted(p.name for p in stage.iterdir() if p.name != MARKER)
        write_whole(stage / MARKER, json.dumps({"written_by": what, "files": files}) + "\n")
        if out.exists():
            out.replace(old)
        stage.replace(out)
    except OSError as exc:
        if old.exists() and not out.exists():
            old.replace(out)
        raise OutputError(
            f"--out: could not move the result into {out}: {exc.strerror or exc} "
            f"(it is complete in {stage})"
        ) from None
    shutil.rmtree(old, ignore_errors=True)


def json_safe(obj: Any) -> Any:
    """NaN/inf become null (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def rows_column(rows: Any, name: str) -> Any:
    """The floats of one CSV column read as dicts (an empty cell is NaN)."""
    return np.array([float(r[name]) if r[name] != "" else math.nan for r in rows])


def json_nan(obj: Any) -> Any:
    """The inverse of :func:`json_safe` on reading: null back to NaN."""
    if isinstance(obj, dict):
        return {k: json_nan(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [json_nan(v) for v in obj]
    return math.nan if obj is None else obj


def csv_column(values: Any) -> list[str]:
    """CSV cells of one column: floats at full precision, an empty cell where there is no
    value (NaN/inf); one pass per column, not per cell (20,000 runs in well under a second)."""
    arr = np.asarray(values)
    if arr.dtype.kind != "f":
        return [str(v) for v in arr.tolist()]
    cells = [repr(v) for v in arr.tolist()]
    for i in np.flatnonzero(~np.isfinite(arr)).tolist():
        cells[i] = ""
    return cells


def write_run(result: SimulationResult, out: Path, *, figures: Sequence[Path] = ()) -> list[Path]:
    """Write the run's files into ``out`` (module docstring); returns the files written.

    ``metrics.csv`` has one row per run; a metric without a value (a run that stopped before
    its first sample) is an empty cell, null in ``metrics.json``.
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "scenario.toml", out / "log.nc", out / "metrics.json", out / "metrics.csv"]
    write_whole(paths[0], dumps_toml(result.scenario))
    result.to_netcdf(paths[1])
    write_whole(paths[2], json.dumps(json_safe(summary(result)), indent=2) + "\n")
    cols = per_run_columns(result)
    columns = [csv_column(c) for c in cols.values()]
    lines = [",".join(cols), *map(",".join, zip(*columns, strict=True))]
    write_whole(paths[3], "\n".join(lines) + "\n")
    return [*paths, *figures]
