"""Every classical controller builds and runs off the default preset and control step.

Conditions: ``pitch-hybrid`` on ``preset="remark1"`` and at dt = 0.005, 0.01, 0.02 and 0.05 s.
The paper's literal controllers need only build and run (they may lose control on the
infeasible paper task); the feasible-task controllers must hold control over a 3 s episode with
the theta error bounded over its last 0.5 s. Measured (seeds 0-3, largest ``|theta - theta_c|``
over the last 0.5 s of 3 s / of the full 20 s episode): at dt = 0.05 s, where every scaled
bandwidth is a fifth of its 0.01 s value, repair 4.3e-3 / 1.7e-3, LQR 1.0e-2 / 1.6e-2, PID
1.2e-2 / 1.0e-2 rad (the PID's slower loops leave the eq-82 disturbance as a +-0.012 rad ripple);
at dt = 0.02 s and on ``remark1`` below 2e-3 rad; no episode lost control. The bound, 0.02 rad,
a third of the 3.27 deg step, fails on a loop that diverges or oscillates, not on a slow one.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from baselines_support import make_env, rollout

from baselines import CONTROLLERS, NONLINEAR_ONLY, make_controller
from baselines.gains import (
    NDIGains,
    ObserverGains,
    PIDGains,
    RepairGains,
    bandwidth_scale,
)
from baselines.model import INTERP_TOL, NominalModel, fit_in_dS, zoh_maps

CONDITIONS = {
    "remark1": {"preset": "remark1"},
    "dt0.005": {"dt": 0.005},
    "dt0.01": {"dt": 0.01},
    "dt0.02": {"dt": 0.02},
    "dt0.05": {"dt": 0.05},
}
LITERAL = ("ndi-nominal", "ndi-adaptive", "ndi-smo", "ndi-hybrid")
FEASIBLE = ("repaired-hybrid-ndi", "lqr-integral", "pid-cascade", "indi")
THETA_BOUND = 0.02  # rad
EPISODE = 3.0  # s of simulated time
TAIL = 0.5  # s over which the theta error is bounded


def test_the_registry_is_split_into_literal_and_feasible_controllers():
    assert sorted(LITERAL + FEASIBLE + NONLINEAR_ONLY) == sorted(CONTROLLERS)


@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("name", NONLINEAR_ONLY)
def test_nonlinear_only_controller_refuses_the_paper_presets(name, condition):
    """Every condition here is a paper preset (table2 or remark1): a controller of the nonlinear
    winged cone has no model to invert there, and says which preset it was given."""
    preset = CONDITIONS[condition].get("preset", "table2")
    with pytest.raises(ValueError, match=f"'{preset}'"):
        make_controller(name, design_for(condition))


def design_for(condition: str):
    return make_env("pitch-hybrid", **CONDITIONS[condition]).unwrapped.design_model()


@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("name", LITERAL)
def test_literal_controller_builds_and_runs(name, condition):
    kwargs = CONDITIONS[condition]
    controller = make_controller(name, design_for(condition))
    dt = kwargs.get("dt", 0.01)
    run = rollout(controller, "pitch-hybrid", steps=round(1.0 / dt), env_kwargs=kwargs)
    assert np.isfinite(run["action"]).all()


@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("name", FEASIBLE)
def test_feasible_controller_holds_control(name, condition):
    kwargs = CONDITIONS[condition]
    controller = make_controller(name, design_for(condition))
    dt = kwargs.get("dt", 0.01)
    run = rollout(controller, "pitch-hybrid", steps=round(EPISODE / dt), env_kwargs=kwargs)
    assert not run["terminated"], f"{name} lost control on {condition}"
    error = np.abs(run["state"][:, 2] - run["reference"][:, 2])[-round(TAIL / dt) :]
    assert error.max() < THETA_BOUND, f"{name} on {condition}: theta error {error.max():.3g}"


def test_one_step_maps_are_within_tolerance_at_the_hardest_condition():
    design = make_env("pitch-hybrid", preset="remark1", dt=0.05).unwrapped.design_model()
    model = NominalModel(design)
    dS = np.linspace(-model.dS_max, model.dS_max, 13)
    A, B = design.linear_model(dS)
    Phi, Gamma, _ = zoh_maps(A, B, design.dt)
    for approx, exact in ((model.Phi.matrix(dS), Phi), (model.Gamma.matrix(dS), Gamma[..., 0])):
        assert np.max(np.abs(approx - exact)) <= INTERP_TOL * np.max(np.abs(exact))


def test_fit_in_dS_raises_naming_the_map_it_cannot_interpolate():
    with pytest.raises(RuntimeError, match=r"step\(dS\).*degree 2 to 4"):
        fit_in_dS("step(dS)", lambda d: np.sign(d)[:, None], 1.0, 1e-6, max_degree=4)


def test_gains_for_table2_at_the_design_step_are_the_defaults():
    table2 = design_for("dt0.01")
    assert NDIGains.for_design(table2) == NDIGains()
    assert ObserverGains.for_design(table2) == ObserverGains()
    assert RepairGains.for_design(table2) == RepairGains()
    assert PIDGains.for_design(table2) == PIDGains()
    assert PIDGains.for_design(design_for("dt0.005")) == PIDGains()


def test_gains_at_a_longer_step_keep_bandwidth_times_dt():
    at = design_for("dt0.05")
    assert PIDGains.for_design(at).kp_q * 0.05 == pytest.approx(PIDGains().kp_q * 0.01)
    assert RepairGains.for_design(at).omega * 0.05 == pytest.approx(RepairGains().omega * 0.01)
    assert ObserverGains.for_design(at).phi[0] * 0.05 == pytest.approx(1.0)


def test_harmonic_gains_follow_the_design_models_area():
    design = design_for("dt0.01")
    wider = dataclasses.replace(design, params=dataclasses.replace(design.params, S=30.0))
    assert NDIGains.for_design(wider).w_hvs[0] == pytest.approx(40.0 / 30.0)
    assert ObserverGains.for_design(wider).k_hvs[0] == pytest.approx(100.0 / 30.0)
    assert RepairGains.for_design(wider).omega_hvs == pytest.approx(35.0 / 30.0)


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan"), "0.01"])
def test_bandwidth_scale_rejects_a_bad_step(dt):
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        bandwidth_scale(dt)
