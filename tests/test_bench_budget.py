"""The equal-budget study: curves rebuilt from the runs' records, and the verdict's logic."""

import numpy as np
import pandas as pd
import pytest

from benchmarks import budget, tune


def test_best_so_far_keeps_the_first_of_equals():
    rows = [{"v": "1"}, {"v": "3"}, {"v": "2"}, {"v": "3"}, {"v": "4"}]
    assert budget._best_so_far(rows, "v") == [0, 1, 1, 1, 4]


def test_a_tuning_curve_rebuilds_the_gains_the_tuner_held(tmp_path):
    run = tmp_path / "tune"
    result = tune.tune("lqr-integral", "train", 8, 2, 0, run, log=lambda *_: None)
    points = budget.tuning_curve(run, "lqr-integral", "pitch-hybrid")
    curve = (run / "curve.csv").read_text().splitlines()
    assert points[-1]["cpu_seconds"] == pytest.approx(float(curve[-1].split(",")[2]))
    assert all(a["cpu_seconds"] < b["cpu_seconds"] for a, b in zip(points, points[1:]))
    # The last point is the shipped result evaluated the same way.
    from baselines import make_controller
    from baselines.tuning import with_knobs
    from hfv_gym.vector_env import HFVVectorEnv

    design = HFVVectorEnv(num_envs=1, scenario="pitch-hybrid").design_model()
    policy = make_controller("lqr-integral", design,
                             gains=with_knobs("lqr-integral", design, result["knobs"]))
    assert points[-1]["theta_iae_median"] == budget._evaluate(policy, "pitch-hybrid")[
        "theta_iae_median"]


@pytest.mark.slow
def test_an_agent_curve_follows_the_model_selection(tmp_path):
    from agents_support import small_config

    from agents.train import train

    run = train(small_config(tmp_path, "ppo", timesteps=512, eval_freq=128))
    points = budget.agent_curve(run, "pitch-hybrid")
    rows = (run / "eval_curve.csv").read_text().splitlines()[1:]
    assert [p["env_steps"] for p in points] == [int(r.split(",")[0]) for r in rows]
    assert all(p["lost"] in range(budget.CURVE_EPISODES + 1) for p in points)


def test_a_curve_without_knob_columns_is_refused_by_name(tmp_path):
    (tmp_path / "curve.csv").write_text(",".join(tune.CURVE_FIELDS) + "\n1,2,3,4,5,0,0.1,0.1\n")
    with pytest.raises(ValueError, match="no knob columns"):
        budget.tuning_curve(tmp_path, "lqr-integral", "pitch-hybrid")
    with pytest.raises(ValueError, match="does not exist"):
        budget.tuning_curve(tmp_path / "absent", "lqr-integral", "pitch-hybrid")


def _metrics(iae: dict[str, list[float]], scenarios) -> pd.DataFrame:
    rows = []
    for scenario in scenarios:
        for policy, values in iae.items():
            for seed, v in enumerate(values):
                rows.append((scenario, policy, seed, "theta", "iae", v))
                rows.append((scenario, policy, seed, "episode", "loss_of_control",
                             float(not np.isfinite(v))))  # fmt: skip
    return pd.DataFrame(rows, columns=["scenario", "policy", "seed", "channel", "metric", "value"])


@pytest.mark.parametrize("learned_offset, says", [
    (-0.5, "**learned wins**"), (+0.5, "**classical wins**"), (0.0, "**No winner**"),
])  # fmt: skip
def test_the_verdict_names_the_winner_only_when_the_paired_interval_excludes_zero(
        tmp_path, monkeypatch, learned_offset, says):  # fmt: skip
    monkeypatch.setattr(budget, "_budget_used", lambda track, method: 900.0)
    rng = np.random.default_rng(0)
    base = 2.0 + rng.random(40)
    iae = {}
    for track in budget.TRACKS:
        for method, policy in budget.policies(track).items():
            offset = learned_offset if method in budget.LEARNED else 0.0
            extra = 0.0 if method in ("repaired-hybrid-ndi", "sac") else 1.0  # the best of each
            iae[policy] = list(base + offset + extra + (0.01 * rng.standard_normal(40)
                                                        if learned_offset == 0 else 0))
    scenarios = [s for t in budget.TRACKS.values() for s in t.judged]
    _metrics(iae, scenarios).to_parquet(tmp_path / "metrics.parquet")
    text = budget.verdict(tmp_path)
    assert text.count(says) == len(scenarios)
    assert "`sac_budget`" in text and "`repaired-hybrid-ndi@tuned`" in text


def test_the_verdict_refuses_a_run_without_the_study_policies(tmp_path):
    _metrics({"lqr-integral@tuned": [1.0]}, ["pitch-hybrid"]).to_parquet(
        tmp_path / "metrics.parquet")
    with pytest.raises(ValueError, match="no pitch-hybrid episodes"):
        budget.verdict(tmp_path)


def test_the_other_methods_of_a_track_are_its_other_shipped_policies():
    ideal, actuated = budget.other_agents("ideal"), budget.other_agents("actuated")
    assert {"td3", "ppo-lstm", "ppo_train_s0"} <= set(ideal)
    assert {"ppo_actuated_s0", "sac_actuated"} <= set(actuated)
    study = {budget.agent_name(a, t) for a in budget.LEARNED for t in budget.TRACKS}
    assert not study & (set(ideal) | set(actuated))
    assert "sac_wc" not in ideal + actuated  # the winged cone's: not on these axes
    assert "ndi-hybrid" in budget.other_tunings("ideal")
    assert not set(budget.CLASSICAL) & set(budget.other_tunings("actuated"))


def test_an_agent_without_its_run_is_one_point_at_its_recorded_budget(tmp_path):
    import json

    from agents.registry import TRAINED_DIR

    meta = json.loads((TRAINED_DIR / "sac" / "metadata.json").read_text())
    source, points = budget.shipped_agent_curve(tmp_path, "sac", "pitch-hybrid")
    assert source == "shipped" and len(points) == 1
    assert points[0]["cpu_seconds"] == meta["cpu_seconds"]
    assert points[0]["env_steps"] == meta["timesteps"]


def test_an_agent_that_recorded_no_cpu_seconds_is_refused_by_name(tmp_path, monkeypatch):
    import json

    import agents.registry

    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "metadata.json").write_text(json.dumps(
        {"command": "hfv-train --algo ppo", "run_dir": "runs/old", "timesteps": 10}))
    monkeypatch.setattr(agents.registry, "TRAINED_DIR", tmp_path)
    with pytest.raises(ValueError, match="agent old recorded no CPU seconds.*hfv-train --algo"):
        budget.shipped_agent_curve(tmp_path, "old", "pitch-hybrid")
