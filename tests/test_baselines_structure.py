"""Structural facts of the paper's NDI (``docs/model.md`` section 4), pinned as tests."""

from __future__ import annotations

import numpy as np
import pytest
from baselines_support import make_env, rollout

from baselines import make_controller
from baselines.gains import NDIGains
from baselines.model import NominalModel

PAPER_NDIS = ["ndi-nominal", "ndi-adaptive", "ndi-smo", "ndi-hybrid"]


@pytest.fixture(scope="module")
def design():
    return make_env("paper-nominal").unwrapped.design_model()


def closed_loop(design, dS: float) -> np.ndarray:
    """``(I - B B+) A - B B+ (K + K_hvs)``: the literal nominal NDI on the nominal model."""
    model = NominalModel(design)
    A, B, Bp = model.A.matrix(dS), model.B.matrix(dS), model.B_pinv(dS)
    g = NDIGains()
    K = np.diag(np.array(g.w) + np.array(g.w_hvs) * dS)
    return (np.eye(3) - np.outer(B, Bp)) @ A - np.outer(B, Bp) @ K


@pytest.mark.parametrize("frac", [-1.0, 0.0, 0.5, 1.0])
def test_third_entry_of_B_pinv_is_zero(design, frac):
    model = NominalModel(design)
    dS = frac * design.params.dS_max
    Bp = model.B_pinv(dS)
    assert Bp[2] == 0.0
    assert Bp @ model.B.matrix(dS) == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("frac", [-1.0, 0.0, 1.0])
def test_nominal_ndi_closed_loop_eigenvalues(design, frac):
    """Predicted: one eigenvalue exactly 0 (theta: the third column of the closed loop is zero),
    one near ``-w_q (1 + dS / S)`` (the pitch-rate damper) and one near ``-Y^alpha(dS)`` (alpha,
    left to its own aerodynamics). The controller implements exactly that law: its Jacobian
    with respect to the measured state, closed around the nominal model, gives the same matrix."""
    dS = frac * design.params.dS_max
    M = closed_loop(design, dS)
    np.testing.assert_array_equal(M[:, 2], 0.0)
    eig = np.sort(np.linalg.eigvals(M).real)
    Y_alpha = -design.linear_model(dS)[0][0, 0]
    w_q = NDIGains().w[1] * (1 + dS / design.params.S)
    np.testing.assert_allclose(eig, [-Y_alpha, -w_q, 0.0], rtol=0.02, atol=1e-12)
    # the controller's own Jacobian: u = -G x (references zero), so A + B G_cl = M
    c = make_controller("ndi-nominal", design)
    obs0 = np.zeros(17)
    obs0[12] = frac
    obs0[16] = 1.0
    h = 1e-3  # deg; the law is linear, so the difference quotient is exact up to rounding
    G = np.empty(3)
    for i in range(3):
        o = obs0.copy()
        o[i] = h
        G[i] = c.predict(o.astype(np.float64))[0][0] * design.elevator_limit / np.deg2rad(h)
    A, B = design.linear_model(dS)
    np.testing.assert_allclose(A + B @ G[None], M, atol=2e-4 * np.abs(M).max())


@pytest.mark.parametrize("name", PAPER_NDIS)
def test_theta_error_does_not_reach_the_elevator(name, design):
    """Perturbing theta_c (and the theta error entry) leaves action and state unchanged."""
    c = make_controller(name, design)
    run = rollout(c, "paper-hybrid", steps=50)
    state = None
    for k in range(50):
        obs = run["obs"][k].astype(np.float64)
        moved = obs.copy()
        moved[5] += 2.0  # theta_c, deg
        moved[8] -= 2.0  # e_theta, deg
        a, s_next = c.predict(obs, state)
        b, s_moved = c.predict(moved, state)
        assert a[0] == b[0]
        if state is not None:
            np.testing.assert_array_equal(s_next, s_moved)
        state = s_next


def test_the_repair_does_respond_to_theta_c(design):
    c = make_controller("repaired-hybrid-ndi", design)
    obs = rollout(c, "paper-hybrid", steps=20)["obs"][-1].astype(np.float64)
    moved = obs.copy()
    moved[5] += 0.5
    assert c.predict(obs)[0][0] != c.predict(moved)[0][0]


def test_literal_ndi_on_paper_nominal_ends_near_zero_alpha_with_theta_ramping(design):
    """``paper-nominal`` (alpha_c = 4 deg, q_c = 0, theta_c = 3.27 deg, morph at 8.5 s).

    Prediction, from the closed loop ``xdot = M x + B B+ (K + K_hvs) x_c`` at the final
    ``dS = dS_max``: the third column of M is zero, so (alpha, q) obey a 2x2 system of their own
    with forcing ``f = B B+ (K + K_hvs) x_c`` and settle where ``M[:2, :2] [alpha, q] = -f[:2]``;
    theta then ramps at ``thetadot = q_ss``, which is not 0 because ``f`` has a q component
    (the alpha error reaches the elevator through ``B+[0]``). The measured end state and ramp
    rate are compared with that equilibrium.
    """
    c = make_controller("ndi-nominal", design)
    run = rollout(c, "paper-nominal")
    dS = design.params.dS_max
    M = closed_loop(design, dS)
    model = NominalModel(design)
    B, Bp = model.B.matrix(dS), model.B_pinv(dS)
    g = NDIGains()
    x_c = run["reference"][-1]
    f = np.outer(B, Bp) @ np.diag(np.array(g.w) + np.array(g.w_hvs) * dS) @ x_c
    alpha_ss, q_ss = np.linalg.solve(M[:2, :2], -f[:2])
    t, x = run["t"], run["state"]
    last = t >= t[-1] - 2.0
    rate = np.polyfit(t[last], x[last, 2], 1)[0]
    assert rate == pytest.approx(q_ss, rel=0.02)
    assert x[-1, 1] == pytest.approx(q_ss, rel=0.02)
    assert x[-1, 0] == pytest.approx(alpha_ss, rel=0.02)
    # alpha ends near 0, far from alpha_c = 4 deg; theta is past theta_c and still climbing
    assert abs(np.rad2deg(x[-1, 0])) < 0.05 and np.rad2deg(x_c[0]) == pytest.approx(4.0)
    assert q_ss > 0 and x[-1, 2] > 0 and rate > 0.5 * q_ss
    assert np.rad2deg(q_ss) == pytest.approx(0.0897, rel=0.02)  # deg/s, the reproduced figure
