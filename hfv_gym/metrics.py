"""Per-episode metrics as pure functions of sampled signals: the one definition of each.

Signals are 1-D arrays sampled at times ``t`` (s). Tracking metrics are per channel (``alpha``,
``q``, ``theta``; SI units: rad, rad/s), control metrics on the ``elevator`` channel (rad), and the
episode outcome on the ``episode`` channel.

Step metrics are measured on a *step segment*: from a change of the channel's reference (from
``r0`` to ``r1``) to the next change or the end of the episode. At ``t = 0`` the previous
reference is trim (0), so the paper's scenarios, which command their step at ``t = 0`` from
``x0 = 0``, have one segment covering the whole episode. A change smaller than ``MIN_STEP``
(0.1 deg) is not a step: step metrics relative to it would be meaningless. A channel whose
reference never steps (``q_c = 0`` in the paper's task) has no step metrics (NaN), only integral
ones. When an episode has several segments (``heldout``), the step metrics are those of its
largest step (the first of equal ones): a band of 2 % of a small step is narrower than the jitter
sensor noise causes, so the smaller steps would measure noise rather than the transient. IAE and
ITAE cover every segment.

Conventions (stated once, used everywhere):

- settling time: time from the step until the response stays inside a band of ``2 %`` (also
  ``5 %``) of the step size ``|r1 - r0|`` around ``r1`` (python-control ``step_info``'s
  ``SettlingTimeThreshold``); ``inf`` if it has not settled by the end of the segment.
- rise time: from first reaching 10 % to first reaching 90 % of the way from ``r0`` to ``r1``
  (``step_info``'s ``RiseTimeLimits``); ``inf`` if 90 % is never reached.
- overshoot: largest excursion past ``r1`` in the step's direction, percent of the step size.
- steady-state error: mean ``|y - r1|`` over the last ``E_SS_WINDOW`` = 2 s of the segment (the
  whole segment if shorter).
- IAE ``int |e| dt`` and ITAE ``int tau |e| dt`` (``tau``: time since the channel's last
  reference change, so a step at ``t = 0`` gives the textbook ITAE), trapezoidal rule.
- control effort: ``int delta_e^2 dt`` (rad^2 s), the deflection measured from trim, held over
  each step (exact for the zero-order hold).
- control total variation: ``sum |delta_e[k+1] - delta_e[k]|`` (rad): chattering.
- peak deflection ``max |delta_e|`` (rad); time in saturation: time with ``|delta_e|`` at the
  position limit (within 0.1 %), s.
- constraint metrics, against the limits the scenario names (:mod:`hfv_gym.constraints`): time
  beyond the alpha and the q limit (``|x| > limit``), counted over the samples after each step,
  each standing for one ``dt``, s; peak ``|q|`` (rad/s); time at the elevator's rate limit
  (the environment's ``info["elevator_rate"]``: the servo's rate, or for the ideal elevator
  ``(delta_e[k] - delta_e[k-1]) / dt``; within ``LIMIT_TOLERANCE`` = 0.1 % of the episode's
  rate limit, the tolerance of time in saturation; NaN when the actuator has no rate limit), s;
  peak ``|rate|`` (rad/s); peak ``|Nys|``, the normal load factor of eq 78 (g) with ``alphadot`` and ``qdot`` the
  true state derivative of the plant that ran (its inertia, ``d_mu*``, ``dS(t)`` and ``d(t)``).
- loss of control: 1 if the episode terminated (``|alpha|`` or ``|theta|`` past its limit), else 0;
  its mean over seeds is the loss-of-control rate.

An episode that lost control scores ``inf`` on every lower-is-better cost (settling, rise,
overshoot, steady-state error, IAE, ITAE, effort, total variation, the times in saturation, at
the rate limit and beyond a constraint), as the
paper's Table 4 writes a divergent scheme's error as infinite: a truncated integral would reward
crashing early. Its peaks (deflection, rate, ``|q|``, load factor) and return are what was
recorded.

An episode's samples are the rows the environment reports while it is alive: the reset's row at
``t = 0``, then one row after each step, the row of a termination included (``k dt``,
``k = 0 .. n - 1``). The benchmark (``benchmarks.metrics``), the training evaluation
(``agents.evaluate``) and the tests all score those rows with these functions.
"""

from __future__ import annotations

import math

import numpy as np

from hfv_gym.params import VehicleParams
from hfv_gym.plant import linear_model, normal_overload, outputs

CHANNELS = ("alpha", "q", "theta")
DEG = math.pi / 180.0
MIN_STEP = 0.1 * DEG  # smallest reference change treated as a step, rad (or rad/s)
E_SS_WINDOW = 2.0  # s
SETTLING_BANDS = (0.02, 0.05)
RISE_LIMITS = (0.1, 0.9)
SATURATION_TOLERANCE = 1e-3  # relative to the position limit
LIMIT_TOLERANCE = SATURATION_TOLERANCE  # "at a limit" of the actuator: within 0.1 % of it

