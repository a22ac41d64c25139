"""A learned policy refuses observations it cannot act on, naming the bad entry."""

import numpy as np
import pytest

import agents
from agents.policy import LearnedPolicy


class ZeroModel:
    """Stands in for a stable-baselines3 model: acts 0 on anything."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(np.atleast_2d(observation)), 1), np.float32), state


def test_a_nan_observation_names_its_index_and_label():
    obs = np.zeros((3, 17))
    obs[1, 8] = np.nan
    with pytest.raises(ValueError, match=r"observation entry \[1, 8\] \(e_theta\) is nan"):
        LearnedPolicy(ZeroModel(), label="zero").predict(obs)


def test_an_infinite_or_float32_overflowing_entry_is_refused():
    obs = np.zeros(17)
    obs[3] = 1e40  # finite in float64, infinite once cast for the network
    with pytest.raises(ValueError, match=r"entry \[3\] \(alpha_c\) is 1e\+40"):
        LearnedPolicy(ZeroModel()).predict(obs)


def test_finite_observations_pass():
    action, _ = LearnedPolicy(ZeroModel()).predict(np.ones((2, 17)))
    assert action.shape == (2, 1)


def test_a_shipped_agent_refuses_nan_before_torch_sees_it():
    obs = np.zeros((2, 18), np.float32)  # HFV-v1's observation, as ppo_train_s0 sees it
    obs[0, 2] = np.nan
    with pytest.raises(ValueError, match=r"ppo_train_s0: observation entry \[0, 2\] \(theta\)"):
        agents.load_agent("ppo_train_s0").predict(obs)
