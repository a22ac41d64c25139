"""API layer: the native vector environment against the single one, autoreset, SB3 adapter."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import stabilising_action
from gymnasium.vector import AutoresetMode

import hfv_gym
from hfv_gym.backend import resolve as resolve_backend
from hfv_gym.env import HFVEnv
from hfv_gym.vector_env import HFVVectorEnv

_policy = stabilising_action


def test_make_vec_gives_the_native_vector_env():
    venv = gym.make_vec(hfv_gym.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, HFVVectorEnv)
    assert venv.unwrapped.max_episode_steps == 2000
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 17) and obs.dtype == np.float32
    assert info["state"].shape == (3, 3)


BACKENDS = ["numpy"] + (["numba"] if resolve_backend() == "numba" else [])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scenario", ["paper-hybrid", "train", "heldout"])
def test_sub_env_i_matches_single_env_with_seed_s_plus_i(scenario, backend):
    """Across a morph and an autoreset into a second episode, to 1e-12.

    Each side closes the loop on its own observations: with the open-loop unstable plant, feeding
    one side's actions to the other would amplify round-off (1e-16) by e^(2.4 t).
    """
    n, seed, steps = 3, 11, 1100
    venv = HFVVectorEnv(num_envs=n, scenario=scenario, max_episode_steps=900, backend=backend)
    obs_v, info_v = venv.reset(seed=seed)
    singles = [HFVEnv(scenario=scenario) for _ in range(n)]
    obs_s = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    need_reset = [False] * n
    for _ in range(steps):
        np.testing.assert_allclose(np.array(obs_s), obs_v, rtol=1e-6, atol=1e-6)
        action = _policy(obs_v)
        actions_s = [_policy(o) for o in obs_s]
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(action)
        for i, env in enumerate(singles):
            if need_reset[i]:  # Gymnasium next-step autoreset: this step only resets
                obs_s[i], _ = env.reset()
                need_reset[i] = False
                assert rew_v[i] == 0 and not term_v[i] and not trunc_v[i]
                np.testing.assert_allclose(info_v["state"][i], env.unwrapped._z[:3], atol=1e-12)
                continue
            o, r, term, _, info = env.step(actions_s[i][0])
            trunc = env._k >= 900
            obs_s[i] = o
            np.testing.assert_allclose(info_v["state"][i], info["state"], rtol=0, atol=1e-12)
            np.testing.assert_allclose(info_v["disturbance"][i], info["disturbance"], atol=1e-12)
            assert info_v["dS"][i] == pytest.approx(info["dS"], abs=1e-12)
            assert rew_v[i] == pytest.approx(r, abs=1e-6)
            assert bool(term_v[i]) == term and bool(trunc_v[i]) == trunc
            need_reset[i] = term or trunc
    assert venv._episodes.min() >= 1  # every sub-environment went into a second episode


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_step_autoreset_reports_final_observation(backend):
    venv = HFVVectorEnv(
        num_envs=2, scenario="paper-nominal", autoreset_mode="same_step", backend=backend
    )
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_vector_bad_actions_raise(backend):
    venv = HFVVectorEnv(num_envs=2, backend=backend)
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
