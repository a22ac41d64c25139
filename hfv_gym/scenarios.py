"""Scenarios: frozen records of the conditions of an episode, and the draw of one episode.

A :class:`Scenario` holds ranges; :meth:`Scenario.sample_batch` maps a fixed number of uniform
variates per episode (``Scenario.n_uniforms``) to concrete values, so an episode consumes its
generator the same way whatever is drawn, and the same seed gives every controller the same plant,
disturbance and commands (common random numbers). :class:`EpisodeDraw` is one episode as a plain
record, :class:`DrawBatch` many as arrays.

Paper scenarios (section IV):

- ``paper-nominal``: IV-A. Morph at 8.5 s (eq 80), d_mu* = 1 deg (the paper never states its value),
  nominal inertia, no disturbance, references alpha_c = 4 deg, q_c = 0, theta_c = 3.27 deg, x0 = 0.
- ``paper-hybrid``: IV-B. Adds the inertia draw of eq 81 (dIy = 0.2) and the disturbance of eq 82.

The paper's three references are jointly infeasible with one elevator (``docs/model.md`` 4.2), so
two feasible tasks with the same conditions track theta alone (alpha and q free):
``pitch-nominal`` and ``pitch-hybrid``. ``train`` is a randomized distribution for learning and
``heldout`` a distribution with wider or shifted ranges, never trained on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from hfv_gym.actuator import Actuator, get_actuator, validate_delay
from hfv_gym.constraints import Constraints
from hfv_gym.params import PRESETS, VehicleParams

DEG = math.pi / 180.0


@dataclass(frozen=True)
class Range:
    """A closed interval ``[low, high]`` sampled uniformly; ``low == high`` is a constant."""

    low: float
    high: float

    def __post_init__(self) -> None:
        if not (self.low <= self.high) or not all(map(math.isfinite, (self.low, self.high))):
            raise ValueError(f"Range needs finite low <= high, got [{self.low}, {self.high}]")

    @classmethod
    def fixed(cls, value: float) -> Range:
        return cls(value, value)

    def at(self, u):
        """The value at uniform variate(s) ``u`` in [0, 1)."""
        return self.low + (self.high - self.low) * u


@dataclass(frozen=True)
class RandomCommands:
    """Piecewise-constant commands of random size and timing on the tracked channels.

    The first step comes at ``first_time``; each later one ``interval`` after the previous; values
    are drawn from ``value_deg`` for each tracked channel (untracked channels stay 0).
    """

    n_steps: tuple[int, int] = (1, 3)  # inclusive range of the number of steps
    first_time: Range = Range(0.0, 2.0)  # s
    interval: Range = Range(4.0, 8.0)  # s
    value_deg: Range = Range(-5.0, 5.0)  # deg


@dataclass(frozen=True)
class EpisodeDraw:
    """Concrete, hidden and observable conditions of one episode (SI units)."""

    inertia: float  # actual pitch inertia Iy, kg m^2 (eq 81)
    d_mu: float  # modelling error of the trim flight-path angle, rad (eq 15)
    disturbance_amplitude: tuple[float, float, float]  # rad/s, rad/s^2, rad/s (eq 82)
    disturbance_frequency: float  # rad/s
    disturbance_phase: float  # rad
    morph_time: float  # s; math.inf for no morph (eq 80)
    morph_amplitude: float  # signed final dS, m^2
    command_times: tuple[float, ...]  # s, increasing
    command_values: tuple[tuple[float, float, float], ...]  # [alpha_c, q_c, theta_c] rad
    sensor_noise: tuple[float, float, float]  # std of the measurement noise per state, SI units
    x0: tuple[float, float, float]  # initial state, rad, rad/s, rad
    # The episode's actuator and sensor delay (hfv_gym.actuator); None: the environment's own.
    actuator_frequency: float | None = None  # servo natural frequency, rad/s (inf: ideal)
    actuator_rate_limit: float | None = None  # rad/s (inf: none)
    sensor_delay: int | None = None  # measurement delay, steps


@dataclass(frozen=True)
class Scenario:
    """The conditions of a family of episodes. Every range is sampled per episode."""

    name: str
    description: str
    tracked: tuple[bool, bool, bool]  # which of alpha, q, theta the task tracks
    preset: str = "table2"  # vehicle parameter preset
    duration: float = 20.0  # s
    commands: tuple[tuple[float, tuple[float, float, float]], ...] = ()  # fixed (t, x_c), rad
    random_commands: RandomCommands | None = None  # replaces ``commands`` when set
    inertia_spread: float = 0.0  # dIy of eq 81: Iy = Iy0 (1 + offset + dIy (2 rand - 1))
    inertia_offset: float = 0.0  # fixed relative inertia change, for robustness sweeps
    d_mu_deg: Range = Range.fixed(1.0)  # deg, |d_mu*| <= 5 (eq 15)
    disturbance_amplitude: Range = Range.fixed(0.0)  # per channel, rad/s (eq 82: 0.07)
    disturbance_frequency: Range = Range.fixed(1.0)  # rad/s (eq 82: 1)
    disturbance_phase: Range = Range.fixed(0.32)  # rad (eq 82: 0.32)
    morph_time: Range | None = Range.fixed(8.5)  # s (eq 80); None: no morph
    morph_fraction: Range = Range.fixed(1.0)  # signed fraction of dS_max (eq 80: +1)
    sensor_noise: Range = Range.fixed(0.0)  # std, SI units of each state (paper: about 1e-4)
    initial_state_deg: Range = Range.fixed(0.0)  # symmetric spread of alpha0, theta0, deg
    # The elevator servo and the sensors (hfv_gym.actuator). ``actuator`` and
    # ``sensor_delay_steps`` are the nominal ones, which the design model holds; the ranges, where
    # set, draw each episode's servo frequency, rate limit and delay around them.
    actuator: str | Actuator = "ideal"
    sensor_delay_steps: int = 0
    actuator_frequency: Range | None = None  # rad/s
    actuator_rate_limit_deg: Range | None = None  # deg/s
    sensor_delay_range: tuple[int, int] | None = None  # inclusive, steps
    extra: dict = field(default_factory=dict, compare=False, hash=False)  # free-form notes
    constraints: Constraints = Constraints()  # alpha and q limits of the constraint metrics

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; valid presets: {sorted(PRESETS)}")
        if not (0.0 <= self.inertia_spread < 1.0):
            raise ValueError(f"inertia_spread must be in [0, 1), got {self.inertia_spread}")
        if not (abs(self.inertia_offset) + self.inertia_spread < 1.0):
            raise ValueError(
                f"inertia_offset {self.inertia_offset} with spread {self.inertia_spread} "
                "allows an inertia <= 0"
            )
        if abs(self.d_mu_deg.low) > 5.0 or abs(self.d_mu_deg.high) > 5.0:
            raise ValueError(f"|d_mu*| must be <= 5 deg (eq 15), got {self.d_mu_deg}")
        if self.sensor_noise.low < 0:
            raise ValueError(f"sensor_noise must be >= 0, got {self.sensor_noise}")
        if self.disturbance_frequency.low < 0:
            raise ValueError(
                f"disturbance_frequency must be >= 0, got {self.disturbance_frequency}"
            )
        if abs(self.morph_fraction.low) > 1.0 or abs(self.morph_fraction.high) > 1.0:
            raise ValueError(f"|morph_fraction| must be <= 1 (eq 17), got {self.morph_fraction}")
        if not (self.duration > 0):
            raise ValueError(f"duration must be > 0, got {self.duration}")
        if not any(self.tracked):
            raise ValueError("a scenario must track at least one channel")
        servo = get_actuator(self.actuator)
        validate_delay("sensor_delay_steps", self.sensor_delay_steps)
        if servo.ideal and (self.actuator_frequency or self.actuator_rate_limit_deg):
            raise ValueError(
                f"scenario {self.name!r}: actuator ranges need a second-order actuator, "
                f"got actuator {self.actuator!r}"
            )
        for label, r in (("actuator_frequency", self.actuator_frequency),
                         ("actuator_rate_limit_deg", self.actuator_rate_limit_deg)):  # fmt: skip
            if r is not None and not (r.low > 0 and math.isfinite(r.high)):
                raise ValueError(f"scenario {self.name!r}: {label} must be > 0 and finite, got {r}")
        if self.sensor_delay_range is not None:
            lo, hi = self.sensor_delay_range
            validate_delay("sensor_delay_range[0]", lo)
            validate_delay("sensor_delay_range[1]", hi)
            if lo > hi:
                raise ValueError(f"sensor_delay_range must be (low, high), got {(lo, hi)}")

    @property
    def max_commands(self) -> int:
        """Number of command slots per episode (padded with ``inf`` times)."""
        if self.random_commands is None:
            return max(1, len(self.commands))
        return self.random_commands.n_steps[1]

    @property
    def n_uniforms(self) -> int:
        """Uniform variates one episode consumes: always the same, whatever is drawn."""
        return N_FIXED_UNIFORMS + 2 + 4 * self.max_commands + N_ACTUATOR_UNIFORMS

    @property
    def actuated(self) -> bool:
        """True where the elevator is a servo (a second-order actuator)."""
        return not get_actuator(self.actuator).ideal

    @property
    def max_delay(self) -> int:
        """The longest measurement delay an episode can have, steps."""
        if self.sensor_delay_range is None:
            return self.sensor_delay_steps
        return self.sensor_delay_range[1]

    @property
    def min_observation_version(self) -> int:
        """The oldest observation a policy can fly this task with: HFV-v0 has no deflection
        sensor, so a task with a servo or a measurement delay needs HFV-v1."""
        return 1 if self.actuated or self.max_delay > 0 else 0

    def sample(self, rng: np.random.Generator, params: VehicleParams | None = None) -> EpisodeDraw:
        """Draw one episode's conditions from ``rng`` (one call, ``n_uniforms`` variates)."""
        return self.sample_batch(rng.random((1, self.n_uniforms)), params).draw(0)

    def sample_batch(self, U: np.ndarray, params: VehicleParams | None = None,
                     actuator: Actuator | None = None, sensor_delay: int | None = None,
                     ) -> DrawBatch:  # fmt: skip
        """Map uniforms ``U`` of shape ``(n, n_uniforms)`` to ``n`` episode draws, vectorised.

        Row ``i`` of ``U`` is the ``i``-th episode's own stream, so a batch of environments and a
        single environment seeded alike draw identical episodes. The inertia is drawn around
        ``params.Iy0`` (eq 81) and the morph amplitude is a fraction of ``params.dS_max``;
        ``params`` defaults to the scenario's preset. The servo's frequency and rate limit are
        drawn from the scenario's ranges, else they are those of ``actuator`` (default: the
        scenario's); the delay likewise from ``sensor_delay_range``, else ``sensor_delay``.
        """
        U = np.asarray(U, dtype=float)
        if U.ndim != 2 or U.shape[1] != self.n_uniforms:
            raise ValueError(f"U must have shape (n, {self.n_uniforms}), got {U.shape}")
        n = U.shape[0]
        preset = PRESETS[self.preset] if params is None else params
        spread = self.inertia_spread * (2.0 * U[:, 0] - 1.0)
        inertia = preset.Iy0 * (1.0 + self.inertia_offset + spread)  # eq 81, multiplicative
        d_mu = self.d_mu_deg.at(U[:, 1]) * DEG
        amplitude = np.repeat(self.disturbance_amplitude.at(U[:, 2])[:, None], 3, axis=1)
        frequency = self.disturbance_frequency.at(U[:, 3])
        phase = self.disturbance_phase.at(U[:, 4])
        if self.morph_time is None:
            morph_time = np.full(n, math.inf)
        else:
            morph_time = self.morph_time.at(U[:, 5])
        morph_amplitude = self.morph_fraction.at(U[:, 6]) * preset.dS_max
        noise = np.repeat(self.sensor_noise.at(U[:, 7])[:, None], 3, axis=1)
        x0_spread = self.initial_state_deg.at(U[:, 8]) * DEG
        x0 = np.zeros((n, 3))
        x0[:, 0] = x0_spread * (2 * U[:, 9] - 1)
        x0[:, 2] = x0_spread * (2 * U[:, 10] - 1)
        times, values = self._commands(U[:, N_FIXED_UNIFORMS:-N_ACTUATOR_UNIFORMS])
        frequency_a, rate_a, delay = self._servo(U[:, -N_ACTUATOR_UNIFORMS:], actuator, sensor_delay)
        return DrawBatch(
            inertia=inertia, d_mu=d_mu, disturbance_amplitude=amplitude,
            disturbance_frequency=frequency, disturbance_phase=phase, morph_time=morph_time,
            morph_amplitude=morph_amplitude, command_times=times, command_values=values,
            sensor_noise=noise, x0=x0, actuator_frequency=frequency_a, actuator_rate_limit=rate_a,
            sensor_delay=delay,
        )  # fmt: skip

    def _servo(self, U: np.ndarray, actuator: Actuator | None, sensor_delay: int | None):
        """Each episode's servo frequency (rad/s), rate limit (rad/s) and delay (steps) from
        its last ``N_ACTUATOR_UNIFORMS`` variates; ``inf`` for an ideal frequency or no limit."""
        n = U.shape[0]
        servo = get_actuator(self.actuator if actuator is None else actuator)
        delay_nominal = self.sensor_delay_steps if sensor_delay is None else sensor_delay
        if servo.ideal:
            frequency = np.full(n, math.inf)
        elif self.actuator_frequency is not None:
            frequency = self.actuator_frequency.at(U[:, 0])
        else:
            frequency = np.full(n, float(servo.natural_frequency))
        if self.actuator_rate_limit_deg is not None:
            rate = self.actuator_rate_limit_deg.at(U[:, 1]) * DEG
        else:
            rate = np.full(n, math.inf if servo.rate_limit is None else servo.rate_limit)
        if self.sensor_delay_range is not None:
            lo, hi = self.sensor_delay_range
            delay = lo + np.minimum((U[:, 2] * (hi - lo + 1)).astype(int), hi - lo)
        else:
            delay = np.full(n, delay_nominal)
        return frequency, rate, delay.astype(float)

    def _commands(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, M = U.shape[0], self.max_commands
        times = np.full((n, M), math.inf)
        values = np.zeros((n, M, 3))
        spec = self.random_commands
        if spec is None:
            for j, (t, v) in enumerate(self.commands):
                times[:, j] = t
                values[:, j] = v
            return times, values
        lo, hi = spec.n_steps
        count = lo + np.minimum((U[:, 0] * (hi - lo + 1)).astype(int), hi - lo)
        t = spec.first_time.at(U[:, 1])
        mask = np.array(self.tracked, dtype=float)
        for j in range(M):
            base = 2 + 4 * j
            active = j < count
            times[:, j] = np.where(active, t, math.inf)
            draws = spec.value_deg.at(U[:, base : base + 3]) * DEG
            values[:, j] = np.where(active[:, None], draws * mask, 0.0)
            t = t + spec.interval.at(U[:, base + 3])
        return times, values


N_FIXED_UNIFORMS = 11  # inertia, d_mu, 3 disturbance, 2 morph, noise, 3 initial state
#: Servo frequency, rate limit, delay: drawn last, so the earlier variates of every scenario
#: are those they were before the actuator existed (the streams are counter-based).
N_ACTUATOR_UNIFORMS = 3


@dataclass(frozen=True)
class DrawBatch:
    """``n`` episode draws as arrays (leading axis: episode); the vectorised form of EpisodeDraw."""

    inertia: np.ndarray  # (n,) kg m^2
    d_mu: np.ndarray  # (n,) rad
    disturbance_amplitude: np.ndarray  # (n, 3)
    disturbance_frequency: np.ndarray  # (n,) rad/s
    disturbance_phase: np.ndarray  # (n,) rad
    morph_time: np.ndarray  # (n,) s, inf: no morph
    morph_amplitude: np.ndarray  # (n,) m^2
    command_times: np.ndarray  # (n, M) s, inf-padded
    command_values: np.ndarray  # (n, M, 3) rad
    sensor_noise: np.ndarray  # (n, 3)
    x0: np.ndarray  # (n, 3)
    actuator_frequency: np.ndarray  # (n,) rad/s, inf: ideal
    actuator_rate_limit: np.ndarray  # (n,) rad/s, inf: none
    sensor_delay: np.ndarray  # (n,) steps, as floats

    def __len__(self) -> int:
        return len(self.inertia)

    def draw(self, i: int) -> EpisodeDraw:
        """Episode ``i`` as a plain record (finite command slots only)."""
        slots = np.isfinite(self.command_times[i])
        return EpisodeDraw(
            inertia=float(self.inertia[i]),
            d_mu=float(self.d_mu[i]),
            disturbance_amplitude=tuple(map(float, self.disturbance_amplitude[i])),
            disturbance_frequency=float(self.disturbance_frequency[i]),
            disturbance_phase=float(self.disturbance_phase[i]),
            morph_time=float(self.morph_time[i]),
            morph_amplitude=float(self.morph_amplitude[i]),
            command_times=tuple(map(float, self.command_times[i][slots])),
            command_values=tuple(tuple(map(float, v)) for v in self.command_values[i][slots]),
            sensor_noise=tuple(map(float, self.sensor_noise[i])),
            x0=tuple(map(float, self.x0[i])),
            actuator_frequency=float(self.actuator_frequency[i]),
            actuator_rate_limit=float(self.actuator_rate_limit[i]),
            sensor_delay=int(self.sensor_delay[i]),
        )

    @classmethod
    def from_draws(cls, draws: list[EpisodeDraw], max_commands: int | None = None,
                   nominal: dict | None = None) -> DrawBatch:  # fmt: skip
        """Stack records into a batch (commands padded to ``max_commands`` slots). An actuator
        field left ``None`` takes ``nominal[field]`` (the environment's servo and delay,
        :func:`hfv_gym.core.nominal_servo`); without ``nominal`` it is refused."""
        M = max_commands or max(1, max(len(d.command_times) for d in draws))
        times = np.full((len(draws), M), math.inf)
        values = np.zeros((len(draws), M, 3))
        for i, d in enumerate(draws):
            if len(d.command_times) > M:
                raise ValueError(f"draw {i} has {len(d.command_times)} commands, more than {M}")
            times[i, : len(d.command_times)] = d.command_times
            values[i, : len(d.command_times)] = d.command_values
        return cls(
            inertia=np.array([d.inertia for d in draws], dtype=float),
            d_mu=np.array([d.d_mu for d in draws], dtype=float),
            disturbance_amplitude=np.array([d.disturbance_amplitude for d in draws], dtype=float),
            disturbance_frequency=np.array([d.disturbance_frequency for d in draws], dtype=float),
            disturbance_phase=np.array([d.disturbance_phase for d in draws], dtype=float),
            morph_time=np.array([d.morph_time for d in draws], dtype=float),
            morph_amplitude=np.array([d.morph_amplitude for d in draws], dtype=float),
            command_times=times,
            command_values=values,
            sensor_noise=np.array([d.sensor_noise for d in draws], dtype=float),
            x0=np.array([d.x0 for d in draws], dtype=float),
            **{name: _or_nominal(name, [getattr(d, name) for d in draws], nominal)
               for name in ("actuator_frequency", "actuator_rate_limit", "sensor_delay")},
        )


def _or_nominal(name: str, values: list, nominal: dict | None) -> np.ndarray:
    if any(v is None for v in values):
        if nominal is None:
            raise ValueError(f"EpisodeDraw.{name} is None and no nominal value was given")
        values = [nominal[name] if v is None else v for v in values]
    try:
        return np.array(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"EpisodeDraw.{name} must be numbers, got {values!r}") from err


PAPER_REFERENCE = (4.0 * DEG, 0.0, 3.27 * DEG)  # alpha_c, q_c, theta_c of section IV, rad
PITCH_REFERENCE = (0.0, 0.0, 3.27 * DEG)  # the same theta_c, alone

_PAPER_HYBRID = dict(
    inertia_spread=0.2,  # eq 81
    disturbance_amplitude=Range.fixed(0.07),  # eq 82
    disturbance_frequency=Range.fixed(1.0),
    disturbance_phase=Range.fixed(0.32),
)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            name="paper-nominal",
            description="Section IV-A: morph at 8.5 s, d_mu* = 1 deg, nominal inertia, "
            "no disturbance",
            tracked=(True, True, True),
            commands=((0.0, PAPER_REFERENCE),),
        ),
        Scenario(
            name="paper-hybrid",
            description="Section IV-B: IV-A plus inertia +-20 % (eq 81) and the disturbance "
            "of eq 82",
            tracked=(True, True, True),
            commands=((0.0, PAPER_REFERENCE),),
            **_PAPER_HYBRID,
        ),
        Scenario(
            name="pitch-nominal",
            description="Feasible task: theta step of 3.27 deg at t = 0 under the IV-A conditions",
            tracked=(False, False, True),
            commands=((0.0, PITCH_REFERENCE),),
        ),
        Scenario(
            name="pitch-hybrid",
            description="Feasible task: theta step of 3.27 deg at t = 0 under the IV-B conditions",
            tracked=(False, False, True),
            commands=((0.0, PITCH_REFERENCE),),
            **_PAPER_HYBRID,
        ),
        Scenario(
            name="train",
            description="Randomized theta-tracking distribution for learning",
            tracked=(False, False, True),
            random_commands=RandomCommands(),
            inertia_spread=0.25,
            d_mu_deg=Range(-5.0, 5.0),
            disturbance_amplitude=Range(0.0, 0.1),
            disturbance_frequency=Range(0.5, 2.0),
            disturbance_phase=Range(0.0, 2 * math.pi),
            morph_time=Range(2.0, 18.0),
            morph_fraction=Range(-1.0, 1.0),
            sensor_noise=Range(0.0, 3e-4),
            initial_state_deg=Range(0.0, 1.0),
        ),
        Scenario(
            name="heldout",
            description="Held-out distribution: wider inertia, larger and faster disturbance, "
            "larger steps and more noise than train",
            tracked=(False, False, True),
            random_commands=RandomCommands(value_deg=Range(-8.0, 8.0), interval=Range(3.0, 6.0)),
            inertia_spread=0.4,
            d_mu_deg=Range(-5.0, 5.0),
            disturbance_amplitude=Range(0.1, 0.15),
            disturbance_frequency=Range(2.0, 4.0),
            disturbance_phase=Range(0.0, 2 * math.pi),
            morph_time=Range(1.0, 19.0),
            morph_fraction=Range(-1.0, 1.0),
            sensor_noise=Range(3e-4, 6e-4),
            initial_state_deg=Range(0.0, 2.0),
        ),
    )
}

