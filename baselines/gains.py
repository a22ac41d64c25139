"""Every controller gain in one place, as frozen dataclasses (units in the field comments).

The paper's Table 3 ("partial algorithm parameters") is missing from the text, so the
variable-structure harmonic gains (w11, w22, w33 of eq 33 and k1, k2, k3 of eq 64) are chosen
here, by one rule: a harmonic gain is the base gain divided by the reference area,
``w_ii = w_i / S`` and ``k_i = phi_i / S``. Then ``K + K_hvs = K (1 + dS / S)``: every loop
gain scales with ``(S + dS) / S``, the factor by which each aerodynamic term of eqs 18-23
scales, so the gains grow with the control authority and with the terms the observer's
switching gain must dominate (eq 69). At full morph (``dS_max = 3.21 m^2``) that is +11.9 %.
What the paper does print is used as printed: K = diag(40, 0.6, 40) (eq 32) and R1, R2, R1_hvs,
R2_hvs (eq 48); its P = diag(15, 2, 0) is not positive definite, so P solves a Lyapunov equation
whose weight Q is the printed diagonal with the zero raised to 1 (see :class:`AdaptiveGains`).

The repair's and the textbook baselines' gains are design choices, each field says how it was
chosen; figures they reach are in the docstrings of the controllers and in their tests. None is
tuned toward the paper's Table 4.

Each default is stated for Table 2's area and the control step of 0.01 s at which it was
chosen. A controller built without explicit gains takes them from its design model through the
class's ``for_design``: the harmonic rule uses the model's ``S``, and every bandwidth that a
discrete step limits (observer switching gains, the repair's theta loop and observer, the PID
loops) is scaled by :func:`bandwidth_scale`, ``min(1, 0.01 s / dt)``, so ``bandwidth * dt`` never
exceeds its value at 0.01 s. The printed K = diag(40, 0.6, 40) is kept at every dt (literal).
Explicit gains are used as given and checked against the model.

Validation that needs only the numbers (signs, finiteness) is done here; validation that needs
the design model (``phi dt < 2``, Hurwitz reference model, positive-definite P) is done when a
controller is built. Both raise ``ValueError`` naming the offending value.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

from hfv_gym import DesignModel

#: Table 2's reference area, m^2: the harmonic rule's area in the defaults of the dataclasses
#: (each ``for_design`` uses the design model's ``S`` instead).
S_REF = 27.03
#: Control step at which the continuous-time bandwidths below were chosen, s.
DESIGN_DT = 0.01


def bandwidth_scale(dt: float) -> float:
    """Factor on the bandwidths chosen at ``DESIGN_DT`` for a control step ``dt``.

    A loop stepped at ``dt`` (forward Euler, or a zero-order hold) keeps its discrete poles only
    while ``bandwidth * dt`` stays where it was designed: at a longer step every bandwidth shrinks
    by ``DESIGN_DT / dt`` (so ``bandwidth * dt`` is as at 0.01 s), at a shorter one it is kept.
    Raises ``ValueError`` for a ``dt`` that is not finite and > 0.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    return min(1.0, DESIGN_DT / dt)


