"""The single Gymnasium environment ``hfv_gym/HFV-v1`` (and ``HFV-v0``, its earlier observation)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from hfv_gym.actuator import Actuator
from hfv_gym.core import DesignModel, EnvConfig, validate_seed
from hfv_gym.scenarios import EpisodeDraw, Scenario
from hfv_gym.vector_env import INFO_ROWS, HFVVectorEnv


class HFVEnv(gym.Env):
    """Longitudinal pitch control of a variable-structure (morphing) hypersonic vehicle.

    ## Description

    The linearised short-period and pitch dynamics of the paper "Adaptive Hybrid Compensation
    Control of Inertia Uncertainty and Disturbance for Variable Structure Hypersonic Vehicle"::

        xdot = (A + A_VS) x + (B + B_VS) delta_e + d(t)                          (eq 57)

    with state ``x = [alpha, q, theta]`` (deviations from trim). The wing area changes by ``dS``
    in a morph (eq 80), the pitch inertia is drawn per episode (eq 81), the trim flight-path angle
    carries an unknown modelling error ``d_mu*`` (eq 15), and a sea-skimming disturbance acts on
    all three state derivatives (eq 82; its theta component is unmatched). Each step advances the
    plant exactly (zero-order hold, :mod:`hfv_gym.integration`). What is random, and how, is the
    scenario's business (:mod:`hfv_gym.scenarios`).

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the elevator command as a fraction of the position limit
    (10 deg for every named actuator). ``actuator`` (a name in ``hfv_gym.ACTUATORS`` or a
    :class:`hfv_gym.Actuator`) is the elevator: ``"ideal"``, the paper's, takes the clipped
    command at once and holds it over the step (with ``elevator_rate_limit_deg``, moving at most
    that rate times ``dt`` per step); a servo (``"fast"``, ``"realistic"``) is a second-order
    system with rate and position limits whose deflection and rate are plant states
    (:mod:`hfv_gym.actuator`). The scenario names its actuator; the argument replaces it.

    ## Observation Space

    ``Box(-1e4, 1e4, (18,), float32)`` (v1); the table is in :mod:`hfv_gym.observation`:
    measured state (deg, deg/s), references, tracking errors, backward-difference rates,
    ``dS / dS_max``, the previous command, the tracked-channel mask and the measured deflection.
    Measurements are ``sensor_delay_steps`` steps old (the scenario's, or the argument) and carry
    Gaussian noise of the scenario's ``sensor_noise`` standard deviation (SI units).

    ## Rewards

    Bounded tracking terms minus control penalties, ``r in [-0.21, 1]``; the formula is in
    :mod:`hfv_gym.reward`.

    ## Implementation

    A thin shell over :class:`hfv_gym.vector_env.HFVVectorEnv` at ``num_envs = 1``: the same
    compiled step (:mod:`hfv_gym.step`), so a single environment and sub-environment ``i`` of a
    vector environment seeded alike give the same bits.

    ## Starting State

    ``x0`` of the episode draw (zero in the paper scenarios), ``dS = 0``, elevator at trim.

    ## Episode End

    Terminated (loss of control) when ``|alpha| > alpha_limit_deg`` or ``|theta| >
    theta_limit_deg`` (both 30 deg by default) on the true state, or when the state is no longer
    finite (with a ``RuntimeWarning``). Truncated at the scenario's duration: 2000 steps, the
    paper's 20 s, at the default ``dt = 0.01`` (``gymnasium.make``'s ``max_episode_steps``
    truncates earlier). Stepping an episode that has ended, or before the first ``reset``,
    raises ``RuntimeError``: call ``reset``.

    ## Information

    ``info`` carries the hidden truth for logging and evaluation only, never seen by a policy:
    ``t`` (s), ``state`` (true x), ``elevator`` (the actual deflection, rad),
    ``elevator_command`` (rad), ``elevator_rate`` (rad/s), ``dS`` (m^2), ``disturbance`` (d(t)),
    ``reference``, ``inertia`` (kg m^2), ``d_mu`` (rad): the fields of
    :data:`hfv_gym.layouts.INFO`.

    ## Arguments

    ``gymnasium.make("hfv_gym/HFV-v1", scenario="paper-hybrid", dt=0.01, preset=None,
    params=None, actuator=None, elevator_limit_deg=None, elevator_rate_limit_deg=None,
    sensor_delay_steps=None, sensor_noise=None, alpha_limit_deg=30.0, theta_limit_deg=30.0,
    morph_rate=1000.0)``; ``None``: the scenario's. ``scenario`` is a name from
    ``hfv_gym.SCENARIOS`` or a :class:`~hfv_gym.scenarios.Scenario`; ``sensor_noise`` overrides
    the scenario's noise level. ``reset(options={"draw": EpisodeDraw(...)})`` forces a draw.
    Classical controllers take :meth:`design_model`, the nominal model without hidden draws.

    ## Version History

    * v1: the elevator servo and the sensor delay; the observation gains the measured
      deflection (entry 17). Its first 17 entries are v0's, bit for bit, on v0's tasks.
    * v0: the 17-entry observation; the ideal, undelayed elevator only (an actuated scenario
      is refused by name). Agents trained on it run on the tasks of the ideal elevator.
    """

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(
        self,
        scenario: str | Scenario = "paper-hybrid",
        dt: float = 0.01,
        preset: str | None = None,
        params=None,
        actuator: str | Actuator | None = None,
        elevator_limit_deg: float | None = None,
        elevator_rate_limit_deg: float | None = None,
        sensor_delay_steps: int | None = None,
        sensor_noise: float | None = None,
        alpha_limit_deg: float = 30.0,
        theta_limit_deg: float = 30.0,
        morph_rate: float = 1000.0,
        observation_version: int = 1,
        render_mode: str | None = None,
    ) -> None:
        self._batch = HFVVectorEnv(
            num_envs=1, scenario=scenario, dt=dt, preset=preset, params=params, actuator=actuator,
            elevator_limit_deg=elevator_limit_deg, elevator_rate_limit_deg=elevator_rate_limit_deg,
            sensor_delay_steps=sensor_delay_steps, sensor_noise=sensor_noise,
            alpha_limit_deg=alpha_limit_deg, theta_limit_deg=theta_limit_deg,
            morph_rate=morph_rate, observation_version=observation_version,
            render_mode=render_mode, num_threads=1,
        )  # fmt: skip
        self.observation_version = self._batch.observation_version
        self.observation_labels = self._batch.observation_labels
        self.config: EnvConfig = self._batch.config
        self.action_space = self._batch.single_action_space
        self.observation_space = self._batch.single_observation_space
        self._ended = True  # no episode running yet
        self._key: int | None = None

    def design_model(self) -> DesignModel:
        """The nominal design model for classical controllers (no hidden draw)."""
        return self._batch.design_model()

    @property
    def draw(self) -> EpisodeDraw:
        """The running episode's draw (hidden truth: for evaluation and logging only)."""
        return self._batch.draws.draw(0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. Episode ``k`` after ``reset(seed=s)`` draws from the counter stream
        ``(s, k)`` (:mod:`hfv_gym.streams`): nothing that happened in earlier episodes changes it.
        ``options={"draw": EpisodeDraw(...)}`` forces the draw."""
        seed = validate_seed(seed)
        if options is not None:
            if not isinstance(options, dict) or sorted(options) not in ([], ["draw"]):
                raise ValueError(
                    f"options must be None or {{'draw': EpisodeDraw}}, got {options!r}"
                )
            draw = options.get("draw")
            if draw is not None and not isinstance(draw, EpisodeDraw):
                raise ValueError(f"options['draw'] must be an EpisodeDraw, got {draw!r}")
            options = None if draw is None else {"draws": [draw]}
        super().reset(seed=seed)
        if seed is None and self._key is None:
            seed = int(self.np_random.integers(2**62))  # the key from the env's own generator
        if seed is not None:
            self._key = seed
        obs, info = self._batch._reset_arrays(seed, options)
        self._ended = False
        return obs[0], _single(info[0])

    def step(self, action):
        if self._ended:
            raise RuntimeError(
                "step() on an episode that has ended (or before reset()): call reset() first"
            )
        if not (type(action) is np.ndarray and action.shape == (1,)):
            action = validate_action(action)
        obs, reward, terminated, truncated, info = self._batch._step_arrays(action)[:5]
        terminated, truncated = bool(terminated[0]), bool(truncated[0])
        self._ended = terminated or truncated
        return obs[0], float(reward[0]), terminated, truncated, _single(info[0])


def validate_action(action: Any) -> np.ndarray:
    """The action as float64 of shape ``(1,)``; ValueError naming a bad one."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"action must be numeric, got {action!r}") from err
    if a.shape != (1,):
        raise ValueError(f"action must have shape (1,), got shape {a.shape}: {action!r}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {action!r}")
    return a


def _single(row: np.ndarray) -> dict:
    """``info`` of one environment from its info row: floats and ``(3,)`` arrays."""
    values = row.tolist()
    return {name: values[rows] if type(rows) is int else row[rows] for name, rows in INFO_ROWS}
