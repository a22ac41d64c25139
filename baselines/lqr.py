"""Textbook baseline: discrete LQR with integral action on theta, scheduled on dS.

Design model: the zero-order-hold discretisation of the nominal model at ``dt`` (exact, from
:func:`baselines.model.zoh_maps`), augmented with the integrator the controller runs::

    z = [alpha, q, theta - theta_c, zeta],   zeta_{k+1} = zeta_k + dt (theta_k - theta_c)
    K(dS) from control.dlqr(Phi_aug, Gamma_aug, Q, R)
    u_k = -K(dS) [alpha, q, theta - b theta_c, zeta]     (setpoint weight b, 2-DOF)

``alpha`` and ``q`` are regulated to 0, their equilibrium for any theta command (with ``q = 0``
the alpha and q rows of eq 57 force ``alpha = delta = 0``). Only theta is tracked: on the paper's
references (alpha_c too) it holds theta_c and lets alpha go. The gains are designed at
``dS = -dS_max, 0, dS_max`` and interpolated linearly in between (gain scheduling).

Anti-windup: conditional integration. The integrator is frozen on a step where the elevator
command saturates and integrating would push it further into the limit.

The weights (:class:`baselines.gains.LQRGains`) put the fast closed-loop pair near
``-46 +- 45j`` rad/s, which ``docs/model.md`` 6 found to work at dt = 0.01 s. The setpoint weight
``b`` leaves the regulator (and its poles) unchanged and only scales how the command enters the
proportional path: with ``b = 1`` the integrator's zero overshoots a step by 18 %. The initial
command of a 3.27 deg step still meets the 10 deg limit for a step or two, which the anti-windup
handles. Measured by the quick suite (``hfv-bench run --quick``: ``pitch-hybrid``, seeds 0-7,
medians in its ``report.md``): theta IAE 0.00394 rad s, 2 % settling 0.17 s, overshoot 0.24 %,
steady-state error 1.0e-4 rad.
python-control is needed to build the controller (``pip install hfv-gym[bench]``), not to run it.
"""

from __future__ import annotations

import numpy as np

from baselines.gains import LQRGains
from baselines.model import zoh_maps
from baselines.policy import Controller, Signals
from hfv_gym import DesignModel


def augmented_model(design: DesignModel, dS: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi_aug (4, 4), Gamma_aug (4, 1))`` of the module docstring at area change ``dS``."""
    A, B = design.linear_model(dS)
    Phi, Gamma, _ = zoh_maps(A, B, design.dt)
    Phi_aug = np.zeros((4, 4))
    Phi_aug[:3, :3] = Phi
    Phi_aug[3, 2] = design.dt
    Phi_aug[3, 3] = 1.0
    Gamma_aug = np.zeros((4, 1))
    Gamma_aug[:3] = Gamma
    return Phi_aug, Gamma_aug


def design_gains(design: DesignModel, gains: LQRGains, dS: float) -> tuple[np.ndarray, np.ndarray]:
    """State-feedback gain ``K (4,)`` and closed-loop eigenvalues (z-plane) at ``dS``."""
    import control  # the bench extra; needed only here, at construction

    Phi_aug, Gamma_aug = augmented_model(design, dS)
    K, _, E = control.dlqr(Phi_aug, Gamma_aug, np.diag(gains.Q), np.array([[gains.R]]))
    return np.asarray(K)[0], np.asarray(E)


class LQRIntegral(Controller):
    """Discrete LQR with integral action on theta, gain-scheduled on dS (module docstring)."""

    label = "lqr-integral"
    state_labels = ("zeta",)

    def __init__(self, design: DesignModel, gains: LQRGains | None = None) -> None:
        super().__init__(design)
        self.gains = gains if gains is not None else LQRGains()
        dS_max = self.model.dS_max
        self.grid = np.array([-dS_max, 0.0, dS_max])
        designs = [design_gains(design, self.gains, float(d)) for d in self.grid]
        self.K = np.stack([k for k, _ in designs])  # (3, 4)
        self.poles = np.stack([e for _, e in designs])  # z-plane, (3, 4)
        if (np.abs(self.poles) >= 1.0).any():
            raise ValueError(f"LQRGains {self.gains}: closed loop not stable, poles {self.poles}")
        # K(dS) = K0 + |dS| * slope on the side of the sign of dS
        self._K0 = tuple(float(k) for k in self.K[1])
        self._slope_pos = tuple(float(k) for k in (self.K[2] - self.K[1]) / dS_max)
        self._slope_neg = tuple(float(k) for k in (self.K[1] - self.K[0]) / dS_max)
        self.setpoint_weight = float(self.gains.setpoint_weight)

    def continuous_poles(self) -> np.ndarray:
        """Closed-loop eigenvalues mapped to the s-plane, ``log(z) / dt``, per design point."""
        return np.log(self.poles.astype(complex)) / self.dt

    def gain(self, dS) -> tuple:
        """Interpolated ``K(dS)``, 4 entries (floats or columns)."""
        if isinstance(dS, float):
            slope = self._slope_pos if dS >= 0 else self._slope_neg
            return tuple(k + dS * s for k, s in zip(self._K0, slope, strict=True))
        d = np.asarray(dS, dtype=float)
        return tuple(
            k + np.where(d >= 0, d * sp, d * sn)
            for k, sp, sn in zip(self._K0, self._slope_pos, self._slope_neg, strict=True)
        )

    def _fresh(self, sig: Signals, xp) -> list:
        return [0.0]

    def _step(self, sig: Signals, columns: list, xp):
        K = self.gain(sig.dS)
        x, theta_c = sig.x, sig.x_c[2]
        e_theta = x[2] - theta_c
        e_prop = x[2] - self.setpoint_weight * theta_c
        zeta = columns[0]
        delta_e = -(K[0] * x[0] + K[1] * x[1] + K[2] * e_prop + K[3] * zeta)
        # conditional integration: freeze where saturated and integrating pushes further out
        push = -K[3] * e_theta
        freeze = (abs(delta_e) >= self.elevator_limit) & (push * delta_e > 0)
        return delta_e, [xp.where(freeze, zeta, zeta + self.dt * e_theta)]

    def diagnostics(self, state):
        if state is None:
            return {}
        return {"integrator": self._columns_of(state, ("zeta",))}
