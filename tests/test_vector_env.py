"""API layer: the native vector environment: make_vec, autoreset, the SB3 adapter."""

import copy
import dataclasses
import pickle
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import hfv_gym
from hfv_gym.scenarios import SCENARIOS, Range
from hfv_gym.vector_env import HFVVectorEnv


def test_make_vec_gives_the_native_vector_env():
    venv = gym.make_vec(hfv_gym.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, HFVVectorEnv)
    assert venv.unwrapped.max_episode_steps == 2000
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 18) and obs.dtype == np.float32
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
    assert obs.shape == (2, 18)
    done_seen = False
    for _ in range(300):
        obs, reward, dones, infos = venv.step(np.ones((2, 1), dtype=np.float32))
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            assert "terminal_observation" in infos[i] and "episode" in infos[i]
            done_seen = True
            break
    assert done_seen


# -- a scenario's duration, copies, and the SB3 adapter's indices --------------------------------

SHORT = dataclasses.replace(SCENARIOS["pitch-hybrid"], name="short", duration=1.5)
#: Loose limits: with zero elevator the vehicle drifts past 30 deg before 1.5 s.
LOOSE = {"alpha_limit_deg": 170.0, "theta_limit_deg": 170.0}


def hold_still(obs):
    return np.zeros(obs.shape[:-1] + (1,), dtype=np.float32)


def steps_until_truncated(env, policy=hold_still, limit=3000):
    """Step ``env`` (single or vector) with ``policy`` of the observations: the step count at
    which it first reports an end, and whether that was a truncation only."""
    obs, _ = env.reset(seed=0)
    for k in range(1, limit):
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        if np.any(terminated) or np.any(truncated):
            return k, bool(np.all(truncated) and not np.any(terminated))
    return None, False


def test_gym_make_truncates_at_a_custom_scenarios_duration():
    env = gym.make(hfv_gym.ENV_ID, scenario=SHORT, **LOOSE)
    assert steps_until_truncated(env) == (150, True)


@pytest.mark.parametrize("mode", ["sync", "async", "vector_entry_point"])
def test_make_vec_truncates_at_a_custom_scenarios_duration(mode):
    venv = gym.make_vec(hfv_gym.ENV_ID, num_envs=2, vectorization_mode=mode, scenario=SHORT,
                        **LOOSE)  # fmt: skip
    try:
        assert steps_until_truncated(venv) == (150, True)
    finally:
        venv.close()


def test_the_vector_env_truncates_at_a_custom_scenarios_duration():
    venv = HFVVectorEnv(num_envs=2, scenario=SHORT, **LOOSE)
    assert venv.max_episode_steps == 150
    assert steps_until_truncated(venv) == (150, True)


LONG = dataclasses.replace(SCENARIOS["pitch-hybrid"], name="long", duration=25.0)


def pitch_feedback(obs):
    """Proportional-derivative feedback on theta's error (observation degrees), as actions."""
    return np.clip(0.1 * (2.0 * obs[..., 8:9] + 0.5 * obs[..., 1:2]), -1, 1).astype(np.float32)


@pytest.mark.parametrize("mode", [None, "sync", "vector_entry_point"])
def test_a_duration_past_the_papers_20_s_is_not_cut_at_2000_steps(mode):
    if mode is None:
        env = gym.make(hfv_gym.ENV_ID, scenario=LONG)
    else:
        env = gym.make_vec(hfv_gym.ENV_ID, num_envs=2, vectorization_mode=mode, scenario=LONG)
    assert steps_until_truncated(env, pitch_feedback) == (2500, True)


def continue_alike(original, copy, n_steps, n):
    """Step both with the same random actions and assert identical bits at every step."""
    actions = np.random.default_rng(1).uniform(-0.3, 0.3, (n_steps, n, 1))
    for a in actions.astype(np.float32):
        out_a, out_b = original.step(a), copy.step(a)
        for x, y in zip(out_a[:4], out_b[:4]):
            np.testing.assert_array_equal(x, y)
        info_a, info_b = out_a[-1], out_b[-1]
        for name in ("state", "t", "dS", "reference") if isinstance(info_a, dict) else ():
            np.testing.assert_array_equal(info_a[name], info_b[name])