def _check_nonnegative(obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(
                    f"{type(obj).__name__}.{name} must be finite and >= 0, got {value!r}"
                )


def _check_positive(obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(
                    f"{type(obj).__name__}.{name} must be finite and > 0, got {value!r}"
                )


def _check_triples(obj) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, tuple) and len(value) != 3:
            raise ValueError(f"{type(obj).__name__}.{f.name} must have 3 entries, got {value!r}")


@dataclass(frozen=True)
class NDIGains:
    """Nominal variable-structure NDI, eqs 30-33."""

    # K = diag(w_alpha, w_q, w_theta), 1/s (eq 32)
    w: tuple[float, float, float] = (40.0, 0.6, 40.0)
    # K_hvs = diag(w11, w22, w33) dS (eq 33), 1/(s m^2); rule w_ii = w_i / S_REF
    w_hvs: tuple[float, float, float] = (40.0 / S_REF, 0.6 / S_REF, 40.0 / S_REF)

    def __post_init__(self) -> None:
        _check_triples(self)
        _check_nonnegative(self, "w", "w_hvs")

    @classmethod
    def for_design(cls, design: DesignModel) -> NDIGains:
        """The printed K with the harmonic rule on ``design``'s area: ``w_hvs = w / S``."""
        w = cls().w
        return cls(w=w, w_hvs=tuple(wi / design.params.S for wi in w))


@dataclass(frozen=True)
class ObserverGains:
    """Sliding-mode disturbance observer, eqs 59-66.

    ``v_i = -(phi_i + k_i dS) tanh(s_i / boundary_layer_i)`` (or ``sign(s_i)``). With the
    paper's ``tanh(s)`` (boundary layer 1 in the units of ``s``) the observer is linear near the
    sliding surface with gain ``(phi_i + k_i dS) / boundary_layer_i`` (1/s), and its forward-Euler
    step is stable only for gain * dt < 2. phi = 100 gives 1.0 at dt = 0.01 s (1.12 at full
    morph), half the bound, and dominates |xi| = |A x + d| (eq 69: a few rad/s^2 here). The
    observer must track all of ``xi``, not only ``d``, so its lag matters in the q channel, where
    ``A_q x`` is large: phi = 50 left an RMS error of 20 % of the eq-82 amplitude there, 100
    leaves 6 % (``paper-hybrid``, nominal inertia). At another dt, :meth:`for_design` keeps
    ``phi dt`` at 1.
    """

    phi: tuple[float, float, float] = (100.0, 100.0, 100.0)  # eq 62, units of xdot
    # eq 64: phi_hvs = k dS, units of phi per m^2; rule k_i = phi_i / S_REF
    k_hvs: tuple[float, float, float] = (100.0 / S_REF, 100.0 / S_REF, 100.0 / S_REF)
    boundary_layer: tuple[float, float, float] = (1.0, 1.0, 1.0)  # tanh(s / eps), units of s
    switching: str = "tanh"  # "tanh" (the paper's smooth choice) or "sign" (eq 61, chatters)

    def __post_init__(self) -> None:
        _check_triples(self)
        _check_positive(self, "phi", "boundary_layer")
        _check_nonnegative(self, "k_hvs")
        if self.switching not in ("tanh", "sign"):
            raise ValueError(
                f"ObserverGains.switching must be 'tanh' or 'sign', got {self.switching!r}"
            )

    @classmethod
    def for_design(cls, design: DesignModel) -> ObserverGains:
        """The defaults on ``design``: ``phi`` scaled by :func:`bandwidth_scale` of its ``dt``
        (``phi dt`` stays 1 at dS = 0, half the Euler bound) and ``k_hvs = phi / S``."""
        phi = 100.0 * bandwidth_scale(design.dt)
        return cls(phi=(phi,) * 3, k_hvs=(phi / design.params.S,) * 3)


@dataclass(frozen=True)
class AdaptiveGains:
    """Model-reference adaptive laws for Theta1 (1x3) and Theta2 (1x1), eqs 46-56.

    The reference model's error dynamics are ``A_e = A_cl(dS) - l_theta e3 e3^T`` (the nominal
    NDI closed loop, whose pitch-angle eigenvalue is 0, with closed-loop-reference-model feedback
    of the theta error). P solves ``A_e(0)^T P + P A_e(0) = -Q`` unless given.
    """

    R1: tuple[float, float, float] = (0.5, 0.5, 0.5)  # diag of R1 (eq 48)
    # diag of R1,hvs, reached at |dS| = dS_max (eq 48)
    R1_hvs: tuple[float, float, float] = (15.0, 15.0, 15.0)
    R2: float = 20.0  # eq 48
    R2_hvs: float = 20.0  # at |dS| = dS_max (eq 48)
    # Lyapunov weight: the printed P = diag(15, 2, 0) with its zero raised to 1
    Q: tuple[float, float, float] = (15.0, 2.0, 1.0)
    l_theta: float = 1.0  # closed-loop reference-model feedback on the theta error, 1/s
    # explicit P (3x3); None: from the Lyapunov equation
    P: tuple[tuple[float, ...], ...] | None = None
    # I_y1 of eq 35, the assumed bound |dIy| <= I_y1 on the relative inertia error; it sets the
    # projection box of Theta (matching values for any inertia in the bound). 0.5 covers every
    # scenario (heldout draws up to 0.4).
    inertia_bound: float = 0.5
    # sigma-modification: Theta leaks toward the nominal (0, 1) at this rate, 1/s. Chosen small
    # (a 20 s time constant, one episode): it bounds the drift the unmodelled disturbance causes
    # without undoing the adaptation within an episode.
    sigma: float = 0.05
    # dead zone on B^T P e1, 1/s: no adaptation while the model-following error is within it
    # (0 = the printed laws; a repair uses it against measurement noise)
    dead_zone: float = 0.0
    # normalisation: the largest fraction of a one-step prediction error one step may correct
    step_fraction: float = 0.2

    def __post_init__(self) -> None:
        _check_nonnegative(self, "R1", "R1_hvs", "R2", "R2_hvs", "sigma", "dead_zone")
        for name in ("R1", "R1_hvs", "Q"):
            if len(getattr(self, name)) != 3:
                raise ValueError(
                    f"AdaptiveGains.{name} must have 3 entries, got {getattr(self, name)!r}"
                )
        for q in self.Q:
            if not (math.isfinite(q) and q > 0):
                raise ValueError(
                    f"AdaptiveGains.Q must be positive definite (entries > 0), got {self.Q!r}"
                )
        if not (0.0 < self.step_fraction < 2.0):
            raise ValueError(
                f"AdaptiveGains.step_fraction must be in (0, 2), got {self.step_fraction!r}"
            )
        if not (0.0 < self.inertia_bound < 1.0):
            raise ValueError(
                f"AdaptiveGains.inertia_bound must be in (0, 1), got {self.inertia_bound!r}"
            )
        if not math.isfinite(self.l_theta):
            raise ValueError(f"AdaptiveGains.l_theta must be finite, got {self.l_theta!r}")


@dataclass(frozen=True)
class PaperGains:
    """The paper's four controllers' gains in one object (:mod:`baselines.ndi`): the nominal
    NDI's, the adaptive laws' and the sliding-mode observer's.

    Each controller takes the parts its structure has and ignores the others: ``ndi-nominal``
    ``ndi``, ``ndi-adaptive`` ``ndi`` and ``adaptation``, ``ndi-smo`` ``ndi`` and ``observer``,
    ``ndi-hybrid`` all three. It is what ``gains=`` of those controllers takes (as every other
    controller takes its one gains class), so :mod:`baselines.tuning` can address a knob to a
    field of one part.
    """

    ndi: NDIGains = field(default_factory=NDIGains)
    adaptation: AdaptiveGains = field(default_factory=AdaptiveGains)
    observer: ObserverGains = field(default_factory=ObserverGains)

    def __post_init__(self) -> None:
        for name, cls in (("ndi", NDIGains), ("adaptation", AdaptiveGains),
                          ("observer", ObserverGains)):  # fmt: skip
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"PaperGains.{name} must be a {cls.__name__}, "
                                 f"got {getattr(self, name)!r}")  # fmt: skip

    @classmethod
    def for_design(cls, design: DesignModel) -> PaperGains:
        """What each of the four takes without explicit gains: ``NDIGains.for_design``, the
        printed ``AdaptiveGains()`` and ``ObserverGains.for_design``."""
        return cls(NDIGains.for_design(design), AdaptiveGains(), ObserverGains.for_design(design))


