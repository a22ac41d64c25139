"""Analytic layer: the exact discrete step against a tight ODE solve over a full paper episode."""

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.signal import place_poles

from hfv_gym import SCENARIOS, linear_model, make_params
from hfv_gym.env import HFVEnv
from hfv_gym.integration import expm_batched
from hfv_gym.scenarios import morph_area


@pytest.mark.parametrize("scale", [1e-3, 0.1, 0.6, 3.0, 20.0])
def test_expm_batched_matches_scipy(scale):
    M = np.random.default_rng(1).standard_normal((50, 6, 6)) * scale
    expected = scipy.linalg.expm(M)
    np.testing.assert_allclose(
        expm_batched(M), expected, rtol=1e-12, atol=1e-13 * np.abs(expected).max()
    )


#: What the documentation claims: the exact step stays within this of a tight ODE solve (rad).
ACCURACY = 2e-12


def _feedback_gain():
    A, B = linear_model(make_params())
    return place_poles(A, B, [-4.0, -5.0, -6.0]).gain_matrix[0]


def test_twenty_second_episode_matches_solve_ivp():
    """paper-hybrid (inertia draw, eq 82 disturbance, eq 80 morph) in closed loop, 2000 steps."""
    env = HFVEnv(scenario="paper-hybrid")
    draw = SCENARIOS["paper-hybrid"].sample(np.random.default_rng(7))
    draw = type(draw)(**{**draw.__dict__, "x0": (0.02, 0.0, -0.01)})
    env.reset(seed=0, options={"draw": draw})
    p, cfg = env.config.params, env.config
    K = _feedback_gain()
    a_amp = np.asarray(draw.disturbance_amplitude)

    def rhs(t, x, u):
        dS = float(morph_area(t, draw.morph_time, draw.morph_amplitude, cfg.morph_rate))
        A, B = linear_model(p, dS, draw.inertia, draw.d_mu)
        d = a_amp * np.sin(draw.disturbance_frequency * t + draw.disturbance_phase)
        return A @ x + B[:, 0] * u + d

    x_ref = np.array(draw.x0)
    x_env = np.array(draw.x0)
    worst = 0.0
    for k in range(2000):
        t0, t1 = k * cfg.dt, (k + 1) * cfg.dt
        u_ref = float(np.clip(-K @ x_ref, -cfg.elevator_limit, cfg.elevator_limit))
        u_env = float(np.clip(-K @ x_env, -cfg.elevator_limit, cfg.elevator_limit))
        # The same held input law on each side; the ODE solve restarts at the morph's kink.
        cuts = [t0, *([draw.morph_time] if t0 < draw.morph_time < t1 else []), t1]
        for a, b in zip(cuts[:-1], cuts[1:]):
            sol = solve_ivp(
                rhs, (a, b), x_ref, args=(u_ref,), method="DOP853", rtol=1e-10, atol=1e-14
            )
            x_ref = sol.y[:, -1]
        _, _, terminated, _, info = env.step(np.array([u_env / cfg.elevator_limit]))
        x_env = info["state"]
        assert not terminated
        worst = max(worst, float(np.abs(x_env - x_ref).max()))
    print("worst deviation from solve_ivp:", worst)
    assert worst < ACCURACY, worst


def test_expm_batched_does_not_depend_on_the_rest_of_the_stack():
    M = np.random.default_rng(2).standard_normal((40, 6, 6)) * np.logspace(-3, 1, 40)[:, None, None]
    whole = expm_batched(M)
    for i in range(40):
        np.testing.assert_array_equal(expm_batched(M[i : i + 1])[0], whole[i])
