"""The tidy metric rows of a recorded trajectory, scored by :mod:`hfv_gym.metrics`.

Each episode of a :class:`~benchmarks.rollout.Trajectory` gives ``(channel, metric, value)``
rows: the tracking metrics of every tracked channel, the control metrics of the elevator, the
constraint metrics against the scenario's limits and the episode's outcome. The definitions,
units and the loss-of-control rule are those of :mod:`hfv_gym.metrics`.
"""

from __future__ import annotations

import math

import numpy as np

from hfv_gym.metrics import (
    CHANNELS,
    channel_metrics,
    control_effort,
    load_factor,
    lost_control_cost,
    peak,
    peak_deflection,
    rate_limit_time,
    saturation_time,
    time_beyond,
    total_variation,
)


def episode_metrics(trajectory, i: int) -> list[tuple[str, str, float]]:
    """``(channel, metric, value)`` rows for episode ``i`` of a
    :class:`~benchmarks.rollout.Trajectory`."""
    n = int(trajectory.alive[:, i].sum())  # recorded samples of this episode
    t = trajectory.t[:n]
    lost = bool(trajectory.terminated[i])
    rows: list[tuple[str, str, float]] = []
    for c, name in enumerate(CHANNELS):
        if not trajectory.tracked[c]:
            continue
        y, r = trajectory.state[:n, i, c], trajectory.reference[:n, i, c]
        rows += [(name, metric, value) for metric, value in channel_metrics(t, y, r, lost).items()]
    u = trajectory.elevator[1:n, i]  # deflection held over each recorded step
    control = {
        "control_effort": control_effort(u, trajectory.dt),
        "control_tv": total_variation(trajectory.elevator[:n, i]),
        "saturation_time": saturation_time(u, trajectory.elevator_limit, trajectory.dt),
    }
    rate = trajectory.elevator_rate[1:n, i]  # the environment's, over each recorded step
    limit = float(trajectory.elevator_rate_limit[i])
    limit = None if math.isinf(limit) else limit
    control["rate_limit_time"] = rate_limit_time(rate, limit, trajectory.dt)
    rows += [("elevator", metric, lost_control_cost(v, lost)) for metric, v in control.items()]
    rows.append(("elevator", "peak_deflection", peak_deflection(u)))
    rows.append(("elevator", "peak_rate", peak(rate)))
    rows += [("constraint", m, v) for m, v in constraint_metrics(trajectory, i, n, lost).items()]
    rows.append(("episode", "loss_of_control", float(lost)))
    rows.append(("episode", "return", float(trajectory.reward[: n - 1, i].sum())))
    return rows


def constraint_metrics(trajectory, i: int, n: int, lost: bool) -> dict[str, float]:
    """The constraint metrics of episode ``i`` (its ``n`` recorded rows), against the limits of
    its scenario (``trajectory.constraints``)."""
    x = trajectory.state[:n, i]
    limits = trajectory.constraints
    dt = trajectory.dt
    held = trajectory.elevator[np.minimum(np.arange(1, n + 1), n - 1), i]  # over the next step
    nys = load_factor(
        trajectory.params, x, held, trajectory.dS[:n, i], trajectory.draws.inertia[i],
        trajectory.draws.d_mu[i], trajectory.disturbance[:n, i],
    )  # fmt: skip
    return {
        "alpha_excess_time": lost_control_cost(time_beyond(x[1:, 0], limits.alpha, dt), lost),
        "q_excess_time": lost_control_cost(time_beyond(x[1:, 1], limits.q, dt), lost),
        "peak_q": peak(x[:, 1]),
        "peak_load_factor": peak(nys),
    }


def trajectory_rows(trajectory) -> list[tuple[str, str, int, str, str, float]]:
    """Tidy rows ``(scenario, policy, seed, channel, metric, value)`` of every episode."""
    rows = []
    for i, seed in enumerate(trajectory.seeds):
        for channel, metric, value in episode_metrics(trajectory, i):
            rows.append((trajectory.scenario, trajectory.policy, int(seed), channel, metric, value))
    return rows
