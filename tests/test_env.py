"""API layer: Gymnasium and stable-baselines3 checks, seeding, bad input, hidden truth."""

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import stabilising_action
from gymnasium.utils.env_checker import check_env

import hfv_gym
from hfv_gym import SCENARIOS

ALL_SCENARIOS = sorted(SCENARIOS)


def _make(scenario="paper-hybrid", **kwargs):
    return gym.make(hfv_gym.ENV_ID, scenario=scenario, **kwargs)


@pytest.mark.parametrize("scenario", ALL_SCENARIOS)
def test_gymnasium_check_env(scenario):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(_make(scenario).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("scenario", ALL_SCENARIOS)
def test_stable_baselines3_check_env(scenario):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(_make(scenario), warn=True)


def _rollout(env, seed, steps=300):
    obs, info = env.reset(seed=seed)
    trace = [obs]
    rng = np.random.default_rng(123)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-0.2, 0.2, 1).astype(np.float32)
        )
        trace.append(np.append(obs, reward))
        if terminated or truncated:
            break
    return trace


@pytest.mark.parametrize("scenario", ["paper-hybrid", "train", "heldout"])
def test_same_seed_same_episode(scenario):
    a, b = _rollout(_make(scenario), 5), _rollout(_make(scenario), 5)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = _rollout(_make(scenario), 6)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c))


def test_episode_k_does_not_depend_on_earlier_episodes():
    """Episode 2 after seed s is the same whether episode 1 was long or short."""
    env = _make("train").unwrapped
    env.reset(seed=3)
    env.reset()
    draw_direct = env.draw
    env.reset(seed=3)
    for _ in range(50):
        if env.step(np.array([1.0], dtype=np.float32))[2]:
            break
    env.reset()
    assert env.draw == draw_direct


def test_time_limit_is_truncation_not_termination():
    env = _make("pitch-nominal")
    obs, _ = env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(stabilising_action(obs)[0])
        steps += 1
    assert truncated and not terminated and steps == 2000


def test_loss_of_control_terminates():
    env = _make("paper-nominal")
    env.reset(seed=0)
    for _ in range(2000):
        _, _, terminated, truncated, info = env.step(np.array([1.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and not truncated
    limit = np.deg2rad(30.0)
    assert abs(info["state"][0]) > limit or abs(info["state"][2]) > limit


def test_observation_layout_and_units():
    env = _make("paper-hybrid")
    obs, info = env.reset(seed=1)
    assert obs.shape == (len(hfv_gym.OBSERVATION_LABELS),) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[3:6], [4.0, 0.0, 3.27], rtol=1e-6)  # references, deg
    obs, _, _, _, info = env.step(np.array([0.3], dtype=np.float32))
    m = env.unwrapped.design_model().decode(obs)
    np.testing.assert_allclose(m.x, info["state"], rtol=1e-6, atol=1e-9)
    assert m.elevator_prev == pytest.approx(info["elevator"], rel=1e-6)
    assert info["elevator"] == pytest.approx(0.3 * np.deg2rad(10.0))


def test_hidden_truth_is_in_info_not_in_observation():
    env = _make("paper-hybrid").unwrapped
    obs, info = env.reset(seed=0)
    for key in ("inertia", "d_mu", "disturbance", "dS", "state", "t"):
        assert key in info
    design = env.design_model()
    assert design.params.Iy0 == hfv_gym.PRESETS["table2"].Iy0
    assert not any(f.name in ("inertia", "d_mu", "draw") for f in dataclasses.fields(design))


def test_pitch_task_masks_untracked_errors():
    env = _make("pitch-hybrid")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[14:17], [0, 0, 1])
    obs, *_ = env.step(np.array([0.5], dtype=np.float32))
    assert obs[6] == 0 and obs[7] == 0 and obs[8] != 0


def test_rate_limit_bounds_the_deflection_change():
    env = _make("pitch-nominal", elevator_rate_limit_deg=50.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert info["elevator"] == pytest.approx(np.deg2rad(50.0) * 0.01)


@pytest.mark.parametrize(
    "action", [np.array([np.nan]), np.array([np.inf]), np.array([0.1, 0.2]), np.zeros((1, 1)), "x"]
)
def test_bad_action_raises_naming_it(action):
    env = _make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(action)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"scenario": "nope"}, "valid scenarios"),
        ({"preset": "nope"}, "valid presets"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"elevator_limit_deg": 0.0}, "elevator_limit"),
        ({"sensor_noise": -1.0}, "sensor_noise"),
    ],
)
def test_bad_construction_fails_clearly(kwargs, match):
    with pytest.raises(ValueError, match=match):
        hfv_gym.env.HFVEnv(**kwargs)


def test_bad_draws_fail_clearly():
    env = hfv_gym.env.HFVEnv("paper-hybrid")
    draw = SCENARIOS["paper-hybrid"].sample(np.random.default_rng(0))
    with pytest.raises(ValueError, match="inertia"):
        env.reset(options={"draw": dataclasses.replace(draw, inertia=-1.0)})
    with pytest.raises(ValueError, match="dS_max"):
        env.reset(options={"draw": dataclasses.replace(draw, morph_amplitude=4.0)})
    with pytest.raises(ValueError, match="inertia"):
        dataclasses.replace(SCENARIOS["train"], inertia_offset=0.9)


def test_dt_is_configurable():
    env = _make("pitch-nominal", dt=0.02, max_episode_steps=1000)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0], dtype=np.float32))
    assert info["t"] == pytest.approx(0.02)
