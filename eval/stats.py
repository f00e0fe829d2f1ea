"""The statistics of every report: one confidence level, one bootstrap count.

* rates: the Wilson score interval (``scipy.stats.binomtest(k, n).proportion_ci``);
* means (and mean paired differences): a seeded bootstrap, BCa (``scipy.stats.bootstrap``), the
  percentile interval where BCa is undefined;
* medians: a seeded percentile bootstrap of the median;
* across training seeds: the Student-t interval of the mean and the seed-to-seed standard
  deviation; the interquartile mean (IQM) over runs and suites with rliable's stratified
  bootstrap;
* the tail: CVaR, the mean of the worst ceil(fraction n) values.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 4999
BOOTSTRAP_SEED = 0
CVAR_FRACTION = 0.10
IQM_TRIM = 0.25  # rliable: the mean of the middle 50 % of the scores


def cvar(values: np.ndarray, fraction: float = CVAR_FRACTION) -> float:
    """Mean of the worst (largest) ceil(fraction n) values."""
    v = np.sort(np.asarray(values, dtype=float))
    k = max(1, math.ceil(fraction * v.size))
    return float(v[-k:].mean())


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence,
                                                               method="wilson")
    return float(ci.low), float(ci.high)


def statistic(function, values: np.ndarray) -> float | None:
    """``function(values)`` as a float; None for no values."""
    return float(function(values)) if values.size else None


def percentile(q: float):
    return lambda values: np.percentile(values, q)


def mean_interval(values: np.ndarray, seed: int, confidence: float = CONFIDENCE,
                  resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float, float]:
    """Bootstrap (BCa) interval of the mean; a constant sample gives the point interval."""
    values = np.asarray(values, dtype=float)
    if values.size < 2 or np.all(values == values[0]):
        return float(values.mean()), float(values.mean())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # BCa's degenerate-sample warnings: handled below
        result = stats.bootstrap((values,), np.mean, confidence_level=confidence,
                                 n_resamples=resamples, method="BCa",
                                 random_state=np.random.default_rng(seed), vectorized=True)
    low, high = result.confidence_interval
    if not (math.isfinite(low) and math.isfinite(high)):  # BCa undefined: percentile instead
        result = stats.bootstrap((values,), np.mean, confidence_level=confidence,
                                 n_resamples=resamples, method="percentile",
                                 random_state=np.random.default_rng(seed), vectorized=True)
        low, high = result.confidence_interval
    return float(low), float(high)


def median_interval(values: ArrayLike, seed: int = BOOTSTRAP_SEED,
                    confidence: float = CONFIDENCE,
                    resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float, float] | None:
    """Percentile-bootstrap interval of the median (seeded); None for no values."""
    x = np.asarray(values, dtype=float).ravel()
    if not x.size:
        return None
    rng = np.random.default_rng(seed)
    medians = np.median(x[rng.integers(0, x.size, size=(resamples, x.size))], axis=1)
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(medians, [tail, 100 - tail])
    return float(low), float(high)


def t_interval(values: ArrayLike, confidence: float = CONFIDENCE
               ) -> tuple[float, float] | None:
    """The Student-t interval of the mean of ``values`` (n - 1 degrees of freedom, the sample
    standard deviation with ddof 1); None for fewer than two values."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return None
    half = stats.t.ppf(0.5 + confidence / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean() - half), float(x.mean() + half)


def seed_sd(values: ArrayLike) -> float | None:
    """The seed-to-seed standard deviation (ddof 1); None for fewer than two values."""
    x = np.asarray(values, dtype=float)
    return float(x.std(ddof=1)) if x.size >= 2 else None


def median_index(values: Sequence[float]) -> int:
    """The index of the median run: the ``(n - 1) // 2``-th of the values sorted ascending (for
    an even n the lower of the two middle runs, the conservative choice); ties keep the order
    given."""
    if not len(values):
        raise ValueError("no values")
    order = sorted(range(len(values)), key=lambda k: values[k])
    return order[(len(values) - 1) // 2]


def iqm(scores: ArrayLike) -> float:
    """The interquartile mean: the mean of the scores left after trimming 25 % at each end
    (``scipy.stats.trim_mean(scores, 0.25)``, as rliable computes it)."""
    x = np.asarray(scores, dtype=float).ravel()
    if not x.size:
        raise ValueError("no scores")
    return float(stats.trim_mean(x, IQM_TRIM))


def bootstrap_iqms(strata: Sequence[ArrayLike], resamples: int = BOOTSTRAP_RESAMPLES,
                   seed: int = BOOTSTRAP_SEED) -> np.ndarray:
    """The stratified bootstrap distribution of the IQM: per resample, the runs of each stratum
    (a suite's per-run scores) are drawn with replacement within that stratum, independently of
    the other strata, and the IQM of the pooled draws is taken; ``resamples`` values."""
    groups = [np.asarray(s, dtype=float).ravel() for s in strata]
    if not groups or any(g.size == 0 for g in groups):
        raise ValueError("every stratum needs at least one score")
    rng = np.random.default_rng(seed)
    drawn = [g[rng.integers(0, g.size, size=(resamples, g.size))] for g in groups]
    return np.asarray(stats.trim_mean(np.concatenate(drawn, axis=1), IQM_TRIM, axis=1),
                      dtype=float)


def stratified_bootstrap_iqm(strata: Sequence[ArrayLike],
                             resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                             confidence: float = CONFIDENCE) -> dict:
    """The IQM of all scores of ``strata`` (one list of per-run scores per suite) and its
    percentile interval over :func:`bootstrap_iqms` (rliable's stratified bootstrap)."""
    boot = bootstrap_iqms(strata, resamples, seed)
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(boot, [tail, 100 - tail])
    pooled = np.concatenate([np.ravel(s) for s in strata])
    return {"iqm": iqm(pooled), "ci95": [float(low), float(high)], "scores": int(pooled.size),
            "strata": len(strata), "resamples": resamples, "seed": seed}
