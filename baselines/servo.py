"""What a controller built for the actuated tasks knows of the elevator servo and the delay.

The design model holds the nominal servo (:class:`hfv_gym.Actuator`) and the nominal measurement
delay ``d`` (``sensor_delay_steps``). At step ``k`` the observation carries the measured state
``x_{k-d}`` and deflection ``delta_{k-d}`` (synchronised: the same delay) and the last command
``u_{k-1}`` (after the position limit); ``u_k`` is held over the coming step. This module gives
the pieces the actuated controllers share:

- :class:`ServoModel`: one step of the nominal servo (``hfv_gym.actuator``)::

      delta_ddot = 2 zeta w (sat_R(g (u - delta)) - delta_dot),   g = w / (2 zeta)

  by the exact map of the mode it is in at the step's start (unsaturated: input ``u``;
  saturated: input ``+-R``), then the rate clipped to ``+-R`` and the deflection stopped at
  ``+-L``, as the environment does. It also returns the mean deflection over the step, which is
  what a zero-order-hold plant model takes as its input.
- :meth:`ServoModel.correct`: the rate estimate from the measured deflection. The deflection is
  measured without noise, so the estimate takes it as it is; the rate is corrected by the
  prediction error of the deflection with the gain that makes the (reduced-order) error
  dynamics deadbeat on the unsaturated model, ``l = Phi_22 / Phi_12``: the rate implied by the
  last two measured deflections and the commands between them.
- :class:`DelayPredictor`: the state now from the measurement ``d`` steps old, by running the
  nominal plant (the zero-order-hold maps of :mod:`baselines.model`, a disturbance estimate held)
  and the servo model over the ``d`` commands sent since.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from baselines.backend import mat_vec
from baselines.model import NominalModel
from hfv_gym import DesignModel


def _servo_map(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[float, ...]:
    """Rows ``(delta1, rate1, mean)`` of one exact step of ``s' = A s + B v`` (v held), as a flat
    9-tuple: ``delta1 = m0 delta + m1 rate + m2 v`` and so on; ``mean`` is the deflection
    averaged over the step."""
    M = np.zeros((4, 4))
    M[:2, :2] = A
    M[:2, 3] = B
    M[2, 0] = 1.0 / dt  # the running mean of delta
    E = expm(M * dt)
    rows = [E[0], E[1], E[2]]
    return tuple(float(v) for r in rows for v in (r[0], r[1], r[3]))


class ServoModel:
    """The nominal servo of a design model, stepped on floats or ``(n,)`` columns."""

    def __init__(self, design: DesignModel) -> None:
        servo = design.actuator
        if servo.ideal:
            raise ValueError("ServoModel needs a second-order actuator (natural_frequency set)")
        dt = float(design.dt)
        w, z = float(servo.natural_frequency), float(servo.damping)
        self.R = float(servo.rate_limit)
        self.L = float(servo.position_limit)
        self.g = float(servo.rate_gain)
        A_free, B_free = servo.linear_model()
        self.free = _servo_map(A_free, B_free[:, 0], dt)
        A_sat = np.array([[0.0, 1.0], [0.0, -2.0 * z * w]])
        self.saturated = _servo_map(A_sat, np.array([0.0, 2.0 * z * w]), dt)
        # deadbeat rate correction of the unsaturated model: l = Phi_22 / Phi_12
        self.rate_gain_correction = self.free[4] / self.free[1]
        #: Half-width of the servo's linear range: a command farther than this from the
        #: deflection drives it at its rate limit, rad.
        self.linear_range = self.R / self.g

    def step(self, delta, rate, u, xp):
        """``(delta1, rate1, mean)`` one step after ``(delta, rate)`` under the command ``u``."""
        s = self.g * (u - delta)
        sat = (s > self.R) | (s < -self.R)
        v = xp.where(sat, xp.clip(s, -self.R, self.R), u)
        m = [xp.where(sat, b, a) for a, b in zip(self.free, self.saturated, strict=True)]
        d1 = m[0] * delta + m[1] * rate + m[2] * v
        r1 = xp.clip(m[3] * delta + m[4] * rate + m[5] * v, -self.R, self.R)
        mean = m[6] * delta + m[7] * rate + m[8] * v
        # the inelastic stop at +-L
        r1 = xp.where(d1 > self.L, xp.clip(r1, -self.R, 0.0), r1)
        r1 = xp.where(d1 < -self.L, xp.clip(r1, 0.0, self.R), r1)
        return xp.clip(d1, -self.L, self.L), r1, mean

    def correct(self, delta_pred, rate_pred, delta_measured):
        """``(delta, rate)`` estimated from a prediction and the measured deflection."""
        return delta_measured, rate_pred + self.rate_gain_correction * (delta_measured - delta_pred)


class DelayPredictor:
    """``x_k`` and the servo state at ``k`` from ``x_{k-d}``, the servo state at ``k-d`` and the
    commands ``u_{k-d} .. u_{k-1}``: ``x_{j+1} = Phi x_j + Gamma ubar_j + Gamma_d d_hat`` with
    ``ubar_j`` the servo model's mean deflection over step ``j`` (or ``u_j`` for the ideal
    elevator)."""

    def __init__(self, model: NominalModel, servo: ServoModel | None) -> None:
        self.model = model
        self.servo = servo

    def predict(self, x, delta, rate, commands, d_hat, dS, xp):
        """``(x, delta, rate)`` after the steps under ``commands`` (oldest first)."""
        Phi = self.model.Phi.at(dS)
        G = self.model.Gamma.at(dS)
        w = mat_vec(self.model.Gamma_d.at(dS), d_hat) if d_hat is not None else (0.0, 0.0, 0.0)
        for u in commands:
            if self.servo is None:
                ubar = u
            else:
                delta, rate, ubar = self.servo.step(delta, rate, u, xp)
            Px = mat_vec(Phi, x)
            x = tuple(Px[i] + G[i] * ubar + w[i] for i in range(3))
        return x, delta, rate
