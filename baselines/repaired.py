"""REPAIR: a hybrid NDI that inverts the theta channel (not one of the paper's controllers).

The paper's NDI cannot control theta (B+ has a zero third entry, ``docs/model.md`` 4.1). This
repair inverts the pitch angle instead, through its relative degree two::

    thetadot   = q + d_3                                            (row 3 of eq 57)
    thetaddot  = qdot + d_3dot = A_q(dS) x + B_q(dS) delta + d_2 + d_3dot

and keeps the paper's three ideas:

1. gains scheduled on dS: ``omega = omega_0 + omega_hvs dS`` (the harmonic-gain rule of
   :mod:`baselines.gains`), and the inversion uses ``A(dS)``, ``B(dS)`` as the paper's does;
2. passive adaptive compensation of the inertia: the model-reference laws of the adaptive NDI
   (:mod:`baselines.adaptive`), ``delta = Theta1 x + Theta2 u``;
3. active sliding-mode compensation of the matched disturbance ``d_2``; and, beyond the paper,
   of the unmatched ``d_3`` and its rate, which the relative-degree-2 inversion can handle:
   ``d_hat_3`` enters the theta-rate estimate ``q + d_hat_3`` and ``d_hat_3dot`` the inversion.

Control law (``theta_c`` piecewise constant, so ``thetadot_c = thetaddot_c = 0``; ``alpha_c`` and
``q_c`` are not tracked: one elevator holds theta or alpha, and this controller holds theta)::

    nu = -k1 (q + d_hat_3) - k0 (theta - theta_c),   k0 = omega^2, k1 = 2 zeta omega
    u  = (nu - A_q x - d_hat_2 - d_hat_3dot) / B_q,  delta = Theta1 x + Theta2 u

The observer is :class:`ResidualSlidingModeObserver`: the paper's boundary-layer sliding-mode
observer applied to the one-step residual of the exact zero-order-hold nominal model, so the
nominal ``A x`` is removed exactly instead of being left to the switching term (eq 68; the
literal observer's lag on ``A_q x`` is its main error, :mod:`baselines.observer`), with a
second, integral (super-twisting-type) state that tracks a drifting disturbance without lag and
gives its rate. It is driven by the command the adapted plant received, so it estimates the
lumped disturbance: eq 82's ``d`` plus whatever inertia and ``d_mu*`` mismatch the adaptation
has not removed. Saturation needs no anti-windup: nothing integrates the tracking error, and the
observer and the reference model see the deflection actually applied.

Measured by the quick suite (``hfv-bench run --quick``, ``pitch-hybrid`` seeds 0-7, metrics of
:mod:`hfv_gym.metrics`): median theta IAE 0.00317 rad s, 2 % settling 0.13 s, overshoot
0.08 %; the initial command uses 97 % of the 10 deg limit, then the elevator moves smoothly (no
chattering: total variation under 0.05 rad after 0.5 s, morph included,
``tests/test_baselines_behaviour.py``). On ``heldout`` no episode is lost; theta IAE 0.0203.

What the adaptation adds here was measured and is nothing: the observer already absorbs the
inertia mismatch, and the whole effect of a +-30 % inertia on this controller's IAE is about 3 %.
With the printed adaptation speed (as in the adaptive NDI) transients drove Theta2 the wrong way
(to its bound, the true value a third away, on a ``heldout`` draw) and the elevator's total
variation on ``heldout`` rose 2.6 times; the repair therefore runs the same laws slowly
(``baselines.gains.REPAIR_ADAPTATION``), which changes the IAE by under 1 %
(``tests/test_baselines_behaviour.py``). ``RepairGains(adapt=False)`` switches it off.

The actuated design (a servo or a measurement delay in the design model). The inversion as it
stands asks the servo for a deflection at once and acts on a state ``d`` steps old; both would
lose the loop. So, with the gains of :data:`baselines.gains.REPAIR_ACTUATED`:

1. Prediction. The observer runs on the measurement's time base: its residual compares the
   measured ``x_{k-d}`` with the nominal prediction from ``x_{k-d-1}``, driven by the servo
   model's mean deflection over that step (:class:`baselines.servo.ServoModel`, its state
   corrected by the measured deflection). The state now, ``x_k``, is predicted from ``x_{k-d}``
   through the ``d`` commands sent since, the disturbance estimate held
   (:class:`baselines.servo.DelayPredictor`). The law acts on ``x_k``.
2. Pseudo-control hedging (Johnson and Calise, "Limited authority adaptive flight control for
   reusable launch vehicles", JGCD 26(6), 2003). Theta follows a second-order reference model
   ``theta_r`` (``reference_omega``, ``reference_zeta``) and the tracking law acts on the error to
   it::

       nu_r  = w_r^2 (theta_c - theta_r) - 2 zeta_r w_r thetadot_r
       nu    = nu_r - k1 (q + d_hat_3 - thetadot_r) - k0 (theta - theta_r)
       u_des = (nu - A_q x - d_hat_2 - d_hat_3dot) / B_q
       u     = u_des limited to the servo's linear range of its predicted deflection and to +-L
       nu_h  = B_q (u_des - ubar),  ubar the servo model's mean deflection over the step under u
       thetadot_r <- thetadot_r + dt (nu_r - nu_h),   theta_r <- theta_r + dt thetadot_r

   The hedge ``nu_h`` is the pitch acceleration asked for and not delivered (servo lag, rate and
   position limits): the reference model is held back by it, so the tracking error does not see
   what the servo cannot give, and the inversion never demands it again and again.
3. The adaptation is off (``adapt=False``): it added nothing on the instant elevator (above),
   and its reference model would need the servo too; the observer absorbs the inertia error.
"""

