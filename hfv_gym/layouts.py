"""Every record layout of the environment, declared once as ordered ``(name, width)`` fields.

The compiled step (:mod:`hfv_gym.step`) indexes flat arrays by offset: a plant-state record, an
episode record, the configuration, the observation and the info row. Each is one
:class:`Layout` below, from which every offset is computed, so adding a field is one line.
``layout.at`` is a namedtuple of the fields' start offsets (and ``size``); numba reads a global
namedtuple as compile-time constants, so ``S[STATE.at.u, i]`` costs what a literal index does.
Fields of width 3 hold ``[alpha, q, theta]`` (or the three channels) in that order.
"""

from __future__ import annotations

from collections import namedtuple

from hfv_gym.actuator import MAX_SENSOR_DELAY


class Layout:
    """Fields ``(name, width)`` laid out one after another from offset 0.

    >>> L = Layout("Demo", [("z", 5), ("u", 1)])
    >>> L.at.u, L.size, L.slice("z")
    (5, 6, slice(0, 5, None))
    """

    def __init__(self, name: str, fields: list[tuple[str, int]]) -> None:
        offsets: dict[str, int] = {}
        self.widths: dict[str, int] = {}
        start = 0
        for field, width in fields:
            if field in offsets or field == "size":
                raise ValueError(f"{name}: field name {field!r} repeated or reserved")
            if not (isinstance(width, int) and width >= 1):
                raise ValueError(f"{name}.{field}: width must be an integer >= 1, got {width!r}")
            offsets[field] = start
            self.widths[field] = width
            start += width
        self.name = name
        self.size = start
        self.at = namedtuple(name, [*offsets, "size"])(*offsets.values(), start)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.widths)

    def slice(self, field: str) -> slice:
        """The rows of ``field``."""
        start = getattr(self.at, field)
        return slice(start, start + self.widths[field])

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {list(self.widths.items())})"


#: The running plant and controller-facing state of one environment (float64 row ``S[:, i]``).
STATE = Layout(
    "State",
    [
        ("z", 5),  # plant [alpha, q, theta] (rad, rad/s, rad) and the exosystem [sin, cos]
        ("u", 1),  # elevator deflection applied over the last step, rad
        ("a_prev", 1),  # that deflection / its limit (the previous applied action)
        ("x_meas_prev", 3),  # last measured [alpha, q, theta], for the rate estimates
        ("x_c", 3),  # current references, rad, rad/s, rad
        ("dS", 1),  # area change at the current time, m^2 (eq 80)
        ("next_cmd", 1),  # time of the next command change, s (inf: none)
        ("u_cmd", 1),  # the commanded deflection after the position limit, rad
        ("u_rate", 1),  # the deflection's rate, rad/s (the servo's state; ideal: the last
        #                 step's change over dt)
        ("u_plant", 1),  # the deflection a step handed back for the morph holds, rad
        ("history", 4 * (MAX_SENSOR_DELAY + 1)),  # ring of true [alpha, q, theta, u] per step
    ],
)

#: Integer counters of one environment (int64 row ``K[:, i]``).
COUNTERS = Layout(
    "Counters",
    [
        ("step", 1),  # steps since the episode started
        ("episode", 1),  # episodes since the stream key was set
        ("built", 1),  # the last episode built into the pool (-1: none)
        ("key", 1),  # the counter-based stream's key (hfv_gym.streams)
    ],
)

#: Per-environment flags (uint8 row ``flags[:, i]``).
FLAGS = Layout("Flags", [("autoreset", 1), ("pending", 1)])

#: The configuration as float64 entries, fixed for the environment's life.
CONFIG = Layout(
    "Config",
    [
        ("dt", 1),  # control step, s
        ("limit", 1),  # elevator position limit, rad
        ("du", 1),  # rate limit times dt, rad (-1: none)
        ("alpha_limit", 1),  # |alpha| beyond it: loss of control, rad
        ("theta_limit", 1),  # |theta| beyond it: loss of control, rad
        ("dS_max", 1),  # m^2 (eq 17)
        ("max_steps", 1),  # truncation
        ("tracked", 3),  # 1.0 where tracked
        ("noisy", 1),  # 1.0 if any episode can carry measurement noise
        ("slots", 1),  # episode records per environment in the pool
        ("same_step", 1),  # 1.0: SAME_STEP autoreset, else NEXT_STEP
        ("commands", 1),  # command slots per episode record (M)
        ("sharp", 1),  # reward constants (hfv_gym.reward): -1 / E_SHARP
        ("wide", 1),  # 1 / E_WIDE
        ("tracking_scale", 1),  # 0.5 / n_tracked
        ("w_action", 1),
        ("w_slew", 1),
        ("inv_limit", 1),  # 1 / limit
        ("rate_scale", 1),  # RAD_TO_DEG / dt: the rate estimates in deg/s
        ("actuated", 1),  # 1.0: a second-order servo (else the ideal elevator)
        ("delayed", 1),  # 1.0 if any episode can have a measurement delay
        ("substeps", 1),  # substeps of a step in which the servo changes mode
    ],
)

