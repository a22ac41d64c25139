"""The winged cone linearised at trim, and the same model as a preset of the linear plant.

One model, two views. :func:`pitch_jacobian` differentiates the nonlinear equations
(:mod:`hfv_gym.winged_cone.dynamics`) at a trim and reduces them to the paper's state ``x =
[alpha, q, theta]`` and input ``delta_e``: airspeed, altitude and throttle frozen at trim (the
short period plus the pitch angle; the phugoid and the altitude modes are left out), ``gamma =
theta - alpha``, ``theta_dot = gamma_dot + alpha_dot``. :func:`linear_preset` writes the same
fits at the same trim as the coefficients of :class:`hfv_gym.params.VehicleParams`, in its
units (SI; static derivatives per degree with the paper's factor 57.3; the rate derivative per
``q b / V`` with ``b = c_bar``), so that ``hfv_gym.linear_model(linear_preset(t))`` is the
Jacobian (``tests/test_winged_cone_linearization.py``).

How each coefficient of eqs 7-12 comes from the fits, at Mach ``M`` and ``alpha*`` of the trim:

- ``Cz_alpha = (dC_L / dalpha) / 57.3 = (0.493 + 1.91 / M) / 57.3`` (A8);
- ``Cz_delta_e = 0``: Wang and Stengel's lift has no elevator term (with the optional
  elevator lift, its slope ``dC_L,de / ddelta_e / 57.3``);
- ``Cm_alpha = d(C_M,alpha + C_M,de) / dalpha / 57.3``: A11's slope minus A13's 0.0292;
- ``Cm_delta_e = 0.0292 / 57.3`` (A13; positive, nose up);
- ``Cm_q = (-0.025 M + 1.37)(-6.83 alpha*^2 + 0.303 alpha* - 0.23) / 2``: A12 is per
  ``q c / (2 V)``, eq 12 per ``q b / V``;
- ``Cm_alphadot = 0``: the fits have no alpha-dot term;
- ``P0 = T*`` (N) and ``alpha0_deg = 57.3 alpha*``: eq 7's thrust term is eq 21's
  ``T sin(alpha) / (m V)`` differentiated;
- ``g = 9.80665`` m/s^2, standard gravity. Eq 21's ``d gamma_dot / d gamma`` is ``g_loc
  sin(gamma) / V`` with ``g_loc = mu / r^2 - V^2 / r`` (20.7 ft/s^2 at Mach 15), so the ``sin
  mu*`` entries of eq 3 differ by ``g / g_loc`` at ``d_mu* != 0``; they vanish at the trim
  (``gamma = 0``), where the two views are equal.
"""

from __future__ import annotations

import numpy as np

from hfv_gym.params import VehicleParams
from hfv_gym.winged_cone.dynamics import vehicle_rates
from hfv_gym.winged_cone.trim import Trim
from hfv_gym.winged_cone.units import (
    AREA,
    CHORD,
    DS_MAX,
    FT,
    FT2,
    G0,
    IYY,
    LBF,
    MASS,
    SLUG,
    SLUG_FT2,
    SLUG_PER_FT3,
)  # fmt: skip

PAPER_DEG = 57.3  # the factor of eqs 7-10 (hfv_gym.plant.DEG)
#: Central-difference step of :func:`pitch_jacobian` (rad, rad/s).
STEP = 1e-6


def pitch_rates(t: Trim, x, delta_e: float, dS_ratio: float = 1.0, inertia_ratio: float = 1.0):
    """``[alpha_dot, q_dot, theta_dot]`` at deviations ``x = [alpha, q, theta]`` and elevator
    deviation ``delta_e`` from trim ``t``, with V, h and the throttle held at trim."""
    alpha = t.alpha + x[0]
    gamma = t.gamma + x[2] - x[0]
    _, gamma_dot, _, alpha_dot, q_dot = vehicle_rates(
        t.V, gamma, t.h, alpha, x[1], t.beta, t.delta_e + delta_e, dS_ratio, inertia_ratio,
        1.0 if t.elevator_lift else 0.0, 0.0, 0.0, 0.0,
    )  # fmt: skip
    return np.array([alpha_dot, q_dot, gamma_dot + alpha_dot])


def pitch_jacobian(t: Trim, dS_ratio: float = 1.0, inertia_ratio: float = 1.0):
    """``(A, B)`` (3x3, 3x1) of :func:`pitch_rates` at ``x = 0`` by central differences."""
    A = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = STEP
        A[:, j] = (pitch_rates(t, e, 0.0, dS_ratio, inertia_ratio)
                   - pitch_rates(t, -e, 0.0, dS_ratio, inertia_ratio)) / (2 * STEP)  # fmt: skip
    zero = np.zeros(3)
    B = (pitch_rates(t, zero, STEP, dS_ratio, inertia_ratio)
         - pitch_rates(t, zero, -STEP, dS_ratio, inertia_ratio))[:, None] / (2 * STEP)  # fmt: skip
    return A, B


def linear_preset(t: Trim) -> VehicleParams:
    """The :class:`~hfv_gym.params.VehicleParams` of the fits at trim ``t`` (module docstring)."""
    M, a = t.mach, t.alpha
    lift_slope = 0.493 + 1.91 / M
    elevator_lift_slope = 0.0
    if t.elevator_lift:
        lift_slope += (-2 * 0.23558 * a - 0.0045181) * t.delta_e
        elevator_lift_slope = (-0.23558 * a - 0.0045181) * a - 0.029134
    moment_slope = 1e-4 * (0.06 - np.exp(-M / 3.0)) * (-2 * 6565.0 * a + 6875.0) - 0.0292
    damping = (-0.025 * M + 1.37) * ((-6.83 * a + 0.303) * a - 0.23)
    return VehicleParams(
        m=MASS * SLUG, Iy0=IYY * SLUG_FT2, S=AREA * FT2, dS_max=DS_MAX * FT2, b=CHORD * FT,
        P0=t.thrust * LBF, alpha0_deg=PAPER_DEG * a, g=G0 * FT, V=t.V * FT,
        rho=t.density * SLUG_PER_FT3, l_xs=0.0,
        Cz_alpha=lift_slope / PAPER_DEG, Cz_delta_e=elevator_lift_slope / PAPER_DEG,
        Cm_alpha=float(moment_slope) / PAPER_DEG, Cm_delta_e=0.0292 / PAPER_DEG,
        Cm_alphadot=0.0, Cm_q=damping / 2.0,
    )  # fmt: skip
