"""Write a single run's folder: ``scenario.toml``, ``log.nc``, ``metrics.json``, ``metrics.csv``.

The figures are drawn by the caller (:mod:`rotorlab.viz`, imports run experiments → viz) and
listed in the returned paths.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rotorlab.experiments.metrics import per_run_table, summary
from rotorlab.experiments.scenario import dumps_toml
from rotorlab.sim.result import SimulationResult


def json_safe(obj: Any) -> Any:
    """NaN/inf become null (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_run(result: SimulationResult, out: Path, *, figures: Sequence[Path] = ()) -> list[Path]:
    """Write the run's folder (module docstring); returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "scenario.toml", out / "log.nc", out / "metrics.json", out / "metrics.csv"]
    paths[0].write_text(dumps_toml(result.scenario))
    result.to_netcdf(paths[1])
    paths[2].write_text(json.dumps(json_safe(summary(result)), indent=2) + "\n")
    rows = per_run_table(result)
    with paths[3].open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return [*paths, *figures]
