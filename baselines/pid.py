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
        saturated = abs(delta_e) >= self.elevator_limit
        # sign with which each integrator's growth reaches the elevator
        push_q = g.ki_q * e_q / B_q
        push_theta = g.kp_q * g.ki_theta * e_theta / B_q
        int_q = xp.where(saturated & (push_q * delta_e > 0), int_q, int_q + self.dt * e_q)
        int_theta = xp.where(
            saturated & (push_theta * delta_e > 0), int_theta, int_theta + self.dt * e_theta
        )
        return delta_e, [int_theta, int_q]

    def diagnostics(self, state):
        if state is None:
            return {}
        return {"integrator": self._columns_of(state, self.state_labels)}