#: metric -> (channel kind, unit, description); the tidy table's vocabulary.
METRICS: dict[str, tuple[str, str, str]] = {
    "settling_time_2pct": ("state", "s", "settling time, 2 % band of the step size"),
    "settling_time_5pct": ("state", "s", "settling time, 5 % band of the step size"),
    "rise_time": ("state", "s", "rise time, 10-90 % of the step"),
    "overshoot": ("state", "%", "overshoot, percent of the step size"),
    "steady_state_error": ("state", "SI", "mean |e| over the last 2 s of the step segment"),
    "iae": ("state", "SI s", "integral of |e|"),
    "itae": ("state", "SI s^2", "integral of (time since reference change) |e|"),
    "control_effort": ("elevator", "rad^2 s", "integral of delta_e^2"),
    "control_tv": ("elevator", "rad", "total variation of delta_e (chattering)"),
    "peak_deflection": ("elevator", "rad", "max |delta_e|"),
    "saturation_time": ("elevator", "s", "time at the elevator position limit"),
    "rate_limit_time": ("elevator", "s", "time at the elevator rate limit (NaN: none)"),
    "peak_rate": ("elevator", "rad/s", "max |d delta_e / dt| (info['elevator_rate'])"),
    "alpha_excess_time": ("constraint", "s", "time with |alpha| beyond the scenario's limit"),
    "q_excess_time": ("constraint", "s", "time with |q| beyond the scenario's limit"),
    "peak_q": ("constraint", "rad/s", "max |q|"),
    "peak_load_factor": ("constraint", "g", "max |Nys| (eq 78)"),
    "loss_of_control": ("episode", "1", "1 if the episode terminated (loss of control)"),
    "return": ("episode", "1", "sum of rewards (higher is better)"),
}
STEP_METRICS = (
    "settling_time_2pct",
    "settling_time_5pct",
    "rise_time",
    "overshoot",
    "steady_state_error",
)
#: Metrics where higher is better; every other metric is a cost.
HIGHER_IS_BETTER = frozenset({"return"})


# -- step metrics on one segment -------------------------------------------------------------


def settling_time(t: np.ndarray, y: np.ndarray, r0: float, r1: float, band: float = 0.02) -> float:
    """Time after ``t[0]`` from which ``|y - r1| < band |r1 - r0|`` holds to the end, s.

    The sample convention is ``control.step_info``'s: the first sample after the last one outside
    the band. ``inf`` if the last sample is outside; NaN for a zero step.
    """
    size = abs(r1 - r0)
    if size == 0:
        return math.nan
    outside = np.nonzero(np.abs(y - r1) >= band * size)[0]
    if outside.size == 0:
        return 0.0
    k = outside[-1] + 1
    return math.inf if k >= len(t) else float(t[k] - t[0])


def rise_time(t: np.ndarray, y: np.ndarray, r0: float, r1: float, limits=RISE_LIMITS) -> float:
    """Time from first reaching ``limits[0]`` to first reaching ``limits[1]`` of the step, s."""
    size = r1 - r0
    if size == 0:
        return math.nan
    progress = (y - r0) / size
    low = np.nonzero(progress >= limits[0])[0]
    high = np.nonzero(progress >= limits[1])[0]
    if high.size == 0:
        return math.inf
    return float(t[high[0]] - t[low[0]])


def overshoot(y: np.ndarray, r0: float, r1: float) -> float:
    """Largest excursion of ``y`` past ``r1`` in the step's direction, % of ``|r1 - r0|``."""
    size = r1 - r0
    if size == 0:
        return math.nan
    excess = np.max(np.sign(size) * (y - r1))
    return float(max(excess, 0.0) / abs(size) * 100.0)


def steady_state_error(
    t: np.ndarray, y: np.ndarray, r1: float, window: float = E_SS_WINDOW
) -> float:
    """Mean ``|y - r1|`` over the last ``window`` seconds of the samples (all if shorter)."""
    tail = t >= t[-1] - window + 1e-12
    return float(np.mean(np.abs(y[tail] - r1)))


# -- integral and control metrics ------------------------------------------------------------


def iae(t: np.ndarray, e: np.ndarray) -> float:
    """``int |e| dt`` by the trapezoidal rule."""
    return float(np.trapezoid(np.abs(e), t))


def itae(t: np.ndarray, e: np.ndarray, tau: np.ndarray | None = None) -> float:
    """``int tau |e| dt``, ``tau`` the time since the last reference change (default
    ``t - t[0]``)."""
    tau = t - t[0] if tau is None else tau
    return float(np.trapezoid(tau * np.abs(e), t))


def control_effort(u: np.ndarray, dt: float) -> float:
    """``int u^2 dt`` of a deflection held over each step (``u[k]`` held over step ``k``)."""
    return float(np.sum(np.square(u)) * dt)


def total_variation(u: np.ndarray) -> float:
    """``sum |u[k+1] - u[k]|``."""
    return float(np.sum(np.abs(np.diff(u)))) if len(u) > 1 else 0.0


