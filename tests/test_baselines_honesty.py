"""A controller sees the nominal design model and the observations, never the hidden draw.

The controllers that need a winged-cone design model (``baselines.NONLINEAR_ONLY``) are checked
on HFV-v1 with the ``wc-m15`` preset here, and on ``HFVWingedCone-v0`` in
``tests/test_baselines_nonlinear.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from baselines_support import make_env, rollout

from baselines import CONTROLLERS, NONLINEAR_ONLY, make_controller
from hfv_gym.scenarios import SCENARIOS

SCENARIO = "pitch-hybrid"


@pytest.fixture(scope="module")
def recorded_observations():
    """A fixed observation sequence: 300 steps of the repair on pitch-hybrid."""
    env = make_env(SCENARIO)
    c = make_controller("repaired-hybrid-ndi", env.unwrapped.design_model())
    return rollout(c, SCENARIO, seed=3, steps=300)["obs"]


def env_with_hidden_draw(env_kwargs=None, **changes):
    """An environment reset with a forced draw: the scenario's sample with fields replaced."""
    draw = SCENARIOS[SCENARIO].sample(np.random.default_rng(11))
    env = make_env(SCENARIO, **(env_kwargs or {}))
    env.reset(seed=0, options={"draw": dataclasses.replace(draw, **changes)})
    assert env.unwrapped.draw.inertia == changes.get("inertia", draw.inertia)
    return env


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_same_observations_same_actions_whatever_the_hidden_draw(name, recorded_observations):
    kwargs = {"preset": "wc-m15"} if name in NONLINEAR_ONLY else {}
    env_a = env_with_hidden_draw(kwargs, inertia=0.8 * 65073.8, d_mu=-4.0 * np.pi / 180,
                                 disturbance_amplitude=(0.0, 0.0, 0.0))  # fmt: skip
    env_b = env_with_hidden_draw(kwargs, inertia=1.2 * 65073.8, d_mu=4.0 * np.pi / 180,
                                 disturbance_amplitude=(0.1, 0.1, 0.1))  # fmt: skip
    assert env_a.unwrapped.draw != env_b.unwrapped.draw
    design_a, design_b = env_a.unwrapped.design_model(), env_b.unwrapped.design_model()
    assert design_a == design_b
    a, b = make_controller(name, design_a), make_controller(name, design_b)
    state_a = state_b = None
    for obs in recorded_observations:
        act_a, state_a = a.predict(obs, state_a)
        act_b, state_b = b.predict(obs, state_b)
        np.testing.assert_array_equal(act_a, act_b)
        if state_a is not None:
            np.testing.assert_array_equal(state_a, state_b)