# The actuated tasks: the same flights with the "realistic" servo (hfv_gym.actuator) and one
# step of measurement delay as the nominal, which the design model holds. The paper's scenarios
# keep the ideal elevator: they reproduce the paper.
_ACTUATED = dict(actuator="realistic", sensor_delay_steps=1)
SCENARIOS.update({
    s.name: s
    for s in (
        dataclasses.replace(
            SCENARIOS["pitch-hybrid"], name="pitch-actuated",
            description="pitch-hybrid with the realistic servo (30 rad/s, damping 0.7, "
            "60 deg/s, +-10 deg) and one step of measurement delay",
            **_ACTUATED,
        ),
        dataclasses.replace(
            SCENARIOS["train"], name="train-actuated",
            description="train's randomization plus a servo of 20-60 rad/s and 30-120 deg/s "
            "and a delay of 0-2 steps, per episode",
            actuator_frequency=Range(20.0, 60.0), actuator_rate_limit_deg=Range(30.0, 120.0),
            sensor_delay_range=(0, 2), **_ACTUATED,
        ),
        dataclasses.replace(
            SCENARIOS["heldout"], name="heldout-actuated",
            description="heldout with a slower servo than training saw (15-25 rad/s, "
            "25-40 deg/s) and two steps of delay",
            actuator_frequency=Range(15.0, 25.0), actuator_rate_limit_deg=Range(25.0, 40.0),
            sensor_delay_range=(2, 2), **_ACTUATED,
        ),
    )
})  # fmt: skip


def get_scenario(scenario: str | Scenario) -> Scenario:
    """Look a scenario up by name (or pass a :class:`Scenario` through)."""
    if isinstance(scenario, Scenario):
        return scenario
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; valid scenarios: {sorted(SCENARIOS)}")
    return SCENARIOS[scenario]


def morph_area(t, morph_time, amplitude, rate: float = 1000.0):
    """Eq 80: ``dS = 0`` before ``morph_time``, then ``amplitude tanh(rate (t - morph_time))``."""
    return np.where(
        t >= morph_time, amplitude * np.tanh(rate * np.maximum(t - morph_time, 0.0)), 0.0
    )
