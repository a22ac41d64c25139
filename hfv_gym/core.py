"""What the single and the vectorized environment share: configuration, the public design model,
and the per-episode plant set-up (pure functions of the configuration and the episode draws)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hfv_gym.integration import exosystem_state, zoh_transition
from hfv_gym.observation import Measurement, decode
from hfv_gym.params import PRESETS, VehicleParams
from hfv_gym.plant import linear_model
from hfv_gym.scenarios import DrawBatch, Range, Scenario, get_scenario

DEG = math.pi / 180.0


@dataclass(frozen=True)
class EnvConfig:
    """Everything that fixes an environment apart from the random draws (SI units)."""

    scenario: Scenario
    params: VehicleParams
    dt: float = 0.01  # control step, s
    elevator_limit: float = 10.0 * DEG  # position limit, rad
    elevator_rate_limit: float | None = None  # rate limit, rad/s; None: no rate limit
    alpha_limit: float = 30.0 * DEG  # loss of control beyond |alpha| > alpha_limit, rad
    theta_limit: float = 30.0 * DEG  # loss of control beyond |theta| > theta_limit, rad
    morph_rate: float = 1000.0  # steepness of the tanh of eq 80, 1/s

    def __post_init__(self) -> None:
        checks = {
            "dt": self.dt,
            "elevator_limit": self.elevator_limit,
            "alpha_limit": self.alpha_limit,
            "theta_limit": self.theta_limit,
            "morph_rate": self.morph_rate,
        }
        if self.elevator_rate_limit is not None:
            checks["elevator_rate_limit"] = self.elevator_rate_limit
        for name, value in checks.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")

    @property
    def steps_per_episode(self) -> int:
        return int(round(self.scenario.duration / self.dt))


def make_config(
    scenario: str | Scenario = "paper-hybrid",
    *,
    dt: float = 0.01,
    preset: str | None = None,
    params: VehicleParams | None = None,
    elevator_limit_deg: float = 10.0,
    elevator_rate_limit_deg: float | None = None,
    sensor_noise: float | None = None,
    alpha_limit_deg: float = 30.0,
    theta_limit_deg: float = 30.0,
    morph_rate: float = 1000.0,
) -> EnvConfig:
    """Build and validate an :class:`EnvConfig` from the environment's keyword arguments."""
    scenario = get_scenario(scenario)
    if sensor_noise is not None:
        if not (math.isfinite(sensor_noise) and sensor_noise >= 0):
            raise ValueError(f"sensor_noise must be finite and >= 0, got {sensor_noise!r}")
        scenario = dataclasses.replace(scenario, sensor_noise=Range.fixed(sensor_noise))
    if params is None:
        name = preset or scenario.preset
        if name not in PRESETS:
            raise ValueError(f"unknown parameter preset {name!r}; valid presets: {sorted(PRESETS)}")
        params = PRESETS[name]
    elif preset is not None:
        raise ValueError("pass either preset or params, not both")
    rate = None if elevator_rate_limit_deg is None else elevator_rate_limit_deg * DEG
    for name, value in (
        ("elevator_limit_deg", elevator_limit_deg),
        ("alpha_limit_deg", alpha_limit_deg),
        ("theta_limit_deg", theta_limit_deg),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return EnvConfig(
        scenario=scenario,
        params=params,
        dt=dt,
        elevator_limit=elevator_limit_deg * DEG,
        elevator_rate_limit=rate,
        alpha_limit=alpha_limit_deg * DEG,
        theta_limit=theta_limit_deg * DEG,
        morph_rate=morph_rate,
    )


@dataclass(frozen=True)
class DesignModel:
    """What a classical controller may know: the nominal plant and the task, never a hidden draw.

    The nominal model has the nominal inertia ``Iy0`` and no modelling error (``d_mu* = 0``); the
    actual inertia, ``d_mu*`` and the disturbance of each episode stay inside the environment.
    """

    params: VehicleParams  # nominal vehicle parameters
    dt: float  # control step, s
    elevator_limit: float  # rad
    elevator_rate_limit: float | None  # rad/s
    tracked: tuple[bool, bool, bool]  # channels the task tracks

    def linear_model(self, dS: float | np.ndarray = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Nominal ``(A + A_VS, B + B_VS)`` at area change ``dS`` (eqs 24, 26)."""
        return linear_model(self.params, dS, None, 0.0)

    def decode(self, obs: np.ndarray) -> Measurement:
        """Observation -> SI units (see :mod:`hfv_gym.observation`)."""
        return decode(obs, self.params.dS_max, self.elevator_limit)

    def action_from_elevator(self, delta_e: np.ndarray) -> np.ndarray:
        """Elevator deflection (rad) -> normalised action in [-1, 1] (clipped)."""
        return np.clip(np.asarray(delta_e, dtype=float) / self.elevator_limit, -1.0, 1.0)


def design_model(config: EnvConfig) -> DesignModel:
    return DesignModel(
        params=config.params,
        dt=config.dt,
        elevator_limit=config.elevator_limit,
        elevator_rate_limit=config.elevator_rate_limit,
        tracked=config.scenario.tracked,
    )


def validate_draws(config: EnvConfig, draws: DrawBatch) -> None:
    """Reject draws the plant cannot take (positive inertia, the eq 17 bound on dS)."""
    bad = ~(draws.inertia > 0) | ~np.isfinite(draws.inertia)
    if bad.any():
        raise ValueError(f"inertia must be > 0, got {draws.inertia[bad][0]!r}")
    over = np.abs(draws.morph_amplitude) > config.params.dS_max
    if over.any():
        raise ValueError(
            f"|dS| = {abs(draws.morph_amplitude[over][0])} exceeds dS_max = "
            f"{config.params.dS_max} (eq 17)"
        )


def episode_map(config: EnvConfig, draws: DrawBatch, dS, out=None, threads: int = 1):
    """One-step maps ``(n, 5, 6)`` of ``n`` episodes at constant area change ``dS`` (m^2),
    written into ``out`` if given, on ``threads`` threads with numba
    (:func:`hfv_gym.integration.zoh_transition`)."""
    A, B = linear_model(config.params, dS, draws.inertia, draws.d_mu)
    return zoh_transition(
        A, B, draws.disturbance_amplitude, draws.disturbance_frequency, config.dt, out, threads
    )


def initial_plant_states(draws: DrawBatch) -> np.ndarray:
    """``z0 = [x0, sin(phase), cos(phase)]`` at t = 0, shape ``(n, 5)``."""
    w = exosystem_state(0.0, draws.disturbance_frequency, draws.disturbance_phase)
    return np.concatenate([draws.x0, w], axis=1)