@dataclass(frozen=True)
class RepairGains:
    """REPAIR (not the paper's): theta-channel NDI with sliding-mode and adaptive compensation.

    Chosen on the nominal model and the elevator limit, then checked on ``pitch-hybrid``,
    ``train`` and ``heldout`` (the figures are in :mod:`baselines.repaired`): ``omega`` is the
    fastest theta loop whose 3.27 deg step stays inside the 10 deg elevator limit (the initial
    command is about ``omega^2 * step / |B_q|``: 0.169 rad at 35 rad/s); ``zeta = 0.9`` keeps the
    overshoot below 0.5 % with the observer in the loop (0.8 gave 1-1.7 %). The observer's q
    channel is a critically damped type-2 loop at 20 rad/s (``phi1 = 2 w``, ``phi2 = w^2``);
    its theta channel is slower, 10 rad/s, because its residual differences the measured theta and
    so carries the sensor noise into the elevator through ``k1`` (at 20 rad/s the elevator's
    total variation under the ``train`` noise was 3 times that at 10 rad/s, for 10 % better IAE).
    """

    omega: float = 35.0  # theta-loop natural frequency at dS = 0, rad/s
    zeta: float = 0.9  # theta-loop damping ratio
    omega_hvs: float = 35.0 / S_REF  # harmonic gain, rad/s per m^2 (rule: omega / S_REF)
    observer_phi1: tuple[float, float, float] = (40.0, 40.0, 20.0)  # proportional switching gain
    observer_phi2: tuple[float, float, float] = (400.0, 400.0, 100.0)  # integral switching gain
    observer_boundary_layer: tuple[float, float, float] = (1.0, 1.0, 1.0)  # units of s
    adapt: bool = True  # passive adaptive compensation of the inertia on
    # the actuated design only (a servo or a delay): the hedged reference model of theta
    reference_omega: float = 10.0  # natural frequency, rad/s
    reference_zeta: float = 1.0  # damping ratio

    def __post_init__(self) -> None:
        _check_triples(self)
        _check_positive(self, "omega", "zeta", "observer_phi1", "observer_phi2",
                        "observer_boundary_layer")  # fmt: skip
        _check_nonnegative(self, "omega_hvs")
        _check_positive(self, "reference_omega", "reference_zeta")

    @classmethod
    def for_design(cls, design: DesignModel) -> RepairGains:
        """The defaults on ``design``: every bandwidth scaled by :func:`bandwidth_scale` of its
        ``dt`` (the theta loop's ``omega`` and the observer's ``w``, ``phi1 = 2 w``,
        ``phi2 = w^2``), so the discrete loop and observer poles stay those chosen at 0.01 s, and
        ``omega_hvs = omega / S``."""
        c = bandwidth_scale(design.dt)
        default = REPAIR_ACTUATED if _actuated(design) else cls()
        omega = default.omega * c
        return cls(
            omega=omega,
            omega_hvs=omega / design.params.S,
            observer_phi1=tuple(p * c for p in default.observer_phi1),
            observer_phi2=tuple(p * c * c for p in default.observer_phi2),
            adapt=default.adapt,
            reference_omega=default.reference_omega * c,
            reference_zeta=default.reference_zeta,
        )


