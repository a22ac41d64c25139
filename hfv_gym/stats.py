"""Statistics over seeds: location, bootstrap intervals, paired differences, who wins.

Every policy meets the same seeds (common random numbers), so comparisons are *paired*: the
difference ``x_i - y_i`` on seed ``i`` removes the variation the draws share. Two ways of saying
who is better sit side by side: rliable's probability of improvement, which compares every seed
of one policy with every seed of the other and so ignores the pairing (*unpaired*), and the
*paired* win rate, the fraction of seeds on which one beats the other on that same seed.

Intervals are 95 % percentile-bootstrap intervals (``scipy.stats.bootstrap``; the percentile
method, because metric samples are often degenerate, e.g. a loss-of-control rate of 0 on every
seed, where BCa fails).

Samples may contain ``inf`` (an episode that lost control, :mod:`hfv_gym.metrics`): the median
and the interquartile mean stay defined while fewer than a quarter of the seeds are infinite; the
mean is then ``inf``, honestly. NaN entries (a metric undefined on an episode) are dropped.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import stats as sps

CONFIDENCE = 0.95
N_RESAMPLES = 2000
BOOTSTRAP_SEED = 12345  # fixed: the same data always gives the same interval


def iqm(x, axis=-1):
    """Interquartile mean: the mean of the middle 50 % (25 % trimmed each side), as in rliable."""
    x = np.sort(np.asarray(x, dtype=float), axis=axis)
    n = x.shape[axis]
    lo = int(math.floor(0.25 * n))
    kept = np.take(x, np.arange(lo, n - lo), axis=axis)
    with np.errstate(invalid="ignore"):
        return np.mean(kept, axis=axis)


def _median(x, axis=-1):
    return np.median(x, axis=axis)


STATISTICS = {"median": _median, "iqm": iqm, "mean": np.mean}


def bootstrap_ci(
    x,
    statistic=_median,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``statistic`` over the sample ``x`` (NaNs dropped)."""
    x = np.asarray(x, dtype=float)
    x = x[~np.isnan(x)]
    if x.size == 0:
        return (math.nan, math.nan)
    if x.size == 1 or np.all(x == x[0]):
        v = float(statistic(x))
        return (v, v)
    return percentile_interval((x,), statistic, confidence, n_resamples, seed)


def percentile_interval(
    samples: tuple, statistic, confidence: float, n_resamples: int, seed: int
) -> tuple[float, float]:
    """``scipy.stats.bootstrap`` percentile interval; several samples are resampled apart."""
    with warnings.catch_warnings(), np.errstate(invalid="ignore"):
        warnings.simplefilter("ignore")
        res = sps.bootstrap(
            tuple(samples),
            statistic,
            confidence_level=confidence,
            n_resamples=n_resamples,
            method="percentile",
            vectorized=True,
            axis=-1,
            rng=np.random.default_rng(seed),
        )
    ci = res.confidence_interval
    return (float(ci.low), float(ci.high))


def stratified_iqm_ci(
    samples,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Percentile interval of the IQM of the pooled ``samples``, each sample (a stratum, e.g. the
    episodes of one training seed) resampled on its own."""
    samples = [np.asarray(x, dtype=float) for x in samples]
    pooled = np.concatenate(samples)
    if np.all(pooled == pooled[0]) or all(x.size == 1 for x in samples):
        v = float(iqm(pooled))
        return (v, v)

    def pooled_iqm(*xs, axis=-1):
        return iqm(np.concatenate(xs, axis=axis), axis=axis)

    return percentile_interval(tuple(samples), pooled_iqm, confidence, n_resamples, seed)


def summarize(x) -> dict[str, float]:
    """n, mean, median, IQM and the 95 % bootstrap intervals of the median and the IQM."""
    x = np.asarray(x, dtype=float)
    x = x[~np.isnan(x)]
    if x.size == 0:
        return {
            "n": 0,
            "mean": math.nan,
            "median": math.nan,
            "iqm": math.nan,
            "median_lo": math.nan,
            "median_hi": math.nan,
            "iqm_lo": math.nan,
            "iqm_hi": math.nan,
        }
    with np.errstate(invalid="ignore"):
        mean = float(np.mean(x))
    med_lo, med_hi = bootstrap_ci(x, _median)
    iqm_lo, iqm_hi = bootstrap_ci(x, iqm)
    return {
        "n": int(x.size),
        "mean": mean,
        "median": float(np.median(x)),
        "iqm": float(iqm(x)),
        "median_lo": med_lo,
        "median_hi": med_hi,
        "iqm_lo": iqm_lo,
        "iqm_hi": iqm_hi,
    }


def probability_of_improvement(x, y, lower_is_better: bool = True) -> float:
    """Unpaired P(X better than Y) as rliable defines it: the Mann-Whitney U statistic.

    ``(1 / (n m)) sum_i sum_j S(x_i, y_j)`` with ``S = 1`` when ``x_i`` is better (``x_i < y_j`` for
    a cost), ``1/2`` on a tie, else 0: every seed of ``x`` against every seed of ``y``, so which
    seeds share draws does not enter (:func:`paired_win_rate` is the paired count). Here ``x`` and
    ``y`` are the two policies' values on the same seeds; NaN pairs are dropped.
    """
    x, y = _paired(x, y)
    if x.size == 0:
        return math.nan
    if not lower_is_better:
        x, y = -x, -y
    xi, yj = x[:, None], y[None, :]
    return float(np.mean((xi < yj) + 0.5 * (xi == yj)))


def paired_win_rate(x, y, lower_is_better: bool = True) -> float:
    """Paired win rate: the fraction of seeds ``i`` on which ``x_i`` beats ``y_i`` (ties 1/2)."""
    x, y = _paired(x, y)
    if x.size == 0:
        return math.nan
    if not lower_is_better:
        x, y = -x, -y
    return float(np.mean((x < y) + 0.5 * (x == y)))


def paired_difference(x, y, lower_is_better: bool = True) -> dict[str, float]:
    """Summary of ``x_i - y_i`` over paired seeds, with the unpaired probability of improvement
    (``p_improvement``) and the paired win rate (``win_rate``).

    A pair where both are ``inf`` (both lost control) is a tie: difference 0. One ``inf`` gives
    ``+-inf``, which the median and its interval carry honestly.
    """
    x, y = _paired(x, y)
    with np.errstate(invalid="ignore"):
        d = np.where((x == y), 0.0, x - y)
    s = summarize(d)
    s["p_improvement"] = probability_of_improvement(x, y, lower_is_better)
    s["win_rate"] = paired_win_rate(x, y, lower_is_better)
    return s


def _paired(x, y) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired samples need equal shapes, got {x.shape} and {y.shape}")
    keep = ~(np.isnan(x) | np.isnan(y))
    return x[keep], y[keep]
