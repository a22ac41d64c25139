"""Cost of one control step: the records of baselines.perf.

Whether the targets are met is a figure printed by ``hfv-bench perf``, not a timed test: a test
that times code fails on a loaded machine and proves nothing on an idle one.
"""

from __future__ import annotations

import pytest

from baselines import CONTROLLERS
from baselines.perf import BATCHED_TARGET_US, SINGLE_TARGET_US, controller_latency_figures

KEYS = {"figure", "unit", "ours", "anchor_name", "anchor", "ratio", "goal"}


@pytest.fixture(scope="module")
def records():
    return controller_latency_figures(calls=20, repeats=1, warmup_steps=5, n_batch=64)


def test_one_single_and_one_batched_record_per_controller(records):
    assert len(records) == 2 * len(CONTROLLERS)
    for r in records:
        assert set(r) == KEYS
        assert r["anchor_name"] == "target" and r["goal"] == "<= 1.0"
        assert r["ratio"] == pytest.approx(r["ours"] / r["anchor"])
        assert r["unit"] in ("us", "us/env") and r["ours"] > 0
    assert {r["anchor"] for r in records} == {SINGLE_TARGET_US, BATCHED_TARGET_US}
