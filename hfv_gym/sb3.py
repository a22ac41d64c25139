"""The native vector environment as a stable-baselines3 ``VecEnv`` (needs the ``rl`` extra).

stable-baselines3 expects the same-step autoreset of its own ``VecEnv`` API: when an episode
ends, ``step_wait`` returns the first observation of the next episode and puts the last one in
``info["terminal_observation"]``. :class:`HFVVectorEnv` does exactly that in ``SAME_STEP`` mode;
this adapter only reshapes its outputs. Not imported by ``hfv_gym`` itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from hfv_gym.vector_env import HFVVectorEnv

#: info keys copied from the native env into each sub-environment's info dict.
INFO_KEYS = ("t", "state", "elevator", "dS", "disturbance", "reference")


class HFVSB3VecEnv(VecEnv):
    """``HFV-v0`` batched for stable-baselines3: ``HFVSB3VecEnv(num_envs=8, scenario="train")``.

    Keyword arguments go to :class:`~hfv_gym.vector_env.HFVVectorEnv`. ``info_keys`` picks the
    hidden-truth entries copied into each info dict (default :data:`INFO_KEYS`; ``()`` is fastest).
    """

    def __init__(
        self, num_envs: int = 1, info_keys: tuple[str, ...] = INFO_KEYS, **env_kwargs: Any
    ):
        env_kwargs["autoreset_mode"] = AutoresetMode.SAME_STEP
        self.venv = HFVVectorEnv(num_envs=num_envs, **env_kwargs)
        self.info_keys = tuple(info_keys)
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self._actions: np.ndarray | None = None
        self.render_mode = None

    def design_model(self):
        return self.venv.design_model()

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seeds, options=self._options[0] if self._options else None)
        self._reset_seeds()
        self._reset_options()
        return np.ascontiguousarray(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos = [{k: info[k][i] for k in self.info_keys} for i in range(self.num_envs)]
        if dones.any():
            final_obs = info["final_obs"]
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = np.array(final_obs[i])
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return np.ascontiguousarray(obs), reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        result = getattr(self.venv, method_name)(*args, **kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))
