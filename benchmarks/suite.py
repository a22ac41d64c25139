"""The benchmark suite as data: frozen records of what is run, on which seeds.

A :class:`Suite` is a list of :class:`SuiteScenario` records (a scenario, possibly a swept
variant of one) and the seeds every policy meets on it. Two suites:

- ``full``: 50 seeds per scenario, fine sweeps.
- ``quick``: 8 seeds, coarse sweeps; about five minutes on two cores with every classical
  controller and every shipped agent (``hfv-bench run --quick``).

Both hold the paper's scenarios (``paper-nominal``, ``paper-hybrid``), the feasible pitch tasks
(``pitch-nominal``, ``pitch-hybrid``), the actuated task (``pitch-actuated``: the realistic servo
and a step of delay), robustness sweeps and the held-out sets (``heldout``,
``heldout-actuated``, on seeds of their own). The sweeps change one condition at a time, of
``pitch-hybrid``:

- ``inertia``: a fixed relative inertia offset (``inertia_offset``, with ``inertia_spread = 0``),
  -40 % to +40 %;
- ``disturbance``: the eq-82 amplitude from 0 to 3 x 0.07;
- ``noise``: the sensor-noise standard deviation from 0 through the paper's 1e-4 level to 1e-2,
  past the level where rankings change;

and of ``pitch-actuated`` (the actuator envelope; the design model keeps the nominal servo):

- ``servo_frequency``: the servo's natural frequency, 15-60 rad/s;
- ``servo_rate``: its rate limit, 20-120 deg/s;
- ``delay``: the measurement delay, 0-3 steps.

The mirrored tests (``SIGN_SWEEPS``) flip one sign of each of the two: the morph (the area
shrinks by dS_max instead of growing) and the commanded theta step (down instead of up). The
task is symmetric in both, so a result that moves with a sign alone is an asymmetry of the
policy; the report lists each one (:mod:`benchmarks.sign_asymmetry`).

The winged-cone group (:func:`winged_cone_group`) flies ``pitch-nominal`` and ``pitch-hybrid``
and a sweep of ``pitch-nominal``'s theta step (``theta_step``, 1-10 deg) twice, on the same
records with the ``wc-m15`` preset: on the nonlinear winged cone (``plant="winged-cone"``,
keys ``wc/...``) and on its linearization at the Mach 15 trim, HFV-v1 on ``wc-m15``
(``plant="linear"``, keys ``wc-linear/...``). Both sides share the design model, the seeds and
the draws, so each policy's two results differ by the plant alone: how far from trim a linear
design holds on the truth it was linearized from (``docs/winged-cone.md``).
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass

from hfv_gym.scenarios import DEG, SCENARIOS, Range, Scenario

BASE_SCENARIOS = ("paper-nominal", "paper-hybrid", "pitch-nominal", "pitch-hybrid")
#: The tasks of the elevator servo and its sensors (hfv_gym.actuator): the actuated table.
ACTUATED_SCENARIOS = ("pitch-actuated",)
HELDOUT_SCENARIOS = ("heldout", "heldout-actuated")
SWEEP_BASE = "pitch-hybrid"
ACTUATED_SWEEP_BASE = "pitch-actuated"
HELDOUT_SEED_BASE = 1_000_000  # held-out episodes never share a seed with the others
#: The plants a suite scenario can name: HFV-v1's linear model (``hfv_gym.vector_env``) and the
#: nonlinear winged cone (``hfv_gym.winged_cone``), at its Mach 15 trim.
PLANTS = ("linear", "winged-cone")
#: The winged-cone group: the preset of the trim's linearization, the scenarios flown on both
#: plants, the base of the theta-step envelope, and the key prefix of each plant's side.
WINGED_CONE_PRESET = "wc-m15"
WINGED_CONE_SCENARIOS = ("pitch-nominal", "pitch-hybrid")
THETA_STEP_BASE = "pitch-nominal"
WINGED_CONE_PREFIX = {"winged-cone": "wc", "linear": "wc-linear"}


def theta_step(s: Scenario, value_deg: float) -> Scenario:
    """``s`` with its one command a theta step of ``value_deg`` at t = 0 (alpha_c = q_c = 0)."""
    if len(s.commands) != 1 or s.random_commands is not None or s.tracked != (False, False, True):
        raise ValueError(
            f"theta_step needs a scenario with one fixed theta command, got {s.name!r}"
        )
    return dataclasses.replace(s, commands=((s.commands[0][0], (0.0, 0.0, value_deg * DEG)),))


def morph_sign(s: Scenario, sign: float) -> Scenario:
    """``s`` with its morph's fraction of dS_max multiplied by ``sign`` (-1: the area shrinks
    where it grew; 1: unchanged)."""
    _check_sign(sign)
    low, high = sorted((sign * s.morph_fraction.low, sign * s.morph_fraction.high))
    return dataclasses.replace(s, morph_fraction=Range(low, high))


def command_sign(s: Scenario, sign: float) -> Scenario:
    """``s`` with every fixed command multiplied by ``sign`` (-1: the step goes down)."""
    _check_sign(sign)
    if s.random_commands is not None or not s.commands:
        raise ValueError(f"command_sign needs fixed commands, got scenario {s.name!r}")
    flipped = tuple((t, tuple(sign * c for c in x)) for t, x in s.commands)
    return dataclasses.replace(s, commands=flipped)


def _check_sign(sign: float) -> None:
    if sign not in (-1.0, 1.0):
        raise ValueError(f"a sign must be -1 or 1, got {sign!r}")


#: The mirrored tests: sweep name -> base. A policy whose result changes when only a sign does
#: has learned (or been designed for) one side of a symmetric task; the report names it.
SIGN_SWEEPS = {
    "morph_sign": SWEEP_BASE,
    "command_sign": SWEEP_BASE,
    "servo_morph_sign": ACTUATED_SWEEP_BASE,
    "servo_command_sign": ACTUATED_SWEEP_BASE,
}

#: sweep name -> (label of the swept value, unit, function (Scenario, value) -> Scenario, base).
#: The servo's sweeps draw the plant's servo while the scenario's nominal one (the design
#: model's) stays: an envelope of one design.
SWEEPS = {
    "inertia": (
        "inertia offset",
        "1",
        lambda s, v: dataclasses.replace(s, inertia_offset=v, inertia_spread=0.0),
        SWEEP_BASE,
    ),
    "disturbance": (
        "disturbance amplitude",
        "rad/s",
        lambda s, v: dataclasses.replace(s, disturbance_amplitude=Range.fixed(v)),
        SWEEP_BASE,
    ),
    "noise": (
        "sensor noise std",
        "SI",
        lambda s, v: dataclasses.replace(s, sensor_noise=Range.fixed(v)),
        SWEEP_BASE,
    ),
    "servo_frequency": (
        "servo natural frequency",
        "rad/s",
        lambda s, v: dataclasses.replace(s, actuator_frequency=Range.fixed(v)),
        ACTUATED_SWEEP_BASE,
    ),
    "servo_rate": (
        "servo rate limit",
        "deg/s",
        lambda s, v: dataclasses.replace(s, actuator_rate_limit_deg=Range.fixed(v)),
        ACTUATED_SWEEP_BASE,
    ),
    "delay": (
        "measurement delay",
        "steps",
        lambda s, v: dataclasses.replace(s, sensor_delay_range=(int(v), int(v))),
        ACTUATED_SWEEP_BASE,
    ),
    "theta_step": ("theta step", "deg", theta_step, THETA_STEP_BASE),
    **{name: (f"sign of the {'morph' if 'morph' in name else 'commands'}", "1",
              morph_sign if "morph" in name else command_sign, base)
       for name, base in SIGN_SWEEPS.items()},
}  # fmt: skip


@dataclass(frozen=True)
class SuiteScenario:
    """One scenario of a suite: a name for the tables and the Scenario record itself."""

    key: str  # e.g. "pitch-hybrid" or "pitch-hybrid/noise=0.001"
    scenario: Scenario  # its ``name`` equals ``key``
    seeds: tuple[int, ...]
    sweep: str | None = None  # name in SWEEPS, or None
    value: float | None = None  # swept value
    trace: bool = False  # keep the first seed's time series for the figures
    same_as: str | None = None  # key of an identical scenario of the suite, whose results it shares
    plant: str = "linear"  # one of PLANTS: the linear model (HFV-v1) or the nonlinear winged cone

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ValueError(f"scenario {self.key!r}: unknown plant {self.plant!r}; valid plants: "
                             f"{list(PLANTS)}")  # fmt: skip
        if self.plant == "winged-cone" and self.scenario.preset != WINGED_CONE_PRESET:
            raise ValueError(
                f"scenario {self.key!r}: the winged cone flies its Mach 15 trim, whose "
                f"linearization is preset {WINGED_CONE_PRESET!r}; got preset "
                f"{self.scenario.preset!r}"
            )


@dataclass(frozen=True)
class Suite:
    name: str
    scenarios: tuple[SuiteScenario, ...]
    chunk_size: int  # seeds per unit of work
    scenarios_per_unit: int  # scenarios run in lockstep by one unit (one predict call per step)

    def get(self, key: str) -> SuiteScenario:
        for s in self.scenarios:
            if s.key == key:
                return s
        raise ValueError(f"unknown scenario {key!r}; valid scenarios: {self.keys()}")

    def keys(self) -> list[str]:
        return [s.key for s in self.scenarios]

    def select(self, keys) -> Suite:
        """The suite restricted to ``keys`` (ValueError naming an unknown one), with the
        scenarios they share results with."""
        chosen = [self.get(k) for k in keys]
        chosen += [self.get(s.same_as) for s in chosen if s.same_as and s.same_as not in keys]
        chosen = tuple(dict.fromkeys(chosen))
        return dataclasses.replace(self, scenarios=chosen)

    def first_seeds(self, n: int) -> Suite:
        """The suite on the first ``n`` seeds of each scenario; ValueError if ``n < 1`` or a
        scenario has fewer."""
        short = [s for s in self.scenarios if len(s.seeds) < n]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1 or short:
            raise ValueError(
                f"seeds must be an integer from 1 to {min(len(s.seeds) for s in self.scenarios)} "
                f"for suite {self.name!r}, got {n!r}"
            )
        records = tuple(dataclasses.replace(s, seeds=s.seeds[:n]) for s in self.scenarios)
        return dataclasses.replace(self, scenarios=records)

    def config_hash(self) -> str:
        """sha256 of the suite's full definition (scenarios, seeds, chunking)."""
        return hashlib.sha256(repr(self).encode()).hexdigest()


