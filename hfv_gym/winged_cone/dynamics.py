"""The winged cone's longitudinal equations of motion (Wang and Stengel, JGCD 23(4), 2000,
eqs 20-24; forces eqs 25-29) with the variable structure of the morphing-vehicle paper.

State ``[V, gamma, h, alpha, q]`` (ft/s, rad, ft, rad, rad/s)::

    V_dot     = (T cos alpha - D) / m - mu sin(gamma) / r^2                       (eq 20)
    gamma_dot = (L + T sin alpha) / (m V) - (mu - V^2 r) cos(gamma) / (V r^2)     (eq 21)
    h_dot     = V sin(gamma)                                                      (eq 22)
    alpha_dot = q - gamma_dot                                                     (eq 23)
    q_dot     = M_yy / I_yy                                                       (eq 24)

with ``r = R_E + h``, ``L, D = q_bar (S + dS) C_L, C_D``, ``M_yy = q_bar (S + dS) c_bar (C_M,alpha
+ C_M,q + C_M,de)`` and ``T = q_bar S C_T``. The morph of eqs 7-12 (``S -> S + dS``) scales
lift, drag and pitching moment by ``area_ratio = (S + dS) / S`` and leaves the thrust (the
``P0`` term of eq 7 is not scaled by the area either) and the chord unchanged. The inertia of
eq 81 is ``I_yy = IYY inertia_ratio``.

The disturbance of eq 82 acts on ``alpha_dot``, ``q_dot`` and ``theta_dot``, as in HFV-v0. With
``theta = gamma + alpha``, a term ``d_theta`` on ``theta_dot`` over ``d_alpha`` on ``alpha_dot``
is ``d_theta - d_alpha`` on ``gamma_dot`` (zero for eq 82, which is the same on all three).

Scalar functions of floats, inlined by the compiled step (:mod:`hfv_gym.winged_cone.step`).
"""

from __future__ import annotations

import math

from hfv_gym.winged_cone.aero import (
    density,
    drag_coefficient,
    elevator_lift_coefficient,
    lift_coefficient_of_inverse,
    mach_factor,
    moment_alpha_coefficient_of_factor,
    moment_elevator_coefficient,
    moment_q_coefficient_of_inverse,
    physics,
    speed_of_sound,
    thrust_coefficient_of_inverse,
)
from hfv_gym.winged_cone.units import AREA, CHORD, IYY, MASS, MU, R_EARTH

#: The engine: ``beta_ddot = -2 zeta w beta_dot - w^2 beta + w^2 beta_c`` (Wang and Stengel,
#: eq 35). Public copies use (0.7, 20 rad/s) and (0.9, 10 rad/s); this is the second, the one of
#: the implementation the shared note cites: the slower engine, the harder case for the speed.
ENGINE_DAMPING = 0.9
ENGINE_FREQUENCY = 10.0  # rad/s
_INV_MASS = 1.0 / MASS
_INV_IYY = 1.0 / IYY


#: Within this angle of zero, :func:`_sin_cos` sums the Taylor series (to ``x^11`` and ``x^12``:
#: the first term left out is below 1e-17 of the result there). The flight-path angle always
#: is, the angle of attack mostly (68 % of the steps of random actions on ``pitch-hybrid``).
SERIES_ANGLE = 0.25


@physics
def _sin_cos(x):
    """``(sin x, cos x)``: by their series within ``SERIES_ANGLE`` (a third of a library call's
    time); else the library's sine, and within 1 rad the cosine as ``sqrt(1 - sin^2 x)`` (exact
    to rounding there, and a square root costs a fraction of a second call)."""
    if -SERIES_ANGLE <= x <= SERIES_ANGLE:
        x2 = x * x
        s = x2 * (-1.0 / 39916800.0) + 1.0 / 362880.0
        s = s * x2 - 1.0 / 5040.0
        s = s * x2 + 1.0 / 120.0
        s = s * x2 - 1.0 / 6.0
        c = x2 * (1.0 / 479001600.0) - 1.0 / 3628800.0
        c = c * x2 + 1.0 / 40320.0
        c = c * x2 - 1.0 / 720.0
        c = c * x2 + 1.0 / 24.0
        c = c * x2 - 0.5
        return x + x * x2 * s, c * x2 + 1.0
    s = math.sin(x)
    if -1.0 < x < 1.0:
        return s, math.sqrt(1.0 - s * s)
    return s, math.cos(x)


