"""The bad-input suite: every case is refused with an error that names the bad value.

One case per line of ``CASES``: what is called, the error expected and a pattern that the
message must match (the value itself, or the name of what is wrong). ``pytest
tests/test_bad_input.py`` reports the count: every case must pass.
"""

import dataclasses
import math
import shutil

import numpy as np
import pytest

from hfv_gym import SCENARIOS, Range, make_params
from hfv_gym.env import HFVEnv
from hfv_gym.vector_env import HFVVectorEnv

DRAW = SCENARIOS["pitch-hybrid"].sample(np.random.default_rng(0))


def _env(**kwargs):
    return HFVEnv(scenario="pitch-hybrid", **kwargs)


def _reset(**kwargs):
    return _env().reset(**kwargs)


def _forced(**changes):
    return _env().reset(seed=0, options={"draw": dataclasses.replace(DRAW, **changes)})


def _step(action):
    env = _env()
    env.reset(seed=0)
    return env.step(action)


def _step_after_the_end():
    env = _env()
    env.reset(seed=0)
    for _ in range(3000):
        _, _, terminated, truncated, _ = env.step(np.array([1.0], dtype=np.float32))
        if terminated or truncated:
            break
    return env.step(np.array([0.0], dtype=np.float32))


def _venv(**kwargs):
    return HFVVectorEnv(num_envs=3, scenario="pitch-hybrid", **kwargs)


def _vreset(**kwargs):
    return _venv().reset(**kwargs)


def _vstep(actions, n=3):
    venv = HFVVectorEnv(num_envs=n, scenario="pitch-hybrid")
    venv.reset(seed=0)
    return venv.step(actions)


def _sb3(seed=None, reset=True):
    from hfv_gym.sb3 import HFVSB3VecEnv

    venv = HFVSB3VecEnv(num_envs=2, scenario="pitch-hybrid")
    if seed is not None:
        venv.seed(seed)
    if reset:
        venv.reset()
    venv.step_async(np.zeros((2, 1), dtype=np.float32))
    return venv.step_wait()


def _controller_predict(obs):
    from benchmarks.policies import make_policy

    policy = make_policy("repaired-hybrid-ndi", _env().design_model())
    return policy.predict(obs)


def _agent_without(tmp_path_factory, part):
    from agents.registry import TRAINED_DIR, load_agent

    folder = tmp_path_factory.mktemp("agent") / "ppo_train_s0"
    shutil.copytree(TRAINED_DIR / "ppo_train_s0", folder)
    (folder / part).unlink()
    return load_agent(folder)


def _agent_predict(obs):
    from agents.registry import load_agent

    return load_agent("ppo_train_s0").predict(obs)


nan_obs = np.zeros(18, dtype=np.float32)  # HFV-v1's observation, as the shipped agents see it
nan_obs[8] = np.nan