from __future__ import annotations

import numpy as np

from baselines.adaptive import ModelReferenceAdaptation
from baselines.backend import mat_vec
from baselines.gains import REPAIR_ADAPTATION, AdaptiveGains, NDIGains, RepairGains
from baselines.model import NominalModel
from baselines.policy import Controller, Signals
from baselines.servo import DelayPredictor, ServoModel
from hfv_gym import DesignModel

CHANNELS = ("alpha", "q", "theta")


class ResidualSlidingModeObserver:
    """Second-order boundary-layer sliding-mode observer on the one-step model residual.

    Per step, with ``x_pred`` the nominal zero-order-hold prediction of ``x`` made one step
    earlier from the applied input (no disturbance)::

        r     = Gamma_d(dS)^-1 (x - x_pred)          held disturbance that explains the step
        s    <- s + dt (r - d_hat)                    sliding variable: integral of the error
        d_hat_dot = phi2 tanh(s / eps),   w <- w + dt d_hat_dot,   d_hat = phi1 tanh(s / eps) + w

    Near ``s = 0`` this is a linear type-2 loop with gains ``phi1 / eps`` and ``phi2 / eps``
    (discrete poles: roots of ``z^2 - (2 - a - b) z + (1 - a)``, ``a = phi1 dt / eps``,
    ``b = phi2 dt^2 / eps``, checked inside the unit circle at construction); away from it the
    switching terms saturate at ``phi1`` and ``phi2`` as a sliding-mode observer's do. At a steady
    drift ``d_hat`` is the disturbance at the middle of the coming step, which is what the held
    elevator acts against. State block ``[x_pred (3), s (3), w (3), d_hat (3), d_hat_dot (3)]``.
    """

    labels = tuple(
        f"{name}_{ch}" for name in ("x_pred", "s", "w", "d_hat", "d_hat_dot") for ch in CHANNELS
    )

    def __init__(self, model: NominalModel, gains: RepairGains) -> None:
        self.model = model
        self.phi1 = tuple(float(p) for p in gains.observer_phi1)
        self.phi2 = tuple(float(p) for p in gains.observer_phi2)
        self.inv_eps = tuple(1.0 / e for e in gains.observer_boundary_layer)
        dt = model.dt
        for i in range(3):
            a = self.phi1[i] * self.inv_eps[i] * dt
            b = self.phi2[i] * self.inv_eps[i] * dt**2
            poles = np.roots([1.0, -(2.0 - a - b), 1.0 - a])
            if not (np.abs(poles) < 1.0).all():
                raise ValueError(
                    f"RepairGains: observer channel {CHANNELS[i]} is unstable at dt={dt}: poles "
                    f"{np.round(poles, 4).tolist()} (observer_phi1={self.phi1[i]}, "
                    f"observer_phi2={self.phi2[i]}, boundary_layer={1.0 / self.inv_eps[i]})"
                )

    def fresh(self, x) -> list:
        """``x_pred = x`` (a zero first residual), everything else 0."""
        return [x[0], x[1], x[2]] + [0.0] * 12

    def update(self, block, x, dS, xp):
        """``(d_hat, d_hat_dot, s, w)`` at this step from the measured ``x``."""
        dt = self.model.dt
        r = mat_vec(
            self.model.Gamma_d_inv.at(dS), (x[0] - block[0], x[1] - block[1], x[2] - block[2])
        )
        d_hat, d_hat_dot, s_new, w_new = [], [], [], []
        for i in range(3):
            s = block[3 + i] + dt * (r[i] - block[9 + i])
            sw = xp.tanh(s * self.inv_eps[i])
            rate = self.phi2[i] * sw
            w = block[6 + i] + dt * rate
            s_new.append(s)
            w_new.append(w)
            d_hat_dot.append(rate)
            d_hat.append(self.phi1[i] * sw + w)
        return d_hat, d_hat_dot, s_new, w_new

    def finish(self, x, s, w, d_hat, d_hat_dot, u, dS, xp=None) -> list:
        """Next block: the state predicted for the next step from the applied input ``u``
        (``xp``, the backend, for a subclass whose prediction needs more than arithmetic)."""
        Phi_x = mat_vec(self.model.Phi.at(dS), x)
        G = self.model.Gamma.at(dS)
        x_pred = [Phi_x[0] + G[0] * u, Phi_x[1] + G[1] * u, Phi_x[2] + G[2] * u]
        return x_pred + s + w + d_hat + d_hat_dot