def peak_deflection(u: np.ndarray) -> float:
    """``max |u|`` (0 for no samples)."""
    return float(np.max(np.abs(u))) if len(u) else 0.0


def saturation_time(
    u: np.ndarray, limit: float, dt: float, tolerance: float = SATURATION_TOLERANCE
) -> float:
    """Time the deflection sits at the position limit (``|u| >= (1 - tolerance) limit``), s."""
    return float(np.count_nonzero(np.abs(u) >= (1.0 - tolerance) * limit) * dt)


def time_beyond(x: np.ndarray, limit: float, dt: float) -> float:
    """Time with ``|x| > limit``: samples beyond it, each standing for one step ``dt``, s."""
    return float(np.count_nonzero(np.abs(x) > limit) * dt)


def peak(x: np.ndarray) -> float:
    """``max |x|`` (0 for no samples)."""
    return float(np.max(np.abs(x))) if len(x) else 0.0


def rate_limit_time(
    rate: np.ndarray, limit: float | None, dt: float, tolerance: float = LIMIT_TOLERANCE
) -> float:
    """Time the deflection moves at the rate limit (``|rate| >= (1 - tolerance) limit``), s;
    NaN for an actuator without one (``limit`` None): there is no limit to be at."""
    if limit is None:
        return math.nan
    return float(np.count_nonzero(np.abs(rate) >= (1.0 - tolerance) * limit) * dt)


def load_factor(
    params: VehicleParams, x: np.ndarray, u: np.ndarray, dS, inertia, d_mu, d: np.ndarray
) -> np.ndarray:
    """Eq 78's normal load factor ``Nys`` (g) at samples of state ``x (n, 3)``, with ``u (n,)``
    the deflection held over the step that starts at each sample, ``dS (n,)`` the area change,
    ``d (n, 3)`` the disturbance, and the plant's own ``inertia`` and ``d_mu`` (kg m^2, rad).
    ``alphadot`` and ``qdot`` are the true state derivative (eq 57 through eq 2's outputs)."""
    A, B = linear_model(params, dS, inertia, d_mu)
    y = outputs(A, B, x, u, d)
    return normal_overload(params, x[..., 1], y[..., 0], y[..., 4])


# -- segments and whole episodes -------------------------------------------------------------


def step_segments(r: np.ndarray, min_step: float = MIN_STEP) -> list[tuple[int, int, float, float]]:
    """Step segments of a reference signal ``r`` (samples): ``(start, stop, r0, r1)`` rows.

    ``r[start:stop]`` is constant ``r1``; ``r0`` is the value before (trim, 0, at ``start = 0``).
    Changes smaller than ``min_step`` are not steps (they still end the previous segment).
    """
    r = np.asarray(r, dtype=float)
    previous = np.concatenate([[0.0], r[:-1]])
    changes = np.nonzero(r != previous)[0].tolist()
    segments = []
    for j, start in enumerate(changes):
        stop = changes[j + 1] if j + 1 < len(changes) else len(r)
        r0, r1 = float(previous[start]), float(r[start])
        if abs(r1 - r0) >= min_step:
            segments.append((start, stop, r0, r1))
    return segments


def time_since_change(t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """For each sample, the time since ``r`` last changed (since ``t[0]`` before any change)."""
    previous = np.concatenate([[r[0]], r[:-1]])
    last = np.maximum.accumulate(np.where(r != previous, np.arange(len(r)), 0))
    return t - t[last]


def lost_control_cost(value: float, lost: bool) -> float:
    """A cost as scored for an episode: ``inf`` if it lost control (NaN, undefined, stays NaN)."""
    return math.inf if lost and not math.isnan(value) else value


def tracking_iae(t: np.ndarray, y: np.ndarray, r: np.ndarray, lost: bool = False) -> float:
    """IAE of one channel of one episode, ``int |y - r| dt`` (``inf`` if it lost control)."""
    return lost_control_cost(iae(t, y - r), lost)


def channel_metrics(
    t: np.ndarray, y: np.ndarray, r: np.ndarray, lost: bool = False
) -> dict[str, float]:
    """Tracking metrics of one channel of one (uncut) episode: response ``y``, reference ``r``.

    ``lost``: the episode lost control, so every defined value is ``inf``.
    """
    e = y - r
    out = {"iae": tracking_iae(t, y, r), "itae": itae(t, e, time_since_change(t, r))}
    segments = step_segments(r)
    if segments:
        start, stop, r0, r1 = max(segments, key=lambda s: abs(s[3] - s[2]))  # the largest step
        ts, ys = t[start:stop], y[start:stop]
        for band in SETTLING_BANDS:
            out[f"settling_time_{round(band * 100)}pct"] = settling_time(ts, ys, r0, r1, band)
        out["rise_time"] = rise_time(ts, ys, r0, r1)
        out["overshoot"] = overshoot(ys, r0, r1)
        out["steady_state_error"] = steady_state_error(ts, ys, r1)
    else:
        out |= {name: math.nan for name in STEP_METRICS}
    return {name: lost_control_cost(value, lost) for name, value in out.items()}
