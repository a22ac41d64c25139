"""The atmosphere and the aerodynamic and propulsive fits of the winged cone (Wang and Stengel,
JGCD 23(4), 2000, eqs A5-A13; data of Shaughnessy et al., NASA TM-102610, 1990).

Scalar functions of floats (``math`` only), compiled by numba and inlined by the step;
imperial units, angles in rad. ``h`` altitude (ft), ``V`` airspeed (ft/s), ``M`` Mach number.
"""

from __future__ import annotations

import math

import numba as nb

from hfv_gym.winged_cone.units import CHORD

#: Compiled, and inlined where the step calls them; callable from Python as they are.
physics = nb.njit(cache=True, inline="always")
_HALF_CHORD = 0.5 * CHORD
DENSITY_EXPONENT = -1.0 / 24000.0  # A7's exp(h DENSITY_EXPONENT), 1/ft
MACH_EXPONENT = -1.0 / 3.0  # A11's exp(M MACH_EXPONENT)
_INV_K15 = 1.0 / (1.0 + 17.0 / 15.0)  # 1 / (k(15) / 0.0105), for A10's Mach scale


@physics
def density(h):
    """A7: ``rho = 0.00238 exp(-h / 24000)``, slug/ft^3."""
    return 0.00238 * math.exp(h * DENSITY_EXPONENT)


@physics
def speed_of_sound(h):
    """A5: ``a = 8.99e-9 h^2 - 9.16e-4 h + 996``, ft/s."""
    return (8.99e-9 * h - 9.16e-4) * h + 996.0


@physics
def altitude_of_density(rho):
    """The altitude (ft) at which A7 gives ``rho`` (slug/ft^3): ``-24000 ln(rho / 0.00238)``."""
    return -24000.0 * math.log(rho / 0.00238)


@physics
def lift_coefficient(alpha, M):
    """A8: ``C_L = alpha (0.493 + 1.91 / M)``."""
    return lift_coefficient_of_inverse(alpha, 1.0 / M)


@physics
def lift_coefficient_of_inverse(alpha, inv_M):
    """A8 with ``inv_M = 1 / M`` (the equations of motion have it without a division)."""
    return alpha * (0.493 + 1.91 * inv_M)


@physics
def elevator_lift_coefficient(alpha, delta_e):
    """The optional elevator lift ``C_L,de = (-0.23558 alpha^2 - 0.0045181 alpha - 0.029134)
    delta_e``: not in Wang and Stengel; a fit to the NASA data published with the public
    implementation named in ``docs/winged-cone.md``. Off by default (it makes the elevator to
    altitude path non-minimum-phase)."""
    return ((-0.23558 * alpha - 0.0045181) * alpha - 0.029134) * delta_e


@physics
def drag_coefficient(alpha, M):
    """A9: ``C_D = 0.0082 (171 alpha^2 + 1.15 alpha + 1)(0.0012 M^2 - 0.054 M + 1)``."""
    return 0.0082 * ((171.0 * alpha + 1.15) * alpha + 1.0) * ((0.0012 * M - 0.054) * M + 1.0)


@physics
def moment_alpha_coefficient(alpha, M):
    """A11: ``C_M,alpha = 1e-4 (0.06 - exp(-M / 3))(-6565 alpha^2 + 6875 alpha + 1)``."""
    return moment_alpha_coefficient_of_factor(alpha, mach_factor(M))


@physics
def mach_factor(M):
    """A11's ``exp(-M / 3)``."""
    return math.exp(M * MACH_EXPONENT)


@physics
def moment_alpha_coefficient_of_factor(alpha, factor):
    """A11 with its ``factor = exp(-M / 3)`` given."""
    return 1e-4 * (0.06 - factor) * ((-6565.0 * alpha + 6875.0) * alpha + 1.0)


@physics
def moment_q_coefficient(alpha, q, V, M):
    """A12: ``C_M,q = (c_bar / (2 V)) q (-0.025 M + 1.37)(-6.83 alpha^2 + 0.303 alpha - 0.23)``."""
    return moment_q_coefficient_of_inverse(alpha, q, 1.0 / V, M)


@physics
def moment_q_coefficient_of_inverse(alpha, q, inv_V, M):
    """A12 with ``inv_V = 1 / V``."""
    shape = (-6.83 * alpha + 0.303) * alpha - 0.23
    return (_HALF_CHORD * inv_V) * q * (-0.025 * M + 1.37) * shape


@physics
def moment_elevator_coefficient(alpha, delta_e):
    """A13: ``C_M,de = 0.0292 (delta_e - alpha)``: a positive deflection pitches the nose up."""
    return 0.0292 * (delta_e - alpha)


@physics
def thrust_coefficient(beta, M):
    """A10 with its Mach dependence: ``C_T = k(M) / k(15) C_T,15(beta)``, ``k(M) = 0.0105
    (1 + 17 / M)``, and the printed Mach-15 law ``C_T,15 = 0.02576 beta`` (beta < 1),
    ``0.0224 + 0.00336 beta`` (beta >= 1), continuous at beta = 1. At Mach 15 this is A10 as
    printed; below 1 it is ``1.15 k(M) beta``, the Mach form of the public implementations.
    The alpha term of A10 (``1 - 164 (alpha - alpha_e)^2``) is switched off, as in the sources."""
    return thrust_coefficient_of_inverse(beta, 1.0 / M)


@physics
def thrust_coefficient_of_inverse(beta, inv_M):
    """A10 (:func:`thrust_coefficient`) with ``inv_M = 1 / M``."""
    scale = (1.0 + 17.0 * inv_M) * _INV_K15
    if beta < 1.0:
        return scale * 0.02576 * beta
    return scale * (0.0224 + 0.00336 * beta)