class RepairedHybridNDI(Controller):
    """REPAIR of the paper's hybrid NDI (eq 77): theta-channel inversion with adaptive and
    sliding-mode compensation. See the module docstring for the law, what is kept, and the
    measured figures."""

    label = "repaired-hybrid-ndi (repair)"
    #: Run the hedged law of the actuated design on the instant elevator too (its position limit
    #: is then what the hedge holds the reference model back for). Off for the repair.
    hedge_ideal_elevator: bool = False

    def __init__(
        self,
        design: DesignModel,
        gains: RepairGains | None = None,
        adaptation: AdaptiveGains | None = None,
    ) -> None:
        super().__init__(design)
        self.gains = gains if gains is not None else RepairGains.for_design(design)
        g = self.gains
        self.observer = ResidualSlidingModeObserver(self.model, g)
        labels = self.observer.labels
        self.mrac = None
        if g.adapt:
            gains_a = adaptation if adaptation is not None else REPAIR_ADAPTATION
            self.mrac = ModelReferenceAdaptation(self.model, NDIGains.for_design(design), gains_a)
            labels += self.mrac.labels
        self.state_labels = labels
        self._n_obs = len(self.observer.labels)
        self.omega0 = float(g.omega)
        self.omega_hvs = float(g.omega_hvs)
        self.two_zeta = 2.0 * float(g.zeta)
        #: The hedged law of "The actuated design" (module docstring) is the one that runs.
        self.hedged = self.actuated or self.hedge_ideal_elevator
        if self.hedged:
            if self.mrac is not None:
                raise ValueError(
                    "RepairGains: the actuated design runs without the adaptation "
                    "(adapt=False; the observer absorbs the inertia error)"
                )
            self.delay = int(design.sensor_delay_steps)
            self.servo = None if design.actuator.ideal else ServoModel(design)
            self.predictor = DelayPredictor(self.model, self.servo)
            servo_labels = ("delta_est", "rate_est") if self.servo is not None else ()
            hist = tuple(f"u_minus_{self.delay - i + 1}" for i in range(self.delay))
            self.state_labels = labels + servo_labels + hist + ("theta_r", "thetadot_r")
            self.omega_r = float(g.reference_omega)
            self.two_zeta_r = 2.0 * float(g.reference_zeta)

    def _fresh(self, sig: Signals, xp) -> list:
        columns = self.observer.fresh(sig.x)
        if self.hedged:
            zero = 0.0 * sig.elevator
            servo = [sig.elevator, zero] if self.servo is not None else []
            return columns + servo + [zero] * self.delay + [sig.x[2], zero]
        if self.mrac is not None:
            columns += self.mrac.fresh(sig.x)
        return columns

    def _step(self, sig: Signals, columns: list, xp):
        if self.hedged:
            return self._step_actuated(sig, columns, xp)
        model = self.model
        x, dS = sig.x, sig.dS
        n_obs = self._n_obs
        d_hat, d_hat_dot, s, w = self.observer.update(columns, x, dS, xp)
        A = model.A.at(dS)
        B = model.B.at(dS)
        A_q_x = A[3] * x[0] + A[4] * x[1] + A[5] * x[2]
        omega = self.omega0 + self.omega_hvs * dS  # harmonic gain
        theta_rate = x[1] + d_hat[2]  # thetadot = q + d_3
        nu = -self.two_zeta * omega * theta_rate - omega * omega * (x[2] - sig.x_c[2])
        u = self._invert(nu, x, A_q_x, B[1], d_hat[1], d_hat_dot[2], dS, xp)
        if self.mrac is None:
            delta_e = u
            u_eff = self.applied_deflection(delta_e, sig, xp)
            tail = []
        else:
            e1, theta1, theta2 = self.mrac.update(columns[n_obs:], x, u, B, dS, xp)
            feedback = theta1[0] * x[0] + theta1[1] * x[1] + theta1[2] * x[2]
            delta_e = feedback + theta2 * u
            u_eff = (self.applied_deflection(delta_e, sig, xp) - feedback) / theta2
            tail = self.mrac.finish(x, e1, theta1, theta2, u_eff, dS, d_hat)
        return delta_e, self.observer.finish(x, s, w, d_hat, d_hat_dot, u_eff, dS, xp) + tail

    def _step_actuated(self, sig: Signals, columns: list, xp):
        """The law for a servo and a delay: see "The actuated design" in the module docstring."""
        model, d, dS = self.model, self.delay, sig.dS
        n_obs = self._n_obs
        j = n_obs + (2 if self.servo is not None else 0)
        commands = list(columns[j : j + d]) + [sig.elevator_prev]  # u_{k-d-1} .. u_{k-1}
        theta_r, thetadot_r = columns[j + d], columns[j + d + 1]
        x_m = sig.x  # measured, d steps old
        d_hat, d_hat_dot, s, w = self.observer.update(columns, x_m, dS, xp)
        if self.servo is not None:  # the servo when x was measured
            delta_p, rate_p, _ = self.servo.step(columns[n_obs], columns[n_obs + 1], commands[0],
                                                 xp)  # fmt: skip
            delta, rate = self.servo.correct(delta_p, rate_p, sig.elevator)
        else:
            delta, rate = commands[-1], 0.0 * commands[-1]
        x, delta_now, rate_now = self.predictor.predict(x_m, delta, rate, commands[1:], d_hat, dS,
                                                        xp)  # fmt: skip
        A = model.A.at(dS)
        B = model.B.at(dS)
        A_q_x = A[3] * x[0] + A[4] * x[1] + A[5] * x[2]
        omega = self.omega0 + self.omega_hvs * dS  # harmonic gain
        # the hedged reference model and the tracking law around it
        w_r = self.omega_r
        nu_r = w_r * w_r * (sig.x_c[2] - theta_r) - self.two_zeta_r * w_r * thetadot_r
        theta_rate = x[1] + d_hat[2]
        nu = (nu_r - self.two_zeta * omega * (theta_rate - thetadot_r)
              - omega * omega * (x[2] - theta_r))  # fmt: skip
        u_des = self._invert(nu, x, A_q_x, B[1], d_hat[1], d_hat_dot[2], dS, xp)
        lim = self.elevator_limit
        if self.servo is not None:  # what the servo can follow, and what it will give
            band = self.servo.linear_range
            u = xp.clip(u_des, xp.clip(delta_now - band, -lim, lim),
                        xp.clip(delta_now + band, -lim, lim))  # fmt: skip
            _, _, ubar = self.servo.step(delta_now, rate_now, u, xp)
        else:
            u = xp.clip(u_des, -lim, lim)
            ubar = u
        # pseudo-control hedge: the acceleration not delivered
        nu_h = self._effectiveness(x, B[1], dS) * (u_des - ubar)
        thetadot_r = thetadot_r + self.dt * (nu_r - nu_h)
        theta_r = theta_r + self.dt * thetadot_r
        # the observer's input over the step after the measurement: the servo's mean deflection
        first = commands[1] if d > 0 else u
        if self.servo is not None:
            _, _, u_obs = self.servo.step(delta, rate, first, xp)
            servo_cols = [delta, rate]
        else:
            u_obs, servo_cols = first, []
        block = self.observer.finish(x_m, s, w, d_hat, d_hat_dot, u_obs, dS, xp)
        return u, block + servo_cols + commands[1:] + [theta_r, thetadot_r]

    def _invert(self, nu, x, A_q_x, B_q, d_2, d_3dot, dS, xp):
        """The relative-degree-2 inversion: the deflection for ``thetaddot = nu`` on the linear
        row q of eq 26 with the estimated ``d_2`` and ``d_3dot``. A subclass inverting another
        model of ``qdot`` overrides it (and :meth:`_effectiveness`)."""
        return (nu - A_q_x - d_2 - d_3dot) / B_q

    def _effectiveness(self, x, B_q, dS):
        """``d qdot / d delta`` of the inverted model: the hedge's acceleration per radian."""
        return B_q

    def diagnostics(self, state):
        if state is None:
            return {}
        labels = self.observer.labels
        out = {
            "disturbance_estimate": self._columns_of(state, labels[9:12]),
            "disturbance_rate_estimate": self._columns_of(state, labels[12:15]),
        }
        if self.mrac is not None:
            out["reference_model"] = self._columns_of(state, self.mrac.labels[0:3])
            out["theta1"] = self._columns_of(state, self.mrac.labels[3:6])
            out["theta2"] = self._columns_of(state, self.mrac.labels[6:7])
        return out
