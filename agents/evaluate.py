"""A light held-out evaluation for training and metadata: returns and theta IAE per episode.

The benchmark (``benchmarks.rollout``) is the reference evaluator; ``agents`` sits below it in
the layers and cannot import it, so this is the same loop reduced to what training needs: one
native vector env with one sub-environment per seed and deterministic actions. It keeps each
episode's alive rows (row 0 included, the row of a termination included, as in
``benchmarks.rollout``) and scores theta on them with :func:`hfv_gym.metrics.tracking_iae`, the
benchmark's own definition, so the numbers here are the benchmark's.
"""

from __future__ import annotations

import numpy as np

from hfv_gym.metrics import tracking_iae
from hfv_gym.plants import DEFAULT_PLANT, make_vector_env

THETA = 2  # index of theta in the state and reference vectors


def evaluate(policy, scenario: str, seeds, env_kwargs: dict | None = None,
             plant: str = DEFAULT_PLANT) -> dict:  # fmt: skip
    """Run ``policy`` on ``scenario`` of ``plant`` (:mod:`hfv_gym.plants`) once per seed;
    summary of returns and theta IAE. The winged cone observes HFV-v1's 18 entries only: a
    policy of HFV-v0 is refused there, naming both."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must be a non-empty list of integers")
    version = getattr(policy, "observation_version", 1)
    kwargs = dict(env_kwargs or {})
    if plant == DEFAULT_PLANT:
        kwargs = {"observation_version": version, **kwargs}
    elif version != 1:
        raise ValueError(f"policy {getattr(policy, 'label', policy)!r} observes HFV-v{version}; "
                         f"plant {plant!r} has HFV-v1's observation only")  # fmt: skip
    venv = make_vector_env(plant, num_envs=len(seeds), scenario=scenario, **kwargs)
    obs, info = venv.reset(seed=seeds)
    N = len(seeds)
    theta = [info["state"][:, THETA].copy()]
    theta_c = [info["reference"][:, THETA].copy()]
    n_rows = np.ones(N, dtype=int)  # alive rows recorded per episode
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
        theta.append(info["state"][:, THETA].copy())
        theta_c.append(info["reference"][:, THETA].copy())
        n_rows += alive
        terminated_any |= terminated & alive
        done |= terminated | truncated
        if done.all():
            break
    theta, theta_c = np.stack(theta), np.stack(theta_c)
    t = np.arange(len(theta)) * venv.config.dt
    iae = np.array(
        [
            tracking_iae(t[:n], theta[:n, i], theta_c[:n, i], bool(terminated_any[i]))
            for i, n in enumerate(n_rows)
        ]
    )
    return {
        "scenario": scenario,
        "plant": plant,
        "seeds": [seeds[0], seeds[-1]],
        "n_episodes": N,
        "theta_iae_median": float(np.median(iae)),
        "theta_iae_mean": float(np.mean(iae)),
        "return_mean": float(np.mean(returns)),
        "n_terminated": int(terminated_any.sum()),
        "theta_iae": iae.tolist(),
    }
