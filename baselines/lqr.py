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
The actuated design. Where the design model has a servo or a measurement delay
(``sensor_delay_steps = d``), the LQR is designed on the plant augmented with the nominal servo
(``design.actuated_model``, discretised by ZOH at ``dt``), ``d`` delay states holding the commands
sent since the measurement, and the integral of the measured theta error
(:func:`actuated_augmented_model`); ``control.dlqr`` with ``Q`` on theta and the integral and
``R`` on the command (:data:`baselines.gains.LQR_ACTUATED`), scheduled on dS as above. Every state
of that design is measured or remembered (the plant and the deflection ``d`` steps old, from the
observation; the commands, from ``elevator_prev`` of the last ``d`` steps) except the servo's rate:
:class:`baselines.servo.ServoModel` predicts the servo's state from its last estimate and the
command, with its rate and position limits, and corrects the rate by the measured deflection
(deadbeat on the unsaturated model). So the delay is compensated by the design itself (the delay
states make it a predictor), no separate observer of the plant is needed. The integrator is
frozen where the command lies beyond the servo's linear range of its predicted deflection
(where the servo runs at its rate limit) or at the position limit, and integrating pushes it
further out. Measured (``docs/baselines.md``): no lost episode of ``pitch-actuated`` seeds 0-49.

python-control is needed to build the controller (``pip install hfv-gym[bench]``), not to run it.
"""

from __future__ import annotations

import numpy as np

from baselines.gains import LQRGains
from baselines.model import zoh_maps
from baselines.policy import Controller, Signals
from baselines.servo import ServoModel
from hfv_gym import DesignModel


def augmented_model(design: DesignModel, dS: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi_aug, Gamma_aug)`` of the module docstring at area change ``dS``: ``(4, 4), (4, 1)``
    for the instant elevator without delay, else the actuated design model of
    :func:`actuated_augmented_model`."""
    if not design.actuator.ideal or design.sensor_delay_steps > 0:
        return actuated_augmented_model(design, dS)
    A, B = design.linear_model(dS)
    Phi, Gamma, _ = zoh_maps(A, B, design.dt)
    Phi_aug = np.zeros((4, 4))
    Phi_aug[:3, :3] = Phi
    Phi_aug[3, 2] = design.dt
    Phi_aug[3, 3] = 1.0
    Gamma_aug = np.zeros((4, 1))
    Gamma_aug[:3] = Gamma
    return Phi_aug, Gamma_aug


def actuated_augmented_model(design: DesignModel, dS: float) -> tuple[np.ndarray, np.ndarray]:
    """The design model with the nominal servo and delay, ``(n, n), (n, 1)``,
    ``n = 3 + 2 [servo] + d + 1``.

    State ``z_k = [X_{k-d}, u_{k-d}, ..., u_{k-1}, zeta_k]``: the plant (with the servo's
    ``delta, delta_dot`` where there is one) when it was measured, the ``d`` commands sent since
    (delay states), and the integral of the measured theta error::

        X_{k-d+1} = Phi X_{k-d} + Gamma u_{k-d}     (ZOH of design.actuated_model, or the plant)
        u_{k-d+i} <- u_{k-d+i+1},   the last slot <- u_k
        zeta_{k+1} = zeta_k + dt theta_{k-d}

    (for ``d = 0`` the input enters ``X`` directly). Every entry of ``z_k`` is measured or
    remembered except the servo rate, which :class:`baselines.servo.ServoModel` estimates.
    """
    if design.actuator.ideal:
        A, B = design.linear_model(dS)
    else:
        A, B = design.actuated_model(dS)
    Phi, Gamma, _ = zoh_maps(A, B, design.dt)
    n_x, d = A.shape[0], int(design.sensor_delay_steps)
    n = n_x + d + 1
    Phi_aug = np.zeros((n, n))
    Gamma_aug = np.zeros((n, 1))
    Phi_aug[:n_x, :n_x] = Phi
    if d == 0:
        Gamma_aug[:n_x] = Gamma
    else:
        Phi_aug[:n_x, n_x] = Gamma[:, 0]
        for i in range(d - 1):
            Phi_aug[n_x + i, n_x + i + 1] = 1.0
        Gamma_aug[n_x + d - 1, 0] = 1.0
    Phi_aug[n - 1, 2] = design.dt
    Phi_aug[n - 1, n - 1] = 1.0
    return Phi_aug, Gamma_aug


def weights(design: DesignModel, gains: LQRGains) -> np.ndarray:
    """The state weight ``Q (n, n)``: ``gains.Q`` on alpha, q, theta and the integral; the servo
    and delay states are not weighted."""
    n = augmented_model(design, 0.0)[0].shape[0]
    Q = np.zeros((n, n))
    for i in range(3):
        Q[i, i] = gains.Q[i]
    Q[n - 1, n - 1] = gains.Q[3]
    return Q