#: The repair where the design model has a servo or a delay (:mod:`baselines.repaired`, "The
#: actuated design"): the adaptation off (it added nothing on the instant elevator, and its
#: reference model would need the servo too), the tracking loop slowed from 35 to 15 rad/s and a
#: hedged reference model of 10 rad/s. Chosen on validation seeds (``pitch-actuated``, seeds
#: 90000-90007) from omega 10, 15, 20 and a reference model of 6, 10, 14 rad/s: the reference
#: model sets the IAE (6: 0.028 rad s, 10: 0.015-0.017, 14: 0.013 with 15 % overshoot), omega
#: barely (0.0167, 0.0155, 0.0151 at 10 rad/s); 15 keeps a margin for slower servos.
REPAIR_ACTUATED = RepairGains(omega=15.0, omega_hvs=15.0 / S_REF, adapt=False,
                              reference_omega=10.0)  # fmt: skip


#: The repair's adaptation: the printed R gains with a dead zone against sensor noise and a
#: normalisation 40 times tighter than the paper controllers' (a step corrects at most 0.5 % of
#: its one-step error). Faster settings let transients drive Theta2 the wrong way (to its bound
#: with the true value 1/3 away on a ``heldout`` draw), and the observer, which already absorbs
#: the inertia mismatch as a lumped disturbance, then sees a plant gain up to 2.2 times nominal.
REPAIR_ADAPTATION = AdaptiveGains(dead_zone=1.0, step_fraction=0.005)


