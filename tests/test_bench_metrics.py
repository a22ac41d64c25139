"""Metrics: step metrics against python-control's step_info, integrals against closed forms."""

import math

import control
import numpy as np
import pytest

from hfv_gym import metrics as M  # noqa: N812


def second_order(zeta: float, wn: float = 2.0, t_end: float = 15.0, dt: float = 0.001):
    t = np.arange(0.0, t_end + dt / 2, dt)
    sys = control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2])
    response = control.step_response(sys, T=t)
    return t, np.squeeze(response.outputs)


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.9])
def test_step_metrics_match_control_step_info(zeta):
    t, y = second_order(zeta)
    for band in (0.02, 0.05):
        info = control.step_info(
            y, T=t, SettlingTimeThreshold=band, RiseTimeLimits=(0.1, 0.9), yfinal=1.0
        )
        assert M.settling_time(t, y, 0.0, 1.0, band) == pytest.approx(
            info["SettlingTime"], abs=1e-12
        )
    assert M.rise_time(t, y, 0.0, 1.0) == pytest.approx(info["RiseTime"], abs=1e-12)
    assert M.overshoot(y, 0.0, 1.0) == pytest.approx(info["Overshoot"], rel=1e-9, abs=1e-9)
    # and the textbook value of the overshoot of a second-order step
    assert M.overshoot(y, 0.0, 1.0) == pytest.approx(
        100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=2e-3
    )


def test_step_metrics_are_relative_to_the_step_not_to_zero():
    t, y = second_order(0.5)
    r0, r1 = 2.0, -1.0  # a downward step of size 3 from 2
    shifted = r0 + (r1 - r0) * y
    assert M.settling_time(t, shifted, r0, r1) == pytest.approx(M.settling_time(t, y, 0.0, 1.0))
    assert M.rise_time(t, shifted, r0, r1) == pytest.approx(M.rise_time(t, y, 0.0, 1.0))
    assert M.overshoot(shifted, r0, r1) == pytest.approx(M.overshoot(y, 0.0, 1.0))


def test_unsettled_and_unrisen_and_zero_steps():
    t = np.linspace(0, 10, 1001)
    ramp = 0.05 * t  # never reaches 90 % of 1, never settles
    assert M.settling_time(t, ramp, 0.0, 1.0) == math.inf
    assert M.rise_time(t, ramp, 0.0, 1.0) == math.inf
    assert M.overshoot(ramp, 0.0, 1.0) == 0.0
    assert math.isnan(M.settling_time(t, ramp, 1.0, 1.0))
    assert M.settling_time(t, np.ones_like(t), 0.0, 1.0) == 0.0


def test_steady_state_error_window_and_integrals():
    t = np.linspace(0, 10, 1001)
    y = np.where(t < 8.0, 0.0, 0.9)  # last 2 s at 0.9 of a unit step
    assert M.steady_state_error(t, y, 1.0) == pytest.approx(0.1)
    e = np.full_like(t, 0.5)
    assert M.iae(t, e) == pytest.approx(5.0)
    assert M.itae(t, e) == pytest.approx(0.5 * 10**2 / 2)
    u = np.array([0.1, -0.1, 0.1, 0.2])
    assert M.control_effort(u, 0.01) == pytest.approx((0.01 + 0.01 + 0.01 + 0.04) * 0.01)
    assert M.total_variation(u) == pytest.approx(0.2 + 0.2 + 0.1)
    assert M.peak_deflection(u) == pytest.approx(0.2)
    assert M.saturation_time(u, 0.2, 0.01) == pytest.approx(0.01)


def test_step_segments_and_time_since_change():
    r = np.array([0.0, 0.0, 1.0, 1.0, 1.0, 1.0 + 1e-6, 3.0, 3.0])
    segs = M.step_segments(r, min_step=0.01)
    assert segs == [(2, 5, 0.0, 1.0), (6, 8, 1.0 + 1e-6, 3.0)]  # the tiny change is no step
    t = np.arange(len(r)) * 0.5
    assert np.allclose(M.time_since_change(t, r), [0, 0.5, 0, 0.5, 1.0, 0, 0, 0.5])
    # a command present at t = 0 is a step from trim
    assert M.step_segments(np.full(5, 2.0)) == [(0, 5, 0.0, 2.0)]


def test_channel_metrics_take_the_largest_step():
    t = np.arange(0, 20, 0.01)
    r = np.select([t < 5, t < 10], [1.0, 1.2], 3.0)  # steps of 1, 0.2 and 1.8 at 0, 5 and 10 s
    y = r.copy()
    y[(t >= 5) & (t < 9)] = 1.0  # the small step takes 4 s to happen: not what is measured
    y[(t >= 10) & (t < 12)] = 1.2  # the largest step takes 2 s
    m = M.channel_metrics(t, y, r)
    assert m["settling_time_2pct"] == pytest.approx(2.0)
    assert m["steady_state_error"] == pytest.approx(0.0)
    assert m["iae"] == pytest.approx(0.2 * 4 + 1.8 * 2, abs=0.02)  # the integral covers all


def test_a_lost_episode_scores_inf(tmp_path):
    from benchmarks.metrics import episode_metrics
    from benchmarks.rollout import rollout

    class Zero:  # open loop: the unstable short period diverges
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 1), np.float32), None

    traj = rollout(Zero(), "pitch-hybrid", [0, 1])
    assert traj.terminated.all()
    rows = {(c, m): v for c, m, v in episode_metrics(traj, 0)}
    assert rows[("episode", "loss_of_control")] == 1.0
    assert rows[("theta", "iae")] == math.inf
    assert rows[("elevator", "control_effort")] == math.inf
    assert rows[("elevator", "peak_deflection")] == 0.0
    assert ("alpha", "iae") not in rows  # alpha is not tracked in the pitch task
