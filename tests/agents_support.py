"""Shared helpers of the ``test_agents_*`` tests: a stateful stand-in controller, small runs.

Not a test module (no ``test_`` prefix); the tests import it from their own directory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from conftest import stabilising_action

from agents.config import TrainConfig
from agents.hyperparams import ZOO_DIR

#: An agent as HFV-v0 shipped it (17 entries): td3 as trained at 7550e45, kept as test data.
HFV_V0_AGENT = str(Path(__file__).parent / "data" / "hfv_v0" / "td3")


class IntegralStandIn:
    """A stand-in classical controller: the tests' state feedback plus integral of theta error.

    Its state (the integral, one entry per environment) must be reset where an episode starts,
    so it exercises the residual machinery's state handling.
    """

    label = "integral-stand-in"

    def __init__(self, gain: float = 2.0, dt: float = 0.01):
        self.gain, self.dt = gain, dt

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float64))
        integral = np.zeros(len(obs)) if state is None else np.array(state, dtype=np.float64)
        if episode_start is not None:
            integral[np.asarray(episode_start, dtype=bool)] = 0.0
        integral = integral + obs[:, 8] * self.dt  # e_theta, deg
        shifted = obs.copy()
        shifted[:, 2] += self.gain * integral  # feedback on theta - theta_c + gain * integral
        u = stabilising_action(shifted)[:, 0]
        return np.clip(u, -1, 1).astype(np.float32)[:, None], integral


def small_hyperparams(tmp_path, algo: str, **changes) -> str:
    """A copy of the zoo file of ``algo`` with ``changes`` in every entry (each plant's), for
    runs of a few hundred steps."""
    with open(ZOO_DIR / f"{algo}.yml") as f:
        content = yaml.safe_load(f)
    content = {env_id: {**entry, **changes} for env_id, entry in content.items()}
    path = tmp_path / f"{algo}_small.yml"
    with open(path, "w") as f:
        yaml.safe_dump(content, f)
    return str(path)


SMALL = {
    "ppo": dict(n_steps=64, batch_size=64, n_epochs=2),
    "ppo_lstm": dict(n_steps=64, batch_size=64, n_epochs=2),
    "sac": dict(learning_starts=64, batch_size=32),
    "td3": dict(learning_starts=64, batch_size=32),
}


def small_config(tmp_path, algo: str, **changes) -> TrainConfig:
    """A run of a few hundred steps into ``tmp_path``: no progress bar, 2 eval episodes."""
    base = dict(
        algo=algo,
        timesteps=256,
        n_envs=2,
        eval_episodes=2,
        eval_freq=0,
        checkpoint_freq=128,
        runs_dir=str(tmp_path / "runs"),
        progress_bar=False,
        verbose=0,
        hyperparams=small_hyperparams(tmp_path, algo, **SMALL[algo]),
    )
    base.update(changes)
    return TrainConfig(**base)