@dataclass(frozen=True)
class LQRGains:
    """Weights of the discrete LQR with integral action (:mod:`baselines.lqr`), SI units.

    State ``[alpha, q, theta - theta_c, zeta]`` (rad, rad/s, rad, rad s), input delta_e (rad).
    Only theta and its integral are weighted. R sets the fast closed-loop pair at
    -44.7 +- 46.3j rad/s (``docs/model.md`` 6: near -46 +- 45j works at dt = 0.01 s; R = 1e-3
    puts it at -79 +- 83j and saturates longer); the integral weight 300 moves the integrator pole
    to -17 rad/s for disturbance rejection. It was chosen on validation episodes, never on a
    suite's, by ``python -m benchmarks.validation`` (``pitch-hybrid``, seeds 90000-90015): the
    lowest median theta IAE among the weights 10, 30, ..., 3000 whose theta overshoot stays
    within 1 % on 90 % of the episodes (median IAE 0.0128, 0.0081, 0.0053, 0.0039 rad s for 10 to
    300; 1000 gives 0.0029 but overshoots by 2.4 % on some inertia draws). With the reference on
    the error (``setpoint_weight = 1``) the integrator's zero overshoots by 18 %; 0.7 gives 0.25 %.
    """

    Q: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 300.0)
    R: float = 1e-2
    # setpoint weight b: the proportional term acts on theta - b theta_c (b = 1: on the error)
    setpoint_weight: float = 0.7

    def __post_init__(self) -> None:
        if len(self.Q) != 4:
            raise ValueError(f"LQRGains.Q must have 4 entries, got {self.Q!r}")
        _check_nonnegative(self, "Q")
        _check_positive(self, "R")
        if not (0.0 <= self.setpoint_weight <= 1.0):
            raise ValueError(
                f"LQRGains.setpoint_weight must be in [0, 1], got {self.setpoint_weight!r}"
            )

    @classmethod
    def for_design(cls, design: DesignModel) -> LQRGains:
        """The defaults above for the instant elevator without delay; :data:`LQR_ACTUATED` where
        the design model has a servo or a measurement delay."""
        return LQR_ACTUATED if _actuated(design) else cls()


def _actuated(design: DesignModel) -> bool:
    """The design model has a servo or a measurement delay."""
    return not design.actuator.ideal or design.sensor_delay_steps > 0


#: The LQR's weights for the actuated design model (:func:`baselines.lqr.actuated_augmented_model`:
#: the plant, the nominal servo, the nominal delay and the integral). Chosen on validation seeds
#: (``pitch-actuated`` and ``train-actuated``, seeds 90000-90015), by the lowest median theta IAE
#: among a small grid (R 0.1-100, integral weight 10-300, setpoint weight 0.3-1) that loses no
#: validation episode: R = 0.1 loses every ``pitch-actuated`` episode, R = 0.3 one in 16 of
#: ``train-actuated`` (whose servo and delay are drawn per episode); R = 1 with the integral
#: weight 100 gives 0.028 rad s on ``pitch-actuated`` and 0.042 on ``train-actuated``. The
#: setpoint weight 0.3 keeps the theta overshoot near 3 % (0.6: 20 %, 1: 55 %).
LQR_ACTUATED = LQRGains(Q=(0.0, 0.0, 1.0, 100.0), R=1.0, setpoint_weight=0.3)


@dataclass(frozen=True)
class PIDGains:
    """Cascaded PI pitch autopilot (:mod:`baselines.pid`).

    Loop-shaping rules, applied on the nominal model: inner q loop bandwidth ``kp_q`` = 80 rad/s,
    inner integral zero a decade below it (``ki_q / kp_q`` = 6.25 rad/s); outer crossover
    ``kp_theta`` = 25 rad/s, about a third of the inner bandwidth, outer integral zero at
    6 rad/s; setpoint weight 0.7 against the zero's overshoot. On pitch-nominal the quick suite
    measures a median theta IAE of 0.00324 rad s (``hfv-bench run --quick``).
    """

    kp_theta: float = 25.0  # outer proportional, (rad/s)/rad
    ki_theta: float = 150.0  # outer integral, (rad/s)/(rad s)
    setpoint_weight: float = 0.7  # outer proportional acts on b theta_c - theta
    kp_q: float = 80.0  # inner proportional, (rad/s^2)/(rad/s)
    ki_q: float = 500.0  # inner integral, (rad/s^2)/(rad)

    def __post_init__(self) -> None:
        _check_nonnegative(self, "ki_theta", "ki_q")
        _check_positive(self, "kp_theta", "kp_q")
        if not (0.0 <= self.setpoint_weight <= 1.0):
            raise ValueError(
                f"PIDGains.setpoint_weight must be in [0, 1], got {self.setpoint_weight!r}"
            )

    @classmethod
    def for_design(cls, design: DesignModel) -> PIDGains:
        """The defaults on ``design``: both loops' bandwidths scaled by :func:`bandwidth_scale` of
        its ``dt``, the
        proportional gains (rad/s) by it, the integral gains (rad/s^2) by its square, so the
        crossovers and the integral zeros keep their ratios and ``kp_q dt`` stays 0.8. Where the
        design has a servo or a delay the gains scaled are :data:`PID_ACTUATED`'s."""
        c = bandwidth_scale(design.dt)
        default = PID_ACTUATED if _actuated(design) else cls()
        return cls(
            kp_theta=default.kp_theta * c,
            ki_theta=default.ki_theta * c * c,
            setpoint_weight=default.setpoint_weight,
            kp_q=default.kp_q * c,
            ki_q=default.ki_q * c * c,
        )


