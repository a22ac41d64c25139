"""The headline table names its statistics: unpaired P(improvement) beside the paired win rate."""

import pandas as pd
import pytest

from benchmarks import report
from benchmarks.policies import REFERENCE_POLICY

THETA_IAE = {REFERENCE_POLICY: [1.0, 2.0, 3.0], "challenger": [1.5, 1.9, 2.9]}


def tidy() -> pd.DataFrame:
    rows = []
    for policy, iae in THETA_IAE.items():
        for seed, value in enumerate(iae):
            rows.append(("pitch-hybrid", policy, seed, "theta", "iae", value))
            for metric in ("overshoot", "settling_time_2pct", "settling_time_5pct"):
                rows.append(("pitch-hybrid", policy, seed, "theta", metric, 0.1))
            rows.append(("pitch-hybrid", policy, seed, "episode", "loss_of_control", 0.0))
    return pd.DataFrame(rows, columns=["scenario", "policy", "seed", "channel", "metric", "value"])


def test_headline_shows_unpaired_probability_and_paired_win_rate():
    df = tidy()
    table = report.headline_table(report.summary_table(df), report.paired_table(df))
    header = next(line for line in table.splitlines() if line.startswith("| policy"))
    assert "| P(improvement), unpaired (rliable) | paired win rate |" in header
    row = next(line for line in table.splitlines() if line.startswith("| challenger"))
    # unpaired: 5 of the 9 (challenger, reference) pairs are wins; paired: seeds 1 and 2 of 3
    assert row.endswith(f"| {5 / 9:.2f} | {2 / 3:.2f} |")


def test_paired_table_carries_both_statistics():
    paired = report.paired_table(tidy())
    row = paired[(paired.policy == "challenger") & (paired.metric == "iae")].iloc[0]
    assert row.p_improvement == pytest.approx(5 / 9)
    assert row.win_rate == pytest.approx(2 / 3)
