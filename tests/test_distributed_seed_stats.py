"""Intervals across training seeds and across evaluation episodes (benchmarks.seed_stats)."""

import numpy as np
import pandas as pd
import pytest

from benchmarks.seed_stats import by_training_seed, markdown, two_level_intervals
from hfv_gym.stats import iqm


def synthetic(rng, offsets, noise, n_episodes=40):
    return {s: off + noise * rng.standard_normal(n_episodes) for s, off in enumerate(offsets)}


def test_seed_to_seed_spread_widens_the_interval_across_seeds_not_across_episodes():
    rng = np.random.default_rng(0)
    data = {
        # Training seeds that differ a lot, each with consistent episodes.
        "spread": synthetic(rng, [1.0, 1.5, 2.0, 2.5, 3.0], noise=0.01),
        # Training seeds that agree, with noisy episodes.
        "agree": synthetic(rng, [2.0] * 5, noise=0.5),
    }
    table = two_level_intervals(data).set_index("algorithm")
    spread, agree = table.loc["spread"], table.loc["agree"]
    assert spread.n_seeds == 5 and spread.n_episodes == 200
    medians = [np.median(data["spread"][s]) for s in range(5)]
    assert spread.seed_medians == pytest.approx(medians)
    assert spread.iqm_over_seeds == pytest.approx(iqm(np.array(medians)))
    assert spread.iqm_pooled == pytest.approx(iqm(np.concatenate(list(data["spread"].values()))))
    width = lambda r, level: r[f"{level}_hi"] - r[f"{level}_lo"]  # noqa: E731
    # Seeds differ: the interval over training seeds is wide, the one over episodes narrow.
    assert width(spread, "seeds") > 0.8 and width(spread, "episodes") < 0.02
    assert spread.seeds_lo < 1.6 and spread.seeds_hi > 2.4
    # Seeds agree: both intervals reflect only episode noise and are of one size.
    assert 0.5 < width(agree, "seeds") / width(agree, "episodes") < 2
    assert width(spread, "seeds") > 4 * width(agree, "seeds")
    for r in (spread, agree):
        assert r.seeds_lo <= r.iqm_over_seeds <= r.seeds_hi
        assert r.episodes_lo <= r.iqm_pooled <= r.episodes_hi
    # Deterministic: the bootstrap seed is fixed.
    assert two_level_intervals(data).equals(two_level_intervals(data))


def test_one_seed_has_no_interval_across_seeds_and_bad_input_is_named():
    table = two_level_intervals({"ppo": {0: [1.0, 2.0, 3.0, np.nan]}})
    row = table.iloc[0]
    assert row.n_seeds == 1 and row.n_episodes == 3 and np.isnan(row.seeds_lo)
    assert row.episodes_lo <= 2.0 <= row.episodes_hi
    with pytest.raises(ValueError, match="empty"):
        two_level_intervals({})
    with pytest.raises(ValueError, match="'sac', training seed 3: no episodes"):
        two_level_intervals({"sac": {3: [np.nan]}})


def test_benchmark_rows_are_grouped_by_the_sweep_name_stem():
    rows = []
    for policy in ("ppo_train_s0", "ppo_train_s1", "agents/trained/sac_train_s2", "sac_train_s4",
                   "td3_train_s0", "ndi-hybrid"):  # fmt: skip
        for seed in range(3):
            rows.append(("pitch-hybrid", policy, seed, "theta", "iae", float(seed + len(policy))))
            rows.append(("pitch-hybrid", policy, seed, "theta", "overshoot", 99.0))
            rows.append(("heldout", policy, seed, "theta", "iae", 99.0))
    df = pd.DataFrame(rows, columns=["scenario", "policy", "seed", "channel", "metric", "value"])
    groups = by_training_seed(df, "pitch-hybrid")
    assert sorted(groups) == ["ppo_train", "sac_train"]  # td3 has one seed, ndi-hybrid none
    assert sorted(groups["sac_train"]) == [2, 4]
    assert list(groups["ppo_train"][1]) == [12.0, 13.0, 14.0]
    text = markdown(two_level_intervals(groups))
    assert text.count("\n") == 3 and "| ppo_train | 2 | 6 |" in text


def test_three_training_seeds_give_their_range_not_a_confidence_interval():
    data = {"ppo": {0: [1.0, 1.1, 0.9], 1: [2.0, 2.2, 1.8], 2: [3.0, 3.3, 2.7]}}
    row = two_level_intervals(data).iloc[0]
    assert row.seeds_interval == "range"
    assert (row.seeds_lo, row.seeds_hi) == (1.0, 3.0)  # the smallest and largest seed medians
    assert "[range 1, 3]" in markdown(two_level_intervals(data))
    five = {"ppo": {s: [float(s)] for s in range(5)}}
    assert two_level_intervals(five).iloc[0].seeds_interval == "95 % CI"
