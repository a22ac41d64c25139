"""``ndi-nonlinear``: the inversion of the winged cone's nominal nonlinear pitch moment, and the
controller built on it (``baselines/ndi_nonlinear.py``, ``docs/baselines.md``).

Bounds of the closed-loop tests, from the figures measured at the commit that added them (full
20 s episodes on ``HFVWingedCone-v0``): theta IAE 0.0160-0.0188 rad s on ``pitch-hybrid`` seeds
0-7, 0.019 on ``pitch-nominal``; see ``docs/baselines.md``. The IAE bound, 0.03 rad s, is
below every other controller's median there (``indi`` 0.032, ``lqr-integral`` 0.045), so it
fails on a loop that loses the hedge or the observer, not on noise.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from baselines_support import make_env

import baselines
from baselines import NONLINEAR_ONLY, make_controller
from baselines.backend import Scalar, Vector
from baselines.pitch_moment import NominalPitchModel
from hfv_gym.metrics import channel_metrics
from hfv_gym.scenarios import SCENARIOS
from hfv_gym.winged_cone.env import WingedConeEnv
from hfv_gym.winged_cone.linearization import pitch_rates

WC = "hfv_gym/HFVWingedCone-v0"
IAE_BOUND = {"pitch-nominal": 0.03, "pitch-hybrid": 0.03, "pitch-actuated": 0.05}
TAIL_BOUND = 0.005  # rad: largest |theta - theta_c| over the last 2 s


@pytest.fixture(scope="module")
def design():
    return WingedConeEnv(scenario="pitch-hybrid").design_model()


@pytest.fixture(scope="module")
def pitch(design):
    return NominalPitchModel(design)


def test_registered_and_listed_as_needing_a_winged_cone_design():
    assert NONLINEAR_ONLY == ("ndi-nonlinear",)
    assert baselines.CONTROLLERS["ndi-nonlinear"] is baselines.NonlinearNDI
    assert baselines.NonlinearNDI.label == "ndi-nonlinear"


def test_the_winged_cone_design_model_names_its_flight_condition(design):
    assert design.flight_condition == "wc-m15" and design.elevator_lift is False
    lifted = WingedConeEnv(scenario="pitch-hybrid", elevator_lift=True).design_model()
    assert lifted.elevator_lift is True
    assert NominalPitchModel(lifted).trim.elevator_lift is True
    # HFV-v1 flying the same trim's linearization names the same condition (one design for
    # both plants); on the paper's vehicle none
    hfv_v1 = make_env("pitch-hybrid", preset="wc-m15").unwrapped.design_model()
    assert hfv_v1.flight_condition == "wc-m15"
    assert make_env("pitch-hybrid").unwrapped.design_model().flight_condition is None


def test_hand_case_at_trim(pitch):
    """At trim (x = 0, dS = 0) the moment is zero, so 1 rad/s^2 needs ``Iy / (q_bar S c_bar
    0.0292)`` of elevator: A7's density at 110000 ft, V = 15060 ft/s, the published constants."""
    rho = 0.00238 * math.exp(-110000.0 / 24000.0)  # slug/ft^3 (A7)
    q_bar = 0.5 * rho * 15060.0**2  # lbf/ft^2
    per_coefficient = q_bar * 3603.0 * 80.0 / 7.0e6  # 1/s^2 per unit C_M
    expected = 1.0 / (per_coefficient * 0.0292)
    assert expected == pytest.approx(0.30150, rel=1e-4)  # about 17 deg for 1 rad/s^2
    assert pitch.invert(1.0, (0.0, 0.0, 0.0), 0.0) == pytest.approx(expected, rel=1e-9)
    assert pitch.invert(0.0, (0.0, 0.0, 0.0), 0.0) == pytest.approx(0.0, abs=1e-9)  # trim holds
    # with 20 % more area the same acceleration takes 1/1.2 of the deflection
    dS = 0.2 * pitch.S
    assert pitch.invert(1.0, (0.0, 0.0, 0.0), dS) == pytest.approx(expected / 1.2, rel=1e-9)


@pytest.mark.parametrize(
    "x, dS, q_dot",
    [((0.02, 0.05, 0.03), 0.0, 0.2), ((-0.04, -0.1, 0.0), 25.0, -0.3),
     ((0.1, 0.2, -0.1), -30.0, 0.0)],
)  # fmt: skip
def test_the_inversion_gives_the_desired_q_dot_on_the_plant_equations(pitch, x, dS, q_dot):
    """The deflection found gives ``q_dot`` on the plant's own equations (eq 24 through
    ``hfv_gym.winged_cone.dynamics``, V, h and throttle at trim, nominal inertia), far from trim
    too, where the linear row of eq 26 would not."""
    u = pitch.invert(q_dot, x, dS)
    rates = pitch_rates(pitch.trim, np.array(x), u, 1.0 + dS / pitch.S)
    assert rates[1] == pytest.approx(q_dot, abs=1e-9)
    np.testing.assert_allclose(pitch.rates(x, u, dS, Scalar), rates, rtol=1e-12, atol=1e-12)