CASES = [
    # -- the single environment: construction
    ("scenario name", lambda: HFVEnv(scenario="nope"), ValueError, "'nope'"),
    ("preset name", lambda: _env(preset="nope"), ValueError, "'nope'"),
    ("dt zero", lambda: _env(dt=0.0), ValueError, "dt.*0.0"),
    ("dt string", lambda: _env(dt="0.01"), ValueError, "dt.*'0.01'"),
    ("dt nan", lambda: _env(dt=math.nan), ValueError, "dt.*nan"),
    ("dt longer than the episode", lambda: _env(dt=50.0), ValueError, "dt = 50.0"),
    ("elevator limit negative", lambda: _env(elevator_limit_deg=-1.0), ValueError, "-1.0"),
    ("rate limit zero", lambda: _env(elevator_rate_limit_deg=0.0), ValueError,
     "elevator_rate_limit_deg.*0.0"),
    ("sensor noise negative", lambda: _env(sensor_noise=-1.0), ValueError, "-1.0"),
    ("sensor noise string", lambda: _env(sensor_noise="x"), ValueError, "'x'"),
    ("alpha limit bool", lambda: _env(alpha_limit_deg=True), ValueError, "True"),
    ("morph rate infinite", lambda: _env(morph_rate=math.inf), ValueError, "morph_rate.*inf"),
    ("params a dict", lambda: _env(params={"V": 1.0}), ValueError, "dict"),
    ("params and preset", lambda: _env(params=make_params(), preset="table2"), ValueError,
     "either preset or params"),
    ("render mode", lambda: _env(render_mode="human"), ValueError, "'human'"),
    # -- the vehicle's parameters
    ("params preset", lambda: make_params("nope"), ValueError, "'nope'"),
    ("params field string", lambda: make_params("table2", Iy0="x"), ValueError, "Iy0.*'x'"),
    ("params unknown field", lambda: make_params("table2", foo=1.0), ValueError, "foo"),
    ("params negative speed", lambda: make_params("table2", V=-1.0), ValueError, "V.*-1.0"),
    ("params overflow", lambda: _env(params=make_params("table2", V=1e200)), ValueError,
     "range"),
    ("params dS_max above S", lambda: make_params("table2", dS_max=30.0), ValueError, "30.0"),
    # -- scenarios
    ("scenario inertia spread", lambda: dataclasses.replace(SCENARIOS["train"],
     inertia_spread=1.5), ValueError, "1.5"),
    ("range reversed", lambda: Range(2.0, 1.0), ValueError, r"\[2.0, 1.0\]"),
    ("scenario d_mu beyond eq 15", lambda: dataclasses.replace(SCENARIOS["train"],
     d_mu_deg=Range(0.0, 6.0)), ValueError, "5 deg"),
    # -- the single environment: reset
    ("seed negative", lambda: _reset(seed=-1), ValueError, "-1"),
    ("seed too large", lambda: _reset(seed=2**63), ValueError, str(2**63)),
    ("seed float", lambda: _reset(seed=1.5), ValueError, "1.5"),
    ("seed string", lambda: _reset(seed="3"), ValueError, "'3'"),
    ("seed bool", lambda: _reset(seed=True), ValueError, "True"),
    ("options not a dict", lambda: _reset(options="x"), ValueError, "'x'"),
    ("options unknown key", lambda: _reset(options={"foo": 1}), ValueError, "foo"),
    ("draw garbage", lambda: _reset(options={"draw": "garbage"}), ValueError, "'garbage'"),
    ("draw d_mu nan", lambda: _forced(d_mu=math.nan), ValueError, "d_mu.*nan"),
    ("draw d_mu beyond eq 15", lambda: _forced(d_mu=0.2), ValueError, "d_mu.*0.2"),
    ("draw inertia negative", lambda: _forced(inertia=-1.0), ValueError, "inertia.*-1.0"),
    ("draw x0 nan", lambda: _forced(x0=(math.nan, 0.0, 0.0)), ValueError, "x0.*nan"),
    ("draw frequency infinite", lambda: _forced(disturbance_frequency=math.inf), ValueError,
     "disturbance_frequency.*inf"),
    ("draw amplitude infinite", lambda: _forced(disturbance_amplitude=(math.inf, 0.0, 0.0)),
     ValueError, "disturbance_amplitude.*inf"),
    ("draw command value nan", lambda: _forced(command_values=((0.0, 0.0, math.nan),)),
     ValueError, "command_values.*nan"),
    ("draw command time nan", lambda: _forced(command_times=(math.nan,)), ValueError,
     "command_times.*nan"),
    ("draw morph above dS_max", lambda: _forced(morph_amplitude=4.0), ValueError, "dS_max"),
    ("draw noise negative", lambda: _forced(sensor_noise=(-1e-4, 0.0, 0.0)), ValueError,
     "sensor_noise.*-0.0001"),
    ("draw too many commands", lambda: _forced(command_times=(0.0, 1.0),
     command_values=((0, 0, 0), (0, 0, 0))), ValueError, "2 commands"),
    # -- the single environment: step
    ("step before reset", lambda: _env().step(np.zeros(1, np.float32)), RuntimeError, "reset"),
    ("step after the end", _step_after_the_end, RuntimeError, "reset"),
    ("action nan", lambda: _step(np.array([math.nan])), ValueError, "nan"),
    ("action shape (2,)", lambda: _step(np.array([0.1, 0.2])), ValueError, r"shape \(2,\)"),
    ("action shape (1, 1)", lambda: _step(np.zeros((1, 1))), ValueError, r"shape \(1, 1\)"),
    ("action string", lambda: _step("x"), ValueError, "'x'"),
    # -- the vector environment
    ("num_envs zero", lambda: HFVVectorEnv(num_envs=0), ValueError, "num_envs.*0"),
    ("num_envs float", lambda: HFVVectorEnv(num_envs=1.5), ValueError, "num_envs.*1.5"),
    ("max_episode_steps zero", lambda: _venv(max_episode_steps=0), ValueError,
     "max_episode_steps.*0"),
    ("autoreset mode", lambda: _venv(autoreset_mode="garbage"), ValueError, "'garbage'"),
    ("num_threads zero", lambda: _venv(num_threads=0), ValueError, "num_threads.*0"),
    ("vector seed negative", lambda: _vreset(seed=-1), ValueError, "-1"),
    ("vector seed overflowing", lambda: _vreset(seed=2**63 - 2), ValueError,
     str(2**63 - 2)),
    ("vector seed list length", lambda: _vreset(seed=[1, 2]), ValueError, "got 2"),
    ("vector seed list float", lambda: _vreset(seed=[1, 1.7, 3]), ValueError, "1.7"),
    ("vector draws count", lambda: _vreset(options={"draws": [DRAW]}), ValueError, "got 1"),
    ("vector draws garbage", lambda: _vreset(options={"draws": "garbage"}), ValueError,
     "'garbage'"),
    ("vector step before reset", lambda: _venv().step(np.zeros((3, 1), np.float32)),
     RuntimeError, "reset"),
    ("vector actions (1, N)", lambda: _vstep(np.zeros((1, 3))), ValueError, r"\(1, 3\)"),
    ("vector actions (2, 2)", lambda: _vstep(np.zeros((2, 2)), n=4), ValueError, r"\(2, 2\)"),
    ("vector actions (N, 1, 1)", lambda: _vstep(np.zeros((3, 1, 1))), ValueError,
     r"\(3, 1, 1\)"),
    ("vector action infinite", lambda: _vstep(np.array([[0.0], [np.inf], [0.0]])), ValueError,
     "inf at index 1"),
    ("vector action strings", lambda: _vstep([["a"], ["b"], ["c"]]), ValueError, "'a'"),
    # -- the stable-baselines3 adapter
    ("sb3 step before reset", lambda: _sb3(reset=False), RuntimeError, "reset"),
    ("sb3 seed negative", lambda: _sb3(seed=-5), ValueError, "-5"),
    # -- controllers
    ("controller observation shape", lambda: _controller_predict(np.zeros(16)), ValueError,
     r"\(16,\)"),
    ("controller observation nan", lambda: _controller_predict(nan_obs), ValueError, "nan"),
    # -- learned agents
    ("agent name", lambda: __import__("agents.registry").registry.load_agent("nope"),
     (ValueError, FileNotFoundError), "nope"),
    ("agent observation nan", lambda: _agent_predict(nan_obs), ValueError, "nan"),
    ("agent observation shape", lambda: _agent_predict(np.zeros(16, np.float32)), ValueError,
     r"16"),
]  # fmt: skip