@physics
def vehicle_rates(V, gamma, h, alpha, q, beta, delta_e, area_ratio, inertia_ratio, elevator_lift,
                  d_alpha, d_q, d_theta):  # fmt: skip
    """``(V_dot, gamma_dot, h_dot, alpha_dot, q_dot)`` of eqs 20-24 (module docstring).

    Args: the state (ft/s, rad, ft, rad, rad/s); the throttle ``beta``; the absolute elevator
    deflection ``delta_e`` (rad); ``area_ratio`` ``(S + dS) / S``; ``inertia_ratio``
    ``I_yy / IYY``; ``elevator_lift`` 1.0 to add the optional elevator lift (0.0: off); the
    disturbance on alpha_dot, q_dot, theta_dot (rad/s, rad/s^2, rad/s).
    """
    return rates_of_inverse_inertia(V, gamma, h, alpha, q, beta, delta_e, area_ratio,
                                    _INV_IYY / inertia_ratio, elevator_lift, d_alpha, d_q,
                                    d_theta)  # fmt: skip


@physics
def rates_of_inverse_inertia(V, gamma, h, alpha, q, beta, delta_e, area_ratio, inv_inertia,
                             elevator_lift, d_alpha, d_q, d_theta):  # fmt: skip
    """:func:`vehicle_rates` with ``inv_inertia = 1 / I_yy`` (1/(slug ft^2)) for
    ``inertia_ratio``: constant over an episode, the compiled step divides once per step."""
    inv_V, M, inv_M = mach_terms(V, h)
    sin_a, cos_a = _sin_cos(alpha)
    sin_g, cos_g = _sin_cos(gamma)
    return rates_of_parts(V, h, alpha, q, beta, delta_e, area_ratio, inv_inertia, elevator_lift,
                          d_alpha, d_q, d_theta, inv_V, M, inv_M, density(h), mach_factor(M),
                          sin_a, cos_a, sin_g, cos_g)  # fmt: skip


@physics
def mach_terms(V, h):
    """``(1 / V, M, 1 / M)``: two divisions (``1 / M`` is ``a / V``)."""
    a = speed_of_sound(h)
    inv_V = 1.0 / V
    return inv_V, V / a, a * inv_V


@physics
def rates_of_parts(V, h, alpha, q, beta, delta_e, area_ratio, inv_inertia, elevator_lift,
                   d_alpha, d_q, d_theta, inv_V, M, inv_M, rho, mach_exp, sin_a, cos_a, sin_g,
                   cos_g):  # fmt: skip
    """The algebra of :func:`rates_of_inverse_inertia` with its transcendental parts given:
    :func:`mach_terms`, the density ``rho``, A11's ``mach_exp = exp(-M / 3)`` and the sines and
    cosines of ``alpha`` and ``gamma`` (the compiled step has them cheaper than by a call at
    three of its four Runge-Kutta stages, :func:`shifted_exp`, :func:`shifted_sin_cos`)."""
    inv_r = 1.0 / (R_EARTH + h)
    q_bar = 0.5 * rho * V * V
    C_L = lift_coefficient_of_inverse(alpha, inv_M) + elevator_lift * elevator_lift_coefficient(
        alpha, delta_e
    )
    C_D = drag_coefficient(alpha, M)
    C_M = (moment_alpha_coefficient_of_factor(alpha, mach_exp)
           + moment_q_coefficient_of_inverse(alpha, q, inv_V, M)
           + moment_elevator_coefficient(alpha, delta_e))  # fmt: skip
    thrust = q_bar * AREA * thrust_coefficient_of_inverse(beta, inv_M)
    qS = q_bar * AREA * area_ratio
    gravity = MU * inv_r * inv_r
    V_dot = (thrust * cos_a - qS * C_D) * _INV_MASS - gravity * sin_g
    gamma_dot = (
        (qS * C_L + thrust * sin_a) * _INV_MASS - (gravity - V * V * inv_r) * cos_g
    ) * inv_V
    gamma_dot += d_theta - d_alpha
    h_dot = V * sin_g
    alpha_dot = q - gamma_dot + d_theta
    q_dot = qS * CHORD * C_M * inv_inertia + d_q
    return V_dot, gamma_dot, h_dot, alpha_dot, q_dot


