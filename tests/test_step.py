"""The compiled step (hfv_gym.step) against the test oracle written out on floats (oracle.py),
and the vector environment's own machinery: the episode pool, resets, threads, streams."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from conftest import stabilising_action
from oracle import OracleEnv, OracleVector

from hfv_gym import step, streams
from hfv_gym.env import HFVEnv
from hfv_gym.layouts import ALL, COUNTERS, EPISODE, INFO, OBSERVATION
from hfv_gym.observation import OBSERVATION_LABELS
from hfv_gym.vector_env import HFVVectorEnv

#: The oracle sums the reward's terms in another grouping: rewards agree to round-off.
REWARD_ROUND_OFF = 1e-15


@pytest.mark.parametrize("scenario", ["paper-hybrid", "train", "heldout", "pitch-hybrid"])
def test_single_env_matches_the_oracle(scenario):
    """Across the morph, loss of control and a second episode: observations and true states bit
    for bit, rewards to round-off. Each side closes the loop on its own observations."""
    env, oracle = HFVEnv(scenario=scenario), OracleEnv(scenario=scenario)
    obs, info = env.reset(seed=11)
    obs_o, info_o = oracle.reset(seed=11)
    rng = np.random.default_rng(0)
    episodes = 0
    for k in range(2300):
        assert np.array_equal(obs, obs_o), k
        assert np.array_equal(info["state"], info_o["state"]) and info["dS"] == info_o["dS"]
        a = stabilising_action(obs)[0] if k % 5 else rng.uniform(-1, 1, 1).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(a)
        obs_o, reward_o, terminated_o, _, info_o = oracle.step(a)
        assert abs(reward - reward_o) <= REWARD_ROUND_OFF and terminated == terminated_o
        if terminated or truncated:
            assert truncated == (oracle._k >= 2000)
            obs, info = env.reset()
            obs_o, info_o = oracle.reset()
            episodes += 1
    assert episodes >= 1


@pytest.mark.parametrize("scenario", ["paper-hybrid", "train", "heldout"])
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_vector_env_matches_the_oracle(scenario, mode):
    """Same seeds, each side on its own observations, across the morph and autoresets
    (max_episode_steps forces several)."""
    n, steps, limit = 6, 1300, 400
    venv = HFVVectorEnv(num_envs=n, scenario=scenario, max_episode_steps=limit,
                        autoreset_mode=mode)  # fmt: skip
    oracle = OracleVector(n, scenario, limit, same_step=mode == "same_step")
    obs, _ = venv.reset(seed=5)
    obs_o, _ = oracle.reset(seed=5)
    for _ in range(steps):
        assert np.array_equal(obs, obs_o)
        obs, reward, terminated, truncated, info = venv.step(stabilising_action(obs))
        obs_o, reward_o, terminated_o, truncated_o, infos = oracle.step(stabilising_action(obs_o))
        np.testing.assert_allclose(reward, reward_o, rtol=0, atol=REWARD_ROUND_OFF)
        assert np.array_equal(terminated, terminated_o) and np.array_equal(truncated, truncated_o)
        assert np.array_equal(info["state"], np.array([i["state"] for i in infos]))
    assert venv._K[COUNTERS.at.episode].min() >= 2  # every sub-environment went through resets


def test_sub_env_i_equals_the_single_env_with_seed_s_plus_i():
    """Exactly, rewards included: both are the same compiled step."""
    n, seed = 3, 11
    venv = HFVVectorEnv(num_envs=n, scenario="train", max_episode_steps=900)
    singles = [HFVEnv(scenario="train") for _ in range(n)]
    obs_v, _ = venv.reset(seed=seed)
    obs_s = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    ended = [False] * n
    for _ in range(1100):
        assert np.array_equal(np.array(obs_s), obs_v)
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(stabilising_action(obs_v))
        for i, env in enumerate(singles):
            if ended[i]:
                obs_s[i], _ = env.reset()
                ended[i] = False
                continue
            obs_s[i], r, term, _, info = env.step(stabilising_action(obs_s[i])[0])
            assert rew_v[i] == r and bool(term_v[i]) == term
            assert np.array_equal(info_v["state"][i], info["state"])
            ended[i] = term or bool(trunc_v[i])


def _same_draws(a, b) -> bool:
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name))
               for f in dataclasses.fields(a))  # fmt: skip


def _assert_steps_agree(oracle, env, rng, steps):
    """Step both with the same random actions: rewards to round-off, the rest exactly (the
    commands and hidden truth come from the pool's record of the running episode)."""
    n = env.num_envs
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        _, r0, t0, _, infos = oracle.step(a)
        _, r1, t1, _, i1 = env.step(a)
        assert np.array_equal(t0, t1)
        np.testing.assert_allclose(r1, r0, rtol=0, atol=REWARD_ROUND_OFF)
        for key in ("reference", "inertia", "d_mu", "state"):
            assert np.array_equal(i1[key], np.array([i[key] for i in infos])), key


@pytest.mark.parametrize("scenario", ["paper-hybrid", "train"])
def test_random_actions_crash_and_refill_the_episode_pool(scenario):
    """Random actions crash episodes every few dozen steps: the pool, full from the reset on
    (the running episode and PREFETCH_DEPTH after it), is refilled in batches and every episode
    still comes from its own (seed, episode) stream."""
    n = 16
    env = HFVVectorEnv(num_envs=n, scenario=scenario)
    oracle = OracleVector(n, scenario, env.max_episode_steps)
    rng = np.random.default_rng(1)
    env.reset(seed=3), oracle.reset(seed=3)
    episodes = env._K[COUNTERS.at.episode]
    assert np.array_equal(env._K[COUNTERS.at.built], episodes + env.PREFETCH_DEPTH)
    _assert_steps_agree(oracle, env, rng, 600)
    assert episodes.min() >= env.PREFETCH_DEPTH + 1  # the pool ran dry and was refilled


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_every_kind_of_reset_agrees_with_the_oracle(mode):
    """Full seeds, no seed, a partial seed list, forced draws (with a partial seed list), and
    resets that fail on bad input, which change nothing."""
    n, scenario = 5, "train"
    env = HFVVectorEnv(num_envs=n, scenario=scenario, max_episode_steps=60, autoreset_mode=mode)
    oracle = OracleVector(n, scenario, 60, same_step=mode == "same_step")
    donor = HFVVectorEnv(num_envs=n, scenario=scenario)
    donor.reset(seed=99)
    rng = np.random.default_rng(2)
    resets = [
        {"seed": 2},
        {},
        {"seed": [None, 7, None, 8, None]},
        {"seed": [None, None, 3, None, None], "options": {"draws": donor.draws}},
        {"options": {"draws": donor.draws}},
    ]
    for kwargs in resets:
        env.reset(**kwargs)
        oracle.reset(**kwargs)
        _assert_steps_agree(oracle, env, rng, 150)
        before = (env.draws, env._K.copy())
        with pytest.raises(ValueError, match="draws"):
            env.reset(options={"draws": []})
        with pytest.raises(ValueError, match="'x'"):
            env.reset(seed=[1, 2, "x", 4, 5])
        assert _same_draws(before[0], env.draws) and np.array_equal(before[1], env._K)
        _assert_steps_agree(oracle, env, rng, 30)


def test_bad_actions_raise_and_leave_the_state_alone():
    env = HFVVectorEnv(num_envs=3)
    env.reset(seed=0)
    before = env._S.copy()
    with pytest.raises(ValueError, match=r"finite.*inf.*index 1"):
        env.step(np.array([[0.0], [np.inf], [0.0]], dtype=np.float32))
    assert np.array_equal(before, env._S)
    for bad in (np.zeros((3, 2)), np.zeros((4, 1)), np.zeros((1, 3)), np.zeros((3, 1, 1)),
                [["a"], ["b"], ["c"]]):  # fmt: skip
        with pytest.raises(ValueError, match="action"):
            env.step(bad)


def test_random_streams_are_bit_identical_to_hfv_gym_streams():
    keys, episodes = np.array([0, 7, 2**40 + 3]), np.array([0, 5, 123])
    expected = streams.noise_keys(keys, episodes)
    got = [step.noise_key(int(k), int(e)) for k, e in zip(keys, episodes)]
    assert [int(v) for v in got] == [int(v) for v in expected]
    many_keys, many_episodes = np.arange(3000) * 977 + 2**40, np.arange(3000) % 13
    expected_uniforms = streams.uniforms(many_keys, many_episodes, 11)
    for threads in (1, step.nb.config.NUMBA_NUM_THREADS):  # 3000 draws: threaded if > 1
        assert np.array_equal(step.uniforms(many_keys, many_episodes, 11, threads),
                              expected_uniforms)  # fmt: skip
    steps = np.array([0, 1, 17, 1999])
    for key in expected:
        ref = streams.normals(np.full(len(steps), key, dtype=np.uint64), steps)
        for j, k in enumerate(steps):
            h_step = np.uint64(step._mix(np.uint64(key) ^ (np.uint64(k) + step._GOLDEN)))
            assert [step._normal(h_step, ch) for ch in range(3)] == ref[j].tolist()


@pytest.mark.parametrize("n, steps", [(64, 300), (1200, 120)])  # 1200: threaded refills too
def test_threaded_step_gives_the_serial_results(n, steps):
    """Each environment's update touches only its own record: the thread count cannot matter."""
    envs = [HFVVectorEnv(num_envs=n, scenario="train", num_threads=t) for t in (1, 2)]
    rng = np.random.default_rng(2)
    for e in envs:
        e.reset(seed=9)
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) = (e.step(a) for e in envs)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(t1, t2) and np.array_equal(u1, u2)
        assert np.array_equal(i1["state"], i2["state"])


