"""Controllers built for the elevator servo and the measurement delay (the actuated tasks).

The instant-elevator designs are pinned by the other ``test_baselines_*`` modules; here: the
actuated designs are what their docstrings say (closed-loop eigenvalues, the increment law, the
limits), they hold the actuated task, and the design model decides which design is built.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import baselines
from baselines import gains
from baselines.backend import Scalar
from baselines.indi import IncrementalNDI
from baselines.lqr import actuated_augmented_model, augmented_model
from baselines.servo import ServoModel
from hfv_gym import ACTUATORS
from hfv_gym.vector_env import HFVVectorEnv

DEG = math.pi / 180.0
ACTUATED = ("lqr-integral", "pid-cascade", "repaired-hybrid-ndi", "indi")


def design_of(scenario: str, **changes):
    design = HFVVectorEnv(num_envs=1, scenario=scenario).design_model()
    return dataclasses.replace(design, **changes) if changes else design


@pytest.fixture(scope="module")
def actuated():
    return design_of("pitch-actuated")


@pytest.fixture(scope="module")
def ideal():
    return design_of("pitch-hybrid")


def observation(design, *, q=0.0, theta=0.0, theta_c=0.0, elevator=0.0, elevator_prev=0.0, dS=0.0):
    """An HFV-v1 observation (18,) of a theta task, SI inputs."""
    r = 180.0 / math.pi
    obs = np.zeros(18)
    obs[1], obs[2], obs[5] = q * r, theta * r, theta_c * r
    obs[8] = (theta - theta_c) * r
    obs[12] = dS / design.params.dS_max
    obs[13] = elevator_prev / design.elevator_limit
    obs[14:17] = (0.0, 0.0, 1.0)
    obs[17] = elevator / design.elevator_limit
    return obs


def test_the_design_model_decides_which_design(ideal, actuated):
    assert actuated.sensor_delay_steps == 1 and not actuated.actuator.ideal
    assert gains.LQRGains.for_design(ideal) == gains.LQRGains()
    assert gains.LQRGains.for_design(actuated) == gains.LQR_ACTUATED
    assert gains.PIDGains.for_design(ideal) == gains.PIDGains()
    assert gains.RepairGains.for_design(ideal) == gains.RepairGains.for_design(ideal)
    assert (
        gains.RepairGains.for_design(ideal).adapt
        and not gains.RepairGains.for_design(actuated).adapt
    )
    for name in ACTUATED:
        assert not baselines.make_controller(name, ideal).actuated
        assert baselines.make_controller(name, actuated).actuated
    # the paper's controllers stay literal: their state is the same on either design
    for name in ("ndi-nominal", "ndi-adaptive", "ndi-smo", "ndi-hybrid"):
        a, b = (baselines.make_controller(name, d) for d in (ideal, actuated))
        assert a.state_labels == b.state_labels


@pytest.mark.parametrize("delay", [0, 1, 2])
@pytest.mark.parametrize("servo", ["realistic", "fast", "ideal"])
def test_actuated_lqr_closed_loop_is_stable(actuated, servo, delay):
    design = dataclasses.replace(actuated, actuator=ACTUATORS[servo], sensor_delay_steps=delay)
    if servo == "ideal" and delay == 0:
        assert augmented_model(design, 0.0)[0].shape == (4, 4)  # the instant-elevator design
        return
    c = baselines.make_controller("lqr-integral", design)
    n = 3 + (0 if servo == "ideal" else 2) + delay + 1
    assert c.K.shape == (3, n) and c.state_size == 1 + (0 if servo == "ideal" else 2) + delay
    for dS, K in zip(c.grid, c.K):
        Phi, Gamma = actuated_augmented_model(design, float(dS))
        eig = np.linalg.eigvals(Phi - Gamma @ K[None, :])
        assert np.abs(eig).max() < 1.0


def test_actuated_augmented_model_shifts_the_commands(actuated):
    design = dataclasses.replace(actuated, sensor_delay_steps=2)
    Phi, Gamma = actuated_augmented_model(design, 0.0)
    # [alpha, q, theta, delta, delta_dot, u_{k-2}, u_{k-1}, zeta]
    assert Phi.shape == (8, 8) and Gamma[:, 0].tolist() == [0, 0, 0, 0, 0, 0, 1, 0]
    assert Phi[5, 6] == 1.0 and Phi[7, 2] == design.dt and Phi[7, 7] == 1.0
    assert Phi[4, 5] > 0  # the oldest command drives the servo


def test_servo_model_rate_and_position_limits(actuated):
    servo = ServoModel(actuated)
    # far from the command: the rate relaxes towards R and never exceeds it
    delta, rate = 0.0, 0.0
    for _ in range(50):
        delta, rate, mean = servo.step(delta, rate, servo.L, Scalar)
        assert abs(rate) <= servo.R + 1e-12 and abs(delta) <= servo.L
    assert delta == pytest.approx(servo.L, abs=1e-3)
    # unsaturated: the linear servo's step response, DC gain 1
    delta, rate = 0.0, 0.0
    for _ in range(100):
        delta, rate, _ = servo.step(delta, rate, 0.01, Scalar)
    assert delta == pytest.approx(0.01, rel=1e-6)
    # the rate correction recovers the rate from two deflections
    d1, r1, _ = servo.step(0.0, 0.3, 0.0, Scalar)
    _, r_hat = servo.correct(*servo.step(0.0, 0.0, 0.0, Scalar)[:2], d1)
    assert r_hat == pytest.approx(r1, rel=1e-9)


def test_indi_increment_law_by_hand(actuated):
    c = IncrementalNDI(actuated)
    g = c.gains
    q, theta, theta_c, delta = 0.02, 0.01, 0.05, 0.03
    obs = observation(actuated, q=q, theta=theta, theta_c=theta_c, elevator=delta,
                      elevator_prev=delta)  # fmt: skip
    # q_f, qdot_f, delta_f, deltadot_f, int_theta, theta_f, thetadot_f
    state = np.array([[0.015, 0.4, 0.025, 0.1, 0.002, 0.009, 0.03]])
    action, new = c.predict(obs, state=state)
    F = c.F
    q_f = F[0] * 0.015 + F[1] * 0.4 + F[2] * q
    qdot_f = F[3] * 0.015 + F[4] * 0.4 + F[5] * q
    delta_f = F[0] * 0.025 + F[1] * 0.1 + F[2] * delta
    thetadot_f = F[3] * 0.009 + F[4] * 0.03 + F[5] * theta
    d3_hat = thetadot_f - q_f
    q_ref = g.kp_theta * (g.setpoint_weight * theta_c - theta) + g.ki_theta * 0.002 - d3_hat
    nu = g.kp_q * (q_ref - q)
    M_delta = c.model.B.at(0.0)[1]
    expected = delta_f + (nu - qdot_f) / M_delta
    assert abs(expected - delta) < c.band  # inside what the servo can follow: not limited
    assert action[0] == pytest.approx(expected / actuated.elevator_limit, rel=1e-6)
    assert new[0, 1] == pytest.approx(qdot_f) and new[0, 2] == pytest.approx(delta_f)
    assert new[0, 4] == pytest.approx(0.002 + actuated.dt * (theta_c - theta))
    # the increment: a deflection measured higher by x gives a command higher by about x (the
    # filter's share of the sample), whatever the model's A_q (the law never uses it)
    obs2 = obs.copy()
    obs2[17] += 0.01 / actuated.elevator_limit
    action2, _ = c.predict(obs2, state=state)
    shift = (action2[0] - action[0]) * actuated.elevator_limit
    assert shift == pytest.approx(F[2] * 0.01, rel=1e-4)


def test_indi_on_the_ideal_elevator_uses_the_last_command(ideal):
    c = IncrementalNDI(ideal)
    obs = observation(ideal, elevator=0.05, elevator_prev=0.02)
    assert c.initial_state(obs)[0, 2] == pytest.approx(0.02)


def test_pid_rate_aware_anti_windup(actuated):
    c = baselines.make_controller("pid-cascade", actuated)
    servo = actuated.actuator
    band = servo.rate_limit / servo.rate_gain + servo.rate_limit * actuated.dt
    assert c.band == pytest.approx(band)
    # a large demand: the command is limited to the band around the measured deflection
    obs = observation(actuated, theta_c=3.0 * DEG, elevator=0.01, elevator_prev=0.02)
    state = np.array([[0.1, 0.02]])
    action, new = c.predict(obs, state=state)
    assert action[0] * actuated.elevator_limit == pytest.approx(0.01 - band, rel=1e-5)
    assert new[0].tolist() == [0.1, 0.02]  # both integrators frozen: they push further out
    # the opposite theta error (integrating pulls the command back) integrates
    obs = observation(actuated, theta_c=-3.0 * DEG, elevator=0.01, elevator_prev=0.02)
    _, new = c.predict(obs, state=state)
    assert new[0, 0] < 0.1 and new[0, 1] == 0.02
    # at the position limit too
    obs = observation(actuated, theta_c=3.0 * DEG, elevator=-0.17, elevator_prev=-0.17)
    action, new = c.predict(obs, state=np.array([[0.3, 0.02]]))
    assert action[0] == pytest.approx(-1.0) and new[0].tolist() == [0.3, 0.02]


def test_actuated_lqr_freezes_its_integrator_beyond_the_servo_range(actuated):
    c = baselines.make_controller("lqr-integral", actuated)
    servo = ServoModel(actuated)
    obs = observation(actuated, theta_c=3.0 * DEG)
    state = c.initial_state(obs)
    state[0, 0] = -0.004  # the command goes beyond the servo's linear range, the same way
    action, new = c.predict(obs, state=state)
    assert abs(action[0] * actuated.elevator_limit) > servo.linear_range
    assert abs(action[0]) < 1.0 and new[0, 0] == -0.004
    state[0, 0] = 0.05  # at the position limit, but integrating pulls the command back
    action, new = c.predict(obs, state=state)
    assert action[0] == 1.0 and new[0, 0] < 0.05


@pytest.mark.parametrize("name", ACTUATED)
def test_single_and_batched_agree_on_both_widths(name, actuated):
    c = baselines.make_controller(name, actuated)
    obs = observation(actuated, q=0.01, theta=0.01, theta_c=0.05, elevator=0.02, elevator_prev=0.03)
    a1, s1 = c.predict(obs)
    a2, s2 = c.predict(obs[None])
    np.testing.assert_allclose(a1, a2[0], rtol=1e-6)
    np.testing.assert_allclose(s1, s2, rtol=1e-9, atol=1e-15)
    a3, _ = c.predict(obs[:17])  # HFV-v0's width: the last command stands for the deflection
    assert a3.shape == (1,)


@pytest.mark.parametrize("name", ACTUATED)
def test_actuated_controllers_hold_pitch_actuated(name, actuated):
    """No lost episode on three seeds of the actuated task (the figures are in the docs)."""
    from benchmarks.rollout import rollout

    traj = rollout(baselines.make_controller(name, actuated), "pitch-actuated", [0, 1, 2])
    assert not traj.terminated.any()
    final = traj.state[-1, :, 2] - traj.reference[-1, :, 2]
    assert np.abs(final).max() < 0.1 * 3.27 * DEG
