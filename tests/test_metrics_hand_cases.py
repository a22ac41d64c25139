"""Each metric of hfv_gym.metrics against a case computed by hand."""

import math

import numpy as np
import pytest

from hfv_gym import metrics as M  # noqa: N812

T3 = np.array([0.0, 1.0, 2.0])


def test_iae_is_the_trapezoid_rule():
    # |e| = 2, 0, 1: (2 + 0) / 2 + (0 + 1) / 2; a rectangle sum would give 3, a right sum 1
    assert M.iae(T3, np.array([2.0, 0.0, -1.0])) == pytest.approx(1.5)


def test_tracking_iae_integrates_the_error_and_scores_a_loss_as_inf():
    y, r = np.array([0.0, 1.0, 1.0]), np.array([1.0, 1.0, 1.0])
    assert M.tracking_iae(T3, y, r) == pytest.approx(0.5)
    assert M.tracking_iae(T3, y, r, lost=True) == math.inf


def test_itae_weighs_by_time_since_the_reference_changed():
    # tau |e| = 0, 1, 2 -> (0 + 1) / 2 + (1 + 2) / 2
    assert M.itae(T3, np.ones(3)) == pytest.approx(2.0)
    # the reference changes at t = 1: tau = 1 (from t[0]), 0, 1 -> (1 + 0) / 2 + (0 + 1) / 2
    tau = M.time_since_change(T3, np.array([0.0, 1.0, 1.0]))
    assert tau == pytest.approx([0.0, 0.0, 1.0])
    assert M.itae(T3, np.ones(3), np.array([1.0, 0.0, 1.0])) == pytest.approx(1.0)


def test_settling_time_is_the_first_sample_after_the_last_one_outside_the_band():
    t = np.arange(6.0)
    y = np.array([0.0, 0.5, 1.1, 0.99, 1.0, 1.0])  # outside 2 % of the unit step up to t = 2
    assert M.settling_time(t, y, 0.0, 1.0, band=0.02) == 3.0
    assert M.settling_time(t, y, 0.0, 1.0, band=0.5) == 2.0  # |0.5 - 1| = 0.5 is on the band


def test_rise_time_is_from_10_to_90_percent():
    t = np.arange(6.0)
    y = np.array([0.0, 0.05, 0.2, 0.5, 0.95, 1.0])  # 10 % first at t = 2, 90 % first at t = 4
    assert M.rise_time(t, y, 0.0, 1.0) == 2.0
    assert M.rise_time(t, -y, 0.0, -1.0) == 2.0  # a downward step


def test_overshoot_is_percent_of_the_step_past_the_target():
    assert M.overshoot(np.array([0.0, 1.1, 1.0]), 0.0, 1.0) == pytest.approx(10.0)
    assert M.overshoot(np.array([2.0, 0.7, 1.0]), 2.0, 1.0) == pytest.approx(30.0)  # downward
    assert M.overshoot(np.array([0.0, 0.9, 1.0]), 0.0, 1.0) == 0.0


def test_steady_state_error_is_the_mean_error_of_the_last_window():
    t = np.arange(0.0, 5.5, 0.5)  # 0 .. 5 s; the last 2 s are the samples in (3, 5]
    y = np.where(t > 3.0, 1.2, 5.0)
    assert M.steady_state_error(t, y, 1.0) == pytest.approx(0.2)


def test_control_metrics():
    u = np.array([0.1, -0.1, 0.2, 0.2])
    assert M.control_effort(u, 0.5) == pytest.approx((0.01 + 0.01 + 0.04 + 0.04) * 0.5)
    assert M.total_variation(u) == pytest.approx(0.2 + 0.3 + 0.0)
    assert M.peak_deflection(u) == pytest.approx(0.2)
    assert M.saturation_time(u, limit=0.2, dt=0.5) == pytest.approx(1.0)  # two steps at 0.2


def test_loss_of_control_makes_every_defined_cost_inf():
    t = np.arange(0.0, 3.0, 0.01)
    r = np.full_like(t, 0.1)
    kept = M.channel_metrics(t, r.copy(), r)
    lost = M.channel_metrics(t, r.copy(), r, lost=True)
    assert kept["iae"] == 0.0 and set(lost.values()) == {math.inf}
    flat = np.zeros_like(t)  # a reference that never steps: no step metrics, even when lost
    no_step = M.channel_metrics(t, flat, flat, lost=True)
    assert math.isnan(no_step["overshoot"]) and no_step["iae"] == math.inf
    assert M.lost_control_cost(0.5, False) == 0.5