#: Within these offsets from a point whose value is known, :func:`shifted_exp` and
#: :func:`shifted_sin_cos` use truncated Taylor series (error below 1e-18 relative there); a
#: call of the library function beyond.
SHIFT_EXP = 2.0**-7
SHIFT_ANGLE = 2.0**-5


@physics
def shifted_exp(e0, x):
    """``e0 exp(x)`` (``e0`` the exponential at the known point); ``exp(x)`` by its Taylor
    series to ``x^6`` for ``|x| <= SHIFT_EXP``."""
    if -SHIFT_EXP <= x <= SHIFT_EXP:
        p = x * (1.0 / 720.0) + 1.0 / 120.0
        p = p * x + 1.0 / 24.0
        p = p * x + 1.0 / 6.0
        p = p * x + 0.5
        p = p * x + 1.0
        return e0 * (p * x + 1.0)
    return e0 * math.exp(x)


@physics
def shifted_sin_cos(x, x0, s0, c0):
    """``(sin x, cos x)`` from ``s0, c0 = sin x0, cos x0`` by the sum formulas, ``sin d`` and
    ``cos d`` (``d = x - x0``) by their Taylor series to ``d^7`` and ``d^8`` for
    ``|d| <= SHIFT_ANGLE``; :func:`_sin_cos` of ``x`` beyond."""
    d = x - x0
    if -SHIFT_ANGLE <= d <= SHIFT_ANGLE:
        d2 = d * d
        sd = d2 * (-1.0 / 5040.0) + 1.0 / 120.0
        sd = sd * d2 - 1.0 / 6.0
        sd = d + d * d2 * sd
        cd = d2 * (1.0 / 40320.0) - 1.0 / 720.0
        cd = cd * d2 + 1.0 / 24.0
        cd = cd * d2 - 0.5
        cd = cd * d2 + 1.0
        return s0 * cd + c0 * sd, c0 * cd - s0 * sd
    return _sin_cos(x)


@physics
def engine_acceleration(beta, beta_dot, beta_c):
    """``beta_ddot`` of the engine's second-order throttle response (eq 35), 1/s^2."""
    w = ENGINE_FREQUENCY
    return w * w * (beta_c - beta) - 2.0 * ENGINE_DAMPING * w * beta_dot


@physics
def servo_acceleration(delta, delta_dot, command, rate_limit, rate_gain, damping_rate):
    """The elevator servo of :mod:`hfv_gym.actuator`: ``delta_ddot = 2 zeta w (sat_R(g (c -
    delta)) - delta_dot)``, ``damping_rate = 2 zeta w``, ``rate_gain = g = w / (2 zeta)``,
    ``rate_limit = R`` (rad/s)."""
    s = rate_gain * (command - delta)
    s = s if s < rate_limit else rate_limit
    s = s if s > -rate_limit else -rate_limit
    return damping_rate * (s - delta_dot)


@physics
def local_gravity(h, V):
    """``mu / r^2 - V^2 / r`` (ft/s^2): gravity less the centripetal term, the ``g`` that
    multiplies ``cos(gamma) / V`` in eq 21 (20.7 ft/s^2 at the Mach 15 trim)."""
    r = R_EARTH + h
    return MU / (r * r) - V * V / r
