"""The linearised longitudinal plant as pure functions (paper eqs 2-12, 18-28, 57, 78, 79).

State ``x = [alpha, q, theta]`` (rad, rad/s, rad), deviations from trim; input ``delta_e`` (rad)::

    xdot = (A + A_VS) x + (B + B_VS) delta_e + d(t)                        (eq 57)

``A + A_VS`` and ``B + B_VS`` (eqs 24, 26) are eqs 3-4 evaluated with the area ``S + dS`` and the
actual inertia ``Iy`` in place of ``S`` and ``Iy0`` (eqs 18-23), so one function builds both.
All functions broadcast over array-valued ``dS``, ``inertia`` and ``d_mu``: a batch of plants is
one call, and the matrices gain the same leading dimensions.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hfv_gym.params import VehicleParams

DEG = 57.3  # the paper's degrees-per-radian factor in eqs 7-10 (kept literal)

STATE_LABELS = ("alpha", "q", "theta")
OUTPUT_LABELS = ("alphadot", "alpha", "q", "theta", "qdot")


class DynamicCoefficients(NamedTuple):
    """The compound coefficients of eqs 7-12 (18-23 when ``dS`` or ``inertia`` differ)."""

    Y_alpha: np.ndarray  # 1/s
    Y_delta_e: np.ndarray  # 1/s
    M_alpha: np.ndarray  # 1/s^2
    M_delta_e: np.ndarray  # 1/s^2
    M_alphadot: np.ndarray  # 1/s
    M_q: np.ndarray  # 1/s


def dynamic_coefficients(
    params: VehicleParams, dS: float | np.ndarray = 0.0, inertia: float | np.ndarray | None = None
) -> DynamicCoefficients:
    """Eqs 7-12 with ``S -> S + dS`` and ``Iy0 -> inertia`` (eqs 18-23).

    Args:
        params: vehicle parameters.
        dS: variable-structure area change, m^2 (|dS| <= dS_max, eq 17).
        inertia: actual pitch inertia Iy, kg m^2; ``None`` means the nominal ``params.Iy0``.
    """
    Iy = params.Iy0 if inertia is None else np.asarray(inertia, dtype=float)
    area = params.S + np.asarray(dS, dtype=float)
    q_bar = 0.5 * params.rho * params.V**2  # dynamic pressure, Pa
    thrust = params.P0 * np.cos(params.alpha0_deg / DEG)
    mV = params.m * params.V
    Y_alpha = (thrust + DEG * params.Cz_alpha * q_bar * area) / mV  # eq 7
    Y_delta_e = DEG * params.Cz_delta_e * q_bar * area / mV  # eq 8
    M_alpha = DEG * params.Cm_alpha * q_bar * area * params.b / Iy  # eq 9
    M_delta_e = DEG * params.Cm_delta_e * q_bar * area * params.b / Iy  # eq 10
    rate_scale = 0.5 * params.rho * params.V * area * params.b**2 / Iy
    M_alphadot = params.Cm_alphadot * rate_scale  # eq 11
    M_q = params.Cm_q * rate_scale  # eq 12
    return DynamicCoefficients(
        *np.broadcast_arrays(Y_alpha, Y_delta_e, M_alpha, M_delta_e, M_alphadot, M_q)
    )


def linear_model(
    params: VehicleParams,
    dS: float | np.ndarray = 0.0,
    inertia: float | np.ndarray | None = None,
    d_mu: float | np.ndarray = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time ``(A + A_VS, B + B_VS)`` of eqs 3-4 / 24, 26.

    Args:
        params: vehicle parameters.
        dS: variable-structure area change, m^2.
        inertia: actual pitch inertia, kg m^2 (``None``: nominal ``Iy0``).
        d_mu: modelling error of the trim flight-path angle, rad (eqs 15-16, mu*_ide = 0).

    Returns:
        ``A`` of shape ``(..., 3, 3)`` in 1/s (and 1/s^2 in row q), ``B`` of shape ``(..., 3, 1)``.

    >>> from hfv_gym import make_params
    >>> A, B = linear_model(make_params())
    >>> A.shape, B.shape
    ((3, 3), (3, 1))
    """
    c = dynamic_coefficients(params, dS, inertia)
    gs = params.g / params.V * np.sin(np.asarray(d_mu, dtype=float))  # (g / V*) sin(mu*)
    shape = np.broadcast_shapes(np.shape(c.Y_alpha), np.shape(gs))
    A = np.zeros(shape + (3, 3))
    A[..., 0, 0] = -c.Y_alpha + gs
    A[..., 0, 1] = 1.0
    A[..., 0, 2] = -gs
    A[..., 1, 0] = c.M_alpha - c.M_alphadot * (c.Y_alpha - gs)
    A[..., 1, 1] = c.M_q + c.M_alphadot
    A[..., 1, 2] = -c.M_alphadot * gs
    A[..., 2, 1] = 1.0
    B = np.zeros(shape + (3, 1))
    B[..., 0, 0] = -c.Y_delta_e
    B[..., 1, 0] = c.M_delta_e - c.M_alphadot * c.Y_delta_e
    return A, B


def state_derivative(
    A: np.ndarray, B: np.ndarray, x: np.ndarray, u: float | np.ndarray, d: np.ndarray | float = 0.0
) -> np.ndarray:
    """Eq 57: ``xdot = A x + B u + d`` for ``x`` of shape ``(..., 3)``, one ``u`` per plant."""
    u = np.asarray(u, dtype=float)
    return (A @ x[..., None])[..., 0] + B[..., 0] * u[..., None] + d


def outputs(
    A: np.ndarray, B: np.ndarray, x: np.ndarray, u: float | np.ndarray, d: np.ndarray | float = 0.0
) -> np.ndarray:
    """Eq 2 outputs ``y = [alphadot, alpha, q, theta, qdot]`` (eqs 5-6 / 25, 27).

    The printed C and D (eqs 5-6) are garbled; their evident meaning is that rows 1 and 5 of y are
    the alpha and q rows of the state equation. Deviation: the disturbance ``d`` is included in
    ``alphadot`` and ``qdot`` (a sensor measures the physical rates), while eq 57 leaves it out of
    ``y``; pass ``d=0`` for the literal reading.
    """
    xdot = state_derivative(A, B, x, u, d)
    return np.stack([xdot[..., 0], x[..., 0], x[..., 1], x[..., 2], xdot[..., 1]], axis=-1)


def normal_overload(
    params: VehicleParams, q: np.ndarray, alphadot: np.ndarray, qdot: np.ndarray
) -> np.ndarray:
    """Eq 78: ``Nys = V/g (q - alphadot) + l_xs/g qdot`` (in g)."""
    return params.V / params.g * (q - alphadot) + params.l_xs / params.g * qdot


def flight_path_angle(x: np.ndarray) -> np.ndarray:
    """Eq 79: ``mu = theta - alpha`` (rad), deviation from trim."""
    return x[..., 2] - x[..., 0]
