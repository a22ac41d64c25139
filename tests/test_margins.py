"""Stability margins: a textbook loop whose margins are known in closed form, and the numerical
linearization of a policy against the closed form of the LQR controller."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from baselines import make_controller
from benchmarks.linearize import linearize
from benchmarks.margins import loop, loop_margins
from hfv_gym.core import design_model, make_config

DT = 0.01


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # python-control at z = 1
@pytest.mark.parametrize("k", [0.5, 1.0, 1.5])
def test_margins_of_a_gain_on_a_discrete_integrator(k):
    """``L(z) = k / (z - 1)``: the response is real and negative only at ``z = -1``, where
    ``L = -k / 2``, so GM = 2 / k; ``|e^{jwT} - 1| = 2 sin(wT / 2) = k`` gives the gain crossover
    ``w_c = (2 / T) asin(k / 2)``, where ``arg L = -(pi / 2 + w_c T / 2)``, so
    PM = pi / 2 - asin(k / 2) and the delay margin is PM / w_c."""
    m = loop_margins(control.ss(control.tf([k], [1.0, -1.0], DT)))
    wc = 2.0 / DT * math.asin(k / 2)
    pm = math.pi / 2 - math.asin(k / 2)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(2 / k), abs=1e-9)
    assert m.lower_gain_margin_db == -math.inf
    assert m.phase_margin_deg == pytest.approx(math.degrees(pm), abs=1e-7)
    assert m.crossover == pytest.approx(wc, rel=1e-9)
    assert m.delay_margin == pytest.approx(pm / wc, rel=1e-7)
    assert m.stable and m.spectral_radius == pytest.approx(abs(1 - k))
    if k == 1.0:  # one sample of delay makes z^2 - z + 1 = 0: on the unit circle
        assert m.delay_margin_samples == pytest.approx(1.0)
    # python-control agrees on the phase margin and the crossover (it misses GM at z = -1)
    _, pm_c, _, _, wgc_c, _ = control.stability_margins(control.tf([k], [1.0, -1.0], DT))
    assert (m.phase_margin_deg, m.crossover) == pytest.approx((pm_c, wgc_c), rel=1e-6)


@pytest.fixture(scope="module")
def design():
    return design_model(make_config("pitch-hybrid"))


@pytest.mark.parametrize("where", [-1.0, 0.0, 1.0])
def test_the_numerical_linearization_of_lqr_is_its_closed_form(design, where):
    dS = where * design.params.dS_max
    lqr = make_controller("lqr-integral", design)
    c = linearize(lqr, design, dS)
    K = np.array(lqr.gain(float(dS)))  # u = -(K0 alpha + K1 q + K2 theta + K3 zeta)
    assert c.D[0, :3] == pytest.approx(-K[:3], rel=1e-6)
    assert c.D[0, 3:] == pytest.approx(np.zeros(5), abs=1e-9)  # no rates, no deflection
    assert c.H[0] == pytest.approx([-K[3]], rel=1e-6)
    assert c.F == pytest.approx(np.eye(1), abs=1e-9)
    assert c.G[0] == pytest.approx([0.0, 0.0, design.dt, 0, 0, 0, 0, 0], abs=1e-9)
    # closing the loop gives the closed-loop poles dlqr designed (plus the loop's memory at 0)
    L = loop(c, design, dS)
    poles = np.linalg.eigvals(L.A - L.B @ L.C)
    for p in lqr.poles[int(where) + 1]:
        assert np.min(np.abs(poles - p)) < 1e-6
    assert loop_margins(L).stable


class TupleStatePolicy:
    """A recurrent-style policy: state is a tuple holding a (1, n, 1) array (batch on axis 1),
    ``u = -(k_theta theta + k_z z)``, ``z+ = z + dt theta``; in SI through the design model."""

    def __init__(self, design, k_theta=2.0, k_z=3.0):
        self.design, self.k = design, (k_theta, k_z)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        m = self.design.decode(np.atleast_2d(observation))
        n = len(m.x)
        z = np.zeros(n) if state is None else state[0][0, :, 0].copy()
        if episode_start is not None:
            z[np.asarray(episode_start, dtype=bool)] = 0.0
        u = -(self.k[0] * m.x[:, 2] + self.k[1] * z)
        action = self.design.action_from_elevator(u)[:, None].astype(np.float32)
        return action, ((z + self.design.dt * m.x[:, 2])[None, :, None],)


def test_a_tuple_state_with_its_batch_axis_inside_is_linearized(design):
    c = linearize(TupleStatePolicy(design), design)
    assert c.D[0, 2] == pytest.approx(-2.0, rel=1e-3)  # float32 actions
    assert c.H[0, 0] == pytest.approx(-3.0, rel=1e-3)
    assert c.F[0, 0] == pytest.approx(1.0, abs=1e-6)
    assert c.G[0, 2] == pytest.approx(design.dt, rel=1e-6)


def test_a_servo_enters_the_loop_and_a_fast_one_changes_little(design):
    import dataclasses

    from hfv_gym.actuator import Actuator

    lqr = make_controller("lqr-integral", design)
    ideal = loop_margins(loop(linearize(lqr, design), design, 0.0))
    fast = dataclasses.replace(design, actuator=Actuator(3000.0, 0.7, rate_limit_deg=1e5))
    slow = dataclasses.replace(design, actuator=Actuator(60.0, 0.7, rate_limit_deg=1e5))
    m_fast = loop_margins(loop(linearize(lqr, fast), fast, 0.0))
    m_slow = loop_margins(loop(linearize(lqr, slow), slow, 0.0))
    assert len(loop(linearize(lqr, fast), fast, 0.0).A) == len(loop(linearize(lqr, design),
                                                                     design, 0.0).A) + 2  # fmt: skip
    assert m_fast.phase_margin_deg == pytest.approx(ideal.phase_margin_deg, abs=3.0)
    assert m_slow.phase_margin_deg < ideal.phase_margin_deg - 10.0  # the servo's phase lag


class V0OnlyPolicy:
    """Accepts HFV-v0's 17 entries only, as a learned agent trained on v0 does."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        if obs.shape[1] != 17:
            raise ValueError(f"expected 17 entries, got {obs.shape[1]}")
        return (-0.1 * obs[:, 2:3]).astype(np.float32), None


def test_a_v0_policy_is_linearized_on_v0s_observation(design):
    c = linearize(V0OnlyPolicy(), design)
    # u = -0.1 theta_deg x limit: per rad of theta, -0.1 (180 / pi) limit
    assert c.D[0, 2] == pytest.approx(-0.1 * 180 / math.pi * design.elevator_limit, rel=1e-4)
    assert c.F.shape == (0, 0)
