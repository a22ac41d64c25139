"""Model-reference adaptive laws of eqs 34-56: passive compensation of the inertia.

The plant's elevator input is ``delta = Theta1 x + Theta2 u`` with ``u`` the NDI's command; the
laws adapt ``Theta1`` (1x3) and ``Theta2`` (1x1) so that the plant with the hidden inertia
responds to ``u`` as the nominal model does (matching conditions, eqs 41-42:
``A = A_p + B_p Theta1*``, ``B = B_p Theta2*``). The inertia scales the whole q row of the plant
by ``Iy0 / Iy``, so ``Theta2* ~ Iy / Iy0`` and ``Theta1* ~ (Iy / Iy0 - 1) A_q / B_q``.

Deviations from the printed equations, each forced by them (``docs/model.md`` 4.4):

- Reference model. Eq 49 needs a Hurwitz reference model, and the nominal NDI closed loop
  ``A_cl = (I - B B+) A - B B+ (K + K_hvs)`` has an eigenvalue at 0 (theta). The reference model
  is that closed loop with closed-loop-reference-model feedback ``l_theta`` of the theta error
  (Gibson, Annaswamy and Lavretsky, 2013), which is the same as the predictor
  ``xdot_m = A x + B u + A_e (x_m - x)``, ``A_e = A_cl - l_theta e3 e3^T``, eigenvalues
  ``{-w_q, -Y^alpha, -l_theta}`` approximately. It is stepped with the exact zero-order-hold map of
  the nominal model (``x_m,k+1 = Phi x_k + Gamma u_k + expm(A_e dt) e1_k``), so on the nominal
  plant ``e1 = x_m - x`` stays 0 up to the interpolation error of the maps in ``dS`` (below 1e-6
  relative, :func:`baselines.model.fit_in_dS`, which also interpolates ``expm(A_e dt)``).
- P. The printed ``P = diag(15, 2, 0)`` (eq 48) is not positive definite. P solves
  ``A_e(dS*)^T P + P A_e(dS*) = -Q`` (``scipy.linalg.solve_continuous_lyapunov``), and eq 49
  needs it to be a common Lyapunov matrix for ``A_e(dS)`` over ``|dS| <= dS_max``, which
  construction checks on a grid of dS. ``dS* = 0`` where that holds (the paper's design does);
  else the grid point nearest 0 whose solution is common (on the winged cone's Mach 15
  linearization, ``dS* = -dS_max``: the solution at 0 fails there). None: ValueError.
- Laws. Eqs 50-56 are dimensionally inconsistent (``(R1 + R1,hvs) B P e1 x^T`` is not 1x3). The
  standard MRAC laws that make eq 47 non-positive are used, with the unknown ``Theta2*^-1``
  replaced by its sign (+1: inertia is positive):
  ``Theta1dot = (B^T P e1) x^T (R1 + R1,hvs |dS| / dS_max)``,
  ``Theta2dot = (R2 + R2,hvs |dS| / dS_max) (B^T P e1) u``, integrated by forward Euler.
  ``R_hvs`` enters as a function of dS as Remark 3 allows, in ``|dS|`` so the gain stays positive.
- Robustness. The unmodified laws drift under the external disturbance (it enters ``e1`` but no
  Theta can explain it) and, at the morph, the jump of ``R_hvs |dS| / dS_max`` amplifies the
  drift until the loop is lost. So Theta is projected onto the box of matching values for every
  inertia within the assumed bound ``|dIy| <= I_y1`` of eq 35 (``Theta2 in [1 - I_y1, 1 + I_y1]``,
  ``|Theta1_i| <= I_y1 max_dS |A_q,i / B_q|``, which pins ``Theta1_theta`` at 0, its matching
  value), and leaks toward the nominal (0, 1) by a sigma-modification. The laws are normalised,
  ``Thetadot = law / m^2`` with ``m^2 = 1 + dt^2 (B^T P B) (phi^T Gamma phi) / mu`` over the
  regressor ``phi = [x, u]``: one Euler step of the unnormalised law would correct a one-step
  prediction error by ``dt^2 (B^T P B) phi^T Gamma phi`` times itself, far more than 1 during a step
  response at the printed gains (B_q ~ -413 1/s^2), so the discrete update would overshoot; with
  the normalisation a step corrects at most the fraction ``mu`` (``step_fraction``). Small
  signals see the printed law almost unchanged.
  An optional dead zone on ``B^T P e1`` (off by default) stops the adaptation on noise.
- Saturation. The reference model is driven by ``u_eff = (delta_applied - Theta1 x) / Theta2``,
  the NDI command the plant actually received, so a saturated elevator is not mistaken for a
  model mismatch.
- Hybrids. With an observer in the loop (eq 77 and the repair) the reference model is also
  advanced by the observed disturbance held over the step (``+ Gamma_d d_hat``), so ``e1`` holds
  only what the observer has not explained.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from baselines.backend import mat_vec
from baselines.gains import AdaptiveGains, NDIGains
from baselines.model import INTERP_TOL, NominalModel, fit_in_dS

E3 = np.array([0.0, 0.0, 1.0])


def reference_error_matrix(
    model: NominalModel, ndi: NDIGains, l_theta: float, dS: float
) -> np.ndarray:
    """``A_e(dS) = A_cl(dS) - l_theta e3 e3^T`` (see the module docstring)."""
    A, B, Bp = model.A.matrix(dS), model.B.matrix(dS), model.B_pinv(dS)
    K = np.diag(np.array(ndi.w) + np.array(ndi.w_hvs) * dS)
    A_cl = A - np.outer(B, Bp) @ (A + K)
    return A_cl - l_theta * np.outer(E3, E3)


def _eq49_violation(A_e: dict[float, np.ndarray], P: np.ndarray):
    """The first ``(dS, eigenvalues)`` where ``A_e^T P + P A_e`` is not negative definite, or
    ``(None, None)``."""
    for d, M in A_e.items():
        eig = np.linalg.eigvalsh(M.T @ P + P @ M)
        if not (eig < 0).all():
            return d, eig
    return None, None


def _common_lyapunov_matrix(A_e: dict[float, np.ndarray], Q: np.ndarray) -> np.ndarray:
    """The Lyapunov solution of ``A_e(dS*)`` for the grid point ``dS*`` nearest 0 whose solution
    satisfies eq 49 on the whole grid; the one at 0 if none does (construction then says where
    eq 49 fails)."""
    solutions = {d: solve_continuous_lyapunov(M.T, -Q) for d, M in A_e.items()}
    for d in sorted(solutions, key=lambda d: (abs(d), d)):
        if _eq49_violation(A_e, solutions[d])[0] is None:
            return solutions[d]
    return solutions[0.0]


class ModelReferenceAdaptation:
    """State block ``[x_m (3), Theta1 (3), Theta2 (1)]`` per environment."""

    labels = (
        "x_m_alpha",
        "x_m_q",
        "x_m_theta",
        "theta1_alpha",
        "theta1_q",
        "theta1_theta",
        "theta2",
    )

    def __init__(self, model: NominalModel, ndi: NDIGains, gains: AdaptiveGains) -> None:
        self.model = model
        self.gains = gains
        dS_max = model.dS_max
        grid = np.linspace(-dS_max, dS_max, 9)
        A_e = {float(d): reference_error_matrix(model, ndi, gains.l_theta, d) for d in grid}
        for d, M in A_e.items():
            eig = np.linalg.eigvals(M)
            if (eig.real >= 0).any():
                raise ValueError(
                    f"AdaptiveGains: the reference model has an eigenvalue with real part >= 0 at "
                    f"dS = {d:.3g}: {np.round(eig, 4).tolist()} (l_theta={gains.l_theta})"
                )
        if gains.P is None:
            P = _common_lyapunov_matrix(A_e, np.diag(gains.Q))
        else:
            P = np.array(gains.P, dtype=float)
            if P.shape != (3, 3) or not np.allclose(P, P.T):
                raise ValueError(f"AdaptiveGains.P must be a symmetric 3x3 matrix, got {gains.P!r}")
        eig_P = np.linalg.eigvalsh(0.5 * (P + P.T))
        if not (eig_P > 0).all():
            raise ValueError(
                f"AdaptiveGains: P is not positive definite, eigenvalues {eig_P.tolist()}"
            )
        d, eig = _eq49_violation(A_e, P)
        if d is not None:
            raise ValueError(
                f"AdaptiveGains: A_e^T P + P A_e is not negative definite at dS = {d:.3g} "
                f"(eigenvalues {np.round(eig, 4).tolist()}); eq 49 fails"
            )
        self.P = P
        self._P = tuple(float(p) for p in P.ravel())
        grid3 = np.array([-dS_max, 0.0, dS_max])

        def reference_error_map(dS):
            return np.stack(
                [expm(reference_error_matrix(model, ndi, gains.l_theta, d) * model.dt) for d in dS]
            )

        self.Phi_e = fit_in_dS("expm(A_e(dS) dt)", reference_error_map, dS_max, INTERP_TOL)
        self.R1 = tuple(float(r) for r in gains.R1)
        self.R1_hvs = tuple(float(r) / dS_max for r in gains.R1_hvs)
        self.R2 = float(gains.R2)
        self.R2_hvs = float(gains.R2_hvs) / dS_max
        self._leak = gains.sigma * model.dt
        self._dead_zone = float(gains.dead_zone)
        B0 = model.B.matrix(0.0)
        self._norm = model.dt**2 * float(B0 @ P @ B0) / gains.step_fraction
        bound = gains.inertia_bound
        A_q = model.A.matrix(grid3)[:, 1, :]
        B_q = model.B.matrix(grid3)[:, 1]
        self.theta1_bound = tuple(
            float(b) for b in bound * np.max(np.abs(A_q / B_q[:, None]), axis=0)
        )
        self.theta2_lo, self.theta2_hi = 1.0 - bound, 1.0 + bound

    def fresh(self, x) -> list:
        """Fresh block: ``x_m = x``, ``Theta1 = 0``, ``Theta2 = 1`` (the nominal plant)."""
        return [x[0], x[1], x[2], 0.0, 0.0, 0.0, 1.0]

    def update(self, block, x, u, B, dS, xp):
        """One Euler step of the laws; returns ``(e1, Theta1, Theta2)`` after the step."""
        P = self._P
        e1 = (block[0] - x[0], block[1] - x[1], block[2] - x[2])  # eq 39
        Pe = mat_vec(P, e1)
        BtPe = B[0] * Pe[0] + B[1] * Pe[1] + B[2] * Pe[2]  # B^T P e1
        if self._dead_zone:
            BtPe = BtPe - xp.clip(BtPe, -self._dead_zone, self._dead_zone)
        scale = abs(dS)
        gain1 = [r + rh * scale for r, rh in zip(self.R1, self.R1_hvs, strict=True)]
        gain2 = self.R2 + self.R2_hvs * scale
        # normalisation: bounds the correction one step can make (module docstring)
        m2 = 1.0 + self._norm * (
            gain2 * u * u + gain1[0] * x[0] * x[0] + gain1[1] * x[1] * x[1] + gain1[2] * x[2] * x[2]
        )
        g = self.model.dt * BtPe / m2
        leak = self._leak
        theta1 = [
            xp.clip(block[3 + i] + g * x[i] * gain1[i] - leak * block[3 + i], -b, b)
            for i, b in enumerate(self.theta1_bound)
        ]
        theta2 = xp.clip(
            block[6] + g * u * gain2 - leak * (block[6] - 1.0), self.theta2_lo, self.theta2_hi
        )
        return e1, theta1, theta2

    def finish(self, x, e1, theta1, theta2, u_eff, dS, d_hat=None) -> list:
        """Next block: the reference model advanced over the step by ``u_eff`` (and by an observed
        disturbance ``d_hat``, held over the step, when a hybrid controller has one)."""
        model = self.model
        Phi_x = mat_vec(model.Phi.at(dS), x)
        Phi_e = mat_vec(self.Phi_e.at(dS), e1)
        G = model.Gamma.at(dS)
        x_m = [Phi_x[i] + G[i] * u_eff + Phi_e[i] for i in range(3)]
        if d_hat is not None:
            Gd = mat_vec(model.Gamma_d.at(dS), d_hat)
            x_m = [x_m[i] + Gd[i] for i in range(3)]
        return [*x_m, *theta1, theta2]
