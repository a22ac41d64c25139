"""Statistics: IQM, bootstrap intervals, probability of improvement, paired differences."""

import math

import numpy as np
import pytest

from hfv_gym import stats as S  # noqa: N812


def test_iqm_is_the_mean_of_the_middle_half():
    x = np.array([100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -50.0])  # sorted: -50 1 2 3 4 5 6 100
    assert S.iqm(x) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))
    assert S.iqm(np.array([1.0, 2.0, math.inf, 3.0, 4.0, 5.0, 6.0, 7.0])) == pytest.approx(4.5)


def test_bootstrap_interval_brackets_the_median_and_is_reproducible():
    x = np.random.default_rng(0).normal(3.0, 1.0, 50)
    lo, hi = S.bootstrap_ci(x)
    assert lo < np.median(x) < hi
    assert hi - lo < 1.0
    assert S.bootstrap_ci(x) == (lo, hi)
    assert S.bootstrap_ci(np.full(8, 0.0)) == (0.0, 0.0)  # degenerate sample: no failure


def test_summary_drops_nan_and_keeps_inf_honest():
    s = S.summarize([1.0, 2.0, 3.0, math.nan, math.inf])
    assert s["n"] == 4
    assert s["mean"] == math.inf
    assert s["median"] == pytest.approx(2.5)


def brute_force_poi(x, y):
    total = 0.0
    for a in x:
        for b in y:
            total += 1.0 if a < b else (0.5 if a == b else 0.0)
    return total / (len(x) * len(y))


def test_probability_of_improvement_is_rliables_mann_whitney_statistic():
    rng = np.random.default_rng(1)
    x, y = rng.normal(0, 1, 12), rng.normal(0.5, 1, 12)
    x[3] = y[5]  # a tie counts one half
    assert S.probability_of_improvement(x, y) == pytest.approx(brute_force_poi(x, y))
    assert S.probability_of_improvement(x, y, lower_is_better=False) == pytest.approx(
        brute_force_poi(-x, -y)
    )
    assert S.probability_of_improvement([1, 2], [3, 4]) == 1.0
    assert S.probability_of_improvement([3, 4], [1, 2]) == 0.0
    assert S.probability_of_improvement([1, 2], [1, 2]) == 0.5


def test_paired_difference():
    y = np.array([1.0, 2.0, 3.0, 4.0, math.inf])
    x = y - 0.5
    x[-1] = math.inf  # both lost control on the last seed: a tie
    d = S.paired_difference(x, y)
    assert d["median"] == pytest.approx(-0.5)
    assert d["win_rate"] == pytest.approx((4 + 0.5) / 5)
    with pytest.raises(ValueError, match="equal shapes"):
        S.paired_difference([1.0], [1.0, 2.0])


def test_stratified_interval_resamples_each_stratum_apart():
    assert S.stratified_iqm_ci([[2.0, 2.0], [2.0]]) == (2.0, 2.0)  # degenerate: no failure
    # strata of one value each: resampling within a stratum changes nothing
    assert S.stratified_iqm_ci([[1.0], [5.0], [9.0]]) == (5.0, 5.0)
    rng = np.random.default_rng(2)
    strata = [rng.normal(m, 0.1, 30) for m in (1.0, 2.0, 3.0)]
    lo, hi = S.stratified_iqm_ci(strata)
    assert lo < S.iqm(np.concatenate(strata)) < hi and hi - lo < 0.2
