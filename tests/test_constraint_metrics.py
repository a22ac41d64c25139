"""Constraint metrics: hand cases of their definitions, the scenario's limits, and a rollout."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from baselines import make_controller
from benchmarks.metrics import episode_metrics
from benchmarks.rollout import rollout
from hfv_gym import make_params
from hfv_gym.constraints import Constraints
from hfv_gym.core import design_model, make_config
from hfv_gym.metrics import load_factor, peak, rate_limit_time, time_beyond
from hfv_gym.plant import linear_model, normal_overload, outputs
from hfv_gym.scenario_file import scenario_from_dict
from hfv_gym.scenarios import SCENARIOS


def test_time_beyond_counts_samples_strictly_past_the_limit():
    x = np.array([0.0, 1.0, 2.0, -3.0, 2.0])
    assert time_beyond(x, 2.0, 0.01) == pytest.approx(0.01)  # only |-3| > 2
    assert time_beyond(x, 0.5, 0.1) == pytest.approx(0.4)


def test_time_at_the_rate_limit_is_within_its_tolerance_and_nan_without_one():
    rate = np.array([0.0, 99.95, 100.0, -100.0, 99.0])
    assert rate_limit_time(rate, 100.0, 0.01) == pytest.approx(0.03)  # 0.1 % tolerance
    assert math.isnan(rate_limit_time(rate, None, 0.01))
    assert peak(rate) == 100.0 and peak(np.array([])) == 0.0


def test_load_factor_is_eq_78_of_the_true_state_derivative():
    params = make_params()
    x = np.array([[0.01, 0.02, 0.03], [0.0, -0.05, 0.01]])
    u, dS, d = np.array([0.02, -0.01]), np.array([0.0, 1.0]), np.zeros((2, 3))
    A, B = linear_model(params, dS, 60000.0, 0.01)
    y = outputs(A, B, x, u, d)
    expected = normal_overload(params, x[:, 1], y[:, 0], y[:, 4])
    assert load_factor(params, x, u, dS, 60000.0, 0.01, d) == pytest.approx(expected)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan, "5", True])
def test_constraints_refuse_a_bad_limit_by_name(bad):
    with pytest.raises(ValueError, match=r"Constraints.alpha_deg must be a finite number > 0"):
        Constraints(alpha_deg=bad)


def test_a_scenario_names_its_limits_and_a_file_can_set_them():
    assert SCENARIOS["pitch-hybrid"].constraints == Constraints()
    s = scenario_from_dict({"name": "tight", "base": "pitch-hybrid",
                            "constraints": {"alpha_deg": 2.0, "q_deg_s": 10.0}})  # fmt: skip
    assert s.constraints == Constraints(alpha_deg=2.0, q_deg_s=10.0)
    with pytest.raises(ValueError, match="unknown field 'constraints.beta_deg'"):
        scenario_from_dict({"name": "x", "base": "pitch-hybrid", "constraints": {"beta_deg": 1}})
    with pytest.raises(ValueError, match="q_deg_s must be a finite number > 0, got -1"):
        scenario_from_dict({"name": "x", "base": "pitch-hybrid", "constraints": {"q_deg_s": -1}})


def test_an_episode_scores_its_constraints_against_its_scenarios_limits():
    design = design_model(make_config("pitch-hybrid"))
    policy = make_controller("lqr-integral", design)
    loose = rollout(policy, "pitch-hybrid", [0])
    tight_scenario = dataclasses.replace(
        SCENARIOS["pitch-hybrid"], name="tight", constraints=Constraints(alpha_deg=0.5, q_deg_s=1)
    )
    tight = rollout(policy, tight_scenario, [0])
    a = {m: v for c, m, v in episode_metrics(loose, 0) if c == "constraint"}
    b = {m: v for c, m, v in episode_metrics(tight, 0) if c == "constraint"}
    assert set(a) == {"alpha_excess_time", "q_excess_time", "peak_q", "peak_load_factor"}
    assert a["alpha_excess_time"] == 0.0 and b["alpha_excess_time"] > 0.0
    assert b["q_excess_time"] > a["q_excess_time"]
    assert a["peak_q"] == b["peak_q"] == pytest.approx(np.abs(loose.state[:, 0, 1]).max())
    assert a["peak_load_factor"] > 1.0  # a 3.27 deg pitch step at Mach 7


def test_a_rate_limited_actuator_scores_time_at_its_rate_limit():
    design = design_model(make_config("pitch-hybrid", elevator_rate_limit_deg=60.0))
    policy = make_controller("lqr-integral", design)
    tr = rollout(policy, "pitch-hybrid", [0], env_kwargs={"elevator_rate_limit_deg": 60.0})
    rows = {m: v for c, m, v in episode_metrics(tr, 0) if c == "elevator"}
    assert rows["rate_limit_time"] > 0.0
    assert rows["peak_rate"] == pytest.approx(math.radians(60.0), rel=1e-6)
