"""The single Gymnasium environment ``hfv_gym/HFVWingedCone-v0``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from hfv_gym.actuator import Actuator
from hfv_gym.core import DesignModel, EnvConfig, validate_seed
from hfv_gym.env import validate_action
from hfv_gym.scenarios import EpisodeDraw, Scenario
from hfv_gym.winged_cone.vector_env import INFO_ROWS, WingedConeVectorEnv


class WingedConeEnv(gym.Env):
    """Pitch control of the NASA winged cone, nonlinear, with the morphing paper's tasks.

    ## Description

    The five-state longitudinal model of Wang and Stengel (JGCD 23(4), 2000) with the fits of
    the NASA winged cone (A5-A13), the engine's second-order throttle dynamics and the
    elevator of :mod:`hfv_gym.actuator` (:mod:`hfv_gym.winged_cone.dynamics`), flown from its
    trim (:mod:`hfv_gym.winged_cone.trim`; ``condition="wc-m15"``: Mach 15 at 110000 ft). The
    morphing paper's variable structure acts as in HFV-v1: the area ``S + dS`` of eq 80 scales
    lift, drag and pitching moment, the pitch inertia is drawn per episode (eq 81), the actual
    trim flight-path angle is ``d_mu*`` (eq 15), and the disturbance of eq 82 adds to
    ``alpha_dot``, ``q_dot`` and ``theta_dot``. Its linearization at trim, reduced to
    ``[alpha, q, theta]``, is ``hfv_gym.linear_model`` of the ``wc-m15`` preset
    (:meth:`design_model`). Each control step of ``dt`` is integrated by fourth-order
    Runge-Kutta substeps (``substeps``: 1 with the ideal elevator, 2 with a servo; 50 over the
    morph). ``docs/winged-cone.md`` is the full manual.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the elevator command, a deviation from the trim deflection,
    as a fraction of the position limit (10 deg), exactly as in HFV-v1; the limits apply to the
    deviation. ``actuator``, ``elevator_limit_deg``, ``elevator_rate_limit_deg``: as HFV-v1's.

    ## Observation Space

    ``Box(-1e4, 1e4, (18,), float32)``: HFV-v1's entries (:mod:`hfv_gym.observation`), with
    the state ``[alpha, q, theta]`` the deviations from trim, in deg and deg/s.

    ## Rewards

    HFV-v1's (:mod:`hfv_gym.reward`).

    ## Starting State

    The trim with the draw's ``x0``, the flight path at ``d_mu* + theta0 - alpha0``; airspeed,
    altitude, throttle and elevator at trim.

    ## Throttle

    ``throttle="autothrottle"`` (default): a PI on the airspeed
    (:class:`~hfv_gym.winged_cone.vector_env.Autothrottle`) holds V near trim as the flight
    path changes; ``"trim"``: the throttle command stays at its trim value.

    ## Episode End

    Terminated when ``|alpha - alpha*|`` or ``|theta - theta*|`` exceeds its limit (30 deg) or
    a state is no longer finite (with a ``RuntimeWarning``); truncated at the scenario's
    duration. Stepping an ended episode, or before ``reset``, raises ``RuntimeError``.

    ## Information

    HFV-v1's keys (``state`` the deviations from trim, ``elevator`` the deflection from trim,
    ``inertia`` in kg m^2, ``dS`` in m^2), and ``airspeed`` (ft/s), ``altitude`` (ft),
    ``mach``, ``flight_path_angle`` (rad) and ``throttle``.

    ## Arguments

    ``gymnasium.make("hfv_gym/HFVWingedCone-v0", scenario="pitch-hybrid", dt=0.01,
    condition="wc-m15", throttle="autothrottle", elevator_lift=False, actuator=None,
    elevator_limit_deg=None, elevator_rate_limit_deg=None, sensor_delay_steps=None,
    sensor_noise=None, alpha_limit_deg=30.0, theta_limit_deg=30.0, morph_rate=1000.0,
    substeps=None)``; ``condition`` is ``"wc-m15"`` or ``"table2"`` (Mach 7 at the paper's
    density, 1615 ft below sea level in the fits' atmosphere); ``elevator_lift`` adds the
    optional elevator lift (its design model is then built at that trim, with that term).

    ## Version History

    * v0: the first version.
    """

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(
        self,
        scenario: str | Scenario = "pitch-hybrid",
        dt: float = 0.01,
        condition: str = "wc-m15",
        throttle: str = "autothrottle",
        elevator_lift: bool = False,
        actuator: str | Actuator | None = None,
        elevator_limit_deg: float | None = None,
        elevator_rate_limit_deg: float | None = None,
        sensor_delay_steps: int | None = None,
        sensor_noise: float | None = None,
        alpha_limit_deg: float = 30.0,
        theta_limit_deg: float = 30.0,
        morph_rate: float = 1000.0,
        substeps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        self._batch = WingedConeVectorEnv(
            num_envs=1, scenario=scenario, dt=dt, condition=condition, throttle=throttle,
            elevator_lift=elevator_lift, actuator=actuator, elevator_limit_deg=elevator_limit_deg,
            elevator_rate_limit_deg=elevator_rate_limit_deg, sensor_delay_steps=sensor_delay_steps,
            sensor_noise=sensor_noise, alpha_limit_deg=alpha_limit_deg,
            theta_limit_deg=theta_limit_deg, morph_rate=morph_rate, substeps=substeps,
            render_mode=render_mode, num_threads=1,
        )  # fmt: skip
        self.config: EnvConfig = self._batch.config
        self.trim = self._batch.trim
        self.observation_labels = self._batch.observation_labels
        self.action_space = self._batch.single_action_space
        self.observation_space = self._batch.single_observation_space
        self._ended = True
        self._key: int | None = None

    def design_model(self) -> DesignModel:
        """The nominal design model for classical controllers (the ``wc-m15`` linear preset)."""
        return self._batch.design_model()

    @property
    def draw(self) -> EpisodeDraw:
        """The running episode's draw (hidden truth)."""
        return self._batch.draws.draw(0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``options={"draw": EpisodeDraw(...)}`` forces the draw."""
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
            seed = int(self.np_random.integers(2**62))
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


def _single(row: np.ndarray) -> dict:
    values = row.tolist()
    return {name: values[rows] if type(rows) is int else row[rows] for name, rows in INFO_ROWS}
