"""The metric registry: every metric defined once, used by run metrics, comparisons and
``report.primary_metric`` (and later by campaigns and tuning objectives).

A metric is a function of the logged signals of a batch (:class:`Signals`) and a time window
[t0, t1) that returns one value per run. Samples are the logged ones (at the log rate) from
t0 up to t1 or the run's stop time, whichever is first, where the position is finite;
integrals use the rectangle rule at the log period Δt. A run with no valid sample gets NaN.

Errors: e = p_ref − p per axis [m], its norm ‖e‖, and the heading error wrapped to [−π, π).

``metrics.json`` / ``metrics.csv`` report :data:`RUN_METRICS` over the whole run, computed
from the loop's running accumulators (:class:`Totals`, :mod:`rotorlab.sim.accumulate`),
sampled at ``rates.metrics_hz`` (default: the outer-loop rate) whatever the log rate, so run 0
of a batch logged at 10 Hz equals the single run. Every run of a batch gets them, also the
runs whose time histories are not kept; they are stored in the Dataset as ``metric_<name>``
(run). Comparison tables report :data:`TABLE_METRICS` per window from the logged samples;
on a log at the metric rate both forms agree to rounding (tested).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.sim.accumulate import ACC
from rotorlab.sim.result import SimulationResult
from rotorlab.status import Status

FloatArray = NDArray[np.float64]


def wrap_angle(a: FloatArray) -> FloatArray:
    """Wrap angles to [−π, π)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class Signals:
    """What metrics read, for B runs and T log samples.

    ``t`` (T,) [s]; ``p`` (B, T, 3) [m]; ``yaw`` (B, T) [rad]; ``p_ref`` (T, 3) [m];
    ``yaw_ref`` (T,) [rad]; ``cmd`` (B, T, N) thrust demand [N]; ``clipped`` (B, T) clipped
    rotors; ``stop_time``, ``saturation_time`` (B,) [s] (the engine's exact count);
    ``hover`` (N,) hover thrusts [N]; ``rotor_b`` thrust coefficient [N s²] of rotor-speed
    vehicles (else None).
    """

    t: FloatArray
    p: FloatArray
    yaw: FloatArray
    p_ref: FloatArray
    yaw_ref: FloatArray
    cmd: FloatArray
    clipped: FloatArray
    stop_time: FloatArray
    saturation_time: FloatArray
    hover: FloatArray
    rotor_b: float | None = None

    @classmethod
    def from_result(cls, result: SimulationResult, hover: FloatArray) -> Signals:
        """The logged runs of a result's Dataset."""
        ds = result.dataset
        keep = ds.sizes["run_logged"]
        b = ds.attrs.get("rotor_speed_b_N_s2")  # set where the rotors fly rotor speeds
        return cls(
            t=ds.time.values,
            p=ds.p_W.values,
            yaw=ds.rpy.values[:, :, 2],
            p_ref=ds.p_ref_W.values,
            yaw_ref=ds.yaw_ref.values,
            cmd=ds.thrust_cmd.values,
            clipped=ds.clipped_rotors.values,
            stop_time=ds.stop_time.values[:keep],
            saturation_time=ds.saturation_time.values[:keep],
            hover=hover,
            rotor_b=b,
        )


@dataclass(frozen=True)
class Window:
    """The valid samples of each run in [t0, t1): ``mask`` (B, T), ``dt`` the log period."""

    t0: float
    t1: float
    mask: NDArray[np.bool_]
    dt: float

    @classmethod
    def of(cls, s: Signals, t0: float = 0.0, t1: float = np.inf) -> Window:
        t = s.t
        mask = (
            (t[None, :] >= t0)
            & (t[None, :] < t1)
            & (t[None, :] <= s.stop_time[:, None] + 1e-12)
            & np.all(np.isfinite(s.p), axis=2)
        )
        dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
        return cls(t0, t1, mask, dt)

    @property
    def count(self) -> FloatArray:
        return self.mask.sum(axis=1).astype(float)


@dataclass(frozen=True)
class Totals:
    """The loop's running accumulators of B runs (:mod:`rotorlab.sim.accumulate`), sampled
    every ``dt`` [s] over the whole run, and the engine's stop and saturation times [s]."""

    acc: FloatArray
    dt: float
    stop_time: FloatArray
    saturation_time: FloatArray
    rotor_b: float | None = None

    def __getitem__(self, name: str) -> FloatArray:
        return np.asarray(self.acc[:, ACC[name]])

    @property
    def count(self) -> FloatArray:
        return self["count"]


