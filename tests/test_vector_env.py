"""API layer: the native vector environment: make_vec, autoreset, the SB3 adapter."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import hfv_gym
from hfv_gym.vector_env import HFVVectorEnv


def test_make_vec_gives_the_native_vector_env():
    venv = gym.make_vec(hfv_gym.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, HFVVectorEnv)
    assert venv.unwrapped.max_episode_steps == 2000
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 17) and obs.dtype == np.float32
    assert info["state"].shape == (3, 3)


def test_same_step_autoreset_reports_final_observation():
    venv = HFVVectorEnv(num_envs=2, scenario="paper-nominal", autoreset_mode="same_step")
    venv.reset(seed=0)
    for _ in range(500):
        obs, _, term, trunc, info = venv.step(np.ones((2, 1), dtype=np.float32))
        if (term | trunc).any():
            break
    assert term.any()
    assert "final_obs" in info and info["_final_obs"].any()
    i = int(np.flatnonzero(term)[0])
    assert np.abs(info["final_obs"][i, 0]) > 10  # the crashed state, deg
    assert obs[i, 13] == 0.0  # the new episode starts at trim


def test_vector_bad_actions_raise():
    venv = HFVVectorEnv(num_envs=2)
    venv.reset(seed=0)
    for bad in (np.array([[0.0], [np.nan]]), np.zeros((3, 1)), np.zeros((2, 2))):
        with pytest.raises(ValueError, match="action"):
            venv.step(bad)


def test_sb3_vec_env_adapter_runs_ppo_collection():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecMonitor

    from hfv_gym.sb3 import HFVSB3VecEnv

    venv = VecMonitor(HFVSB3VecEnv(num_envs=2, scenario="paper-nominal"))
    venv.seed(4)
    obs = venv.reset()
    assert obs.shape == (2, 17)
    done_seen = False
    for _ in range(300):
        obs, reward, dones, infos = venv.step(np.ones((2, 1), dtype=np.float32))
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            assert "terminal_observation" in infos[i] and "episode" in infos[i]
            done_seen = True
            break
    assert done_seen
