"""The training evaluation, the benchmark and the baselines' tests score an episode alike."""

import numpy as np
import pytest
from baselines_support import rollout as single_env_rollout
from baselines_support import step_metrics

from agents.evaluate import evaluate
from baselines import make_controller
from benchmarks.metrics import episode_metrics
from benchmarks.rollout import rollout

STEPS = 300  # 3 s: the step and its transient, which is where the definitions used to differ


class OpenLoop:
    """Zero elevator: the unstable short period diverges and the episode terminates."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), 1), np.float32), None


@pytest.fixture(scope="module")
def lqr():
    from hfv_gym.env import HFVEnv

    return make_controller("lqr-integral", HFVEnv(scenario="pitch-hybrid").design_model())


def benchmark_theta_iae(policy, seeds):
    traj = rollout(policy, "pitch-hybrid", seeds, max_steps=STEPS)
    return [
        dict(((c, m), v) for c, m, v in episode_metrics(traj, i))[("theta", "iae")]
        for i in range(len(seeds))
    ], traj


def test_evaluate_and_the_benchmark_give_the_same_theta_iae(lqr):
    seeds = [3, 4]
    expected, traj = benchmark_theta_iae(lqr, seeds)
    got = evaluate(lqr, "pitch-hybrid", seeds, env_kwargs={"max_episode_steps": STEPS})
    assert not traj.terminated.any()
    assert got["theta_iae"] == pytest.approx(expected, rel=1e-12)
    # the reset's row counts half (trapezoid): dropping or doubling it is a visible difference
    half_first_row = 0.5 * abs(traj.reference[0, 0, 2] - traj.state[0, 0, 2]) * traj.dt
    assert half_first_row > 1e-3 * expected[0]


def test_a_lost_episode_is_inf_for_both():
    expected, traj = benchmark_theta_iae(OpenLoop(), [0])
    got = evaluate(OpenLoop(), "pitch-hybrid", [0], env_kwargs={"max_episode_steps": STEPS})
    assert traj.terminated.all() and got["n_terminated"] == 1
    assert got["theta_iae"] == expected == [np.inf]


def test_the_baselines_tests_step_metrics_are_the_benchmarks(lqr):
    expected, _ = benchmark_theta_iae(lqr, [5])
    run = single_env_rollout(lqr, "pitch-hybrid", seed=5, steps=STEPS)
    assert step_metrics(run)["iae"] == pytest.approx(expected[0], rel=1e-9)
