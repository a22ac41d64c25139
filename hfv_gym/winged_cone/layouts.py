"""The record layouts of the winged cone's compiled step (:class:`hfv_gym.layouts.Layout`).

Arrays are env-major: row ``i`` of each is environment ``i``'s record, indexed ``[i, field]``.
The observation is HFV-v1's (:data:`hfv_gym.layouts.OBSERVATION`, the same entries and meaning).
"""

from __future__ import annotations

import hashlib
import inspect

from hfv_gym.actuator import MAX_SENSOR_DELAY
from hfv_gym.layouts import OBSERVATION, Layout

#: The running state of one environment (float64).
STATE = Layout(
    "WingedConeState",
    [
        ("V", 1),  # airspeed, ft/s
        ("gamma", 1),  # flight-path angle, rad
        ("h", 1),  # altitude, ft
        ("alpha", 1),  # angle of attack, rad
        ("q", 1),  # pitch rate, rad/s
        ("beta", 1),  # throttle setting
        ("beta_dot", 1),  # its rate, 1/s
        ("delta", 1),  # elevator deflection from its trim value, rad
        ("delta_dot", 1),  # its rate, rad/s
        ("v_int", 1),  # the autothrottle's integral of the airspeed error, ft
        ("beta_c", 1),  # throttle command over the last step
        ("x", 3),  # [alpha, q, theta] from trim (rad, rad/s, rad): what the sensors measure
        ("u_cmd", 1),  # commanded deflection after the position limit, rad
        ("a_prev", 1),  # the previous applied action (u_cmd / limit)
        ("x_meas_prev", 3),  # last measured x, for the rate estimates
        ("x_c", 3),  # current references
        ("next_cmd", 1),  # time of the next command change, s (inf: none)
        ("dS", 1),  # area change now, m^2 (eq 80)
        ("phase_sine", 1),  # sin(w t + phase) of eq 82 at the current step's t
        ("history", 4 * (MAX_SENSOR_DELAY + 1)),  # ring of true [x, delta] per step
    ],
)

#: Integer counters of one environment (int64).
COUNTERS = Layout("WingedConeCounters", [("step", 1), ("episode", 1), ("built", 1), ("key", 1),
                                         ("autoreset", 1)])  # fmt: skip

#: One episode's constants (float64), then the command times (M) and values (3M).
EPISODE = Layout(
    "WingedConeEpisode",
    [
        ("inertia", 1),  # kg m^2 (eq 81, around the preset's Iy0)
        ("inertia_ratio", 1),  # inertia / Iy0
        ("d_mu", 1),  # error of the trim flight-path angle, rad (eq 15)
        ("amplitude", 3),  # disturbance amplitude per channel (eq 82)
        ("frequency", 1),  # rad/s
        ("phase", 1),  # rad
        ("morph_time", 1),  # s (inf: none)
        ("morph_amplitude", 1),  # signed final dS, m^2
        ("noise", 3),  # measurement-noise standard deviation per channel, SI
        ("x0", 3),  # initial deviation [alpha, q, theta]
        ("servo_rate", 1),  # rate limit R, rad/s (inf: none)
        ("servo_gain", 1),  # g = omega_n / (2 zeta)
        ("servo_damping", 1),  # 2 zeta omega_n, 1/s
        ("delay", 1),  # measurement delay, steps
    ],
)

#: The configuration (float64), fixed for the environment's life.
CONFIG = Layout(
    "WingedConeConfig",
    [(name, 1) for name in (
        "dt", "limit", "inv_limit", "du", "alpha_limit", "theta_limit", "dS_max", "area",
        "max_steps", "tracked_alpha", "tracked_q", "tracked_theta", "tracking_scale", "noisy",
        "slots", "same_step", "commands", "sharp", "wide", "w_action", "w_slew", "rate_scale",
        "actuated", "delayed", "substeps", "morph_substeps", "morph_rate", "morph_settled",
        "V_trim", "h_trim", "alpha_trim", "beta_trim", "delta_trim", "elevator_lift",
        "autothrottle", "kp", "ki", "beta_min", "beta_max",
    )],
)  # fmt: skip

#: The hidden truth of a step (``info``), one float64 row: HFV-v1's fields, then the flight's.
INFO = Layout(
    "WingedConeInfo",
    [
        ("t", 1),  # s
        ("state", 3),  # true [alpha, q, theta] from trim
        ("elevator", 1),  # deflection from trim, rad
        ("elevator_command", 1),  # rad
        ("elevator_rate", 1),  # rad/s
        ("dS", 1),  # m^2
        ("disturbance", 3),  # d(t) of eq 82
        ("reference", 3),
        ("inertia", 1),  # kg m^2
        ("d_mu", 1),  # rad
        ("airspeed", 1),  # V, ft/s
        ("altitude", 1),  # h, ft
        ("mach", 1),
        ("flight_path_angle", 1),  # gamma, rad (absolute)
        ("throttle", 1),  # beta
    ],
)

OBS = OBSERVATION  # the observation of HFV-v1


def fingerprint() -> str:
    """A hash of these layouts, the observation's and the physics' source: the compiled step's
    variants are named after it, so numba's cache never serves a stale compilation (it tracks
    only the file a function is defined in, and the step inlines the physics' modules)."""
    from hfv_gym.winged_cone import aero, dynamics, units

    text = ";".join(repr(x) for x in (STATE, COUNTERS, EPISODE, CONFIG, INFO, OBS))
    text += "".join(inspect.getsource(m) for m in (aero, dynamics, units))
    return hashlib.sha256(text.encode()).hexdigest()[:10]
