"""The nominal model a controller evaluates at every step, precomputed so that ``predict`` is cheap.

``A + A_VS`` and ``B + B_VS`` (eqs 24, 26) are exact quadratics in ``dS``: every aerodynamic
coefficient of eqs 18-23 is proportional to ``S + dS`` except ``Y^alpha``, which is affine in it,
and the matrices hold at most products of two coefficients (``M^alphadot Y^alpha``,
``M^alphadot Y^delta_e``). So three evaluations, at ``dS = -dS_max, 0, dS_max``, give them for any
``dS`` as ``M0 + dS M1 + dS^2 M2``, exactly (checked at construction). The pseudo-inverse of the
3x1 ``B`` is closed-form, ``B+ = B^T / (B^T B)``.

The zero-order-hold maps over one control step (``Phi = expm(A dt)``,
``Gamma = int expm(A s) ds B``, and ``Gamma_d = int expm(A s) ds``, through which a disturbance
held over the step enters) are not polynomials in ``dS``, and a fixed quadratic is not close enough
to them everywhere: its error grows with ``dt`` and with the plant's poles (measured over
``|dS| <= dS_max``, relative to the largest entry: 5e-7 on ``table2`` at dt = 0.01 s, 1.9e-6 on
``remark1`` and at dt = 0.02 s, 9e-6 at dt = 0.05 s, 3.6e-5 on ``remark1`` at dt = 0.05 s). Each
map is therefore interpolated through the Chebyshev-Lobatto points of ``[-dS_max, dS_max]`` by the
polynomial of lowest degree (from 2) whose measured error is below ``INTERP_TOL`` = 1e-6
(:func:`fit_in_dS`): degree 2 (the points ``-dS_max, 0, dS_max``) for every map on ``table2``
at dt <= 0.01 s, degree 3 for the maps that need it on ``remark1`` and at dt = 0.02 or 0.05 s
(largest error then 7e-8, at dt = 0.05 s; 4e-7 on ``remark1`` at dt = 0.05 s). The maps are
entire in ``dS``: each degree gains two to three decades, and degree 6 reaches rounding. Nothing
here calls scipy after construction: ``predict`` evaluates the polynomials entry by entry
(:class:`Entries`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from hfv_gym import DesignModel

#: Relative error allowed of A and B, exact quadratics in ``dS`` (rounding only).
EXACT_TOL = 1e-10
#: Relative error allowed of the interpolated one-step maps.
INTERP_TOL = 1e-6
#: Highest interpolation degree tried; the maps are entire in ``dS``, so the error falls by two to
#: three decades per degree and reaches rounding (1e-13) by degree 6 on every preset and dt tried.
MAX_DEGREE = 8
#: Points of ``[-dS_max, dS_max]`` at which an interpolant's error is measured.
N_CHECK = 41


def lobatto_nodes(dS_max: float, degree: int) -> np.ndarray:
    """The ``degree + 1`` Chebyshev-Lobatto points of ``[-dS_max, dS_max]``, ascending.

    Written with a sine so that the ends are exactly ``+-dS_max`` and, for an even degree, the
    middle node exactly 0 (degree 2 gives ``[-dS_max, 0, dS_max]``).
    """
    k = np.arange(degree + 1)
    return dS_max * np.sin(np.pi * (k / degree - 0.5))


def polynomial_coefficients(grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Coefficients ``(n, ...)`` of ``c0 + c1 dS + ... + c_{n-1} dS^(n-1)`` through ``n`` points."""
    V = np.vander(grid, len(grid), increasing=True)
    return np.tensordot(np.linalg.inv(V), values, axes=1)


def fit_in_dS(name: str, f, dS_max: float, tol: float, max_degree: int = MAX_DEGREE) -> Entries:
    """The lowest-degree (from 2) polynomial in ``dS`` interpolating ``f`` within ``tol``.

    ``f(dS)`` maps an ``(n,)`` array to values ``(n, ...)``. The interpolant goes through the
    Chebyshev-Lobatto points of ``[-dS_max, dS_max]``; its error is the largest absolute error
    over ``N_CHECK`` evenly spaced points relative to the largest ``|f|`` there. Raises
    ``RuntimeError`` naming ``f`` and the error reached when no degree up to ``max_degree``
    meets ``tol``.
    """
    check = np.linspace(-dS_max, dS_max, N_CHECK)
    exact = f(check)
    scale = max(float(np.max(np.abs(exact))), 1e-300)
    errors = []
    for degree in range(2, max_degree + 1):
        nodes = lobatto_nodes(dS_max, degree)
        entries = Entries(polynomial_coefficients(nodes, f(nodes)))
        err = float(np.max(np.abs(entries.matrix(check) - exact))) / scale
        if err <= tol:
            return entries
        errors.append(f"{err:.2e}")
    raise RuntimeError(
        f"{name} is not interpolated within a relative error of {tol:.0e} by a polynomial in dS "
        f"of degree 2 to {max_degree} (errors {', '.join(errors)}; dS_max={dS_max})"
    )


