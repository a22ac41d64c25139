"""A light held-out evaluation for training and metadata: returns and theta IAE per episode.

The benchmark (``benchmarks.rollout``) is the reference evaluator; ``agents`` sits below it in
the layers and cannot import it, so this is the same loop reduced to what training needs: one
native vector env with one sub-environment per seed, deterministic actions, and the theta IAE
``sum_k |theta_k - theta_c,k| dt`` over the rows where the episode is alive (row 0 included, the
row of a termination included, as in ``benchmarks.rollout``).
"""

from __future__ import annotations

import numpy as np

from hfv_gym.vector_env import HFVVectorEnv


def evaluate(policy, scenario: str, seeds, env_kwargs: dict | None = None) -> dict:
    """Run ``policy`` on ``scenario`` once per seed; summary of returns and theta IAE."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must be a non-empty list of integers")
    venv = HFVVectorEnv(num_envs=len(seeds), scenario=scenario, **(env_kwargs or {}))
    dt = venv.config.dt
    obs, info = venv.reset(seed=seeds)
    N = len(seeds)
    iae = np.abs(info["state"][:, 2] - info["reference"][:, 2]) * dt
    returns = np.zeros(N)
    done = np.zeros(N, dtype=bool)
    terminated_any = np.zeros(N, dtype=bool)
    state, episode_start = None, np.ones(N, dtype=bool)
    for _ in range(venv.max_episode_steps):
        action, state = policy.predict(
            obs, state=state, episode_start=episode_start, deterministic=True
        )
        episode_start = np.zeros(N, dtype=bool)
        obs, reward, terminated, truncated, info = venv.step(
            np.asarray(action, np.float32).reshape(N, 1)
        )
        alive = ~done
        returns += np.where(alive, reward, 0.0)
        iae += np.where(alive, np.abs(info["state"][:, 2] - info["reference"][:, 2]) * dt, 0.0)
        terminated_any |= terminated & alive
        done |= terminated | truncated
        if done.all():
            break
    return {
        "scenario": scenario,
        "seeds": [seeds[0], seeds[-1]],
        "n_episodes": N,
        "theta_iae_median": float(np.median(iae)),
        "theta_iae_mean": float(np.mean(iae)),
        "return_mean": float(np.mean(returns)),
        "n_terminated": int(terminated_any.sum()),
        "theta_iae": iae.tolist(),
    }
