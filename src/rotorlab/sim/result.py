"""One result object per run (or batch of runs).

:class:`SimulationResult` carries the status (with a message), the resolved scenario, the
seed, package versions and the logs as an ``xarray.Dataset`` with units in attributes.
``to_netcdf`` writes everything into one file; :func:`load_result` reads it back.

Dataset layout (dimensions ``run``, ``time``, and ``axis``/``angle``/``rotor``/``state``):

=====================  =========================  ===========
variable               dims                       units
=====================  =========================  ===========
``p_W``                run, time, axis            m
``v_W``                run, time, axis            m/s
``rpy``                run, time, angle           rad
``w_B``                run, time, axis            rad/s
``x``                  run, time, state           (plant's own)
``thrust_cmd``         run, time, rotor           N
``thrust``             run, time, rotor           N (delivered)
``clipped_rotors``     run, time                  count
``p_ref_W``            time, axis                 m
``yaw_ref``            time                       rad
``status``             run                        code (Status)
``stop_time``          run                        s
``saturation_time``    run                        s
=====================  =========================  ===========
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from rotorlab._io import write_whole
from rotorlab.status import Status


@dataclass(frozen=True)
class SimulationResult:
    """What a run returns."""

    dataset: xr.Dataset
    scenario: dict[str, Any]
    seed: int
    versions: dict[str, str]
    statuses: tuple[Status, ...]
    messages: tuple[str, ...]
    extras: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    """Settings that could not act in this run (wind without drag, an event after the end)."""

    @property
    def status(self) -> Status:
        """COMPLETE when every run completed, else the status of the first run that did not."""
        for s in self.statuses:
            if s != Status.COMPLETE:
                return s
        return Status.COMPLETE

    @property
    def message(self) -> str:
        """One line: the overall status and, for failures, which runs and why."""
        n = len(self.statuses)
        bad = [i for i, s in enumerate(self.statuses) if s != Status.COMPLETE]
        if not bad:
            return f"complete: {n} run(s) reached the final time"
        first = bad[0]
        return f"{len(bad)} of {n} run(s) stopped early; first: run {first}: {self.messages[first]}"

    @property
    def ok(self) -> bool:
        return self.status == Status.COMPLETE

    @property
    def n_runs(self) -> int:
        return len(self.statuses)

    def to_netcdf(self, path: str | Path) -> Path:
        """Write logs, scenario, seed and versions into one netCDF file (h5netcdf)."""
        path = Path(path)
        ds = self.dataset.copy()
        ds.attrs = dict(ds.attrs)
        ds.attrs["scenario_json"] = json.dumps(self.scenario)
        ds.attrs["seed"] = int(self.seed)
        ds.attrs["versions_json"] = json.dumps(self.versions)
        ds.attrs["warnings_json"] = json.dumps(list(self.warnings))
        ds["status_message"] = ("run", np.array(self.messages, dtype=object))
        # the file is made in memory and written whole by Python: HDF5 never meets a full
        # disk (h5py then printed ~60 lines and could crash the process on exit)
        return write_whole(path, ds.to_netcdf(engine="h5netcdf"))


def load_result(path: str | Path) -> SimulationResult:
    """Read a result written by :meth:`SimulationResult.to_netcdf`."""
    with xr.open_dataset(path, engine="h5netcdf") as opened:
        ds = opened.load()
    messages = tuple(str(m) for m in ds["status_message"].values)
    ds = ds.drop_vars("status_message")
    scenario = json.loads(ds.attrs.pop("scenario_json"))
    versions = json.loads(ds.attrs.pop("versions_json"))
    seed = int(ds.attrs.pop("seed"))
    warnings = tuple(json.loads(ds.attrs.pop("warnings_json", "[]")))
    statuses = tuple(Status(int(s)) for s in ds["status"].values)
    return SimulationResult(
        dataset=ds,
        scenario=scenario,
        seed=seed,
        versions=versions,
        statuses=statuses,
        messages=messages,
        warnings=warnings,
    )


def versions() -> dict[str, str]:
    """Versions of rotorlab and the packages that shape its numbers."""
    import numba
    import scipy

    from rotorlab._version import __version__

    return {
        "rotorlab": __version__,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "xarray": xr.__version__,
    }
