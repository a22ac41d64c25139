"""The residual wrapper and the deployable ResidualPolicy apply the same actions."""

import numpy as np
import pytest
from agents_support import IntegralStandIn
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from agents.policy import LearnedPolicy
from agents.residual import ResidualPolicy, ResidualVecEnv, combine, make_controller
from hfv_gym.sb3 import HFVSB3VecEnv


def test_combine_adds_scales_and_clips():
    out = combine(np.array([[0.5], [0.9], [-0.9]]), np.array([[1.0], [1.0], [-1.0]]), 0.2)
    assert out.dtype == np.float32
    assert np.allclose(out[:, 0], [0.7, 1.0, -1.0])


def _controller(name, design_model):
    if name == "integral-stand-in":
        return IntegralStandIn()
    return make_controller(name, design_model)


@pytest.mark.parametrize("controller", ["integral-stand-in", "repaired-hybrid-ndi"])
def test_wrapper_and_policy_apply_identical_actions(controller):
    raw = HFVSB3VecEnv(num_envs=3, scenario="train", max_episode_steps=60)
    design = raw.design_model()
    wrapped = ResidualVecEnv(raw, _controller(controller, design), scale=0.3)
    venv = VecNormalize(wrapped, norm_reward=False)
    model = PPO(
        "MlpPolicy", venv, n_steps=64, seed=1, device="cpu", policy_kwargs=dict(log_std_init=0.0)
    )
    # Larger output weights, so the residual is not negligible next to the controller.
    with np.errstate(all="ignore"):
        model.policy.action_net.weight.data *= 100.0
    venv.seed(5)
    obs = venv.reset()  # VecNormalize keeps learning: policy and step see the same statistics
    policy = ResidualPolicy(LearnedPolicy(model, venv), _controller(controller, design), scale=0.3)
    alone = _controller(controller, design)  # the controller without the residual, in step
    state, alone_state, start = None, None, np.ones(3, dtype=bool)
    n_resets, residual_size = 0, 0.0
    for _ in range(150):  # crosses two episode ends (max_episode_steps=60)
        raw_obs = venv.get_original_obs()
        expected, state = policy.predict(raw_obs, state=state, episode_start=start)
        agent_action, _ = model.predict(obs, deterministic=True)
        obs, _, dones, _ = venv.step(agent_action)
        assert np.array_equal(wrapped.last_applied, expected)
        u_c, alone_state = alone.predict(raw_obs, state=alone_state, episode_start=start)
        residual_size = max(residual_size, float(np.abs(expected - u_c).max()))
        start = dones
        n_resets += int(dones.sum())
    assert n_resets >= 6
    assert residual_size > 0.01


def test_policy_resets_controller_state_at_episode_start():
    policy = ResidualPolicy(_Zero(), IntegralStandIn(), scale=0.2)
    obs = np.zeros((2, 17), dtype=np.float32)
    obs[:, 8] = 1.0  # a standing theta error grows the integral
    state = None
    for _ in range(10):
        _, state = policy.predict(obs, state=state, episode_start=np.zeros(2, dtype=bool))
    _, state = policy.predict(obs, state=state, episode_start=np.array([True, False]))
    assert state[0][0] == pytest.approx(0.01) and state[0][1] == pytest.approx(0.11)


def test_scale_must_be_positive():
    with pytest.raises(ValueError, match="scale must be > 0"):
        ResidualPolicy(_Zero(), IntegralStandIn(), scale=0.0)


class _Zero:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(observation), 1), dtype=np.float32), None
