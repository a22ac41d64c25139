"""The winged cone's nominal nonlinear pitch dynamics, as a controller may know them, and their
inversion for the elevator.

The nonlinear plant (:mod:`hfv_gym.winged_cone.dynamics`, Wang and Stengel, JGCD 23(4), 2000,
eqs 21, 23, 24 with the fits A8, A11-A13) reduced to the paper's state ``x = [alpha, q, theta]``
(deviations from trim, rad, rad/s, rad) and elevator deviation ``u`` (rad), with what the
observation does not give held at their nominal values: airspeed ``V*``, altitude ``h*`` and
throttle ``beta*`` at trim (so the Mach number, ``q_bar`` and the thrust are the trim's), the
nominal inertia ``Iy0`` and mass of the design model, ``d_mu* = 0``::

    alpha_a = alpha* + alpha,   delta_a = delta_e* + u,   gamma = gamma* + theta - alpha
    r_S     = (S + dS) / S                                          (the morph, eqs 7-12)
    qdot    = q_bar S c_bar r_S / Iy0 (C_M,alpha(alpha_a) + C_M,q(alpha_a, q)
                                       + C_M,de(alpha_a, delta_a))  (eq 24; A11, A12, A13)
    gammadot = q_bar S r_S C_L(alpha_a, delta_a) / (m V*) + T* sin(alpha_a) / (m V*)
               - g_loc cos(gamma) / V*                              (eq 21; A8)
    alphadot = q - gammadot,   thetadot = q                          (eq 23)

The inversion. A13, ``C_M,de = 0.0292 (delta_e - alpha)``, is affine in the deflection, so the
moment is too, and the deflection that gives a desired ``qdot_d`` is closed-form::

    u = (qdot_d / (q_bar S c_bar r_S / Iy0) - C_M(alpha_a, q, delta_e*)) / C_M,delta

with ``C_M,delta = dC_M,de / ddelta_e`` (0.0292), read from the fit and checked to be constant at
construction (a fit that is not affine in the deflection is refused rather than inverted
wrongly). The fits are the plant's own functions (:mod:`hfv_gym.winged_cone.aero`), called
through their pure-Python form so that they run on floats and on ``(n,)`` columns alike.

Which trim: the design model's ``flight_condition``, set by ``hfv_gym/HFVWingedCone-v0`` and, on
HFV-v1, wherever the vehicle is a preset of ``hfv_gym.params.PRESET_CONDITIONS`` (the
linearization of that trim). Any other design model has no nonlinear model to invert:
:func:`winged_cone_trim` refuses it, naming its preset.
"""

from __future__ import annotations

import functools
import math

from hfv_gym import DesignModel
from hfv_gym.params import PRESETS
from hfv_gym.winged_cone import aero
from hfv_gym.winged_cone.dynamics import local_gravity
from hfv_gym.winged_cone.trim import CONDITIONS, Trim, trim
from hfv_gym.winged_cone.units import FT, FT2, SLUG, SLUG_FT2


def _pure(f):
    """The Python function under a numba dispatcher (runs on numpy columns too)."""
    return getattr(f, "py_func", f)


_lift = _pure(aero.lift_coefficient)
_elevator_lift = _pure(aero.elevator_lift_coefficient)
_moment_alpha = _pure(aero.moment_alpha_coefficient)
_moment_q = _pure(aero.moment_q_coefficient)
_moment_elevator = _pure(aero.moment_elevator_coefficient)


def preset_name(design: DesignModel) -> str:
    """The name of the :data:`hfv_gym.PRESETS` entry that is ``design.params``, or a phrase."""
    for name, params in PRESETS.items():
        if params == design.params:
            return repr(name)
    return "(custom VehicleParams, no preset)"


@functools.lru_cache(maxsize=8)
def _trim(condition: str, elevator_lift: bool) -> Trim:
    return trim(condition, elevator_lift=elevator_lift)


def winged_cone_trim(design: DesignModel, who: str = "ndi-nonlinear") -> Trim:
    """The winged-cone trim whose linearization ``design`` is (module docstring); ValueError
    naming the preset where the design model has none."""
    condition = design.flight_condition
    if condition is None:
        raise ValueError(
            f"{who} inverts the nonlinear winged-cone model, and this design model has no "
            f"winged-cone flight condition: its preset is {preset_name(design)}, not 'wc-m15' "
            f"(use hfv_gym/HFVWingedCone-v0, or HFV-v1 with preset='wc-m15')"
        )
    if condition not in CONDITIONS:
        raise ValueError(f"{who}: unknown flight condition {condition!r} in the design model; "
                         f"valid: {sorted(CONDITIONS)}")  # fmt: skip
    return _trim(condition, bool(design.elevator_lift))