AGENT_PART_CASES = ["vecnormalize.pkl", "model.zip", "manifest.json"]


@pytest.mark.parametrize("name, call, error, pattern", CASES, ids=[c[0] for c in CASES])
def test_refused_with_an_error_naming_the_value(name, call, error, pattern):
    with pytest.raises(error, match=pattern):
        call()


@pytest.mark.parametrize("part", AGENT_PART_CASES)
def test_an_agent_with_a_missing_part_is_refused_naming_the_file(tmp_path_factory, part):
    with pytest.raises((FileNotFoundError, ValueError), match=part.replace(".", r"\.")):
        _agent_without(tmp_path_factory, part)


def test_a_non_finite_state_ends_the_episode_and_says_so():
    env = HFVEnv(scenario="pitch-hybrid", params=make_params("table2", Cm_q=1e6))
    env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match="non-finite state"):
        _, _, terminated, _, info = env.step(np.zeros(1, np.float32))
    assert terminated and not np.isfinite(info["state"]).all()


def test_parameters_act_on_the_plant_as_on_the_design_model():
    """Iy0 and dS_max set through params are the plant's as well as the design model's."""
    params = make_params("table2", Iy0=80000.0, dS_max=2.0)
    env = HFVEnv(scenario="pitch-nominal", params=params)
    _, info = env.reset(seed=0)
    assert info["inertia"] == 80000.0 == env.design_model().params.Iy0
    assert env.draw.morph_amplitude == 2.0
    spread = HFVVectorEnv(num_envs=64, scenario="train", params=params)
    spread.reset(seed=0)
    inertia = spread.draws.inertia
    assert 80000.0 * 0.75 <= inertia.min() and inertia.max() <= 80000.0 * 1.25
    assert np.abs(spread.draws.morph_amplitude).max() <= 2.0


def test_numpy_numbers_are_taken_where_python_numbers_are():
    env = HFVEnv(scenario="pitch-hybrid", dt=np.float32(0.01), elevator_limit_deg=np.int64(10))
    obs, _ = env.reset(seed=np.int64(3))
    assert np.array_equal(obs, HFVEnv(scenario="pitch-hybrid").reset(seed=3)[0])
    venv = HFVVectorEnv(num_envs=np.int64(2), scenario="pitch-hybrid")
    venv.reset(seed=[np.int64(1), np.uint8(2)])
