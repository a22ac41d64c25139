"""Policy layer: every controller speaks stable-baselines3's predict protocol, one or many."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from baselines_support import make_env, rollout

import baselines
import hfv_gym
from baselines import CONTROLLERS, NONLINEAR_ONLY, make_controller

NAMES = list(CONTROLLERS)
SCENARIO = "pitch-hybrid"


@pytest.fixture(scope="module")
def designs():
    """The table2 design, and HFV-v1 on the wc-m15 preset for the controllers that need a
    winged-cone design model (``NONLINEAR_ONLY``; they refuse table2, tested elsewhere)."""
    return {
        "table2": make_env(SCENARIO).unwrapped.design_model(),
        "wc-m15": make_env(SCENARIO, preset="wc-m15").unwrapped.design_model(),
    }


@pytest.fixture(scope="module")
def design(designs):
    return designs["table2"]


def env_kwargs(name: str) -> dict:
    return {"preset": "wc-m15"} if name in NONLINEAR_ONLY else {}


def design_of(name: str, designs):
    return designs["wc-m15" if name in NONLINEAR_ONLY else "table2"]


@pytest.fixture(scope="module")
def observations():
    """Observations of three different episodes in lockstep, 40 steps: (40, 3, 17)."""
    c = make_controller("repaired-hybrid-ndi", make_env(SCENARIO).unwrapped.design_model())
    runs = [rollout(c, "train", seed=s, steps=40) for s in (0, 1, 2)]
    return np.stack([r["obs"] for r in runs], axis=1)


def test_registry_names_classes_and_labels():
    assert NAMES == [
        "ndi-nominal", "ndi-adaptive", "ndi-smo", "ndi-hybrid",
        "repaired-hybrid-ndi", "lqr-integral", "pid-cascade", "indi", "ndi-nonlinear",
    ]  # fmt: skip
    for name, cls in CONTROLLERS.items():
        expected = name + " (repair)" if name == "repaired-hybrid-ndi" else name
        assert cls.label == expected
    assert baselines.RepairedHybridNDI.label == "repaired-hybrid-ndi (repair)"
    assert "REPAIR" in baselines.RepairedHybridNDI.__doc__


def test_make_controller_unknown_name_lists_valid_names(design):
    with pytest.raises(ValueError, match="ndi-nominal") as err:
        make_controller("ndi-magic", design)
    for name in NAMES:
        assert name in str(err.value)
    assert isinstance(
        make_controller("repaired-hybrid-ndi (repair)", design), baselines.RepairedHybridNDI
    )


def test_controller_needs_a_design_model():
    with pytest.raises(TypeError, match="DesignModel"):
        make_controller("ndi-nominal", object())


@pytest.mark.parametrize("name", NAMES)
def test_predict_shapes_dtype_range(name, designs, observations):
    c = make_controller(name, design_of(name, designs))
    obs = observations[5]
    a1, s1 = c.predict(obs[0])
    assert a1.shape == (1,) and a1.dtype == np.float32 and np.all(np.abs(a1) <= 1.0)
    a3, s3 = c.predict(obs)
    assert a3.shape == (3, 1) and a3.dtype == np.float32 and np.all(np.abs(a3) <= 1.0)
    if c.state_size == 0:
        assert s1 is None and s3 is None
    else:
        assert s1.shape == (1, c.state_size) and s3.shape == (3, c.state_size)
        assert len(c.state_labels) == c.state_size
    c.predict(obs[0], deterministic=False)  # accepted, ignored


@pytest.mark.parametrize("name", NAMES)
def test_batched_equals_single_per_environment(name, designs, observations):
    """One batched call per step gives, row by row, what one single call per environment gives."""
    c = make_controller(name, design_of(name, designs))
    batch_state, single_states = None, [None, None, None]
    for k in range(observations.shape[0]):
        start_b = np.full(3, k == 0)
        a_b, batch_state = c.predict(observations[k], batch_state, start_b)
        for i in range(3):
            a_i, single_states[i] = c.predict(
                observations[k, i], single_states[i], np.array([k == 0])
            )
            np.testing.assert_allclose(a_b[i], a_i, rtol=0, atol=1e-6)
            if c.state_size:
                np.testing.assert_allclose(
                    batch_state[i], single_states[i][0], rtol=1e-9, atol=1e-12
                )


@pytest.mark.parametrize("name", [n for n in NAMES if CONTROLLERS[n].__name__ != "NominalNDI"])
def test_episode_start_resets_only_its_row(name, designs, observations):
    c = make_controller(name, design_of(name, designs))
    state = None
    for k in range(10):
        _, state = c.predict(observations[k], state)
    fresh = c.initial_state(observations[10])
    _, after = c.predict(observations[10], state, np.array([False, True, False]))
    _, from_fresh = c.predict(observations[10], fresh)
    _, from_none = c.predict(observations[10])
    np.testing.assert_array_equal(after[1], from_fresh[1])
    np.testing.assert_array_equal(from_none, from_fresh)
    _, continued = c.predict(observations[10], state)
    np.testing.assert_array_equal(after[[0, 2]], continued[[0, 2]])


@pytest.mark.parametrize("name", NAMES)
def test_bad_observations_and_states_raise(name, designs, observations):
    c = make_controller(name, design_of(name, designs))
    obs = observations[3, 0].astype(float)
    bad = obs.copy()
    bad[4] = np.nan
    for o in (bad, np.stack([obs, bad]), obs[:16], np.zeros((2, 16)), np.zeros((2, 3, 17))):
        with pytest.raises(ValueError):
            c.predict(o)
    inf = obs.copy()
    inf[0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        c.predict(inf)
    if c.state_size:
        with pytest.raises(ValueError, match="state must have shape"):
            c.predict(np.stack([obs, obs]), np.zeros((3, c.state_size)))
        with pytest.raises(ValueError, match="episode_start"):
            c.predict(np.stack([obs, obs]), np.zeros((2, c.state_size)), np.zeros(3, bool))


@pytest.mark.parametrize("name", NAMES)
def test_evaluate_policy_runs_unchanged(name, designs):
    """stable-baselines3's evaluator on the single env (it wraps it in DummyVecEnv) and on a
    DummyVecEnv of two: the controller is passed as the model, unchanged."""
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    c = make_controller(name, design_of(name, designs))

    def short_env():
        return Monitor(gym.make(hfv_gym.ENV_ID, scenario=SCENARIO, max_episode_steps=60,
                                **env_kwargs(name)))  # fmt: skip

    rewards, lengths = evaluation.evaluate_policy(
        c, short_env(), n_eval_episodes=2, return_episode_rewards=True
    )
    assert lengths == [60, 60] and all(np.isfinite(rewards))
    venv = DummyVecEnv([short_env, short_env])
    rewards, lengths = evaluation.evaluate_policy(
        c, venv, n_eval_episodes=4, return_episode_rewards=True
    )
    assert lengths == [60] * 4 and all(np.isfinite(rewards))


@pytest.mark.parametrize("name", ["repaired-hybrid-ndi", "lqr-integral", "ndi-hybrid"])
def test_evaluate_policy_on_native_sb3_vector_env(name):
    """The stable-baselines3 adapter of the native vector env (``hfv_gym.sb3``).

    Skipped where ``hfv_gym.sb3`` cannot be imported; it uses the adapter
    class ``HFVSB3VecEnv(num_envs=..., **env_kwargs)`` with ``design_model()``.
    """
    sb3 = pytest.importorskip("hfv_gym.sb3")
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    venv = sb3.HFVSB3VecEnv(num_envs=4, scenario=SCENARIO, max_episode_steps=60)
    c = make_controller(name, venv.design_model())
    rewards, lengths = evaluation.evaluate_policy(
        c, venv, n_eval_episodes=8, return_episode_rewards=True, warn=False
    )
    assert lengths == [60] * 8 and all(np.isfinite(rewards))


def test_batched_predict_on_the_native_vector_env_matches_single_envs():
    """The repair driven through ``gymnasium.make_vec`` (one batched predict per step) follows
    the same trajectories as single environments seeded alike (one predict each)."""
    n, steps = 3, 150
    venv = gym.make_vec(hfv_gym.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        scenario="train")  # fmt: skip
    c = make_controller("repaired-hybrid-ndi", venv.unwrapped.design_model())
    obs, _ = venv.reset(seed=7)
    state, states_b = None, []
    for _ in range(steps):
        action, state = c.predict(obs, state)
        obs, *_ = venv.step(action)
        states_b.append(obs[:, :3])
    for i in range(n):
        run = rollout(c, "train", seed=7 + i, steps=steps)
        np.testing.assert_allclose(run["obs"][1:, :3], np.array(states_b)[:-1, i], atol=1e-4)


def test_diagnostics_shapes(design, observations):
    expected = {
        "ndi-adaptive": {"reference_model": 3, "theta1": 3, "theta2": 1},
        "ndi-smo": {"disturbance_estimate": 3},
        "ndi-hybrid": {"reference_model": 3, "theta1": 3, "theta2": 1, "disturbance_estimate": 3},
        "repaired-hybrid-ndi": {
            "disturbance_estimate": 3, "disturbance_rate_estimate": 3,
            "reference_model": 3, "theta1": 3, "theta2": 1,
        },
        "lqr-integral": {"integrator": 1},
        "pid-cascade": {"integrator": 2},
        "ndi-nominal": {},
    }  # fmt: skip
    for name, keys in expected.items():
        c = make_controller(name, design)
        _, state = c.predict(observations[2])
        diag = c.diagnostics(state)
        assert {k: v.shape for k, v in diag.items()} == {k: (3, w) for k, w in keys.items()}
