"""Validation seeds are nobody's test seeds; the LQR weight's choice runs from them."""

import numpy as np
import pytest

from agents.config import EVAL_SEED, FINAL_EVAL_SEED, TRAIN_SEED_BASE, TrainConfig
from benchmarks import validation
from benchmarks.suite import SUITES


def test_validation_seeds_are_disjoint_from_every_suite_and_agent_seed():
    seeds = set(validation.VALIDATION_SEEDS)
    assert len(seeds) == len(validation.VALIDATION_SEEDS) >= 8
    for suite in SUITES.values():
        for record in suite.scenarios:
            assert not seeds & set(record.seeds), (suite.name, record.key)
    episodes = TrainConfig().eval_episodes
    for first in (EVAL_SEED, FINAL_EVAL_SEED):
        assert not seeds & set(range(first, first + episodes))
    assert max(seeds) < TRAIN_SEED_BASE


def test_the_choice_is_the_lowest_theta_iae_within_the_overshoot_bound(monkeypatch):
    over = validation.MAX_OVERSHOOT
    iae_and_overshoot = {  # 1000 has the lowest IAE but overshoots; 30 and 100 tie
        10.0: (3.0, 0.0),
        30.0: (1.0, 0.5 * over),
        100.0: (1.0, over),
        1000.0: (0.5, 2 * over),
    }

    def values(policy, scenario, seeds):
        iae, overshoot = iae_and_overshoot[policy.gains.Q[3]]
        return {
            ("theta", "iae"): np.full(10, iae),
            ("theta", "overshoot"): np.full(10, overshoot),
            ("elevator", "control_tv"): np.ones(10),
        }

    monkeypatch.setattr(validation, "validation_values", values)
    best, scores = validation.choose_lqr_integral_weight(list(iae_and_overshoot))
    assert best == 30.0 and sorted(scores) == sorted(iae_and_overshoot)
    with pytest.raises(ValueError, match="no integral weight in"):
        validation.choose_lqr_integral_weight([1000.0])
    with pytest.raises(ValueError, match=r"positive numbers, got \[10.0, -1.0\]"):
        validation.choose_lqr_integral_weight([10, -1])


def test_the_overshoot_bound_is_on_a_quantile_not_the_median():
    overshoot = np.r_[np.zeros(8), 5.0, 5.0]  # two episodes of ten overshoot by 5 %
    values = {("theta", "iae"): np.ones(10), ("theta", "overshoot"): overshoot,
              ("elevator", "control_tv"): np.ones(10)}  # fmt: skip
    scores = validation.lqr_scores(values)
    assert scores["overshoot_median"] == 0.0
    assert scores["overshoot_quantile"] > validation.MAX_OVERSHOOT