#: A morph at 0.5 s and a 1.5 s episode: the copies continue through a morph and an autoreset.
MORPHING = dataclasses.replace(SHORT, morph_time=Range.fixed(0.5))


@pytest.mark.parametrize("copier", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy],
                         ids=["pickle", "deepcopy"])  # fmt: skip
def test_a_copied_vector_env_continues_bit_identically(copier):
    venv = HFVVectorEnv(num_envs=3, scenario=MORPHING, autoreset_mode="same_step", **LOOSE)
    venv.reset(seed=7)
    for _ in range(45):
        venv.step(np.full((3, 1), 0.1, dtype=np.float32))
    twin = copier(venv)
    assert twin._pool.base is twin._pool_records  # the view is rebuilt on the copy's own array
    continue_alike(venv, twin, 200, 3)


@pytest.mark.parametrize("copier", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy],
                         ids=["pickle", "deepcopy"])  # fmt: skip
def test_a_copied_sb3_vec_env_continues_bit_identically(copier):
    pytest.importorskip("stable_baselines3")
    from hfv_gym.sb3 import HFVSB3VecEnv

    venv = HFVSB3VecEnv(num_envs=2, scenario=MORPHING, **LOOSE)
    venv.seed(3)
    venv.reset()
    for _ in range(45):
        venv.step(np.full((2, 1), -0.1, dtype=np.float32))
    twin = copier(venv)
    actions = np.random.default_rng(2).uniform(-0.3, 0.3, (200, 2, 1)).astype(np.float32)
    for a in actions:
        (obs_a, r_a, d_a, infos_a), (obs_b, r_b, d_b, infos_b) = venv.step(a), twin.step(a)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(r_a, r_b)
        np.testing.assert_array_equal(d_a, d_b)
        for i_a, i_b in zip(infos_a, infos_b):
            assert i_a.keys() == i_b.keys()
            for key in i_a:
                np.testing.assert_array_equal(i_a[key], i_b[key])


def test_the_sb3_adapter_honours_indices_or_says_why_not():
    pytest.importorskip("stable_baselines3")
    from hfv_gym.sb3 import HFVSB3VecEnv

    venv = HFVSB3VecEnv(num_envs=3, scenario="pitch-hybrid")
    assert venv.get_attr("max_episode_steps", indices=[0, 2]) == [2000, 2000]
    assert venv.get_attr("num_envs", indices=1) == [3]
    assert venv.get_attr("num_envs") == [3, 3, 3]
    for bad in (3, [0, -1], [True], ["0"]):
        with pytest.raises(ValueError, match="indices|index"):
            venv.get_attr("num_envs", indices=bad)
    with pytest.raises(ValueError, match="index 5 out of range"):
        venv.env_method("design_model", indices=[0, 5])
    with pytest.raises(ValueError, match=r"set_attr\('info_keys', indices=\[1\]\) cannot be"):
        venv.set_attr("info_keys", (), indices=[1])
    venv.set_attr("max_episode_steps", 2000, indices=[2, 0, 1])  # all of them: honoured
    design = venv.env_method("design_model", indices=[1])
    assert len(design) == 1 and design[0] == venv.design_model()
    with pytest.raises(ValueError, match=r"env_method\('reset', indices=\[0\]\) cannot be"):
        venv.env_method("reset", indices=[0])
    assert len(venv.env_method("reset", seed=0)) == 3  # every sub-environment: one batched call


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True, 2**63 - 1])
def test_the_sb3_adapter_refuses_a_bad_seed_by_value(seed):
    pytest.importorskip("stable_baselines3")
    from hfv_gym.sb3 import HFVSB3VecEnv

    venv = HFVSB3VecEnv(num_envs=2, scenario="pitch-hybrid")
    with pytest.raises(
        ValueError, match=re.escape(repr(seed)) if seed != 2**63 - 1 else "num_envs"
    ):
        venv.seed(seed)
    assert venv.seed(5) == [5, 6]


def test_the_sb3_adapter_refuses_reset_options_that_differ_per_environment():
    pytest.importorskip("stable_baselines3")
    from hfv_gym.sb3 import HFVSB3VecEnv

    venv = HFVSB3VecEnv(num_envs=2, scenario="pitch-hybrid")
    venv.set_options([{"draws": None}, {}])
    with pytest.raises(ValueError, match="same for every sub-environment"):
        venv.reset()