def test_the_batch_backend_is_the_scalar_one(pitch):
    rng = np.random.default_rng(0)
    X = [rng.uniform(-0.1, 0.1, 5) for _ in range(3)]
    dS, qd = rng.uniform(-30, 30, 5), rng.uniform(-1, 1, 5)
    u = pitch.invert(qd, X, dS)
    f = pitch.rates(X, u, dS, Vector)
    for i in range(5):
        xi = (X[0][i], X[1][i], X[2][i])
        assert u[i] == pytest.approx(pitch.invert(qd[i], xi, dS[i]), rel=1e-12)
        np.testing.assert_allclose([c[i] for c in f], pitch.rates(xi, u[i], dS[i], Scalar),
                                   rtol=1e-12, atol=1e-15)  # fmt: skip


def test_the_linear_part_is_the_design_models(design, pitch):
    """Near trim the nonlinear model is the design model's linearization: its remainder is
    second order (the morph's lift change aside, which the linear model does not hold)."""
    c = baselines.NonlinearNDI(design)
    A, B = c.model.A.at(0.0), c.model.B.at(0.0)
    small = pitch.remainder((1e-4, 1e-4, 1e-4), 1e-4, 0.0, A, B, Scalar)
    assert max(abs(r) for r in small) < 1e-7
    assert pitch.effectiveness(0.0) == pytest.approx(B[1], rel=1e-9)


@pytest.mark.parametrize("preset", ["table2", "remark1"])
def test_refuses_a_design_model_without_a_winged_cone_condition(preset):
    design = make_env("pitch-hybrid", preset=preset).unwrapped.design_model()
    with pytest.raises(ValueError, match=f"preset is '{preset}'"):
        make_controller("ndi-nonlinear", design)


def test_refuses_the_adaptation(design):
    gains = baselines.gains.RepairGains.for_design(design)
    with pytest.raises(ValueError, match="adapt=False"):
        make_controller("ndi-nonlinear", design, gains=dataclasses.replace(gains, adapt=True))


def episode(env_id: str, scenario: str, seed: int, **kwargs):
    env = gym.make(env_id, scenario=scenario, **kwargs)
    c = make_controller("ndi-nonlinear", env.unwrapped.design_model())
    obs, info = env.reset(seed=seed)
    x, ref, observations = [info["state"][2]], [info["reference"][2]], []
    state, start, terminated = None, np.array([True]), False
    while True:
        observations.append(obs)
        action, state = c.predict(obs, state, start)
        start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        x.append(info["state"][2])
        ref.append(info["reference"][2])
        if terminated or truncated:
            break
    dt = env.unwrapped.config.dt
    x, ref = np.array(x), np.array(ref)
    m = channel_metrics(np.arange(len(x)) * dt, x, ref, lost=bool(terminated))
    return bool(terminated), m["iae"], np.abs(x - ref)[-round(2.0 / dt) :].max(), observations


@pytest.mark.parametrize(
    "scenario, seed",
    [("pitch-nominal", 0), ("pitch-hybrid", 0), ("pitch-hybrid", 1), ("pitch-hybrid", 6),
     ("pitch-actuated", 0), ("pitch-actuated", 1)],
)  # fmt: skip
def test_holds_control_on_the_winged_cone(scenario, seed):
    lost, iae, tail, _ = episode(WC, scenario, seed)
    assert not lost
    assert iae < IAE_BOUND[scenario], f"theta IAE {iae:.4f} on {scenario} seed {seed}"
    assert tail < TAIL_BOUND, f"theta error {tail:.4f} rad over the last 2 s"


def test_runs_on_hfv_v1_flying_the_linearization():
    lost, iae, tail, _ = episode("hfv_gym/HFV-v1", "pitch-hybrid", 0, preset="wc-m15")
    assert not lost and iae < IAE_BOUND["pitch-hybrid"] and tail < TAIL_BOUND


def test_never_reads_the_hidden_draw_of_the_winged_cone():
    """The same observations give the same actions whatever the episode's inertia, d_mu* and
    disturbance: the controller sees only the design model, equal for both."""
    *_, observations = episode(WC, "pitch-hybrid", 3)
    base = SCENARIOS["pitch-hybrid"].sample(np.random.default_rng(11))
    designs = []
    for inertia, d_mu, amplitude in ((0.7, -4.0, 0.0), (1.3, 4.0, 0.1)):
        env = WingedConeEnv(scenario="pitch-hybrid")
        draw = dataclasses.replace(base, inertia=inertia * 9490725.638319802,
                                   d_mu=math.radians(d_mu),
                                   disturbance_amplitude=(amplitude,) * 3)  # fmt: skip
        env.reset(seed=0, options={"draw": draw})
        assert env.draw.inertia == draw.inertia
        designs.append(env.design_model())
    assert designs[0] == designs[1]
    a, b = (make_controller("ndi-nonlinear", d) for d in designs)
    state_a = state_b = None
    for obs in observations[:400]:
        act_a, state_a = a.predict(obs, state_a)
        act_b, state_b = b.predict(obs, state_b)
        np.testing.assert_array_equal(act_a, act_b)
        np.testing.assert_array_equal(state_a, state_b)