#: The constants of one episode (a record of the episode table, float64). The fields before
#: ``z0`` are those every step reads (``HOT``); the command times (M) and values (3M, row-major
#: M x 3) follow the declared fields, M being the scenario's command slots.
EPISODE = Layout(
    "Episode",
    [
        ("phi", 30),  # the one-step map, row-major 5 x 6 (hfv_gym.integration)
        ("morph_start", 1),  # s: from here the morph needs substeps (inf once settled)
        ("morph_end", 1),  # s: the morph has settled (inf once settled)
        ("amplitude", 3),  # disturbance amplitude per channel (eq 82)
        ("inertia", 1),  # kg m^2 (eq 81)
        ("d_mu", 1),  # rad (eq 15)
        ("noise", 3),  # measurement-noise standard deviation per channel, SI
        # -- the sensors' and the servo's (hot where delayed or actuated) --
        ("delay", 1),  # measurement delay, steps
        ("servo_rate", 1),  # rate limit R, rad/s (inf: none)
        ("servo_gain", 1),  # g = omega_n / (2 zeta): the servo's rate command per rad of error
        # The servo's two modes over a step (hfv_gym.actuator), each 15 entries: the servo's map
        # [delta, delta_dot] <- F [delta, delta_dot] + f v (F row-major 2 x 2, then f) and the
        # plant's rows [alpha, q, theta] += P [delta, delta_dot] + p v (P row-major 3 x 2, then
        # p), v being delta_c (unsaturated) or +-R (saturated).
        ("servo_free", 15),
        ("servo_saturated", 15),
        # -- cold: read only in a step in which the servo changes mode --
        ("phi_sub", 30),  # the plant's map over a piece of dt / substeps
        ("servo_free_sub", 15),
        ("servo_saturated_sub", 15),
        ("phi_fine", 30),  # over a finer piece, dt / substeps^2
        ("servo_free_fine", 15),
        ("servo_saturated_fine", 15),
        ("servo_frequency", 1),  # omega_n, rad/s (inf: ideal)
        ("z0", 5),  # initial plant and exosystem state
        ("dS0", 1),  # area change at t = 0, m^2
        ("frequency", 1),  # disturbance frequency, rad/s
        ("phase", 1),  # disturbance phase, rad
        ("morph_amplitude", 1),  # signed final dS, m^2
        ("morph_time", 1),  # s (inf: no morph)
    ],
)
EPISODE_HOT = EPISODE.at.delay  # rows [0, EPISODE_HOT): read every step (ideal, no delay)
EPISODE_HOT_SERVO = EPISODE.at.phi_sub  # with a servo or a measurement delay

#: The observation every policy sees (:mod:`hfv_gym.observation` documents each entry).
OBSERVATION = Layout(
    "Observation",
    [
        (name, 1)
        for name in (
            "alpha",
            "q",
            "theta",
            "alpha_c",
            "q_c",
            "theta_c",
            "e_alpha",
            "e_q",
            "e_theta",
            "alpha_rate",
            "q_rate",
            "theta_rate",
            "dS",
            "elevator_prev",
            "tracked_alpha",
            "tracked_q",
            "tracked_theta",
            "elevator",
        )  # fmt: skip
    ],
)
#: HFV-v0's observation: the entries before ``elevator`` (the deflection sensor came with v1).
OBSERVATION_V0_SIZE = OBSERVATION.at.elevator

#: The hidden truth of a step, for logging and evaluation (``info``), one float64 row each.
INFO = Layout(
    "Info",
    [
        ("t", 1),  # s
        ("state", 3),  # true [alpha, q, theta]
        ("elevator", 1),  # the actual deflection, rad
        ("elevator_command", 1),  # the commanded deflection after the position limit, rad
        ("elevator_rate", 1),  # rad/s (ideal elevator: the last step's change over dt)
        ("dS", 1),  # m^2
        ("disturbance", 3),  # d(t) of eq 82
        ("reference", 3),  # [alpha_c, q_c, theta_c]
        ("inertia", 1),  # kg m^2
        ("d_mu", 1),  # rad
    ],
)

#: Every layout the compiled step reads: their fingerprint names its compiled variants, so a
#: cached compilation never runs with a layout it was not compiled for.
ALL = (STATE, COUNTERS, FLAGS, CONFIG, EPISODE, OBSERVATION, INFO)


def fingerprint() -> str:
    """A short hash of every layout's fields and widths."""
    import hashlib

    text = ";".join(repr(layout) for layout in ALL)
    return hashlib.sha256(text.encode()).hexdigest()[:10]
