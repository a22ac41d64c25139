"""Shared helpers of the ``test_baselines_*`` tests: one rollout loop and its step metrics.

Not a test module (no ``test_`` prefix); the tests import it from their own directory.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np

import hfv_gym
from hfv_gym.metrics import channel_metrics
from hfv_gym.scenarios import SCENARIOS


def make_env(scenario: str, **kwargs):
    return gym.make(hfv_gym.ENV_ID, scenario=scenario, **kwargs)


def draw_for(scenario: str, seed: int, **changes):
    """The draw ``HFVEnv.reset(seed=seed)`` would make, with fields replaced by ``changes``."""
    env = make_env(scenario)
    env.reset(seed=seed)
    draw = env.unwrapped.draw
    return dataclasses.replace(draw, **changes) if changes else draw


def scenario_draw(scenario: str, rng_seed: int, **changes):
    """A draw sampled from the scenario with its own generator, fields replaced by ``changes``."""
    draw = SCENARIOS[scenario].sample(np.random.default_rng(rng_seed))
    return dataclasses.replace(draw, **changes) if changes else draw


def rollout(
    controller,
    scenario: str,
    seed: int = 0,
    steps: int | None = None,
    draw=None,
    env_kwargs: dict | None = None,
    keep_state: bool = False,
) -> dict[str, np.ndarray]:
    """Run ``controller`` for one episode; arrays over steps of what it saw and what happened.

    ``state`` rows are the true plant state after each step (times ``t`` = dt, 2 dt, ...),
    ``initial_state`` and ``initial_reference`` the reset's row (t = 0); ``obs`` the observation
    the controller acted on, ``obs_state`` and ``obs_disturbance`` the hidden truth at that
    observation's time; ``diag`` (with ``keep_state``) the controller's diagnostics after each
    ``predict``.
    """
    env = make_env(scenario, **(env_kwargs or {}))
    obs, info = env.reset(seed=seed, options={"draw": draw} if draw is not None else None)
    initial = {"initial_state": info["state"], "initial_reference": info["reference"]}
    steps = steps if steps is not None else env.unwrapped.config.steps_per_episode
    state, start = None, np.array([True])
    keys = ("t", "obs", "obs_state", "obs_disturbance", "action", "state", "reference",
            "elevator", "disturbance", "dS")  # fmt: skip
    out = {k: [] for k in keys}
    diag = []
    for _ in range(steps):
        action, state = controller.predict(obs, state=state, episode_start=start)
        start = np.array([False])
        out["obs"].append(obs)
        out["obs_state"].append(info["state"])
        out["obs_disturbance"].append(info["disturbance"])
        out["action"].append(action)
        if keep_state:
            diag.append(controller.diagnostics(state))
        obs, _, terminated, truncated, info = env.step(action)
        out["t"].append(info["t"])
        out["state"].append(info["state"])
        out["reference"].append(info["reference"])
        out["elevator"].append(info["elevator"])
        out["disturbance"].append(info["disturbance"])
        out["dS"].append(info["dS"])
        if terminated or truncated:
            break
    result = {k: np.asarray(v) for k, v in (out | initial).items()}
    result["terminated"] = np.asarray(terminated)
    result["dt"] = np.asarray(env.unwrapped.config.dt)
    if keep_state:
        result["diag"] = {k: np.concatenate([d[k] for d in diag]) for k in diag[0]}
    return result


def step_metrics(run: dict, channel: int = 2) -> dict:
    """The benchmark's metrics (:func:`hfv_gym.metrics.channel_metrics`) of ``channel`` in ``run``.

    Scored on the episode's rows from the reset's on: ``iae`` (rad s), ``overshoot`` (%),
    ``settling`` (2 % band, s) and ``ss_error`` (mean ``|x - x_c|`` over the last 2 s), each
    ``inf`` if the episode lost control.
    """
    x = np.concatenate([[run["initial_state"][channel]], run["state"][:, channel]])
    ref = np.concatenate([[run["initial_reference"][channel]], run["reference"][:, channel]])
    t = np.arange(len(x)) * float(run["dt"])
    m = channel_metrics(t, x, ref, lost=bool(run["terminated"]))
    return {
        "iae": m["iae"],
        "overshoot": m["overshoot"],
        "settling": m["settling_time_2pct"],
        "ss_error": m["steady_state_error"],
    }
