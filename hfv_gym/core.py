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
        if not isinstance(self.scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {self.scenario!r}")
        if not isinstance(self.params, VehicleParams):
            raise ValueError(
                f"params must be a hfv_gym.VehicleParams (see hfv_gym.make_params), "
                f"got {type(self.params).__name__}: {self.params!r}"
            )
        for name in ("dt", "elevator_limit", "alpha_limit", "theta_limit", "morph_rate"):
            positive_number(name, getattr(self, name))
        if self.elevator_rate_limit is not None:
            positive_number("elevator_rate_limit", self.elevator_rate_limit)
        if self.steps_per_episode < 1:
            raise ValueError(
                f"the scenario's duration {self.scenario.duration} s is shorter than dt = {self.dt}"
            )
        try:
            A, B = linear_model(self.params, self.params.dS_max)
        except (OverflowError, FloatingPointError) as err:
            raise ValueError(f"params give a plant out of floating-point range ({err}): "
                             f"{self.params!r}") from err  # fmt: skip
        if not (np.isfinite(A).all() and np.isfinite(B).all()):
            raise ValueError(f"params give a non-finite plant (A = {A.tolist()}): {self.params!r}")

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
    """Build and validate an :class:`EnvConfig` from the environment's keyword arguments.

    ``params`` (a :class:`VehicleParams`) is the vehicle of both the plant and the design model:
    the scenario's inertia draw (eq 81) is around ``params.Iy0`` and its morph amplitude a
    fraction of ``params.dS_max``.
    """
    scenario = get_scenario(scenario)
    if sensor_noise is not None:
        sensor_noise = real_number("sensor_noise", sensor_noise)
        if not sensor_noise >= 0:
            raise ValueError(f"sensor_noise must be finite and >= 0, got {sensor_noise!r}")
        scenario = dataclasses.replace(scenario, sensor_noise=Range.fixed(sensor_noise))
    if params is None:
        name = scenario.preset if preset is None else preset
        if not isinstance(name, str) or name not in PRESETS:
            raise ValueError(f"unknown parameter preset {name!r}; valid presets: {sorted(PRESETS)}")
        params = PRESETS[name]
    elif preset is not None:
        raise ValueError("pass either preset or params, not both")
    rate = None
    if elevator_rate_limit_deg is not None:
        rate = positive_number("elevator_rate_limit_deg", elevator_rate_limit_deg) * DEG
    return EnvConfig(
        scenario=scenario,
        params=params,
        dt=positive_number("dt", dt),
        elevator_limit=positive_number("elevator_limit_deg", elevator_limit_deg) * DEG,
        elevator_rate_limit=rate,
        alpha_limit=positive_number("alpha_limit_deg", alpha_limit_deg) * DEG,
        theta_limit=positive_number("theta_limit_deg", theta_limit_deg) * DEG,
        morph_rate=positive_number("morph_rate", morph_rate),
    )


def real_number(name: str, value) -> float:
    """``value`` as a finite float (Python or numpy reals; not bool or str); ValueError naming
    ``name`` and the value otherwise."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def positive_number(name: str, value) -> float:
    """:func:`real_number` that must be > 0."""
    value = real_number(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


#: Seeds are integers in [0, SEED_LIMIT): the streams' keys are int64 (hfv_gym.streams).
SEED_LIMIT = 2**63


def validate_seed(seed, name: str = "seed") -> int | None:
    """The one seed rule of every entry point: ``None`` or an integer (Python or numpy, not bool)
    in ``[0, 2**63)``; ValueError naming the value otherwise."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{name} must be an integer in [0, 2**63) or None, got {seed!r}")
    seed = int(seed)
    if not 0 <= seed < SEED_LIMIT:
        raise ValueError(f"{name} must be an integer in [0, 2**63) or None, got {seed!r}")
    return seed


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
    """Reject draws the plant cannot take, naming the field and the value: every entry finite
    (a morph or a command slot may be at ``inf``: none), inertia > 0, ``|d_mu*| <= 5 deg``
    (eq 15), ``|dS| <= dS_max`` (eq 17), noise >= 0, command times increasing."""
    for field in dataclasses.fields(DrawBatch):
        values = np.asarray(getattr(draws, field.name), dtype=float)
        allowed_inf = field.name in ("morph_time", "command_times")
        bad = np.isnan(values) if allowed_inf else ~np.isfinite(values)
        if allowed_inf:
            bad |= values == -np.inf
        if bad.any():
            where = np.argwhere(bad)[0]
            raise ValueError(
                f"draw {where[0]}: {field.name} must be finite, got {values[tuple(where)]!r}"
            )
    with np.errstate(invalid="ignore"):  # inf - inf between padded command slots
        increasing = np.diff(draws.command_times, axis=1, prepend=-np.inf) > 0
    checks = (
        ("inertia", draws.inertia, draws.inertia > 0, "must be > 0"),
        ("d_mu", draws.d_mu, np.abs(draws.d_mu) <= 5.0 * DEG + 1e-12, "must be within 5 deg "
         "(eq 15)"),
        ("morph_amplitude", draws.morph_amplitude,
         np.abs(draws.morph_amplitude) <= config.params.dS_max,
         f"|dS| must not exceed dS_max = {config.params.dS_max} (eq 17)"),
        ("sensor_noise", draws.sensor_noise, draws.sensor_noise >= 0, "must be >= 0"),
        ("command_times", draws.command_times,
         increasing | np.isinf(draws.command_times), "must be increasing"),
    )  # fmt: skip
    for name, values, ok, rule in checks:
        ok = np.asarray(ok)
        if not ok.all():
            where = np.argwhere(~ok)[0]
            raise ValueError(f"draw {where[0]}: {name} {rule}, got {values[tuple(where)]!r}")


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
