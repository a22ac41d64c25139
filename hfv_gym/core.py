"""What the single and the vectorized environment share: configuration, the public design model,
and the per-episode plant set-up (pure functions of the configuration and the episode draws)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hfv_gym.actuator import MAX_SENSOR_DELAY, Actuator, get_actuator, validate_delay
from hfv_gym.checks import positive_number, real_number
from hfv_gym.integration import exosystem_state, zoh_transition
from hfv_gym.observation import Measurement, decode
from hfv_gym.params import PRESET_CONDITIONS, PRESETS, VehicleParams
from hfv_gym.plant import linear_model
from hfv_gym.scenarios import DrawBatch, Range, Scenario, get_scenario

DEG = math.pi / 180.0


@dataclass(frozen=True)
class EnvConfig:
    """Everything that fixes an environment apart from the random draws (SI units). The elevator
    servo and the nominal sensor delay are the scenario's (:attr:`Scenario.actuator`, after the
    environment's overrides)."""

    scenario: Scenario
    params: VehicleParams
    dt: float = 0.01  # control step, s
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
        for name in ("dt", "alpha_limit", "theta_limit", "morph_rate"):
            positive_number(name, getattr(self, name))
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

    @property
    def actuator(self) -> Actuator:
        """The nominal elevator servo (each episode's may be drawn around it)."""
        return get_actuator(self.scenario.actuator)

    @property
    def elevator_limit(self) -> float:
        """Position limit, rad."""
        return self.actuator.position_limit

    @property
    def elevator_rate_limit(self) -> float | None:
        """Nominal rate limit, rad/s; None: none."""
        return self.actuator.rate_limit


def make_config(
    scenario: str | Scenario = "paper-hybrid",
    *,
    dt: float = 0.01,
    preset: str | None = None,
    params: VehicleParams | None = None,
    actuator: str | Actuator | None = None,
    elevator_limit_deg: float | None = None,
    elevator_rate_limit_deg: float | None = None,
    sensor_delay_steps: int | None = None,
    sensor_noise: float | None = None,
    alpha_limit_deg: float = 30.0,
    theta_limit_deg: float = 30.0,
    morph_rate: float = 1000.0,
) -> EnvConfig:
    """Build and validate an :class:`EnvConfig` from the environment's keyword arguments.

    ``params`` (a :class:`VehicleParams`) is the vehicle of both the plant and the design model:
    the scenario's inertia draw (eq 81) is around ``params.Iy0`` and its morph amplitude a
    fraction of ``params.dS_max``.

    The overrides replace what the scenario draws by one fixed value, as ``sensor_noise`` does:
    ``actuator`` (a name in ``hfv_gym.ACTUATORS`` or an :class:`Actuator`) is every episode's
    servo (the scenario's frequency and rate ranges no longer apply); ``elevator_limit_deg`` and
    ``elevator_rate_limit_deg`` replace the servo's position and rate limits;
    ``sensor_delay_steps`` is every episode's measurement delay.
    """
    scenario = get_scenario(scenario)
    if sensor_noise is not None:
        sensor_noise = real_number("sensor_noise", sensor_noise)
        if not sensor_noise >= 0:
            raise ValueError(f"sensor_noise must be finite and >= 0, got {sensor_noise!r}")
        scenario = dataclasses.replace(scenario, sensor_noise=Range.fixed(sensor_noise))
    scenario = _with_servo(scenario, actuator, elevator_limit_deg, elevator_rate_limit_deg)
    if sensor_delay_steps is not None:
        delay = validate_delay("sensor_delay_steps", sensor_delay_steps)
        scenario = dataclasses.replace(scenario, sensor_delay_steps=delay, sensor_delay_range=None)
    if params is None:
        name = scenario.preset if preset is None else preset
        if not isinstance(name, str) or name not in PRESETS:
            raise ValueError(f"unknown parameter preset {name!r}; valid presets: {sorted(PRESETS)}")
        params = PRESETS[name]
    elif preset is not None:
        raise ValueError("pass either preset or params, not both")
    return EnvConfig(
        scenario=scenario,
        params=params,
        dt=positive_number("dt", dt),
        alpha_limit=positive_number("alpha_limit_deg", alpha_limit_deg) * DEG,
        theta_limit=positive_number("theta_limit_deg", theta_limit_deg) * DEG,
        morph_rate=positive_number("morph_rate", morph_rate),
    )