def test_threads_by_default_only_for_large_batches(numba_threads):
    large = HFVVectorEnv.THREADS_FROM_NUM_ENVS
    assert HFVVectorEnv(num_envs=large - 1).num_threads == 1
    assert HFVVectorEnv(num_envs=large).num_threads == numba_threads
    assert HFVVectorEnv(num_envs=large, num_threads=1).num_threads == 1
    # A one-thread environment leaves numba's thread count (the user's) as it found it.
    step.nb.set_num_threads(numba_threads)
    env = HFVVectorEnv(num_envs=large, num_threads=1)
    env.reset(seed=0)
    for _ in range(100):
        env.step(np.zeros((large, 1), dtype=np.float32))
    assert step.nb.get_num_threads() == numba_threads


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_num_threads_is_validated(bad):
    with pytest.raises(ValueError, match="num_threads"):
        HFVVectorEnv(num_envs=2, num_threads=bad)


def test_layouts_are_declared_once_and_the_observation_labels_come_from_them():
    assert OBSERVATION_LABELS == OBSERVATION.names and OBSERVATION.size == 18
    assert EPISODE.slice("phi") == slice(0, 30) and INFO.slice("state") == slice(1, 4)
    for layout in ALL:
        starts = [getattr(layout.at, name) for name in layout.names]
        widths = [layout.widths[name] for name in layout.names]
        assert starts == list(np.cumsum([0, *widths[:-1]])) and layout.size == sum(widths)


def test_import_hfv_gym_imports_neither_numba_torch_nor_rerun():
    code = ("import hfv_gym, sys; bad = {'numba', 'torch', 'rerun'} & set(sys.modules); "
            "assert not bad, bad")  # fmt: skip
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