class NominalPitchModel:
    """The nominal nonlinear pitch rates and their inversion (module docstring), on the
    backend ``xp`` of :mod:`baselines.backend`."""

    def __init__(self, design: DesignModel, who: str = "ndi-nonlinear") -> None:
        t = winged_cone_trim(design, who)
        p = design.params
        self.trim = t
        self.alpha0, self.delta0, self.gamma0 = t.alpha, t.delta_e, t.gamma
        self.V, self.mach = t.V, t.mach
        self.S = float(p.S)  # m^2, for the area ratio of an observed dS (m^2)
        area, chord = p.S / FT2, p.b / FT  # ft^2, ft
        mass, inertia = p.m / SLUG, p.Iy0 / SLUG_FT2  # nominal: slug, slug ft^2
        q_bar = t.dynamic_pressure
        #: ``qdot`` per unit of ``C_M`` at ``dS = 0``: ``q_bar S c_bar / Iy0``, 1/s^2.
        self.moment_scale = q_bar * area * chord / inertia
        self.lift_scale = q_bar * area / (mass * t.V)  # gammadot per unit C_L, 1/s
        self.thrust_term = t.thrust / (mass * t.V)  # 1/s
        self.gravity_term = local_gravity(t.h, t.V) / t.V  # 1/s
        self.elevator_lift = 1.0 if t.elevator_lift else 0.0
        self.cm_delta = self._elevator_slope()

    @staticmethod
    def _elevator_slope() -> float:
        """``dC_M,de / ddelta_e`` of A13, checked constant over the flight envelope's angles
        (the closed-form inversion needs the moment affine in the deflection)."""
        slope = _moment_elevator(0.0, 1.0) - _moment_elevator(0.0, 0.0)
        for alpha in (-0.3, 0.0, 0.3):
            for d0, d1 in ((-0.2, -0.1), (0.0, 0.2), (0.1, 0.3)):
                s = (_moment_elevator(alpha, d1) - _moment_elevator(alpha, d0)) / (d1 - d0)
                if not math.isclose(s, slope, rel_tol=1e-9, abs_tol=1e-12):
                    raise RuntimeError(
                        f"the pitching moment of the elevator fit is not affine in the deflection "
                        f"(slope {s!r} at alpha={alpha}, {slope!r} at 0): no closed-form inversion"
                    )
        if slope == 0.0:
            raise RuntimeError("the elevator fit gives no pitching moment: nothing to invert")
        return slope

    def area_ratio(self, dS):
        return 1.0 + dS / self.S

    def moment_coefficient(self, x, u):
        """``C_M`` (A11 + A12 + A13) at the deviations ``x`` and the elevator deviation ``u``."""
        a = self.alpha0 + x[0]
        return (_moment_alpha(a, self.mach) + _moment_q(a, x[1], self.V, self.mach)
                + _moment_elevator(a, self.delta0 + u))  # fmt: skip

    def q_dot(self, x, u, dS):
        """Nominal ``qdot`` (eq 24), rad/s^2."""
        return self.moment_scale * self.area_ratio(dS) * self.moment_coefficient(x, u)

    def rates(self, x, u, dS, xp):
        """Nominal ``(alphadot, qdot, thetadot)`` (module docstring)."""
        a = self.alpha0 + x[0]
        ratio = self.area_ratio(dS)
        C_L = _lift(a, self.mach)
        if self.elevator_lift:
            C_L = C_L + _elevator_lift(a, self.delta0 + u)
        gamma = self.gamma0 + x[2] - x[0]
        gamma_dot = (self.lift_scale * ratio * C_L + self.thrust_term * xp.sin(a)
                     - self.gravity_term * xp.cos(gamma))  # fmt: skip
        q_dot = self.moment_scale * ratio * self.moment_coefficient(x, u)
        return x[1] - gamma_dot, q_dot, x[1]

    def effectiveness(self, dS):
        """``d qdot / d u``, 1/s^2 (constant in ``x``: A13 is affine)."""
        return self.moment_scale * self.area_ratio(dS) * self.cm_delta

    def invert(self, q_dot, x, dS):
        """The elevator deviation ``u`` (rad) at which :meth:`q_dot` is ``q_dot``, closed form."""
        needed = q_dot / (self.moment_scale * self.area_ratio(dS))
        return (needed - self.moment_coefficient(x, 0.0)) / self.cm_delta

    def remainder(self, x, u, dS, A, B, xp):
        """What the nonlinear rates add to the design model's linear ones, ``f(x, u, dS) - A(dS)
        x - B(dS) u``, per channel (``A`` a row-major 9-tuple, ``B`` a 3-tuple)."""
        f = self.rates(x, u, dS, xp)
        return tuple(
            f[i] - (A[3 * i] * x[0] + A[3 * i + 1] * x[1] + A[3 * i + 2] * x[2]) - B[i] * u
            for i in range(3)
        )
