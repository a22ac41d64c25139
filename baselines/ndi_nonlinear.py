"""``ndi-nonlinear``: dynamic inversion of the winged cone's nominal NONLINEAR pitch moment.

The paper's idea (eq 29: cancel the model, impose a virtual control) on the plant its model was
meant for: where the paper's NDI and the repair invert the linear row q of eq 26,
``qdot = A_q(dS) x + B_q(dS) delta``, this controller inverts the nominal nonlinear pitching
moment of the winged cone (Wang and Stengel eq 24 with the fits A11-A13,
:class:`baselines.pitch_moment.NominalPitchModel`), closed form since A13 is affine in the
deflection::

    qdot_d = nu - d_hat_2 - d_hat_3dot
    u      = (qdot_d / (q_bar S c_bar r_S / Iy0) - C_M(alpha* + alpha, q, delta_e*)) / C_M,delta

The outer loops are the repair's (:mod:`baselines.repaired`): theta through its relative degree
two, ``nu = -k1 (q + d_hat_3) - k0 (theta - theta_c)`` with ``omega`` scheduled on dS, and on
the actuated tasks the same prediction through the delay, the same command limit and the same
pseudo-control hedging (the hedge is the nonlinear model's ``d qdot / d delta`` times the
deflection not delivered). The gains are :class:`baselines.gains.RepairGains`' for the design,
the adaptation off.

One deviation from the repair: the hedged law (a reference model of theta held back by the
acceleration not delivered) runs on the instant elevator too. The winged cone's elevator has
little authority at Mach 15 (``d qdot / d delta`` 3.3 1/s^2 against the paper's 413 on
``table2``: 10 deg gives 0.58 rad/s^2), so the repair's 35 rad/s theta loop, sized for
``table2``, saturates on a 3.27 deg step and overshoots; the hedge is what the repair does
about a limit it cannot follow. Chosen on validation seeds (``pitch-hybrid`` 90000-90003 on
``HFVWingedCone-v0``), median theta IAE: unhedged 0.0575 rad s (94 % overshoot), unhedged at the
3.1 rad/s whose step fits the limit 0.0501, hedged with the repair's gains (35 rad/s, reference
model 10 rad/s) 0.0160 (0.1 % overshoot); reference model 8, 12, 14 rad/s 0.0181, 0.0171 (12 %
overshoot), 0.0205; tracking loop 15, 25 rad/s 0.0173, 0.0163.

With a servo or a delay the reference model is also limited to the elevator's authority
(:func:`default_gains`): the repair's 10 rad/s reference model, hedged behind the servo's band
and a step of delay, falls into a saturated limit cycle on the winged cone (``pitch-actuated``
seeds 0-3: theta IAE 1.7-2.1 rad s, not lost; the repair's actuated design does the same,
1.7-2.1). Validation seeds 90000-90003 of ``pitch-actuated``: the rule's 3.2 rad/s 0.0433, 4.5
rad/s 0.0306, 3 rad/s with the tracking loop at 6 rad/s 0.0500. The rule is conservative; it is
kept because it follows from the design model, not from a search.

What changes with the model. The residual sliding-mode observer must estimate the disturbance
relative to the model the law inverts, or the nonlinearity would be cancelled twice (once by the
inversion, once as a "disturbance"). Its one-step prediction is therefore the zero-order-hold
linear map plus the nonlinear remainder held over the step::

    x_pred = Phi(dS) x + Gamma(dS) u + Gamma_d(dS) (f(x, u, dS) - A(dS) x - B(dS) u)

(``f`` the nominal nonlinear rates): exact for the linear part, first order in the step for the
remainder. The delay predictor adds the same remainder. So ``d_hat`` is what the nominal
nonlinear model does not explain: the inertia draw, ``d_mu*``, eq 82's disturbance, and the
airspeed and altitude the model holds at trim (the vehicle climbs thousands of feet in an
episode). The adaptation of the repair is off: its model-reference laws are linear, and on the
instant elevator they add nothing the observer does not already absorb (:mod:`baselines.repaired`).

Nominal values only: the trim (V*, h*, beta*, alpha*, delta_e*) of the design model's flight
condition, its ``Iy0``, mass, area and chord; never the episode's inertia, ``d_mu*`` or the
environment's state. On HFV-v1 with the ``wc-m15`` preset (the linearization of the same trim)
it runs unchanged: there the observer sees the remainder as a disturbance of the linear plant and
the loop is, up to the observer's lag, the repair's.
"""