@dataclass(frozen=True)
class Metric:
    """One metric: name, unit, one-line meaning, table label, its function of the logged
    signals in a window and (whole-run metrics) its function of the loop's accumulators."""

    name: str
    unit: str
    meaning: str
    fn: Callable[[Signals, Window], FloatArray]
    label: str = ""
    from_totals: Callable[[Totals], FloatArray] | None = None


METRICS: dict[str, Metric] = {}


def metric(
    name: str,
    unit: str,
    meaning: str,
    label: str = "",
    totals: Callable[[Totals], FloatArray] | None = None,
    per_sample: bool = True,
) -> Callable[..., Any]:
    """Decorator: register a metric ``fn(signals, window) -> (B,)`` (and its accumulator
    form ``totals(Totals) -> (B,)``, NaN where a run has no sample unless ``per_sample`` is
    False: the engine's stop and saturation times exist for every run)."""

    def deco(
        fn: Callable[[Signals, Window], FloatArray],
    ) -> Callable[[Signals, Window], FloatArray]:
        if name in METRICS:
            raise ValueError(f"metric {name!r} is defined twice")
        wrapped = None
        if totals is not None:
            tot_fn = totals

            def wrapped(t: Totals) -> FloatArray:
                with np.errstate(invalid="ignore", divide="ignore"):
                    vals = np.asarray(tot_fn(t), dtype=float)
                    return np.where(t.count == 0, np.nan, vals) if per_sample else vals

        METRICS[name] = Metric(name, unit, meaning, fn, label or name, wrapped)
        return fn

    return deco


def _tot_rms(key: str, scale: float = 1.0) -> Callable[[Totals], FloatArray]:
    return lambda t: scale * np.sqrt(t[key] / t.count)


def _tot_max(key: str, scale: float = 1.0) -> Callable[[Totals], FloatArray]:
    return lambda t: scale * t[key]


def _tot_peak(t: Totals) -> FloatArray:
    top = t["max_cmd"]
    return np.sqrt(np.maximum(top, 0.0) / t.rotor_b) if t.rotor_b else top


# ------------------------------------------------------------------ helpers
def _err(s: Signals, w: Window) -> FloatArray:
    with np.errstate(invalid="ignore"):
        return np.where(w.mask[..., None], s.p_ref[None] - s.p, 0.0)


def _eyaw(s: Signals, w: Window) -> FloatArray:
    with np.errstate(invalid="ignore"):
        return np.where(w.mask, wrap_angle(s.yaw_ref[None] - s.yaw), 0.0)


def _norm(s: Signals, w: Window) -> FloatArray:
    return np.sqrt(np.sum(_err(s, w) ** 2, axis=2))


def _rms(values: FloatArray, w: Window) -> FloatArray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.sum(values**2, axis=1) / w.count)


def _max(values: FloatArray, w: Window) -> FloatArray:
    return np.max(np.abs(values), axis=1, initial=0.0)


def _none_to_nan(
    fn: Callable[[Signals, Window], FloatArray],
) -> Callable[[Signals, Window], FloatArray]:
    def wrapped(s: Signals, w: Window) -> FloatArray:
        return np.where(w.count == 0, np.nan, fn(s, w))

    return wrapped


# ------------------------------------------------------------------ definitions
def _axis_rms(i: int) -> Callable[[Signals, Window], FloatArray]:
    def fn(s: Signals, w: Window) -> FloatArray:
        return _rms(_err(s, w)[..., i], w)

    return fn


def _axis_max(i: int) -> Callable[[Signals, Window], FloatArray]:
    def fn(s: Signals, w: Window) -> FloatArray:
        return _max(_err(s, w)[..., i], w)

    return fn


for _i, _ax in enumerate("xyz"):
    metric(
        f"rmse_{_ax}_m",
        "m",
        f"RMS of the {_ax} position error",
        f"RMS {_ax} [m]",
        totals=_tot_rms(f"sum_e{_ax}2"),
    )(_none_to_nan(_axis_rms(_i)))