def zoh_maps(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Gamma, Gamma_d)`` of one zero-order-hold step of ``xdot = A x + B u + d``.

    With ``M = [[A, I, B], [0, 0, 0]] dt``, ``expm(M)`` holds ``Phi`` and
    ``int expm(A s) ds [I, B]``.
    """
    n = A.shape[-1]
    M = np.zeros(A.shape[:-2] + (2 * n + 1, 2 * n + 1))
    M[..., :n, :n] = A
    M[..., :n, n : 2 * n] = np.eye(n)
    M[..., :n, 2 * n :] = B
    E = expm(M * dt)
    return E[..., :n, :n], E[..., :n, 2 * n :], E[..., :n, n : 2 * n]


class Entries:
    """A matrix-valued polynomial in ``dS``, evaluated entry by entry (row-major tuple).

    ``at(dS)`` works on a float (cached for the last value: ``dS`` is piecewise constant) and on
    an ``(n,)`` array, by Horner's rule; an entry's trailing zero coefficients are dropped, so an
    entry with no ``dS`` dependence stays a float.
    """

    def __init__(self, coef: np.ndarray) -> None:
        coef = np.asarray(coef, dtype=float)
        self.shape = coef.shape[1:]
        flat = coef.reshape(coef.shape[0], -1)
        self._terms = [_trimmed(flat[:, i]) for i in range(flat.shape[1])]
        self._last_dS: float | None = None
        self._last: tuple = ()

    def at(self, dS) -> tuple:
        if isinstance(dS, float):
            if dS == self._last_dS:
                return self._last
            out = tuple(_horner(c, dS) for c in self._terms)
            self._last_dS, self._last = dS, out
            return out
        return tuple(c[0] if len(c) == 1 else _horner(c, dS) for c in self._terms)

    def matrix(self, dS) -> np.ndarray:
        """The full matrix ``(..., *shape)`` (for construction and tests, not for ``predict``)."""
        dS = np.asarray(dS, dtype=float)
        d = dS.reshape(dS.shape + (1,) * len(self.shape))
        n = max(len(c) for c in self._terms)
        c = np.array([c + (0.0,) * (n - len(c)) for c in self._terms]).T.reshape((n,) + self.shape)
        out = c[-1] + 0.0 * d
        for ci in c[-2::-1]:
            out = ci + d * out
        return out


def _trimmed(coef: np.ndarray) -> tuple[float, ...]:
    terms = [float(c) for c in coef]
    while len(terms) > 1 and terms[-1] == 0.0:
        terms.pop()
    return tuple(terms)


def _horner(c: tuple[float, ...], dS):
    out = c[-1]
    for ci in c[-2::-1]:
        out = ci + dS * out
    return out


class NominalModel:
    """``A(dS)``, ``B(dS)``, ``B+(dS)`` and the one-step maps of the nominal design model.

    Attributes ``A, B, Phi, Gamma, Gamma_d, Gamma_d_inv`` are :class:`Entries`; ``B`` and
    ``Gamma`` are vectors (3 entries), the others 3x3 (9 entries, row-major).
    """

    def __init__(self, design: DesignModel) -> None:
        self.design = design
        self.dt = float(design.dt)
        self.dS_max = float(design.params.dS_max)
        dt, dS_max = self.dt, self.dS_max

        def maps(dS):
            A, B = design.linear_model(dS)
            Phi, Gamma, Gamma_d = zoh_maps(A, B, dt)
            return Phi, Gamma[..., 0], Gamma_d

        self.A = fit_in_dS("A(dS)", lambda d: design.linear_model(d)[0], dS_max, EXACT_TOL, 2)
        self.B = fit_in_dS(
            "B(dS)", lambda d: design.linear_model(d)[1][..., 0], dS_max, EXACT_TOL, 2
        )
        self.Phi = fit_in_dS("Phi(dS)", lambda d: maps(d)[0], dS_max, INTERP_TOL)
        self.Gamma = fit_in_dS("Gamma(dS)", lambda d: maps(d)[1], dS_max, INTERP_TOL)
        self.Gamma_d = fit_in_dS("Gamma_d(dS)", lambda d: maps(d)[2], dS_max, INTERP_TOL)
        self.Gamma_d_inv = fit_in_dS(
            "Gamma_d(dS)^-1", lambda d: np.linalg.inv(maps(d)[2]), dS_max, INTERP_TOL
        )

    def B_pinv(self, dS) -> np.ndarray:
        """Moore-Penrose pseudo-inverse ``B+ = B^T / (B^T B)`` as a vector, ``(..., 3)``."""
        B = self.B.matrix(dS)
        return B / (B * B).sum(axis=-1, keepdims=True)


def pinv_entries(B: tuple) -> tuple:
    """``B+ = B^T / (B^T B)`` of a 3-vector given entry by entry."""
    b0, b1, b2 = B
    s = 1.0 / (b0 * b0 + b1 * b1 + b2 * b2)
    return (b0 * s, b1 * s, b2 * s)
