"""Smoke runs of every algorithm through train(), resuming a run, selecting on validation data."""

import json
import pickle

import numpy as np
import pytest
from agents_support import IntegralStandIn, small_config

import agents.envs
import agents.residual
from agents.train import train

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3", "ppo_lstm"])
def test_smoke_each_algorithm(tmp_path, algo):
    run_dir = train(small_config(tmp_path, algo, eval_freq=128))
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["algo"] == algo and meta["timesteps"] >= 256
    assert meta["commit"] and meta["wall_seconds"] > 0 and meta["cpu_seconds"] > 0
    best = meta["final_evaluation"]["best"]
    assert best["n_episodes"] == 2 and best["seeds"] == [20_000, 20_001]
    # A few hundred steps of training need not hold control: a lost episode scores inf.
    assert best["theta_iae_median"] > 0 and not np.isnan(best["theta_iae_median"])
    assert (run_dir / "best" / "best_model.zip").exists()
    assert (run_dir / "best" / "vecnormalize.pkl").exists()
    assert (run_dir / "eval_curve.csv").read_text().count("\n") >= 2  # header + evaluations
    assert any((run_dir / "tb").glob("attempt_01_from_0/events.out.tfevents.*"))
    assert meta["validation"] == {"scenario": "train", "plant": "linear",
                                  "seeds": [10_000, 10_001]}  # fmt: skip
    assert meta["plant"] == "linear" and meta["env_id"] == "hfv_gym/HFV-v1"


@pytest.mark.parametrize("controller", ["integral-stand-in", "repaired-hybrid-ndi"])
def test_smoke_residual(tmp_path, monkeypatch, controller):
    if controller == "integral-stand-in":
        monkeypatch.setattr(agents.envs, "make_controller", lambda name, design: IntegralStandIn())
        monkeypatch.setattr(
            agents.residual, "make_controller", lambda name, design: IntegralStandIn()
        )
    # The evaluations (2000-step episodes) dominate the time: one run evaluates during training.
    eval_freq = 128 if controller == "integral-stand-in" else 0
    run_dir = train(small_config(tmp_path, "ppo", residual=controller, eval_freq=eval_freq))
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["residual"] == controller and meta["residual_scale"] == 0.2
    assert run_dir.name == f"ppo-residual-{controller}_train_s0"
    # The residual around a stabilising controller keeps the step episodes alive.
    assert meta["final_evaluation"]["final"]["n_terminated"] == 0
    if eval_freq:
        assert meta["final_evaluation"]["best"]["n_terminated"] == 0


def _checkpoint(run_dir, steps, name):
    with open(run_dir / "checkpoints" / f"steps_{steps:012d}" / name, "rb") as f:
        return pickle.load(f)


def test_interrupted_sac_run_resumes_from_its_checkpoint(tmp_path, capsys):
    config = small_config(tmp_path, "sac", n_envs=1, timesteps=256)
    run_dir = train(config)
    # Checkpoints fall where a rollout starts, after the update: every transition is stored.
    assert _checkpoint(run_dir, 256, "replay_buffer.pkl").pos == 256
    saved = json.loads((run_dir / "checkpoints" / f"steps_{256:012d}" / "clock.json").read_text())
    capsys.readouterr()
    config.timesteps = 384
    train(config)
    assert "from the checkpoint at 256 steps" in capsys.readouterr().out
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["timesteps"] == 384
    # Restored, not restarted: the buffer and the normalization statistics hold all the steps.
    assert _checkpoint(run_dir, 384, "replay_buffer.pkl").pos == 384  # a restart: 128
    stats = _checkpoint(run_dir, 384, "vecnormalize.pkl")
    assert stats.obs_rms.count > 384  # a restart would have seen only the last 128 steps
    assert len(list((run_dir / "checkpoints").iterdir())) == 2  # keeps the last 2
    # The budget spent is the checkpoint's plus the resumed invocation's, in CPU as in wall time.
    assert meta["cpu_seconds"] > saved["cpu_seconds"] > 0
    assert meta["wall_seconds"] > saved["wall_seconds"] > 0


