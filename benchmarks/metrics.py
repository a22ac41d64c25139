"""The tidy metric rows of a recorded trajectory, scored by :mod:`hfv_gym.metrics`.

Each episode of a :class:`~benchmarks.rollout.Trajectory` gives ``(channel, metric, value)``
rows: the tracking metrics of every tracked channel, the control metrics of the elevator and the
episode's outcome. The definitions, units and the loss-of-control rule are those of
:mod:`hfv_gym.metrics`.
"""

from __future__ import annotations

from hfv_gym.metrics import (
    CHANNELS,
    channel_metrics,
    control_effort,
    lost_control_cost,
    peak_deflection,
    saturation_time,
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
    rows += [("elevator", metric, lost_control_cost(v, lost)) for metric, v in control.items()]
    rows.append(("elevator", "peak_deflection", peak_deflection(u)))
    rows.append(("episode", "loss_of_control", float(lost)))
    rows.append(("episode", "return", float(trajectory.reward[: n - 1, i].sum())))
    return rows


def trajectory_rows(trajectory) -> list[tuple[str, str, int, str, str, float]]:
    """Tidy rows ``(scenario, policy, seed, channel, metric, value)`` of every episode."""
    rows = []
    for i, seed in enumerate(trajectory.seeds):
        for channel, metric, value in episode_metrics(trajectory, i):
            rows.append((trajectory.scenario, trajectory.policy, int(seed), channel, metric, value))
    return rows