def sweep_scenario(sweep: str, value: float, seeds: tuple[int, ...]) -> SuiteScenario:
    """The sweep's base scenario with one condition set to ``value``; ``same_as`` it if nothing
    changed."""
    if sweep not in SWEEPS:
        raise ValueError(f"unknown sweep {sweep!r}; valid sweeps: {sorted(SWEEPS)}")
    label, _, change, base_name = SWEEPS[sweep]
    base = SCENARIOS[base_name]
    key = f"{base_name}/{sweep}={value:g}"
    changed = change(base, value)
    same_as = base_name if changed == base else None
    scenario = dataclasses.replace(
        changed, name=key, description=f"{base_name} with {label} = {value:g}"
    )
    return SuiteScenario(key, scenario, seeds, sweep, float(value), same_as=same_as)


def winged_cone_group(seeds: tuple[int, ...], steps_deg: tuple[float, ...]) -> list[SuiteScenario]:
    """The winged-cone group on ``seeds``: :data:`WINGED_CONE_SCENARIOS` (traced) and the
    ``theta_step`` sweep of ``steps_deg`` on the nonlinear plant (``wc/...``) and the same
    records on its linearization (``wc-linear/...``); the records of the two sides differ by
    their names only."""
    records = []
    for plant, prefix in WINGED_CONE_PREFIX.items():
        where = (
            "the nonlinear winged cone at its Mach 15 trim"
            if plant == "winged-cone"
            else f"its linearization at trim (HFV-v1, preset {WINGED_CONE_PRESET})"
        )
        for name in WINGED_CONE_SCENARIOS:
            key = f"{prefix}/{name}"
            scenario = dataclasses.replace(SCENARIOS[name], name=key, preset=WINGED_CONE_PRESET,
                                           description=f"{name} on {where}")  # fmt: skip
            records.append(SuiteScenario(key, scenario, seeds, trace=True, plant=plant))
        for value in steps_deg:
            point = sweep_scenario("theta_step", value, seeds)
            key = f"{prefix}/{point.key}"
            description = f"{point.scenario.description} on {where}"
            scenario = dataclasses.replace(point.scenario, name=key, preset=WINGED_CONE_PRESET,
                                           description=description)  # fmt: skip
            same_as = None if point.same_as is None else f"{prefix}/{point.same_as}"
            records.append(dataclasses.replace(point, key=key, scenario=scenario,
                                               same_as=same_as, plant=plant))  # fmt: skip
    return records


