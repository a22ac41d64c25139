"""A trained model as a policy: the saved observation normalization applied before ``predict``."""

from __future__ import annotations

import numpy as np

from hfv_gym.observation import OBSERVATION_LABELS


class LearnedPolicy:
    """``model.predict`` on observations normalized as in training (``VecNormalize`` statistics).

    ``normalizer`` is the unpickled ``VecNormalize`` of the run (its ``venv`` is not needed) or
    None. Same ``predict(observation, state, episode_start, deterministic)`` as every policy.
    ``observation_version`` is the environment version it observes (HFV-v0: 17 entries, HFV-v1:
    18): an observation of the other width is refused, naming both.
    """

    def __init__(self, model, normalizer=None, label: str | None = None,
                 observation_version: int = 1):  # fmt: skip
        self.model = model
        self.normalizer = normalizer
        self.label = label or type(model).__name__
        self.observation_version = observation_version
        space = getattr(model, "observation_space", None)  # None: a stand-in without one
        self.width = None if space is None else int(space.shape[0])

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore"):  # an overflow becomes inf, refused just below
            obs = np.asarray(observation, dtype=np.float32)
        if self.width is not None and obs.shape[-1:] != (self.width,):
            raise ValueError(
                f"{self.label} observes HFV-v{self.observation_version} ({self.width} entries); "
                f"got an observation of shape {obs.shape}: run it on an environment made with "
                f"observation_version={self.observation_version}"
            )
        self._check_finite(observation, obs)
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

    def _check_finite(self, observation, obs: np.ndarray) -> None:
        """A NaN or infinity would come out of the network as a torch distribution error."""
        bad = np.argwhere(~np.isfinite(obs))
        if not len(bad):
            return
        index = tuple(int(i) for i in bad[0])
        entry = index[-1] if index else None
        name = (
            f" ({OBSERVATION_LABELS[entry]})"
            if entry is not None
            else ""
        )
        value = np.asarray(observation)[index]
        raise ValueError(
            f"{self.label}: observation entry {list(index)}{name} is {value}; "
            f"a learned agent needs finite observations ({len(bad)} non-finite entries)"
        )
