"""Campaign statistics: per-cell summaries, bootstrap intervals, failure rates, paired
differences.

Conventions (stated in every report):

* summaries (mean, std with ddof = 1, median, p5/p95 by linear interpolation — numpy's default
  — and max) are over the runs of a cell that *completed* and have a finite value; failures
  are counted separately (failure rate and the stop reasons);
* confidence intervals of the mean and the median: percentile bootstrap
  (:func:`scipy.stats.bootstrap`, ``method="percentile"``) with a seeded generator, so the
  same campaign gives the same interval;
* failure rate and win rate intervals: Wilson score intervals (closed form,
  :meth:`scipy.stats.binomtest(...).proportion_ci`);
* paired differences d_i = m_i(variant) − m_i(baseline) over the runs i where both completed
  (common random numbers make run i the same conditions in both); lower is better, so the
  win rate is the fraction of pairs with d_i < 0 (ties count as half a win).
"""

from __future__ import annotations

import math
import zlib
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

FloatArray = NDArray[np.float64]
STAT_KEY = 5
"""Spawn-key slot of the bootstrap streams."""


def _rng(seed: int, *labels: str) -> np.random.Generator:
    key = tuple(zlib.crc32(s.encode()) for s in labels)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STAT_KEY, *key)))


def bootstrap_ci(
    x: FloatArray,
    statistic: Any,
    *,
    seed: int,
    label: str,
    resamples: int = 2000,
    confidence: float = 0.95,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``statistic`` (a numpy reducer taking ``axis``);
    (nan, nan) for fewer than 2 values, the value itself when all values are equal."""
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        return (math.nan, math.nan)
    if np.all(x == x[0]):
        v = float(statistic(x))
        return (v, v)
    res = stats.bootstrap(
        (x,),
        statistic,
        n_resamples=resamples,
        confidence_level=confidence,
        method="percentile",
        vectorized=True,
        rng=_rng(seed, label),
    )
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n ((nan, nan) for n = 0)."""
    if n == 0:
        return (math.nan, math.nan)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def describe(
    values: FloatArray,
    *,
    seed: int,
    label: str,
    resamples: int = 2000,
    confidence: float = 0.95,
) -> dict[str, float]:
    """n, mean, std, median, p5, p95, max and the intervals of the mean and the median."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        keys = (
            "mean",
            "std",
            "median",
            "p5",
            "p95",
            "max",
            "mean_ci_low",
            "mean_ci_high",
            "median_ci_low",
            "median_ci_high",
        )
        return {"n": 0, **dict.fromkeys(keys, math.nan)}
    m_lo, m_hi = bootstrap_ci(
        x, np.mean, seed=seed, label=f"{label}/mean", resamples=resamples, confidence=confidence
    )
    d_lo, d_hi = bootstrap_ci(
        x, np.median, seed=seed, label=f"{label}/median", resamples=resamples, confidence=confidence
    )
    return {
        "n": n,
        "mean": float(np.mean(x)),
        "std": float(np.std(x, ddof=1)) if n > 1 else math.nan,
        "median": float(np.median(x)),
        "p5": float(np.percentile(x, 5)),
        "p95": float(np.percentile(x, 95)),
        "max": float(np.max(x)),
        "mean_ci_low": m_lo,
        "mean_ci_high": m_hi,
        "median_ci_low": d_lo,
        "median_ci_high": d_hi,
    }


def failures(statuses: Sequence[str], confidence: float = 0.95) -> dict[str, Any]:
    """Failure count and rate (anything but ``complete``), its Wilson interval, the reasons."""
    n = len(statuses)
    reasons = Counter(s for s in statuses if s != "complete")
    k = sum(reasons.values())
    lo, hi = wilson(k, n, confidence)
    return {
        "runs": n,
        "failures": k,
        "failure_rate": k / n if n else math.nan,
        "failure_rate_ci_low": lo,
        "failure_rate_ci_high": hi,
        "reasons": dict(sorted(reasons.items())),
    }


def paired(
    variant: FloatArray,
    baseline: FloatArray,
    ok: NDArray[np.bool_],
    *,
    seed: int,
    label: str,
    resamples: int = 2000,
    confidence: float = 0.95,
) -> dict[str, float]:
    """Paired differences variant − baseline over the runs ``ok`` (both completed)."""
    v = np.asarray(variant, dtype=float)
    b = np.asarray(baseline, dtype=float)
    use = np.asarray(ok, dtype=bool) & np.isfinite(v) & np.isfinite(b)
    d = v[use] - b[use]
    n = int(d.size)
    if n == 0:
        keys = (
            "mean_diff",
            "mean_diff_ci_low",
            "mean_diff_ci_high",
            "median_diff",
            "win_rate",
            "win_rate_ci_low",
            "win_rate_ci_high",
        )
        return {"pairs": 0, **dict.fromkeys(keys, math.nan)}
    lo, hi = bootstrap_ci(
        d, np.mean, seed=seed, label=f"{label}/paired", resamples=resamples, confidence=confidence
    )
    wins = float(np.sum(d < 0) + 0.5 * np.sum(d == 0))
    w_lo, w_hi = wilson(round(wins), n, confidence)
    return {
        "pairs": n,
        "mean_diff": float(np.mean(d)),
        "mean_diff_ci_low": lo,
        "mean_diff_ci_high": hi,
        "median_diff": float(np.median(d)),
        "win_rate": wins / n,
        "win_rate_ci_low": w_lo,
        "win_rate_ci_high": w_hi,
    }


__all__ = ["bootstrap_ci", "describe", "failures", "paired", "wilson"]