def make_suite(
    name: str,
    n_seeds: int,
    sweep_values: dict[str, tuple[float, ...]],
    chunk_size: int,
    scenarios_per_unit: int,
    theta_steps: tuple[float, ...] = (),
) -> Suite:
    seeds = tuple(range(n_seeds))
    records = [SuiteScenario(k, SCENARIOS[k], seeds, trace=True)
               for k in BASE_SCENARIOS + ACTUATED_SCENARIOS]  # fmt: skip
    for sweep, values in sweep_values.items():
        records += [sweep_scenario(sweep, v, seeds) for v in values]
    records += winged_cone_group(seeds, theta_steps)
    heldout = tuple(HELDOUT_SEED_BASE + s for s in seeds)
    records += [SuiteScenario(k, SCENARIOS[k], heldout, trace=True) for k in HELDOUT_SCENARIOS]
    return Suite(name, tuple(records), chunk_size, scenarios_per_unit)


SUITES: dict[str, Suite] = {
    "quick": make_suite(
        "quick",
        8,
        {
            "inertia": (-0.4, -0.2, 0.0, 0.2, 0.4),
            "disturbance": (0.0, 0.07, 0.21),
            "noise": (0.0, 1e-4, 1e-3, 3e-3),
            "servo_frequency": (15.0, 30.0, 60.0),
            "servo_rate": (20.0, 60.0, 120.0),
            "delay": (0, 1, 3),
            **dict.fromkeys(SIGN_SWEEPS, (-1.0, 1.0)),
        },
        chunk_size=8,
        scenarios_per_unit=100,  # all in one lockstep batch per policy
        theta_steps=(1.0, 3.0, 6.0, 10.0),
    ),
    "full": make_suite(
        "full",
        50,
        {
            "inertia": (-0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4),
            "disturbance": (0.0, 0.035, 0.07, 0.105, 0.14, 0.175, 0.21),
            "noise": (0.0, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2),
            "servo_frequency": (15.0, 20.0, 30.0, 45.0, 60.0),
            "servo_rate": (20.0, 30.0, 45.0, 60.0, 90.0, 120.0),
            "delay": (0, 1, 2, 3),
            **dict.fromkeys(SIGN_SWEEPS, (-1.0, 1.0)),
        },
        chunk_size=25,
        scenarios_per_unit=8,
        theta_steps=tuple(float(v) for v in range(1, 11)),
    ),
}


def scenario_suite(scenario: Scenario, n_seeds: int, chunk_size: int = 25) -> Suite:
    """A suite of one scenario (a scenario file's) on seeds ``0 .. n_seeds - 1``, traced, named
    after it."""
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int) or n_seeds < 1:
        raise ValueError(f"seeds must be an integer >= 1, got {n_seeds!r}")
    record = SuiteScenario(scenario.name, scenario, tuple(range(n_seeds)), trace=True)
    return Suite(scenario.name, (record,), chunk_size, scenarios_per_unit=1)


def get_suite(name: str) -> Suite:
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; valid suites: {sorted(SUITES)}")
    return SUITES[name]
