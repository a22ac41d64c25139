"""Validation seeds are nobody's test seeds; the LQR weight's choice runs from them."""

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

    def medians(policy, scenario, seeds):
        iae, overshoot = iae_and_overshoot[policy.gains.Q[3]]
        return {validation.THETA_IAE: iae, validation.THETA_OVERSHOOT: overshoot}

    monkeypatch.setattr(validation, "validation_medians", medians)
    best, scores = validation.choose_lqr_integral_weight(list(iae_and_overshoot))
    assert best == 30.0 and sorted(scores) == sorted(iae_and_overshoot)
    with pytest.raises(ValueError, match="no integral weight in"):
        validation.choose_lqr_integral_weight([1000.0])
    with pytest.raises(ValueError, match=r"positive numbers, got \[10.0, -1.0\]"):
        validation.choose_lqr_integral_weight([10, -1])
