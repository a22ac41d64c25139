"""hfv-gym: a Gymnasium benchmark of a variable-structure hypersonic vehicle's pitch control.

>>> import gymnasium as gym, hfv_gym
>>> env = gym.make("hfv_gym/HFV-v1", scenario="pitch-actuated")
>>> obs, info = env.reset(seed=0)
>>> obs.shape
(18,)
"""

from gymnasium.envs.registration import register

from hfv_gym.actuator import ACTUATORS, Actuator, get_actuator
from hfv_gym.core import DesignModel, EnvConfig, make_config
from hfv_gym.observation import OBSERVATION_LABELS, Measurement, decode
from hfv_gym.params import PRESETS, VehicleParams, make_params
from hfv_gym.plant import (
    dynamic_coefficients,
    flight_path_angle,
    linear_model,
    normal_overload,
    outputs,
)
from hfv_gym.scenarios import SCENARIOS, EpisodeDraw, Range, Scenario, get_scenario

ENV_ID = "hfv_gym/HFV-v1"
#: The earlier version: the 17-entry observation, the ideal elevator only.
ENV_ID_V0 = "hfv_gym/HFV-v0"
#: The paper's 20 s at the default dt = 0.01 s: the steps of an episode of every built-in
#: scenario. The environment truncates at its scenario's duration itself, so the registration
#: sets no time limit of its own (a custom scenario's duration is honoured by gymnasium.make).
MAX_EPISODE_STEPS = 2000

register(
    id=ENV_ID,
    entry_point="hfv_gym.env:HFVEnv",
    vector_entry_point="hfv_gym.vector_env:HFVVectorEnv",
)
#: The nonlinear winged cone (hfv_gym.winged_cone): HFV-v1's observation, action and tasks.
ENV_ID_WINGED_CONE = "hfv_gym/HFVWingedCone-v0"

register(
    id=ENV_ID_WINGED_CONE,
    entry_point="hfv_gym.winged_cone.env:WingedConeEnv",
    vector_entry_point="hfv_gym.winged_cone.vector_env:WingedConeVectorEnv",
)
register(
    id=ENV_ID_V0,
    entry_point="hfv_gym.env:HFVEnv",
    vector_entry_point="hfv_gym.vector_env:HFVVectorEnv",
    kwargs={"observation_version": 0},
)

__all__ = [
    "ACTUATORS", "Actuator", "DesignModel", "ENV_ID", "ENV_ID_V0", "get_actuator", "EnvConfig", "EpisodeDraw", "MAX_EPISODE_STEPS", "Measurement",
    "OBSERVATION_LABELS", "PRESETS", "Range", "SCENARIOS", "Scenario", "VehicleParams", "decode",
    "dynamic_coefficients", "flight_path_angle", "get_scenario", "linear_model", "make_config",
    "make_params", "normal_overload", "outputs",
    "ENV_ID_WINGED_CONE",
]  # fmt: skip
