"""The nominal model a controller evaluates at every step, precomputed so that ``predict`` is cheap.

``A + A_VS`` and ``B + B_VS`` (eqs 24, 26) are exact quadratics in ``dS``: every aerodynamic
coefficient of eqs 18-23 is proportional to ``S + dS`` except ``Y^alpha``, which is affine in it,
and the matrices hold at most products of two coefficients (``M^alphadot Y^alpha``,
``M^alphadot Y^delta_e``). So three evaluations, at ``dS = -dS_max, 0, dS_max``, give them for any
``dS`` as ``M0 + dS M1 + dS^2 M2``, exactly (checked at construction). The pseudo-inverse of the
3x1 ``B`` is closed-form, ``B+ = B^T / (B^T B)``.

The zero-order-hold maps over one control step (``Phi = expm(A dt)``,
``Gamma = int expm(A s) ds B``, and ``Gamma_d = int expm(A s) ds``, through which a disturbance
held over the step enters) are not polynomials in ``dS``; they are interpolated by the same
quadratic through the three points, with a relative error below 1e-6 (checked at construction).
Nothing here calls scipy after construction: ``predict`` evaluates the quadratics entry by entry
(:class:`Entries`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from hfv_gym import DesignModel

#: Relative error allowed of the quadratic in ``dS`` (exact for A and B up to rounding).
EXACT_TOL = 1e-10
#: Relative error allowed of the interpolated one-step maps.
INTERP_TOL = 1e-6


def quadratic_coefficients(grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Coefficients ``(3, ...)`` of ``c0 + c1 dS + c2 dS^2`` through three points ``grid``."""
    V = np.vander(grid, 3, increasing=True)
    return np.tensordot(np.linalg.inv(V), values, axes=1)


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
    """A matrix-valued quadratic in ``dS``, evaluated entry by entry (row-major tuple).

    ``at(dS)`` works on a float (cached for the last value: ``dS`` is piecewise constant) and on
    an ``(n,)`` array; an entry with no ``dS`` dependence stays a float.
    """

    def __init__(self, coef: np.ndarray) -> None:
        self.shape = coef.shape[1:]
        flat = np.asarray(coef, dtype=float).reshape(3, -1)
        self._terms = [tuple(float(c) for c in flat[:, i]) for i in range(flat.shape[1])]
        self._last_dS: float | None = None
        self._last: tuple = ()

    def at(self, dS) -> tuple:
        if isinstance(dS, float):
            if dS == self._last_dS:
                return self._last
            out = tuple(c0 + dS * (c1 + dS * c2) for c0, c1, c2 in self._terms)
            self._last_dS, self._last = dS, out
            return out
        return tuple(
            c0 if c1 == 0.0 and c2 == 0.0 else c0 + dS * (c1 + dS * c2)
            for c0, c1, c2 in self._terms
        )

    def matrix(self, dS) -> np.ndarray:
        """The full matrix ``(..., *shape)`` (for construction and tests, not for ``predict``)."""
        dS = np.asarray(dS, dtype=float)
        c = np.array(self._terms).T.reshape((3,) + self.shape)
        d = dS.reshape(dS.shape + (1,) * len(self.shape))
        return c[0] + d * (c[1] + d * c[2])


class NominalModel:
    """``A(dS)``, ``B(dS)``, ``B+(dS)`` and the one-step maps of the nominal design model.

    Attributes ``A, B, Phi, Gamma, Gamma_d, Gamma_d_inv`` are :class:`Entries`; ``B`` and
    ``Gamma`` are vectors (3 entries), the others 3x3 (9 entries, row-major).
    """

    def __init__(self, design: DesignModel) -> None:
        self.design = design
        self.dt = float(design.dt)
        self.dS_max = float(design.params.dS_max)
        grid = np.array([-self.dS_max, 0.0, self.dS_max])
        A, B = design.linear_model(grid)  # (3, 3, 3), (3, 3, 1)
        self.A = Entries(quadratic_coefficients(grid, A))
        self.B = Entries(quadratic_coefficients(grid, B[..., 0]))
        Phi, Gamma, Gamma_d = zoh_maps(A, B, self.dt)
        self.Phi = Entries(quadratic_coefficients(grid, Phi))
        self.Gamma = Entries(quadratic_coefficients(grid, Gamma[..., 0]))
        self.Gamma_d = Entries(quadratic_coefficients(grid, Gamma_d))
        self.Gamma_d_inv = Entries(quadratic_coefficients(grid, np.linalg.inv(Gamma_d)))
        probe = 0.37 * self.dS_max
        A_p, B_p = design.linear_model(probe)
        Phi_p, Gamma_p, Gamma_d_p = zoh_maps(A_p, B_p, self.dt)
        for name, approx, exact, tol in (
            ("A(dS)", self.A, A_p, EXACT_TOL),
            ("B(dS)", self.B, B_p[:, 0], EXACT_TOL),
            ("Phi(dS)", self.Phi, Phi_p, INTERP_TOL),
            ("Gamma(dS)", self.Gamma, Gamma_p[:, 0], INTERP_TOL),
            ("Gamma_d(dS)", self.Gamma_d, Gamma_d_p, INTERP_TOL),
            ("Gamma_d(dS)^-1", self.Gamma_d_inv, np.linalg.inv(Gamma_d_p), INTERP_TOL),
        ):
            _check(name, approx.matrix(probe), exact, tol)

    def B_pinv(self, dS) -> np.ndarray:
        """Moore-Penrose pseudo-inverse ``B+ = B^T / (B^T B)`` as a vector, ``(..., 3)``."""
        B = self.B.matrix(dS)
        return B / (B * B).sum(axis=-1, keepdims=True)


def pinv_entries(B: tuple) -> tuple:
    """``B+ = B^T / (B^T B)`` of a 3-vector given entry by entry."""
    b0, b1, b2 = B
    s = 1.0 / (b0 * b0 + b1 * b1 + b2 * b2)
    return (b0 * s, b1 * s, b2 * s)


def _check(name: str, approx: np.ndarray, exact: np.ndarray, tol: float) -> None:
    err = np.max(np.abs(approx - exact)) / max(np.max(np.abs(exact)), 1e-300)
    if not err <= tol:
        raise RuntimeError(
            f"{name} is not reproduced by its quadratic in dS (relative error {err:.2e})"
        )