from __future__ import annotations

import dataclasses
import math

from baselines.backend import mat_vec
from baselines.gains import RepairGains
from baselines.model import NominalModel
from baselines.pitch_moment import NominalPitchModel
from baselines.repaired import RepairedHybridNDI, ResidualSlidingModeObserver
from baselines.servo import DelayPredictor
from hfv_gym import DesignModel


class NonlinearResidualObserver(ResidualSlidingModeObserver):
    """The repair's observer with the nominal nonlinear one-step prediction (module docstring)."""

    def __init__(self, model: NominalModel, gains: RepairGains, pitch: NominalPitchModel) -> None:
        super().__init__(model, gains)
        self.pitch = pitch

    def finish(self, x, s, w, d_hat, d_hat_dot, u, dS, xp=None) -> list:
        block = super().finish(x, s, w, d_hat, d_hat_dot, u, dS, xp)
        rho = self.pitch.remainder(x, u, dS, self.model.A.at(dS), self.model.B.at(dS), xp)
        held = mat_vec(self.model.Gamma_d.at(dS), rho)
        return [block[i] + held[i] for i in range(3)] + block[3:]


class NonlinearDelayPredictor(DelayPredictor):
    """The delay predictor with the nominal nonlinear remainder held over each step."""

    def __init__(self, model: NominalModel, servo, pitch: NominalPitchModel) -> None:
        super().__init__(model, servo)
        self.pitch = pitch

    def predict(self, x, delta, rate, commands, d_hat, dS, xp):
        model = self.model
        Phi, G, Gd = model.Phi.at(dS), model.Gamma.at(dS), model.Gamma_d.at(dS)
        A, B = model.A.at(dS), model.B.at(dS)
        zero = (0.0, 0.0, 0.0)
        for u in commands:
            if self.servo is None:
                ubar = u
            else:
                delta, rate, ubar = self.servo.step(delta, rate, u, xp)
            rho = self.pitch.remainder(x, ubar, dS, A, B, xp)
            dh = zero if d_hat is None else d_hat
            w = mat_vec(Gd, (dh[0] + rho[0], dh[1] + rho[1], dh[2] + rho[2]))
            Px = mat_vec(Phi, x)
            x = tuple(Px[i] + G[i] * ubar + w[i] for i in range(3))
        return x, delta, rate


#: The theta step the reference model is sized for: the tasks' 3.27 deg (``pitch-*``), rad.
REFERENCE_STEP = math.radians(3.27)


def default_gains(design: DesignModel, pitch: NominalPitchModel) -> RepairGains:
    """The repair's gains for ``design``, the adaptation off; with a servo or a delay the
    reference model no faster than the elevator's authority allows: ``w_r^2 REFERENCE_STEP <=
    |d qdot / d delta| L`` (its initial acceleration within the position limit ``L``)."""
    gains = dataclasses.replace(RepairGains.for_design(design), adapt=False)
    if design.actuator.ideal and design.sensor_delay_steps == 0:
        return gains
    authority = math.sqrt(abs(pitch.effectiveness(0.0)) * design.elevator_limit / REFERENCE_STEP)
    return dataclasses.replace(gains, reference_omega=min(gains.reference_omega, authority))


class NonlinearNDI(RepairedHybridNDI):
    """Dynamic inversion of the nominal nonlinear pitch moment with the repair's theta loop
    (module docstring). Refuses (ValueError, naming the preset) a design model with no
    winged-cone flight condition."""

    label = "ndi-nonlinear"
    hedge_ideal_elevator = True

    def __init__(self, design: DesignModel, gains: RepairGains | None = None) -> None:
        pitch = NominalPitchModel(design, self.label)  # refuses a non-winged-cone design first
        if gains is None:
            gains = default_gains(design, pitch)
        elif gains.adapt:
            raise ValueError("ndi-nonlinear runs without the repair's adaptation: its gains must "
                             "have adapt=False")  # fmt: skip
        super().__init__(design, gains)
        self.pitch = pitch
        self.observer = NonlinearResidualObserver(self.model, self.gains, pitch)
        if self.actuated:
            self.predictor = NonlinearDelayPredictor(self.model, self.servo, pitch)

    def _invert(self, nu, x, A_q_x, B_q, d_2, d_3dot, dS, xp):
        return self.pitch.invert(nu - d_2 - d_3dot, x, dS)

    def _effectiveness(self, x, B_q, dS):
        return self.pitch.effectiveness(dS)
