"""The evaluator: common random numbers across policies, lockstep batches, policy lookup."""

import dataclasses
import json

import numpy as np
import pytest

from agents.manifest import write_manifest
from benchmarks.policies import make_policy, valid_names
from benchmarks.rollout import rollout, rollout_batch
from hfv_gym.core import design_model, make_config
from hfv_gym.scenarios import SCENARIOS

SHORT = dataclasses.replace(
    SCENARIOS["pitch-hybrid"],
    name="pitch-hybrid-short",
    duration=3.0,
    sensor_noise=SCENARIOS["train"].sensor_noise,
)
SEEDS = [3, 11, 42, 7]


def policy(name, scenario=SHORT):
    return make_policy(name, design_model(make_config(scenario)))


def test_every_policy_meets_the_same_draws():
    a = rollout(policy("repaired-hybrid-ndi"), SHORT, SEEDS)
    b = rollout(policy("ndi-nominal"), SHORT, SEEDS)
    for f in dataclasses.fields(a.draws):
        np.testing.assert_array_equal(
            getattr(a.draws, f.name), getattr(b.draws, f.name), err_msg=f.name
        )
    # the draws differ across seeds (so the comparison above is not vacuous) ...
    assert len(set(a.draws.inertia)) == len(SEEDS)
    assert len(set(a.draws.sensor_noise[:, 0])) == len(SEEDS)
    # ... and the recorded exogenous signals are the same, while the responses are not
    np.testing.assert_array_equal(a.disturbance, b.disturbance)
    np.testing.assert_array_equal(a.reference, b.reference)
    np.testing.assert_array_equal(a.dS, b.dS)
    assert not np.allclose(a.state, b.state)


def test_recorded_draws_are_the_episodes_own_even_after_an_autoreset():
    import gymnasium as gym

    import hfv_gym

    class Zero:  # open loop: every episode loses control early and the vector env autoresets
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 1), np.float32), None

    traj = rollout(Zero(), SHORT, SEEDS)
    assert traj.terminated.all()
    env = gym.make(hfv_gym.ENV_ID, scenario=SHORT)
    for i, seed in enumerate(SEEDS):
        env.reset(seed=seed)
        assert traj.draws.draw(i) == env.unwrapped.draw


def test_lockstep_batch_equals_separate_rollouts():
    other = dataclasses.replace(SCENARIOS["paper-hybrid"], name="paper-short", duration=2.0)
    jobs = [(SHORT, SEEDS), (other, [5, 6])]
    batch = rollout_batch(policy("repaired-hybrid-ndi"), jobs)
    for (scenario, seeds), traj in zip(jobs, batch):
        alone = rollout(policy("repaired-hybrid-ndi", scenario), scenario, seeds)
        assert traj.scenario == scenario.name and traj.state.shape == alone.state.shape
        for name in ("state", "elevator", "reward", "alive", "observation"):
            np.testing.assert_array_equal(getattr(traj, name), getattr(alone, name), err_msg=name)
        for name, value in alone.diagnostics.items():
            np.testing.assert_array_equal(traj.diagnostics[name], value, err_msg=name)


def test_unknown_policy_lists_the_valid_ones():
    with pytest.raises(ValueError, match="unknown policy 'nope'.*repaired-hybrid-ndi"):
        policy("nope")
    assert {"ndi-nominal", "repaired-hybrid-ndi", "lqr-integral", "pid-cascade"} <= set(
        valid_names()
    )


def test_an_agent_for_another_observation_space_is_refused(tmp_path):
    folder = tmp_path / "old-agent"
    folder.mkdir()
    (folder / "model.zip").write_bytes(b"not read: the labels are checked first")
    meta = {
        "algo": "ppo",
        "seed": 0,
        "normalize": None,
        "residual": None,
        "observation_labels": ["x", "y"],
        "observation_shape": [2],
    }
    (folder / "metadata.json").write_text(json.dumps(meta))
    write_manifest(folder)  # a well-formed agent, only for another observation space
    with pytest.raises(ValueError, match="another observation space"):
        policy(str(folder))


@pytest.mark.slow
def test_a_stable_baselines3_model_goes_through_the_same_evaluator():
    from stable_baselines3 import PPO

    from benchmarks.runner import evaluate
    from hfv_gym.sb3 import HFVSB3VecEnv

    venv = HFVSB3VecEnv(num_envs=2, scenario="train")
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, seed=0, device="cpu")
    traj = rollout(model, SHORT, SEEDS, policy_name="ppo-untrained", max_steps=50)
    assert traj.policy == "ppo-untrained" and traj.action.shape[1] == len(SEEDS)
    assert np.abs(traj.action).max() <= 1.0
    df = evaluate(model, SHORT, SEEDS, policy_name="ppo-untrained")
    assert set(df.seed) == set(SEEDS) and set(df.policy) == {"ppo-untrained"}
    assert {"iae", "loss_of_control", "control_effort"} <= set(df.metric)
