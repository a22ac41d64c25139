"""The elevator servo and the sensors: integration against solve_ivp, limits, delay, versions."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hfv_gym
from hfv_gym import ACTUATORS, Actuator
from hfv_gym.plant import linear_model
from hfv_gym.scenarios import SCENARIOS, Range
from hfv_gym.vector_env import HFVVectorEnv

#: Largest deviation from solve_ivp (rtol 1e-12) of [alpha, q, theta] and of the deflection over
#: 0.4 s of a square-wave command that drives the servo in and out of its rate limit, with the
#: default 10 x 10 pieces of a step that changes mode (measured: 6e-7, 5.8e-6 rad/s, 8.5e-7;
#: 1.7e-7 rad). The error is that of a mode change inside the finest piece: it falls as its
#: length squared.
STATE_TOLERANCE = (2e-6, 2e-5, 3e-6)
DEFLECTION_TOLERANCE = 5e-7


def _servo_trajectory(actuator: str, amplitude: float, steps: int = 40):
    scenario = dataclasses.replace(SCENARIOS["pitch-actuated"], morph_time=None,
                                   sensor_delay_steps=0, actuator=actuator)  # fmt: skip
    env = HFVVectorEnv(scenario=scenario)
    env.reset(seed=1)
    draw = env.draws.draw(0)
    commands, states, servo = [], [], []
    for k in range(steps):
        a = amplitude if (k // 6) % 2 else -amplitude
        _, _, terminated, truncated, info = env.step(np.array([a]))
        assert not (terminated[0] or truncated[0])
        commands.append(a)
        states.append(info["state"][0].copy())
        servo.append([info["elevator"][0], info["elevator_rate"][0]])
    return env, draw, np.array(commands), np.array(states), np.array(servo)


def _reference(env, draw, commands):
    """The continuous plant and servo of hfv_gym.actuator, integrated by solve_ivp."""
    servo, dt = env.config.actuator, env.config.dt
    A, B = linear_model(env.config.params, 0.0, draw.inertia, draw.d_mu)
    amp, w, phase = np.array(draw.disturbance_amplitude), draw.disturbance_frequency, \
        draw.disturbance_phase  # fmt: skip
    R, g = servo.rate_limit, servo.rate_gain
    c = 2 * servo.damping * servo.natural_frequency

    def f(t, y, command):
        rate_command = min(max(g * (command - y[3]), -R), R)
        return np.r_[A @ y[:3] + amp * math.sin(w * t + phase) + B[:, 0] * y[3], y[4],
                     c * (rate_command - y[4])]  # fmt: skip

    y, out = np.r_[np.array(draw.x0), 0.0, 0.0], []
    for k, a in enumerate(commands):
        y = solve_ivp(f, (k * dt, (k + 1) * dt), y, args=(a * servo.position_limit,),
                      rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]  # fmt: skip
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("actuator", ["realistic", "fast"])
def test_the_servo_with_its_rate_limit_active_matches_solve_ivp(actuator):
    env, draw, commands, states, servo = _servo_trajectory(actuator, amplitude=0.3)
    reference = _reference(env, draw, commands)
    rate_command = env.config.actuator.rate_gain * (commands * env.config.elevator_limit
                                                     - servo[:, 0])  # fmt: skip
    assert (np.abs(rate_command) > env.config.elevator_rate_limit).sum() >= 5  # the limit acts
    error = np.abs(reference[:, :3] - states).max(axis=0)
    assert (error < STATE_TOLERANCE).all(), error
    assert np.abs(reference[:, 3] - servo[:, 0]).max() < DEFLECTION_TOLERANCE


def test_the_servo_below_its_rate_limit_is_exact():
    env, draw, commands, states, servo = _servo_trajectory("realistic", amplitude=0.02)
    reference = _reference(env, draw, commands)
    np.testing.assert_allclose(states, reference[:, :3], rtol=0, atol=1e-13)


def _limits_hold(scenario, n: int = 24, steps: int = 400, seed: int = 0):
    """Bang-bang and random commands (the hardest on the limits) over ``steps`` steps."""
    env = HFVVectorEnv(num_envs=n, scenario=scenario, alpha_limit_deg=90.0, theta_limit_deg=90.0)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    limit = env.config.elevator_limit
    du = None if env.config.elevator_rate_limit is None else env.config.elevator_rate_limit
    previous = np.zeros(n)
    for k in range(steps):
        rates = env.draws.actuator_rate_limit  # each episode's own
        kind = k // 50 % 3
        a = (np.sign(rng.standard_normal(n)) if kind == 0 else rng.uniform(-1.5, 1.5, n)
             if kind == 1 else np.full(n, 1.0 if k % 20 < 10 else -1.0))  # fmt: skip
        _, _, terminated, truncated, info = env.step(a)
        deflection, rate = info["elevator"], info["elevator_rate"]
        fresh = terminated | truncated  # the next step starts a new episode
        assert np.all(np.abs(deflection) <= limit * (1 + 1e-12)), np.abs(deflection).max()
        if scenario.actuated:
            assert np.all(np.abs(rate) <= rates * (1 + 1e-12))
        elif du is not None:
            step = np.abs(deflection - previous)[~fresh]
            assert np.all(step <= du * env.config.dt * (1 + 1e-9) + 1e-15)
        previous = np.where(fresh, 0.0, deflection)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_no_trajectory_exceeds_its_actuators_limits(name):
    _limits_hold(SCENARIOS[name])


def test_the_limits_hold_across_the_actuator_envelope_and_an_ideal_rate_limit():
    base = SCENARIOS["pitch-actuated"]
    for changes in (dict(actuator_frequency=Range.fixed(60.0), actuator_rate_limit_deg=Range.fixed(20.0)),
                    dict(actuator_frequency=Range.fixed(15.0)), dict(sensor_delay_range=(3, 3))):  # fmt: skip
        _limits_hold(dataclasses.replace(base, **changes), n=8, steps=200)
    _limits_hold(dataclasses.replace(SCENARIOS["pitch-hybrid"],
                                     actuator=Actuator(None, rate_limit_deg=120.0)), n=8, steps=200)


def test_measurements_are_the_state_delay_steps_ago():
    scenario = dataclasses.replace(SCENARIOS["pitch-actuated"], sensor_delay_steps=2)
    env = HFVVectorEnv(num_envs=3, scenario=scenario, alpha_limit_deg=90.0, theta_limit_deg=90.0)
    obs, info = env.reset(seed=4)
    truth = [np.c_[info["state"], info["elevator"]]]
    for k in range(40):
        obs, _, terminated, _, info = env.step(np.full(3, 0.04 if k < 20 else -0.02))
        assert not terminated.any()
        truth.append(np.c_[info["state"], info["elevator"]])
        past = truth[max(len(truth) - 1 - 2, 0)]
        np.testing.assert_allclose(obs[:, :3], np.degrees(past[:, :3]), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(obs[:, 17], past[:, 3] / env.config.elevator_limit, atol=1e-7)
        np.testing.assert_allclose(obs[:, 13], 0.04 if k < 20 else -0.02, atol=1e-7)


def test_v0_is_v1s_first_entries_on_the_ideal_tasks_and_refuses_a_servo():
    v0 = gym.make(hfv_gym.ENV_ID_V0, scenario="pitch-hybrid")
    v1 = gym.make(hfv_gym.ENV_ID, scenario="pitch-hybrid")
    o0, _ = v0.reset(seed=3)
    o1, _ = v1.reset(seed=3)
    assert o0.shape == (17,) and o1.shape == (18,)
    for _ in range(30):
        assert np.array_equal(o0, o1[:17]) and o1[17] == o1[13]
        o0 = v0.step(np.array([0.02], dtype=np.float32))[0]
        o1 = v1.step(np.array([0.02], dtype=np.float32))[0]
    with pytest.raises(ValueError, match="HFV-v0.*pitch-actuated.*use HFV-v1"):
        gym.make(hfv_gym.ENV_ID_V0, scenario="pitch-actuated")
    with pytest.raises(ValueError, match="HFV-v0"):
        gym.make(hfv_gym.ENV_ID_V0, scenario="pitch-hybrid", sensor_delay_steps=1)


def test_the_design_model_holds_the_nominal_servo_and_delay():
    design = HFVVectorEnv(scenario="train-actuated").design_model()
    assert design.actuator == ACTUATORS["realistic"] and design.sensor_delay_steps == 1
    F, G = design.actuated_model(0.0)
    A, B = design.linear_model(0.0)
    assert F.shape == (5, 5) and G.shape == (5, 1)
    np.testing.assert_array_equal(F[:3, :3], A)
    np.testing.assert_array_equal(F[:3, 3], B[:, 0])
    assert F[4, 3] == -30.0**2 and G[4, 0] == 30.0**2
    ideal = HFVVectorEnv(scenario="pitch-hybrid").design_model()
    assert ideal.actuator.ideal and ideal.sensor_delay_steps == 0


def test_each_episode_draws_its_servo_and_delay_within_the_scenarios_ranges():
    env = HFVVectorEnv(num_envs=256, scenario="train-actuated")
    env.reset(seed=0)
    d = env.draws
    assert 20.0 <= d.actuator_frequency.min() and d.actuator_frequency.max() <= 60.0
    assert math.radians(30.0) <= d.actuator_rate_limit.min()
    assert d.actuator_rate_limit.max() <= math.radians(120.0)
    assert set(np.unique(d.sensor_delay)) == {0.0, 1.0, 2.0}


def test_an_override_replaces_what_the_scenario_draws():
    env = HFVVectorEnv(num_envs=16, scenario="train-actuated", actuator="fast",
                       sensor_delay_steps=0)  # fmt: skip
    env.reset(seed=0)
    d = env.draws
    assert set(d.actuator_frequency) == {60.0} and set(d.sensor_delay) == {0.0}
    assert set(d.actuator_rate_limit) == {math.radians(120.0)}
    env = HFVVectorEnv(num_envs=4, scenario="pitch-actuated", elevator_rate_limit_deg=30.0)
    env.reset(seed=0)
    assert set(env.draws.actuator_rate_limit) == {math.radians(30.0)}
    assert env.design_model().elevator_rate_limit == math.radians(30.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(actuator="slow"), "unknown actuator 'slow'"),
        (dict(actuator=3), "unknown actuator 3"),
        (dict(sensor_delay_steps=-1), "sensor_delay_steps must be an integer in \\[0, 8\\], got -1"),
        (dict(sensor_delay_steps=9), "got 9"),
        (dict(sensor_delay_steps=1.5), "got float 1.5"),
        (dict(sensor_delay_steps=True), "got bool True"),
        (dict(elevator_rate_limit_deg=0.0), "elevator_rate_limit_deg must be a finite number > 0"),
        (dict(observation_version=2), "observation_version must be one of \\(0, 1\\), got 2"),
    ],
)
def test_bad_servo_and_sensor_arguments_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HFVVectorEnv(scenario="pitch-actuated", **kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(natural_frequency=-30.0, rate_limit_deg=60.0), "natural_frequency must be"),
        (dict(natural_frequency=30.0), "needs a rate_limit_deg"),
        (dict(natural_frequency=30.0, rate_limit_deg=60.0, damping=0.0), "damping must be"),
        (dict(natural_frequency=None, position_limit_deg=math.inf), "position_limit_deg must be"),
    ],
)
def test_a_bad_actuator_is_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Actuator(**kwargs)


def test_a_forced_draw_with_a_bad_servo_is_refused_by_name():
    env = HFVVectorEnv(scenario="pitch-actuated")
    draw = SCENARIOS["pitch-actuated"].sample(np.random.default_rng(0))
    for changes, match in ((dict(actuator_frequency=math.nan), "actuator_frequency must be"),
                           (dict(actuator_frequency=math.inf), "actuator_frequency must be a finite"),
                           (dict(actuator_rate_limit=-1.0), "actuator_rate_limit must be > 0"),
                           (dict(sensor_delay=2), "sensor_delay must be <= 1"),
                           (dict(sensor_delay=-1), "sensor_delay must be a whole number")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            env.reset(options={"draws": [dataclasses.replace(draw, **changes)]})
    ideal = HFVVectorEnv(scenario="pitch-hybrid")
    with pytest.raises(ValueError, match="actuator_frequency must be inf"):
        ideal.reset(options={"draws": [dataclasses.replace(draw, actuator_frequency=30.0)]})
    with pytest.raises(ValueError, match="actuator_rate_limit must be the ideal elevator's own"):
        ideal.reset(options={"draws": [dataclasses.replace(draw, actuator_frequency=math.inf,
                                                           actuator_rate_limit=1.0)]})  # fmt: skip
    env.reset(options={"draws": [dataclasses.replace(draw, actuator_frequency=None,
                                                     actuator_rate_limit=None, sensor_delay=None)]})
    assert env.draws.actuator_frequency[0] == 30.0  # None: the environment's nominal servo


def test_a_scenario_with_servo_ranges_needs_a_servo():
    with pytest.raises(ValueError, match="actuator ranges need a second-order actuator"):
        dataclasses.replace(SCENARIOS["pitch-hybrid"], actuator_frequency=Range(20.0, 60.0))
    with pytest.raises(ValueError, match="sensor_delay_range must be \\(low, high\\)"):
        dataclasses.replace(SCENARIOS["pitch-actuated"], sensor_delay_range=(2, 1))


def test_the_morph_under_the_servo_ends_in_the_post_morph_maps():
    """A morph in the middle of a servo step: the plant takes the mean deflection over the
    step, and the post-morph maps (hot and cold rows) replace the episode's."""
    scenario = dataclasses.replace(SCENARIOS["pitch-actuated"], morph_time=Range.fixed(0.105),
                                   sensor_delay_steps=0)  # fmt: skip
    env = HFVVectorEnv(scenario=scenario, alpha_limit_deg=90.0, theta_limit_deg=90.0)
    env.reset(seed=2)
    for k in range(30):
        _, _, terminated, _, info = env.step(np.array([0.05 if k < 15 else -0.05]))
        assert not terminated[0]
    assert info["dS"][0] == env.draws.morph_amplitude[0]
    from hfv_gym.episodes import EpisodeTable

    fresh = np.empty((env._table.n_rows, 1))
    draws = env.draws
    env._table.write_maps(env.config, draws, draws.morph_amplitude, fresh)
    running = env._running(np.arange(1))
    for field in ("phi", "servo_free", "servo_saturated", "phi_sub", "servo_saturated_fine"):
        rows = hfv_gym.layouts.EPISODE.slice(field)
        np.testing.assert_array_equal(running[rows], fresh[rows])
    assert isinstance(env._table, EpisodeTable)


def test_an_agent_of_hfv_v0_runs_on_v0_and_a_mismatch_is_refused_by_name():
    from agents_support import HFV_V0_AGENT

    from agents import load_agent
    from agents.evaluate import evaluate
    from benchmarks.policies import observation_version, runs_on

    folder = HFV_V0_AGENT
    agent = load_agent(folder)
    assert agent.observation_version == 0 and observation_version(folder) == 0
    assert runs_on(folder, SCENARIOS["pitch-hybrid"])
    assert not runs_on(folder, SCENARIOS["pitch-actuated"])
    assert runs_on("lqr-integral", SCENARIOS["pitch-actuated"])
    v1 = HFVVectorEnv(num_envs=2, scenario="pitch-hybrid")
    obs, _ = v1.reset(seed=0)
    with pytest.raises(ValueError, match="td3 observes HFV-v0 \\(17 entries\\).*shape \\(2, 18\\)"):
        agent.predict(obs)
    result = evaluate(agent, "pitch-hybrid", [0])  # the evaluator makes the agent's version
    assert result["n_episodes"] == 1
