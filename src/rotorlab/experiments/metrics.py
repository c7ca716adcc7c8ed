"""Metrics computed from the logs (never inside the loop).

Per run, over the logged samples up to the run's stop time:

* ``rmse_{x,y,z}_m``, ``max_abs_error_{x,y,z}_m`` — position error p_ref − p per axis;
* ``rmse_yaw_rad``, ``max_abs_error_yaw_rad`` — yaw error wrapped to (−π, π];
* ``rmse_position_m`` — RMS of the 3-D position error norm;
* ``saturation_time_s`` — time with at least one rotor clipped (counted by the engine at the
  inner-loop rate, exact, not from the decimated log);
* ``stop_time_s`` — when the run ended.

Metrics are sampled at the log rate: a batch logged at 10 Hz gives RMS values of those
samples (state the rate when comparing). Every run of a batch gets its metrics, also the runs
whose time histories are not kept; they are stored in the Dataset as ``metric_<key>`` (run).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.sim.result import SimulationResult
from rotorlab.status import Status

METRIC_KEYS = (
    "rmse_x_m",
    "rmse_y_m",
    "rmse_z_m",
    "rmse_yaw_rad",
    "rmse_position_m",
    "max_abs_error_x_m",
    "max_abs_error_y_m",
    "max_abs_error_z_m",
    "max_abs_error_yaw_rad",
    "saturation_time_s",
    "stop_time_s",
)


def wrap_angle(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap angles to [−π, π)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def compute_metrics(
    t: NDArray[np.float64],
    p: NDArray[np.float64],
    yaw: NDArray[np.float64],
    p_ref: NDArray[np.float64],
    yaw_ref: NDArray[np.float64],
    stop_time: NDArray[np.float64],
    saturation_time: NDArray[np.float64],
) -> dict[str, NDArray[np.float64]]:
    """Vectorised metrics for a batch: ``p`` (B, T, 3), ``yaw`` (B, T), refs (T, 3), (T,)."""
    valid = (t[None, :] <= stop_time[:, None] + 1e-12) & np.all(np.isfinite(p), axis=2)
    count = valid.sum(axis=1).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        err = np.where(valid[..., None], p_ref[None] - p, 0.0)
        eyaw = np.where(valid, wrap_angle(yaw_ref[None] - yaw), 0.0)
        out: dict[str, NDArray[np.float64]] = {}
        for i, ax in enumerate("xyz"):
            out[f"rmse_{ax}_m"] = np.sqrt(np.sum(err[..., i] ** 2, axis=1) / count)
            out[f"max_abs_error_{ax}_m"] = np.max(np.abs(err[..., i]), axis=1)
        out["rmse_yaw_rad"] = np.sqrt(np.sum(eyaw**2, axis=1) / count)
        out["max_abs_error_yaw_rad"] = np.max(np.abs(eyaw), axis=1)
        out["rmse_position_m"] = np.sqrt(np.sum(err**2, axis=(1, 2)) / count)
    none = count == 0
    for k in out:
        out[k] = np.where(none, np.nan, out[k])
    out["saturation_time_s"] = np.asarray(saturation_time, dtype=float)
    out["stop_time_s"] = np.asarray(stop_time, dtype=float)
    return {k: out[k] for k in METRIC_KEYS}


def run_metrics(result: SimulationResult, run: int = 0) -> dict[str, float]:
    """The metrics of one run."""
    ds = result.dataset
    return {k: float(ds[f"metric_{k}"].sel(run=run)) for k in METRIC_KEYS}


def summary(result: SimulationResult) -> dict[str, Any]:
    """``{"status", "message", "seed", "metrics": {flat}}`` for ``metrics.json``.

    A single run gives its metrics. A batch gives, over all runs, the median of each metric
    (same keys), the 95th percentile as ``p95_<key>``, ``n_runs`` and ``n_complete``.
    """
    ds = result.dataset
    metrics: dict[str, float] = {}
    if result.n_runs == 1:
        metrics.update(run_metrics(result, 0))
    else:
        for k in METRIC_KEYS:
            vals = ds[f"metric_{k}"].values.astype(float)
            finite = np.isfinite(vals)
            metrics[k] = float(np.median(vals[finite])) if finite.any() else float("nan")
            metrics[f"p95_{k}"] = (
                float(np.percentile(vals[finite], 95)) if finite.any() else float("nan")
            )
        metrics["n_runs"] = float(result.n_runs)
        metrics["n_complete"] = float(sum(s == Status.COMPLETE for s in result.statuses))
    return {
        "status": result.status.name.lower(),
        "message": result.message,
        "seed": result.seed,
        "metrics": metrics,
    }


def per_run_table(result: SimulationResult) -> list[dict[str, Any]]:
    """One row per run: run index, status, metrics (for ``metrics.csv``)."""
    rows = []
    for r in range(result.n_runs):
        row: dict[str, Any] = {"run": r, "status": result.statuses[r].name.lower()}
        row.update(run_metrics(result, r))
        rows.append(row)
    return rows