#: The PID where the design model has a servo or a delay. Chosen on validation seeds
#: (``pitch-actuated``, seeds 90000-90007): first every gain of the defaults scaled together
#: (0.1 to 0.4: 0.1 and 0.4 lose every episode, the best, 0.3, gives 0.075 rad s with 30 %
#: overshoot), then the inner loop held at kp_q = 20, ki_q = 60 and a few outer gains and setpoint
#: weights tried (kp_theta 5-10, ki_theta 5-25, b 0.3-0.7): 0.046 rad s, overshoot 12 %.
PID_ACTUATED = PIDGains(kp_theta=8.0, ki_theta=25.0, setpoint_weight=0.3, kp_q=20.0, ki_q=60.0)


@dataclass(frozen=True)
class INDIGains:
    """Incremental NDI of the pitch rate with a PI theta loop (:mod:`baselines.indi`).

    The defaults are for the instant elevator; they were chosen on validation seeds
    (``pitch-hybrid``, seeds 90000-90007) from a grid (kp_theta 20, 30; ki_theta 100, 300;
    kp_q 80, 120; w_f 80; the feedforward of the measured ``thetadot - q`` off or on): median
    theta IAE 0.0025 rad s with the feedforward, overshoot 3 % (without it 0.0056 with 5 %;
    ki_theta = 100: 0.0056 with 0.03 %). The filter at 80 rad/s sits above the pitch-rate loop,
    so its lag is a small part of the loop's.
    """

    kp_theta: float = 30.0  # theta loop, (rad/s)/rad
    ki_theta: float = 300.0  # theta integral, (rad/s)/(rad s)
    setpoint_weight: float = 0.7  # the proportional term acts on b theta_c - theta
    kp_q: float = 120.0  # pitch-rate loop, (rad/s^2)/(rad/s)
    filter_frequency: float = 80.0  # w_f of the synchronised filters, rad/s
    filter_damping: float = 0.7  # zeta_f
    d3_feedforward: float = 1.0  # weight of the measured thetadot - q in q_ref (0: off)

    def __post_init__(self) -> None:
        _check_nonnegative(self, "ki_theta", "d3_feedforward")
        _check_positive(self, "kp_theta", "kp_q", "filter_frequency", "filter_damping")
        if not (0.0 <= self.setpoint_weight <= 1.0):
            raise ValueError(
                f"INDIGains.setpoint_weight must be in [0, 1], got {self.setpoint_weight!r}"
            )

    @classmethod
    def for_design(cls, design: DesignModel) -> INDIGains:
        """The defaults for the instant elevator, :data:`INDI_ACTUATED` where the design model
        has a servo or a delay; the loop bandwidths scaled by :func:`bandwidth_scale`."""
        base = INDI_ACTUATED if _actuated(design) else cls()
        c = bandwidth_scale(design.dt)
        return dataclasses.replace(
            base, kp_theta=base.kp_theta * c, ki_theta=base.ki_theta * c * c,
            kp_q=base.kp_q * c, filter_frequency=base.filter_frequency * c,
        )  # fmt: skip


#: INDI where the design model has a servo or a delay. Chosen on validation seeds
#: (``pitch-actuated`` seeds 90000-90007, then ``train-actuated`` seeds 90000-90015) from about
#: 40 settings: the pitch-rate loop is the limit (kp_q = 40 loses every ``pitch-actuated``
#: episode); the feedforward of the measured ``thetadot - q`` takes the IAE from 0.068 to 0.025
#: (kp_theta 8, ki_theta 15); kp_theta = 8 then loses 1-2 of 16 ``train-actuated`` episodes
#: (its slow servo and two-step delay draws), 5 none: 0.019 rad s on ``pitch-actuated`` (3 %
#: overshoot) and 0.043 on ``train-actuated``. The filter frequency (30 or 60 rad/s) hardly
#: matters.
INDI_ACTUATED = INDIGains(kp_theta=5.0, ki_theta=15.0, setpoint_weight=0.3, kp_q=22.0,
                          filter_frequency=60.0)  # fmt: skip
