"""Textbook baseline: cascaded PI pitch autopilot, theta outer loop, q inner loop, anti-windup.

::

    outer:  q_cmd = kp_theta (b theta_c - theta) + ki_theta int (theta_c - theta) dt
    inner:  delta = [kp_q (q_cmd - q) + ki_q int (q_cmd - q) dt] / B_q(dS)

Dividing the inner loop by the nominal elevator effectiveness ``B_q(dS)`` (row q of eq 26)
makes its gains accelerations per unit rate error (1/s, 1/s^2), sign-correct and scheduled on
dS. The inner proportional gain also stabilises the statically unstable short period
(``M^alpha > 0``): pitch-rate feedback adds stiffness ``kp_q Y^alpha`` through the alpha row.
The outer integrator rejects the unmatched theta-channel disturbance, the inner one the matched
disturbance, the inertia error and ``d_mu*``. No derivative terms: the inner loop is the outer
loop's damping, and the observation's rate estimates are backward differences.

Anti-windup: conditional integration. Both integrators are frozen on a step where the elevator
command saturates and integrating would push it further into the limit (the inner integrator
on the sign of its own contribution, the outer one on the sign its contribution reaches the
elevator with). The setpoint weight ``b`` keeps the integrator's zero from causing overshoot.

With a servo or a measurement delay in the design model (the actuated tasks) the loops are
slower (:meth:`baselines.gains.PIDGains.for_design`) and the anti-windup is rate-aware: the
command the servo can follow is within its linear range of the deflection, ``|u - delta| <=
R / g`` (beyond it the servo moves at its rate limit ``R`` whatever the command,
:mod:`hfv_gym.actuator`). With the measured deflection ``delta_m`` (``d`` steps old, so the
deflection may have moved ``d R dt`` since) the command is limited to::

    delta_m - (R / g + d R dt)  <=  u  <=  delta_m + (R / g + d R dt),    |u| <= L

and both integrators are frozen, as above, where the unlimited command lies outside that band
and integrating pushes it further out (back-calculation would need a tracking gain; conditional
integration needs none and is what the instant-elevator design does at the position limit).

Measured by the quick suite (``hfv-bench run --quick``, ``pitch-hybrid`` seeds 0-7): median theta
IAE 0.0089 rad s, 2 % settling 0.17 s, overshoot 0.8 %: the outer integrator rejects the
unmatched theta disturbance only slowly.
"""

from __future__ import annotations

from baselines.gains import PIDGains
from baselines.policy import Controller, Signals
from hfv_gym import DesignModel


class CascadedPID(Controller):
    """Cascaded PI pitch autopilot with anti-windup (module docstring)."""

    label = "pid-cascade"
    state_labels = ("int_theta", "int_q")

    def __init__(self, design: DesignModel, gains: PIDGains | None = None) -> None:
        super().__init__(design)
        self.gains = gains if gains is not None else PIDGains.for_design(design)
        self.band = None
        if self.actuated:
            servo = design.actuator
            if servo.ideal:  # a delay alone: the position limit is the only one
                self.band = float("inf")
            else:
                rate = float(servo.rate_limit)
                delay = design.sensor_delay_steps
                self.band = rate / float(servo.rate_gain) + delay * rate * self.dt

    def _fresh(self, sig: Signals, xp) -> list:
        return [0.0, 0.0]

    def _step(self, sig: Signals, columns: list, xp):
        g = self.gains
        theta, q, theta_c = sig.x[2], sig.x[1], sig.x_c[2]
        e_theta = theta_c - theta
        int_theta, int_q = columns
        q_cmd = g.kp_theta * (g.setpoint_weight * theta_c - theta) + g.ki_theta * int_theta
        e_q = q_cmd - q
        B_q = self.model.B.at(sig.dS)[1]
        delta_e = (g.kp_q * e_q + g.ki_q * int_q) / B_q
        if self.band is not None:
            return self._limited(delta_e, sig, e_theta, e_q, B_q, int_theta, int_q, xp)
        saturated = abs(delta_e) >= self.elevator_limit
        # sign with which each integrator's growth reaches the elevator
        push_q = g.ki_q * e_q / B_q
        push_theta = g.kp_q * g.ki_theta * e_theta / B_q
        int_q = xp.where(saturated & (push_q * delta_e > 0), int_q, int_q + self.dt * e_q)
        int_theta = xp.where(
            saturated & (push_theta * delta_e > 0), int_theta, int_theta + self.dt * e_theta
        )
        return delta_e, [int_theta, int_q]

    def _limited(self, delta_e, sig, e_theta, e_q, B_q, int_theta, int_q, xp):
        """The rate-aware limit and conditional integration of the module docstring."""
        g, lim = self.gains, self.elevator_limit
        lo = xp.clip(sig.elevator - self.band, -lim, lim)
        hi = xp.clip(sig.elevator + self.band, -lim, lim)
        u = xp.clip(delta_e, lo, hi)
        excess = delta_e - u  # > 0: the command is above what the servo can follow
        push_q = g.ki_q * e_q / B_q
        push_theta = g.kp_q * g.ki_theta * e_theta / B_q
        int_q = xp.where(push_q * excess > 0, int_q, int_q + self.dt * e_q)
        int_theta = xp.where(push_theta * excess > 0, int_theta, int_theta + self.dt * e_theta)
        return u, [int_theta, int_q]

    def diagnostics(self, state):
        if state is None:
            return {}
        return {"integrator": self._columns_of(state, self.state_labels)}