def design_gains(design: DesignModel, gains: LQRGains, dS: float) -> tuple[np.ndarray, np.ndarray]:
    """State-feedback gain ``K (n,)`` and closed-loop eigenvalues (z-plane) at ``dS``."""
    import control  # the bench extra; needed only here, at construction

    Phi_aug, Gamma_aug = augmented_model(design, dS)
    K, _, E = control.dlqr(Phi_aug, Gamma_aug, weights(design, gains), np.array([[gains.R]]))
    return np.asarray(K)[0], np.asarray(E)


class LQRIntegral(Controller):
    """Discrete LQR with integral action on theta, gain-scheduled on dS (module docstring)."""

    label = "lqr-integral"
    state_labels = ("zeta",)

    def __init__(self, design: DesignModel, gains: LQRGains | None = None) -> None:
        super().__init__(design)
        self.gains = gains if gains is not None else LQRGains.for_design(design)
        dS_max = self.model.dS_max
        self.grid = np.array([-dS_max, 0.0, dS_max])
        designs = [design_gains(design, self.gains, float(d)) for d in self.grid]
        self.K = np.stack([k for k, _ in designs])  # (3, n)
        self.poles = np.stack([e for _, e in designs])  # z-plane, (3, n)
        if (np.abs(self.poles) >= 1.0).any():
            raise ValueError(f"LQRGains {self.gains}: closed loop not stable, poles {self.poles}")
        # K(dS) = K0 + |dS| * slope on the side of the sign of dS
        self._K0 = tuple(float(k) for k in self.K[1])
        self._slope_pos = tuple(float(k) for k in (self.K[2] - self.K[1]) / dS_max)
        self._slope_neg = tuple(float(k) for k in (self.K[1] - self.K[0]) / dS_max)
        self.setpoint_weight = float(self.gains.setpoint_weight)
        self.delay = int(design.sensor_delay_steps)
        self.servo = None if design.actuator.ideal else ServoModel(design)
        if self.actuated:
            servo_labels = ("delta_est", "rate_est") if self.servo is not None else ()
            hist = tuple(f"u_minus_{self.delay - i + 1}" for i in range(self.delay))
            self.state_labels = ("zeta",) + servo_labels + hist

    def continuous_poles(self) -> np.ndarray:
        """Closed-loop eigenvalues mapped to the s-plane, ``log(z) / dt``, per design point."""
        return np.log(self.poles.astype(complex)) / self.dt

    def gain(self, dS) -> tuple:
        """Interpolated ``K(dS)``, ``n`` entries (floats or columns)."""
        if isinstance(dS, float):
            slope = self._slope_pos if dS >= 0 else self._slope_neg
            return tuple(k + dS * s for k, s in zip(self._K0, slope, strict=True))
        d = np.asarray(dS, dtype=float)
        return tuple(
            k + np.where(d >= 0, d * sp, d * sn)
            for k, sp, sn in zip(self._K0, self._slope_pos, self._slope_neg, strict=True)
        )

    def _fresh(self, sig: Signals, xp) -> list:
        if not self.actuated:
            return [0.0]
        servo = [sig.elevator, 0.0 * sig.elevator] if self.servo is not None else []
        return [0.0] + servo + [0.0 * sig.elevator] * self.delay

    def _step(self, sig: Signals, columns: list, xp):
        if self.actuated:
            return self._step_actuated(sig, columns, xp)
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

    def _step_actuated(self, sig: Signals, columns: list, xp):
        """The law on the actuated design state (:func:`actuated_augmented_model`)."""
        K = self.gain(sig.dS)
        x, theta_c, d = sig.x, sig.x_c[2], self.delay
        zeta = columns[0]
        j = 3 if self.servo is not None else 1
        commands = list(columns[j : j + d]) + [sig.elevator_prev]  # u_{k-d-1} .. u_{k-1}
        z = [x[0], x[1], x[2] - self.setpoint_weight * theta_c]
        servo_now = []
        if self.servo is not None:
            # the servo when x was measured: the last estimate stepped by u_{k-d-1}, corrected
            delta_p, rate_p, _ = self.servo.step(columns[1], columns[2], commands[0], xp)
            delta, rate = self.servo.correct(delta_p, rate_p, sig.elevator)
            z += [delta, rate]
            servo_now = [delta, rate]
        z += commands[1:]
        z.append(zeta)
        u = -sum(k * v for k, v in zip(K, z, strict=True))
        # conditional integration: freeze where the command cannot be followed (position limit,
        # or beyond the servo's linear range, where it moves at its rate limit) and integrating
        # pushes it further out
        e_theta = x[2] - theta_c
        push = -K[-1] * e_theta
        out = abs(u) >= self.elevator_limit
        if self.servo is not None:
            delta_now, rate_now = servo_now
            for c in commands[1:]:  # the servo now, from the commands sent since
                delta_now, rate_now, _ = self.servo.step(delta_now, rate_now, c, xp)
            out = out | (abs(u - delta_now) > self.servo.linear_range)
            direction = u - delta_now
        else:
            direction = u
        freeze = out & (push * direction > 0)
        new = [xp.where(freeze, zeta, zeta + self.dt * e_theta)] + servo_now + commands[1:]
        return u, new

    def diagnostics(self, state):
        if state is None:
            return {}
        return {"integrator": self._columns_of(state, ("zeta",))}
