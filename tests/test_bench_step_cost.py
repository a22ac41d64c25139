"""hfv-bench cost: the breakdown of the compiled step runs and its ablations still apply.

What the figures say is printed by the command, not asserted here (timing is not a test)."""

import json

import numpy as np
import pytest

from benchmarks import step_cost
from benchmarks.cli import main


def test_every_ablation_still_cuts_something_from_the_compiled_pass():
    import inspect

    from hfv_gym import step

    source = inspect.getsource(step)
    for _, cut in step_cost.ABLATIONS:
        assert step_cost._ablated_source(source, cut) != source
    with pytest.raises(ValueError, match="ABLATIONS"):
        step_cost._ablated_source(source, "no_such_line(")


def test_cost_figures_name_every_part_for_each_n_and_thread_count():
    records = step_cost.cost_figures(ns=(16,), threads=(1,), rounds=1, steps=20)
    names = [r["figure"].split(", N = ")[0] for r in records]
    assert names[:5] == ["episodes ended", "the whole step", "of which the compiled pass",
                         "of which starting episodes", "of which the rest (Python)"]  # fmt: skip
    assert "a pass that only moves the step's bytes" in names
    assert sum("without" in name for name in names) == len(step_cost.ABLATIONS)
    assert all(np.isfinite(r["ours"]) and r["ours"] >= 0 for r in records)  # 0: no refill due
    assert records[1]["ours"] > 0
    assert records[0]["unit"] == "per 1000 env-steps"
    assert all(r["unit"] == "ns/env-step" for r in records[1:])
    assert all(r["goal"] == "report" for r in records)


def test_cost_command_writes_json_and_rejects_bad_counts(tmp_path, capsys):
    out = tmp_path / "cost.json"
    assert main(["cost", "--num-envs", "8", "--threads", "1", "--rounds", "1",
                 "--json", str(out)]) == 0  # fmt: skip
    payload = json.loads(out.read_text())
    assert payload["commit"] and len(payload["records"]) == 10
    assert main(["cost", "--num-envs", "0"]) == 2
    assert "--num-envs must be >= 1, got 0" in capsys.readouterr().err


def test_cost_splits_another_scenario_and_refuses_an_unknown_one(capsys):
    records = step_cost.cost_figures(ns=(16,), threads=(1,), rounds=1, steps=20,
                                     scenario="pitch-actuated")  # fmt: skip
    assert all("(pitch-actuated)" in r["figure"] for r in records)
    assert main(["cost", "--num-envs", "8", "--scenario", "nope"]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err
