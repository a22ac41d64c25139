"""A template policy plugin for hfv-gym: copy this package, rename it, replace the law.

``make_policy(design_model)`` is the factory registered under the entry-point group
``hfv_gym.policies`` (see ``pyproject.toml``). It gets the scenario's nominal design model (the
plant a controller may know; never the hidden inertia or disturbance) and returns an object with
stable-baselines3's ``predict``. The law here is the smallest stable one: a discrete LQR on
``[alpha, q, theta - theta_c]`` of the zero-order-hold plant at ``dS = 0``, without integral
action, so it leaves a steady-state error under the disturbance (a plugin should beat that).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_discrete_are

Q = np.diag([1.0, 1.0, 1.0e3])  # weights on alpha (rad), q (rad/s), theta error (rad)
R = np.array([[1.0]])  # weight on the deflection (rad)


class TemplateLQR:
    """``u = -K [alpha, q, theta - theta_c]``, memoryless (``state`` stays None)."""

    def __init__(self, design_model) -> None:
        A, B = design_model.linear_model(0.0)
        dt = design_model.dt
        # zero-order hold: the matrix exponential of the augmented [[A, B], [0, 0]] dt
        M = expm(np.block([[A, B], [np.zeros((1, 4))]]) * dt)
        Phi, Gamma = M[:3, :3], M[:3, 3:]
        P = solve_discrete_are(Phi, Gamma, Q, R)
        self.K = np.linalg.solve(R + Gamma.T @ P @ Gamma, Gamma.T @ P @ Phi)[0]
        self.design = design_model

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=float)
        m = self.design.decode(np.atleast_2d(obs))  # SI units (hfv_gym.observation)
        error = m.x - m.x_c * np.array([0.0, 0.0, 1.0])  # alpha and q regulated to trim
        action = self.design.action_from_elevator(-(error @ self.K)).astype(np.float32)[:, None]
        return (action[0] if obs.ndim == 1 else action), None


def make_policy(design_model) -> TemplateLQR:
    return TemplateLQR(design_model)
