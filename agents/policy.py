"""A trained model as a policy: the saved observation normalization applied before ``predict``."""

from __future__ import annotations

import numpy as np


class LearnedPolicy:
    """``model.predict`` on observations normalized as in training (``VecNormalize`` statistics).

    ``normalizer`` is the unpickled ``VecNormalize`` of the run (its ``venv`` is not needed) or
    None. Same ``predict(observation, state, episode_start, deterministic)`` as every policy.
    """

    def __init__(self, model, normalizer=None, label: str | None = None):
        self.model = model
        self.normalizer = normalizer
        self.label = label or type(model).__name__

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float32)
        if self.normalizer is None or not self.normalizer.norm_obs:
            return obs
        return self.normalizer.normalize_obs(obs).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = self.normalize(observation)
        if episode_start is None and state is not None:
            episode_start = np.zeros(len(obs) if obs.ndim == 2 else 1, dtype=bool)
        return self.model.predict(
            obs, state=state, episode_start=episode_start, deterministic=deterministic
        )
