"""Incremental nonlinear dynamic inversion (INDI) of the pitch rate, with a theta loop around it.

Sieberling, Chu and Mulder, "Robust flight control using incremental nonlinear dynamic inversion
and angular acceleration prediction", JGCD 33(6), 2010; Smeur, Chu and de Croon, "Adaptive
incremental nonlinear dynamic inversion for attitude control of micro air vehicles", JGCD 39(3),
2016. Not one of the paper's controllers.

Where NDI inverts the whole model, ``qdot = A_q(dS) x + B_q(dS) delta + d_2``, INDI inverts only
its increment over a short time: around the current deflection ``delta_0`` and the measured
angular acceleration ``qdot_0``, ``qdot ~ qdot_0 + M_delta (delta - delta_0)``. Every term but
the control effectiveness ``M_delta = B_q(dS)`` (row q of eq 26, the only model information the
law uses) is in the measured ``qdot_0``: the aerodynamic moment, the inertia error, ``d_mu*``, the
matched disturbance ``d_2``. The law::

    delta_c = delta_f + (nu - qdot_f) / M_delta(dS)

``qdot_f`` is the derivative of the measured pitch rate through a second-order low-pass filter
``H(s) = w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2)`` and ``delta_f`` the measured deflection through
the same filter, so both carry the same lag (the synchronisation of Smeur et al., which keeps the
increment consistent; they are measured with the same delay too). The filters are stepped by the
exact map of ``H`` with each new sample held over the step. With the instant elevator (no
deflection sensor, or none needed) the deflection is the last command (``elevator_prev``, equal
to the observation's ``elevator`` there).

The virtual control is a cascade on theta, whose rate ``thetadot = q + d_3`` the elevator does
not reach directly. In the same sensor-based spirit the unmatched ``d_3`` is measured, not
modelled: ``d_hat_3 = thetadot_f - q_f``, the filtered derivative of the measured theta less the
filtered pitch rate (the same filter again, so the two are synchronised), is subtracted from the
pitch-rate reference; the integral takes what is left::

    q_ref = kp_theta (b theta_c - theta) + ki_theta int (theta_c - theta) dt - c_3 d_hat_3
    nu    = kp_q (q_ref - q)

(``c_3 = d3_feedforward``, 1; 0 leaves the integral alone against ``d_3``.)

Limits. The command is kept where the servo can follow it (:mod:`baselines.pid`'s band: the
position limit and, with a servo, the linear range ``R / g`` of the measured deflection, widened
by ``d R dt`` for a delay of ``d`` steps); the increment law itself needs no anti-windup (it
starts from the measured deflection every step), the theta integrator is frozen where the
unlimited command lies outside the band and integrating pushes it further out.

Gains (:class:`baselines.gains.INDIGains`): one set for the instant elevator, a slower one where
the design model has a servo or a delay (figures in ``docs/baselines.md``).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from baselines.gains import INDIGains
from baselines.policy import Controller, Signals
from hfv_gym import DesignModel


def filter_map(w_f: float, zeta_f: float, dt: float) -> tuple[float, ...]:
    """One exact step of ``H(s)``'s state ``[y, ydot]`` under an input held over ``dt``:
    ``(p00, p01, g0, p10, p11, g1)`` with ``y' = p00 y + p01 ydot + g0 u`` and so on."""
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, 0] = -w_f * w_f
    M[1, 1] = -2.0 * zeta_f * w_f
    M[1, 2] = w_f * w_f
    E = expm(M * dt)
    return tuple(float(v) for v in (E[0, 0], E[0, 1], E[0, 2], E[1, 0], E[1, 1], E[1, 2]))


class IncrementalNDI(Controller):
    """INDI of the pitch rate with a PI theta loop (module docstring)."""

    label = "indi"
    state_labels = ("q_f", "qdot_f", "delta_f", "deltadot_f", "int_theta", "theta_f",
                    "thetadot_f")  # fmt: skip

    def __init__(self, design: DesignModel, gains: INDIGains | None = None) -> None:
        super().__init__(design)
        self.gains = gains if gains is not None else INDIGains.for_design(design)
        g = self.gains
        self.F = filter_map(float(g.filter_frequency), float(g.filter_damping), self.dt)
        if not (
            np.abs(np.linalg.eigvals(np.array([[self.F[0], self.F[1]], [self.F[3], self.F[4]]])))
            < 1
        ).all():
            raise ValueError(f"INDIGains: the filter is not stable at dt={self.dt}")  # fmt: skip
        servo = design.actuator
        if servo.ideal:
            self.band = float("inf")
        else:
            rate = float(servo.rate_limit)
            self.band = rate / float(servo.rate_gain) + design.sensor_delay_steps * rate * self.dt
        # the instant elevator without a delay: the deflection is the last command
        self._use_command = servo.ideal and design.sensor_delay_steps == 0

    def _fresh(self, sig: Signals, xp) -> list:
        delta = sig.elevator_prev if self._use_command else sig.elevator
        zero = 0.0 * sig.x[1]
        return [sig.x[1], zero, delta, zero, zero, sig.x[2], zero]

    def _filter(self, y, ydot, u):
        F = self.F
        return F[0] * y + F[1] * ydot + F[2] * u, F[3] * y + F[4] * ydot + F[5] * u

    def _step(self, sig: Signals, columns: list, xp):
        g, lim = self.gains, self.elevator_limit
        q_f, qdot_f, delta_f, deltadot_f, int_theta, theta_f, thetadot_f = columns
        q, theta, theta_c = sig.x[1], sig.x[2], sig.x_c[2]
        delta_m = sig.elevator_prev if self._use_command else sig.elevator
        q_f, qdot_f = self._filter(q_f, qdot_f, q)
        delta_f, deltadot_f = self._filter(delta_f, deltadot_f, delta_m)
        theta_f, thetadot_f = self._filter(theta_f, thetadot_f, theta)
        d3_hat = g.d3_feedforward * (thetadot_f - q_f)  # thetadot - q: the unmatched d_3
        e_theta = theta_c - theta
        q_ref = (g.kp_theta * (g.setpoint_weight * theta_c - theta) + g.ki_theta * int_theta
                 - d3_hat)  # fmt: skip
        nu = g.kp_q * (q_ref - q)
        M_delta = self.model.B.at(sig.dS)[1]
        delta_c = delta_f + (nu - qdot_f) / M_delta  # the increment law
        lo = xp.clip(delta_m - self.band, -lim, lim)
        hi = xp.clip(delta_m + self.band, -lim, lim)
        u = xp.clip(delta_c, lo, hi)
        push = g.kp_q * g.ki_theta * e_theta / M_delta  # sign with which int_theta reaches u
        int_theta = xp.where(push * (delta_c - u) > 0, int_theta, int_theta + self.dt * e_theta)
        return u, [q_f, qdot_f, delta_f, deltadot_f, int_theta, theta_f, thetadot_f]

    def diagnostics(self, state):
        if state is None:
            return {}
        return {
            "angular_acceleration_estimate": self._columns_of(state, ("qdot_f",)),
            "filtered_deflection": self._columns_of(state, ("delta_f",)),
            "integrator": self._columns_of(state, ("int_theta",)),
        }
