"""The native vector environment as a stable-baselines3 ``VecEnv`` (needs the ``rl`` extra).

stable-baselines3 expects the same-step autoreset of its own ``VecEnv`` API: when an episode
ends, ``step_wait`` returns the first observation of the next episode and puts the last one in
``info["terminal_observation"]``. Both native vector envs (:class:`HFVVectorEnv`, the linear
plant's, and :class:`~hfv_gym.winged_cone.vector_env.WingedConeVectorEnv`, the winged cone's)
do exactly that in ``SAME_STEP`` mode; this adapter only reshapes their outputs. Not imported by
``hfv_gym`` itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from hfv_gym.core import validate_seed
from hfv_gym.plants import DEFAULT_PLANT, make_vector_env

#: info keys copied from the native env into each sub-environment's info dict.
INFO_KEYS = ("t", "state", "elevator", "dS", "disturbance", "reference")
#: Methods of the native vector envs that only read what every sub-environment shares: the one
#: kind of ``env_method`` call that can be honoured for some of the sub-environments.
SHARED_QUERIES = ("design_model",)


class HFVSB3VecEnv(VecEnv):
    """A native vector env batched for stable-baselines3:
    ``HFVSB3VecEnv(num_envs=8, scenario="train")`` (HFV-v1), or with ``plant="winged-cone"``
    the nonlinear winged cone (:mod:`hfv_gym.plants`; ValueError naming another plant).

    Keyword arguments go to the plant's vector env (:class:`~hfv_gym.vector_env.HFVVectorEnv`,
    :class:`~hfv_gym.winged_cone.vector_env.WingedConeVectorEnv`). ``info_keys`` picks the
    hidden-truth entries copied into each info dict (default :data:`INFO_KEYS`, which both plants
    report; ``()`` is fastest).

    The adapter wraps ONE batched environment, so its attributes and methods belong to all
    sub-environments at once. Hence the rule for ``indices`` (an int, an iterable of ints in
    ``[0, num_envs)``, or None for all; ValueError naming any other):

    - ``get_attr(name, indices)`` returns the shared value once per requested index;
    - ``set_attr(name, value, indices)`` needs every index: setting an attribute on some
      sub-environments of a batched environment cannot be honoured, so it raises ValueError;
    - ``env_method(name, ..., indices)`` calls the method once on the batched environment and
      returns its result once per requested index; for some of the sub-environments only the
      read-only :data:`SHARED_QUERIES` are allowed (anything else would act on all of them).

    ``seed(s)`` validates ``s`` as :func:`hfv_gym.core.validate_seed` does (sub-environment
    ``i`` gets ``s + i`` at the next reset); per-environment reset options must be equal.
    """

    def __init__(
        self,
        num_envs: int = 1,
        info_keys: tuple[str, ...] = INFO_KEYS,
        plant: str = DEFAULT_PLANT,
        **env_kwargs: Any,
    ):
        env_kwargs["autoreset_mode"] = AutoresetMode.SAME_STEP
        self.plant = plant
        self.venv = make_vector_env(plant, num_envs=num_envs, **env_kwargs)
        self.info_keys = tuple(info_keys)
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self._actions: np.ndarray | None = None
        self.render_mode = None

    def design_model(self):
        return self.venv.design_model()

    def seed(self, seed: int | None = None) -> list[int | None]:
        if seed is not None:
            seed = validate_seed(seed)
            validate_seed(seed + self.num_envs - 1, f"seed + num_envs - 1 (seed = {seed})")
        return super().seed(seed)

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seeds, options=self._shared_options())
        self._reset_seeds()
        self._reset_options()
        return np.ascontiguousarray(obs)

    def _shared_options(self) -> dict | None:
        """The one options dict of the batched reset; ValueError if sub-environments differ."""
        options = self._options or [{}]
        if any(o != options[0] for o in options):
            raise ValueError(
                f"reset options must be the same for every sub-environment of a batched "
                f"environment, got {options!r}"
            )
        return options[0] or None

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
        chosen = self._get_indices(indices)
        if sorted(set(chosen)) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr({attr_name!r}, indices={chosen}) cannot be honoured: the "
                f"{self.num_envs} sub-environments are one batched environment and share their "
                "attributes; set it for all of them (indices=None)"
            )
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        chosen = self._get_indices(indices)
        some = sorted(set(chosen)) != list(range(self.num_envs))
        if some and method_name not in SHARED_QUERIES:
            raise ValueError(
                f"env_method({method_name!r}, indices={chosen}) cannot be honoured: a method "
                f"of the batched environment acts on all {self.num_envs} sub-environments; "
                f"call it for all of them (indices=None), or one of {list(SHARED_QUERIES)}"
            )
        result = getattr(self.venv, method_name)(*args, **kwargs)
        return [result] * len(chosen)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices) -> list[int]:
        """``indices`` as a list of ints in ``[0, num_envs)``; ValueError naming a bad one."""
        if indices is None:
            return list(range(self.num_envs))
        many = not isinstance(indices, (int, np.integer))
        try:
            chosen = list(indices) if many else [indices]
        except TypeError:
            raise ValueError(
                f"indices must be None, an int or a list of ints, got {indices!r}"
            ) from None
        for i in chosen:
            if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
                raise ValueError(f"indices must be ints, got {i!r} in {indices!r}")
            if not 0 <= i < self.num_envs:
                raise ValueError(
                    f"index {i} out of range for {self.num_envs} sub-environments: {indices!r}"
                )
        return [int(i) for i in chosen]
