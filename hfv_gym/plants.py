"""The two plants by name, for code that runs either: ``"linear"`` (HFV-v1, the paper's linear
pitch model) and ``"winged-cone"`` (HFVWingedCone-v0, the nonlinear winged cone of
``docs/winged-cone.md``). Both take the same scenarios, actions and observations (HFV-v1's), so a
policy or a training run differs only in the name. The vector env of each is the one its
Gymnasium registration names (``vector_entry_point``), imported when first asked for: the winged
cone's compiled step is not loaded by a user of the linear plant.
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from hfv_gym import ENV_ID, ENV_ID_WINGED_CONE

#: Plant name -> its Gymnasium id.
PLANTS = {"linear": ENV_ID, "winged-cone": ENV_ID_WINGED_CONE}
DEFAULT_PLANT = "linear"


def plant_env_id(plant: str) -> str:
    """The Gymnasium id of ``plant``; ValueError naming it and the valid names otherwise."""
    if not isinstance(plant, str) or plant not in PLANTS:
        raise ValueError(f"unknown plant {plant!r}; valid plants: {list(PLANTS)}")
    return PLANTS[plant]


def vector_env_class(plant: str) -> type:
    """The native vector env class of ``plant`` (``HFVVectorEnv`` or ``WingedConeVectorEnv``)."""
    return load_env_creator(gym.spec(plant_env_id(plant)).vector_entry_point)


def make_vector_env(plant: str, num_envs: int = 1, **kwargs):
    """``num_envs`` sub-environments of ``plant``; ``kwargs`` go to its vector env."""
    return vector_env_class(plant)(num_envs=num_envs, **kwargs)