def test_resume_loads_the_checkpointed_model(tmp_path):
    from stable_baselines3 import PPO

    config = small_config(tmp_path, "ppo")
    run_dir = train(config)
    ckpt = PPO.load(run_dir / "checkpoints" / "steps_000000000256" / "model.zip", device="cpu")
    train(config)  # nothing left to learn: the final model is the checkpoint
    final = PPO.load(run_dir / "final_model.zip", device="cpu")
    for a, b in zip(ckpt.policy.parameters(), final.policy.parameters()):
        assert np.array_equal(a.detach().numpy(), b.detach().numpy())


def test_resume_refuses_other_settings(tmp_path):
    config = small_config(tmp_path, "ppo")
    train(config)
    config.residual_scale = 0.5
    with pytest.raises(ValueError, match="residual_scale"):
        train(config)


def test_selection_sees_only_the_validation_set(tmp_path, monkeypatch):
    import agents.evaluate
    import agents.train
    from agents.config import FINAL_EVAL_SEED, VALIDATION_SCENARIO, VALIDATION_SEEDS

    evaluated, eval_envs = [], []
    evaluate, make_env = agents.evaluate.evaluate, agents.train.make_env

    def recording_evaluate(policy, scenario, seeds, env_kwargs=None, **kwargs):
        evaluated.append((scenario, list(seeds)))
        return evaluate(policy, scenario, seeds, env_kwargs, **kwargs)

    def recording_make_env(n_envs, scenario, **kwargs):
        if kwargs.get("eval_seeds") is not None:
            eval_envs.append((scenario, kwargs["eval_seeds"], n_envs))
        return make_env(n_envs, scenario, **kwargs)

    monkeypatch.setattr(agents.evaluate, "evaluate", recording_evaluate)
    monkeypatch.setattr(agents.train, "make_env", recording_make_env)
    train(small_config(tmp_path, "ppo", eval_freq=128))
    assert eval_envs == [(VALIDATION_SCENARIO, VALIDATION_SEEDS[0], 2)]  # EvalCallback's returns
    selection = [(sc, seeds) for sc, seeds in evaluated if seeds[0] != FINAL_EVAL_SEED]
    assert len(selection) == 2  # the validations at 128 and 256 steps
    for scenario, seeds in selection:
        assert scenario == VALIDATION_SCENARIO and set(seeds) <= set(VALIDATION_SEEDS)


def test_a_cpu_budget_stops_the_run_and_each_validation_keeps_its_model(tmp_path, capsys):
    from agents.registry import load_run_policy

    config = small_config(tmp_path, "ppo", timesteps=10**6, eval_freq=128, cpu_budget=2.0)
    run_dir = train(config)
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert "CPU budget of 2 s spent" in capsys.readouterr().out
    assert meta["timesteps"] < 10**6 and meta["cpu_budget"] == 2.0
    # The run stops at the first step past the budget: over it by less than one validation.
    assert 2.0 <= meta["cpu_seconds"] < 2.0 + 5.0
    rows = (run_dir / "eval_curve.csv").read_text().splitlines()[1:]
    steps = sorted(int(r.split(",")[0]) for r in rows)
    kept = sorted(int(p.name.removeprefix("steps_")) for p in (run_dir / "validations").iterdir())
    assert kept == steps and steps
    # The model a validation evaluated is the model the selection kept, for the best row.
    best = max(rows, key=lambda r: float(r.split(",")[3])).split(",")
    obs = np.zeros((1, 18), dtype=np.float32)
    chosen = load_run_policy(run_dir, int(best[0]), config).predict(obs, deterministic=True)[0]
    shipped = load_run_policy(run_dir, "best", config).predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(chosen, shipped)
    # A rerun of a spent run trains no further.
    train(config)
    assert "has spent its CPU budget" in capsys.readouterr().out