def _with_servo(scenario: Scenario, actuator, limit_deg, rate_deg) -> Scenario:
    """``scenario`` with the environment's servo overrides applied (see :func:`make_config`)."""
    if actuator is None and limit_deg is None and rate_deg is None:
        return scenario
    servo = get_actuator(scenario.actuator if actuator is None else actuator)
    changes: dict = {}
    if limit_deg is not None:
        servo = dataclasses.replace(
            servo, position_limit_deg=positive_number("elevator_limit_deg", limit_deg)
        )
    if rate_deg is not None:
        servo = dataclasses.replace(
            servo, rate_limit_deg=positive_number("elevator_rate_limit_deg", rate_deg)
        )
        changes["actuator_rate_limit_deg"] = None
    if actuator is not None:
        changes.update(actuator_frequency=None, actuator_rate_limit_deg=None)
    return dataclasses.replace(scenario, actuator=servo, **changes)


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
    It holds the nominal servo and measurement delay (the episode's may be drawn around them).
    """

    params: VehicleParams  # nominal vehicle parameters
    dt: float  # control step, s
    actuator: Actuator  # the nominal elevator servo
    sensor_delay_steps: int  # the nominal measurement delay, steps
    tracked: tuple[bool, bool, bool]  # channels the task tracks
    #: The winged-cone flight condition (a name of ``hfv_gym.winged_cone.CONDITIONS``) whose trim
    #: ``params`` linearizes, set by ``hfv_gym/HFVWingedCone-v0``; None where the design model
    #: is not the winged cone's (the paper's presets). A controller that inverts the nonlinear
    #: model (``baselines``' ``ndi-nonlinear``) needs it to know the trim (V, h, alpha*, delta_e*).
    flight_condition: str | None = None
    #: That trim was solved with the optional elevator lift (``HFVWingedCone-v0``'s
    #: ``elevator_lift``); meaningful only with ``flight_condition``.
    elevator_lift: bool = False

    @property
    def elevator_limit(self) -> float:
        """Position limit, rad."""
        return self.actuator.position_limit

    @property
    def elevator_rate_limit(self) -> float | None:
        """rad/s, or None."""
        return self.actuator.rate_limit

    def linear_model(self, dS: float | np.ndarray = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Nominal ``(A + A_VS, B + B_VS)`` at area change ``dS`` (eqs 24, 26)."""
        return linear_model(self.params, dS, None, 0.0)

    def actuated_model(self, dS: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The nominal plant with the unsaturated servo: state ``[alpha, q, theta, delta,
        delta_dot]``, input the commanded deflection ``delta_c`` (rad)."""
        A, B = self.linear_model(dS)
        Aa, Ba = self.actuator.linear_model()
        F = np.zeros((5, 5))
        F[:3, :3] = A
        F[:3, 3] = B[:, 0]
        F[3:, 3:] = Aa
        G = np.zeros((5, 1))
        G[3:] = Ba
        return F, G

    def decode(self, obs: np.ndarray) -> Measurement:
        """Observation -> SI units (see :mod:`hfv_gym.observation`)."""
        return decode(obs, self.params.dS_max, self.elevator_limit)

    def action_from_elevator(self, delta_e: np.ndarray) -> np.ndarray:
        """Elevator deflection (rad) -> normalised action in [-1, 1] (clipped)."""
        return np.clip(np.asarray(delta_e, dtype=float) / self.elevator_limit, -1.0, 1.0)


def design_model(config: EnvConfig) -> DesignModel:
    """The nominal design model of ``config``; where its vehicle is a preset of
    ``PRESET_CONDITIONS`` (unchanged) it names the winged-cone trim the preset linearizes."""
    conditions = [c for p, c in PRESET_CONDITIONS.items() if config.params == PRESETS[p]]
    return DesignModel(
        params=config.params,
        dt=config.dt,
        actuator=config.actuator,
        sensor_delay_steps=config.scenario.sensor_delay_steps,
        tracked=config.scenario.tracked,
        flight_condition=conditions[0] if conditions else None,
    )


def nominal_servo(config: EnvConfig) -> dict[str, float]:
    """The environment's nominal servo and delay as the draw fields an ``EpisodeDraw`` may
    leave ``None`` (:meth:`DrawBatch.from_draws`)."""
    servo = config.actuator
    return {
        "actuator_frequency": math.inf if servo.ideal else servo.natural_frequency,
        "actuator_rate_limit": math.inf if servo.rate_limit is None else servo.rate_limit,
        "sensor_delay": float(config.scenario.sensor_delay_steps),
    }


def validate_draws(config: EnvConfig, draws: DrawBatch) -> None:
    """Reject draws the plant cannot take, naming the field and the value: every entry finite
    (a morph or a command slot may be at ``inf``: none), inertia > 0, ``|d_mu*| <= 5 deg``
    (eq 15), ``|dS| <= dS_max`` (eq 17), noise >= 0, command times increasing."""
    for field in dataclasses.fields(DrawBatch):
        values = np.asarray(getattr(draws, field.name), dtype=float)
        allowed_inf = field.name in ("morph_time", "command_times", "actuator_frequency",
                                     "actuator_rate_limit")
        bad = np.isnan(values) if allowed_inf else ~np.isfinite(values)
        if allowed_inf:
            bad |= values == -np.inf
        if bad.any():
            where = np.argwhere(bad)[0]
            raise ValueError(
                f"draw {where[0]}: {field.name} must be finite, got {values[tuple(where)]!r}"
            )
    servo = config.actuator
    if servo.ideal and np.isfinite(draws.actuator_frequency).any():
        where = np.flatnonzero(np.isfinite(draws.actuator_frequency))[0]
        raise ValueError(f"draw {where}: actuator_frequency must be inf (the environment's "
                         f"elevator is ideal), got {draws.actuator_frequency[where]!r}")  # fmt: skip
    rate = math.inf if servo.rate_limit is None else servo.rate_limit
    if servo.ideal and (draws.actuator_rate_limit != rate).any():
        where = np.flatnonzero(draws.actuator_rate_limit != rate)[0]
        raise ValueError(f"draw {where}: actuator_rate_limit must be the ideal elevator's own, "
                         f"{rate!r} rad/s, got {draws.actuator_rate_limit[where]!r}")  # fmt: skip
    longest = config.scenario.max_delay
    if (draws.sensor_delay > longest).any():
        where = np.flatnonzero(draws.sensor_delay > longest)[0]
        raise ValueError(f"draw {where}: sensor_delay must be <= {longest}, the environment's "
                         f"longest (set sensor_delay_steps to allow more), got "
                         f"{draws.sensor_delay[where]!r}")  # fmt: skip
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
        ("actuator_frequency", draws.actuator_frequency,
         draws.actuator_frequency > 0 if servo.ideal else np.isfinite(draws.actuator_frequency)
         & (draws.actuator_frequency > 0), "must be a finite frequency > 0 in rad/s"),
        ("actuator_rate_limit", draws.actuator_rate_limit, draws.actuator_rate_limit > 0,
         "must be > 0 (inf: none)"),
        ("sensor_delay", draws.sensor_delay, (draws.sensor_delay >= 0)
         & (draws.sensor_delay <= MAX_SENSOR_DELAY) & (draws.sensor_delay % 1 == 0),
         f"must be a whole number of steps in [0, {MAX_SENSOR_DELAY}]"),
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
