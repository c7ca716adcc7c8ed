"""A campaign's folder: chunk rows as CSV files, decimated logs in a Zarr store, written so
that a killed campaign resumes where it stopped (:mod:`rotorlab.experiments.campaign`)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from rotorlab._io import WriteError, os_reason, write_whole
from rotorlab.experiments.campaign_plan import TOTAL_METRICS, ChunkResult, Plan, describe_plan
from rotorlab.experiments.output import OutputError, csv_column, json_safe
from rotorlab.experiments.scenario import (
    Scenario,
    dumps_toml,
)
from rotorlab.status import Status


# --------------------------------------------------------------------------- the store
class Store:
    """The campaign folder: chunk rows as CSV files, decimated logs in a Zarr store."""

    def __init__(self, out: Path, plan: Plan) -> None:
        self.out = Path(out)
        self.plan = plan
        self.chunk_dir = self.out / "chunks"
        self.zarr = self.out / "logs.zarr"

    # ---- opening
    def open(self, *, resume: bool) -> None:
        """Create the folder, or check that it holds this campaign (``resume``)."""
        out = self.out
        here = Path.cwd().resolve()
        if out.resolve() == here or out.resolve() in here.parents:
            raise OutputError(f"--out: {out} is the current folder or one above it")
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out: {out} exists and is not a folder")
        meta = out / "campaign.json"
        if out.is_dir() and any(out.iterdir()):
            if not resume:
                raise OutputError(
                    f"--out: {out} is not empty; add --resume to continue the campaign in it, "
                    "or give a new folder (a campaign is never overwritten)"
                )
            if not meta.is_file():
                raise OutputError(f"--out: {out} holds no campaign (no campaign.json)")
            try:
                old = json.loads(meta.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise OutputError(f"--out: {meta} is unreadable ({exc})") from None
            if old.get("fingerprint") != self.plan.fingerprint:
                raise OutputError(
                    f"--out: {out} holds a different campaign ({old.get('name')!r}: other "
                    "settings, rotorlab version or compiled code); --resume continues only the "
                    "same one"
                )
            return
        existed = out.is_dir()
        try:
            out.mkdir(parents=True, exist_ok=True)
            self.chunk_dir.mkdir(exist_ok=True)
            self._create_zarr()
            write_whole(out / "scenario.toml", dumps_toml(_toml_ready(self.plan.scenario)))
            write_whole(meta, json.dumps(json_safe(describe_plan(self.plan)), indent=2) + "\n")
        except (OSError, WriteError) as exc:  # nothing half-made is left (it was empty)
            if existed:
                for entry in out.iterdir():
                    shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
            else:
                shutil.rmtree(out, ignore_errors=True)
            reason = exc.reason if isinstance(exc, WriteError) else os_reason(exc)
            raise OutputError(f"--out: cannot create the campaign in {out}: {reason}") from None

    def _create_zarr(self) -> None:
        import xarray as xr

        plan = self.plan
        n_time = self.n_time
        t = np.arange(n_time) / plan.spec.log_hz
        chunks = {"cell": 1, "run": plan.spec.chunk_runs, "time": n_time}
        for k, c in enumerate(plan.cells):
            # lazily: no data is written for a chunk until it is finished (fill value NaN)
            shape = (1, plan.runs, n_time)
            ds = xr.Dataset(
                {
                    "position_error_m": (
                        ("cell", "run", "time"),
                        _lazy_nan(shape, chunks),
                        {"units": "m", "long_name": "‖p_W − p_ref_W‖"},
                    ),
                    "p_W_m": (
                        ("cell", "run", "time", "axis"),
                        _lazy_nan((*shape, 3), {**chunks, "axis": 3}),
                        {"units": "m", "long_name": "position, world frame"},
                    ),
                },
                # integer coordinates (Zarr v3 has no stable string type): cell k is
                # attrs["cells"][k], axis 0/1/2 is x/y/z
                coords={"cell": [k], "run": np.arange(plan.runs), "time": t},
                attrs={
                    "campaign": plan.scenario.name,
                    "time_units": "s",
                    "cells": json.dumps([c.key for c in plan.cells]),
                    "axis": "x, y, z (world frame, z up)",
                },
            )
            enc = {
                v: {
                    "chunks": tuple(chunks.get(str(d), 3) for d in ds[v].dims),
                    "fill_value": np.nan,
                }
                for v in ds.data_vars
            }
            if k == 0:
                ds.to_zarr(self.zarr, mode="w", encoding=enc, compute=False, consolidated=False)
            else:
                ds.to_zarr(self.zarr, append_dim="cell", compute=False, consolidated=False)

    @property
    def n_time(self) -> int:
        """Log samples of the longest cell (a case may set its own ``duration_s``; a shorter
        cell's samples end in NaN after its end)."""
        plan = self.plan
        return max(
            c.scenario.n_steps // round(c.scenario.rates.physics_hz / plan.spec.log_hz) + 1
            for c in plan.cells
        )

    # ---- chunks
    def chunk_path(self, cell: int, lo: int) -> Path:
        return self.chunk_dir / f"{self.plan.cells[cell].key}-{lo:07d}.csv"

    def done(self) -> set[tuple[int, int]]:
        return {(c, lo) for c, lo, _hi in self.plan.chunks() if self.chunk_path(c, lo).is_file()}

    def write_chunk(self, res: ChunkResult) -> None:
        """The chunk's logs into its region of the Zarr store, then its rows (the rows file
        is the chunk's 'done' mark, so a kill between the two only repeats the chunk)."""
        import xarray as xr

        pad = self.n_time - res.position_error.shape[1]  # a shorter cell: NaN after its end
        err = np.pad(res.position_error, ((0, 0), (0, pad)), constant_values=np.nan)
        p_w = np.pad(res.p_W, ((0, 0), (0, pad), (0, 0)), constant_values=np.nan)
        ds = xr.Dataset(
            {
                "position_error_m": (("cell", "run", "time"), err[None]),
                "p_W_m": (("cell", "run", "time", "axis"), p_w[None]),
            }
        )
        path = self.chunk_path(res.cell, res.lo)
        try:
            ds.to_zarr(
                self.zarr,
                region={
                    "cell": slice(res.cell, res.cell + 1),
                    "run": slice(res.lo, res.hi),
                    "time": slice(None),
                    "axis": slice(None),
                },
                consolidated=False,
            )
            write_whole(path, _rows_csv(self.plan, res))
        except (OSError, WriteError) as exc:  # the chunk is not marked done: flown again
            reason = exc.reason if isinstance(exc, WriteError) else os_reason(exc)
            raise OutputError(
                f"--out: could not store chunk {path.name} in {self.out}: {reason}; the "
                "chunks stored so far are kept (free space, then run again with --resume)"
            ) from None

    def rows(self) -> list[dict[str, str]]:
        """Every run's row, in cell then run order (whatever order chunks finished in)."""
        import csv

        rows: list[dict[str, str]] = []
        for c, lo, _hi in self.plan.chunks():
            with self.chunk_path(c, lo).open(newline="") as fh:
                rows += list(csv.DictReader(fh))
        return rows


def _lazy_nan(shape: tuple[int, ...], chunks: dict[str, int]) -> Any:
    import dask.array as da

    return da.full(shape, np.nan, dtype=np.float32, chunks=tuple(chunks.values()))


def _toml_ready(scn: Scenario) -> dict[str, Any]:
    from rotorlab.experiments.scenario import _jsonable

    out: dict[str, Any] = _jsonable(scn.model_dump(mode="json"))
    return out


def _rows_csv(plan: Plan, res: ChunkResult) -> str:
    c = plan.cells[res.cell]
    n = res.hi - res.lo
    cols: dict[str, list[str]] = {
        "cell": [c.key] * n,
        "case": [c.case_name] * n,
        "variant": [c.variant_name] * n,
        "run": [str(i) for i in range(res.lo, res.hi)],
        "run_index": [str(plan.run_index(i)) for i in range(res.lo, res.hi)],
        "status": [Status(int(s)).name.lower() for s in res.status],
        "stop_time_s": csv_column(res.stop_time),
    }
    for name in TOTAL_METRICS:
        if name != "stop_time_s":
            cols[name] = csv_column(res.metrics[name])
    for name, values in res.world.items():
        cols[f"world:{name}"] = csv_column(values)
    for vname, per in res.vehicles.items():
        cols[f"vehicle:{vname}:status"] = [Status(int(s)).name.lower() for s in per["status"]]
        for name in TOTAL_METRICS:
            cols[f"vehicle:{vname}:{name}"] = csv_column(per[name])
    for d in c.dispersions:
        cols[f"draw:{d.key}"] = [_cell_text(r[d.key]) for r in res.draws]
    lines = [",".join(cols), *(",".join(row) for row in zip(*cols.values(), strict=True))]
    return "\n".join(lines) + "\n"


def _cell_text(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return '"' + json.dumps(v).replace('"', '""') + '"'
    return str(v)