for _i, _ax in enumerate("xyz"):
    metric(
        f"max_abs_error_{_ax}_m",
        "m",
        f"largest |{_ax} position error|",
        f"max |e{_ax}| [m]",
        totals=_tot_max(f"max_e{_ax}"),
    )(_none_to_nan(_axis_max(_i)))

metric(
    "rmse_yaw_rad",
    "rad",
    "RMS of the wrapped yaw error",
    "RMS ψ [rad]",
    totals=_tot_rms("sum_eyaw2"),
)(_none_to_nan(lambda s, w: _rms(_eyaw(s, w), w)))
metric(
    "max_abs_error_yaw_rad",
    "rad",
    "largest |wrapped yaw error|",
    "max |eψ| [rad]",
    totals=_tot_max("max_eyaw"),
)(_none_to_nan(lambda s, w: _max(_eyaw(s, w), w)))
metric(
    "rmse_heading_deg",
    "deg",
    "RMS of the wrapped heading error",
    "RMS ψ [°]",
    totals=_tot_rms("sum_eyaw2", 180.0 / np.pi),
)(_none_to_nan(lambda s, w: np.degrees(_rms(_eyaw(s, w), w))))
metric(
    "max_abs_error_heading_deg",
    "deg",
    "largest |wrapped heading error|",
    "max |eψ| [°]",
    totals=_tot_max("max_eyaw", 180.0 / np.pi),
)(_none_to_nan(lambda s, w: np.degrees(_max(_eyaw(s, w), w))))
metric(
    "rmse_position_m",
    "m",
    "RMS of the position-error norm ‖e‖",
    "RMS ‖e‖ [m]",
    totals=_tot_rms("sum_norm2"),
)(_none_to_nan(lambda s, w: _rms(_norm(s, w), w)))
metric(
    "max_abs_error_m",
    "m",
    "largest position-error norm ‖e‖",
    "max ‖e‖ [m]",
    totals=_tot_max("max_norm"),
)(_none_to_nan(lambda s, w: _max(_norm(s, w), w)))
metric(
    "ise_m2_s", "m² s", "integral of ‖e‖² dt", "ISE [m² s]", totals=lambda t: t["sum_norm2"] * t.dt
)(_none_to_nan(lambda s, w: np.sum(_norm(s, w) ** 2, axis=1) * w.dt))
metric("iae_m_s", "m s", "integral of ‖e‖ dt", "IAE [m s]", totals=lambda t: t["sum_norm"] * t.dt)(
    _none_to_nan(lambda s, w: np.sum(_norm(s, w), axis=1) * w.dt)
)
metric(
    "itae_m_s2",
    "m s²",
    "integral of (t − t0) ‖e‖ dt",
    "ITAE [m s²]",
    totals=lambda t: t["sum_t_norm"] * t.dt,
)(_none_to_nan(lambda s, w: np.sum((s.t[None] - w.t0) * _norm(s, w), axis=1) * w.dt))


@metric(
    "effort_N2_s",
    "N² s",
    "integral of Σ(f_cmd,i − f_hover,i)² dt",
    "effort [N² s]",
    totals=lambda t: t["sum_effort"] * t.dt,
)
@_none_to_nan
def _effort(s: Signals, w: Window) -> FloatArray:
    with np.errstate(invalid="ignore"):
        dev = np.where(w.mask[..., None], s.cmd - s.hover[None, None], 0.0)
    return np.asarray(np.sum(dev**2, axis=(1, 2)) * w.dt)


@metric(
    "peak_actuator",
    "rad/s or N",
    "peak commanded rotor speed √(f_cmd/b) (rotor-speed vehicles) or peak thrust command",
    "peak Ω [rad/s] / f [N]",
    totals=_tot_peak,
)
@_none_to_nan
def _peak(s: Signals, w: Window) -> FloatArray:
    with np.errstate(invalid="ignore"):
        peak = np.max(np.where(w.mask[..., None], s.cmd, -np.inf), axis=(1, 2))
    if s.rotor_b:
        return np.asarray(np.sqrt(np.maximum(peak, 0.0) / s.rotor_b))
    return np.asarray(peak)


metric(
    "saturation_s",
    "s",
    "samples with a clipped rotor × the sample period",
    "sat. [s]",
    totals=lambda t: t["sat_samples"] * t.dt,
)(_none_to_nan(lambda s, w: np.sum(w.mask & (s.clipped > 0), axis=1) * w.dt))
metric(
    "saturation_time_s",
    "s",
    "time with at least one rotor clipped (the engine's exact count at the inner rate, whole run)",
    "sat. time [s]",
    totals=lambda t: np.asarray(t.saturation_time, dtype=float),
    per_sample=False,
)(lambda s, w: np.asarray(s.saturation_time, dtype=float))
metric(
    "stop_time_s",
    "s",
    "when the run ended",
    "stop [s]",
    totals=lambda t: np.asarray(t.stop_time, dtype=float),
    per_sample=False,
)(lambda s, w: np.asarray(s.stop_time, dtype=float))

RUN_METRICS = (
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
"""What ``metrics.json`` / ``metrics.csv`` report for each run (whole run)."""
TABLE_METRICS = (
    "rmse_x_m",
    "rmse_y_m",
    "rmse_z_m",
    "rmse_heading_deg",
    "rmse_position_m",
    "max_abs_error_m",
    "max_abs_error_heading_deg",
    "ise_m2_s",
    "iae_m_s",
    "itae_m_s2",
    "effort_N2_s",
    "peak_actuator",
    "saturation_s",
)
"""The columns of a comparison table (per window)."""


def evaluate(
    s: Signals, names: tuple[str, ...] | list[str], t0: float = 0.0, t1: float = np.inf
) -> dict[str, FloatArray]:
    """The named metrics of every run of ``s`` over [t0, t1) (from the logged samples)."""
    w = Window.of(s, t0, t1)
    return {n: np.asarray(METRICS[n].fn(s, w), dtype=float) for n in names}


def evaluate_totals(t: Totals, names: tuple[str, ...] | list[str]) -> dict[str, FloatArray]:
    """The named whole-run metrics of every run from the loop's accumulators."""
    out = {}
    for n in names:
        fn = METRICS[n].from_totals
        if fn is None:
            raise ValueError(f"metric {n!r} has no accumulator form (windowed metrics only)")
        out[n] = np.asarray(fn(t), dtype=float)
    return out


def run_metrics(result: SimulationResult, run: int = 0) -> dict[str, float]:
    """The metrics of one run."""
    ds = result.dataset
    return {k: float(ds[f"metric_{k}"].values[run]) for k in RUN_METRICS}


def summary(result: SimulationResult) -> dict[str, Any]:
    """``{"status", "message", "seed", "warnings", "metrics": {flat}}`` for ``metrics.json``.

    A single run gives its metrics. A batch gives, over all runs, the median of each metric
    (same keys), the 95th percentile as ``p95_<key>``, ``n_runs`` and ``n_complete``
    (integers), and says so in ``"statistic"``.
    Metrics of runs that stopped before their first sample are NaN (null in JSON).
    """
    ds = result.dataset
    metrics: dict[str, float] = {}
    out: dict[str, Any] = {}
    counts: dict[str, int] = {}
    if result.n_runs == 1:
        metrics.update(run_metrics(result, 0))
    else:
        counts["n_runs"] = int(result.n_runs)
        counts["n_complete"] = int(sum(s == Status.COMPLETE for s in result.statuses))
        out["statistic"] = (
            f"median over the {result.n_runs} runs (runs that never sampled a metric left out); "
            "p95_<key>: the 95th percentile; n_runs, n_complete: counts"
        )
        for k in RUN_METRICS:
            vals = ds[f"metric_{k}"].values.astype(float)
            finite = np.isfinite(vals)
            metrics[k] = float(np.median(vals[finite])) if finite.any() else float("nan")
            metrics[f"p95_{k}"] = (
                float(np.percentile(vals[finite], 95)) if finite.any() else float("nan")
            )
    return {
        "status": result.status.name.lower(),
        "message": result.message,
        "seed": result.seed,
        "warnings": list(result.warnings),
        **out,
        "metrics": {**metrics, **counts},
    }


def per_run_columns(result: SimulationResult) -> dict[str, Any]:
    """The columns of ``metrics.csv``: run index, status, every run metric (arrays)."""
    ds = result.dataset
    cols: dict[str, Any] = {
        "run": np.arange(result.n_runs),
        "status": np.array([s.name.lower() for s in result.statuses]),
    }
    for k in RUN_METRICS:
        cols[k] = ds[f"metric_{k}"].values
    return cols
