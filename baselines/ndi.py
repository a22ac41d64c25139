"""The paper's four NDI controllers, as literally as the equations allow (eqs 29-77).

All four share the nominal variable-structure NDI of eqs 29-33::

    u = (B + B_VS)+ [-(A + A_VS) x + v],    v = xdot_c - (K + K_hvs) e,    e = x - x_c
    K = diag(w_alpha, w_q, w_theta),        K_hvs = diag(w11, w22, w33) dS

and add the passive adaptive compensation of the inertia (eqs 34-56, :mod:`baselines.adaptive`),
the sliding-mode observer's active compensation of the disturbance (eqs 59-76,
:mod:`baselines.observer`), or both (eq 77).

Deviations common to all four:

- ``(B + B_VS)^-1`` of eq 29 does not exist (B is 3x1); the Moore-Penrose pseudo-inverse
  ``B+ = B^T / (B^T B)`` is used, as eq 58 does. Its third entry is 0, so the theta error never
  reaches the elevator: the nominal NDI is in effect a pitch-rate damper (``qdot ~ -w_q q``), its
  closed loop ``(I - B B+) A - B B+ K`` has an eigenvalue at 0, and theta is not controlled
  (``docs/model.md`` 4.1). The tests pin this.
- ``e = x - x_c`` over all three states (eq 31), from the measured state and the references of
  the observation; on a channel the task does not track the reference is 0, so that channel is
  regulated to trim. ``xdot_c = 0`` (piecewise-constant commands, as the paper says).
- The harmonic gains of Table 3 are missing; ``w_ii = w_i / S`` (:mod:`baselines.gains`).
- The controller sees the nominal model only (nominal inertia, ``d_mu* = 0``); ``dS`` is
  measured (it is in the observation, as the paper's controller is told it).

On the paper's references (``paper-nominal``) the closed loop settles at an equilibrium with
``q = q_ss != 0``: alpha ends near 0.03 deg instead of 4 deg and theta ramps at ``q_ss`` (about
0.09 deg/s at full morph), because one elevator cannot hold alpha_c and theta_c together
(``docs/model.md`` 4.2). The reproduced figure is pinned in ``tests/test_baselines_structure.py``.

Measured (seeds 0-9; theta IAE in rad s over 20 s): on ``paper-hybrid`` nominal 2.47, adaptive
0.75, sliding-mode 1.02, hybrid 0.96, each with alpha IAE 1.35-1.37 (alpha stays near 0, not at
4 deg); on ``pitch-hybrid`` 2.23, 0.82, 1.01 and 0.96. None settles: theta drifts with the
unmatched disturbance and the ramp above. The elevator never exceeds 2.5 % of its range.
"""

from __future__ import annotations

from baselines.adaptive import ModelReferenceAdaptation
from baselines.backend import mat_vec
from baselines.gains import AdaptiveGains, NDIGains, ObserverGains, PaperGains
from baselines.model import pinv_entries
from baselines.observer import SlidingModeObserver
from baselines.policy import Controller, Signals
from hfv_gym import DesignModel


class _PaperNDI(Controller):
    """Shared implementation; the public classes below fix which compensations are on."""

    adaptive = False
    observed = False

    def __init__(
        self,
        design: DesignModel,
        ndi: NDIGains | None = None,
        adaptation: AdaptiveGains | None = None,
        observer: ObserverGains | None = None,
        *,
        gains: PaperGains | None = None,
    ) -> None:
        super().__init__(design)
        if gains is not None:
            given = [n for n, g in (("ndi", ndi), ("adaptation", adaptation),
                                    ("observer", observer)) if g is not None]  # fmt: skip
            if given:
                raise ValueError(f"{self.label}: give gains=PaperGains(...) or {given}, not both")
            if not isinstance(gains, PaperGains):
                raise ValueError(f"{self.label}: gains must be a PaperGains, got {gains!r}")
            ndi, adaptation, observer = gains.ndi, gains.adaptation, gains.observer
        self.ndi = ndi if ndi is not None else NDIGains.for_design(design)
        self.w = tuple(float(w) for w in self.ndi.w)
        self.w_hvs = tuple(float(w) for w in self.ndi.w_hvs)
        lowest = [w - wh * self.model.dS_max for w, wh in zip(self.w, self.w_hvs, strict=True)]
        if min(lowest) < 0:
            raise ValueError(
                f"NDIGains: K + K_hvs dS must stay >= 0 over |dS| <= {self.model.dS_max}, "
                f"got w={self.ndi.w}, w_hvs={self.ndi.w_hvs}"
            )
        self.mrac = self.smo = None
        labels: tuple[str, ...] = ()
        if self.adaptive:
            gains = adaptation if adaptation is not None else AdaptiveGains()
            self.mrac = ModelReferenceAdaptation(self.model, self.ndi, gains)
            labels += self.mrac.labels
        if self.observed:
            gains = observer if observer is not None else ObserverGains.for_design(design)
            self.smo = SlidingModeObserver(self.model, gains)
            labels += self.smo.labels
        self.state_labels = labels
        # every part, used or not, as make_controller(..., gains=) and hfv-tune pass them
        self.gains = PaperGains(
            ndi=self.ndi,
            adaptation=adaptation if adaptation is not None else AdaptiveGains(),
            observer=observer if observer is not None else ObserverGains.for_design(design),
        )
        self._j = len(self.mrac.labels) if self.mrac is not None else 0  # first observer column

    def _fresh(self, sig: Signals, xp) -> list:
        columns = []
        if self.mrac is not None:
            columns += self.mrac.fresh(sig.x)
        if self.smo is not None:
            columns += self.smo.fresh(sig.x)
        return columns

    def _step(self, sig: Signals, columns: list, xp):
        model = self.model
        x, x_c, dS = sig.x, sig.x_c, sig.dS
        Ax = mat_vec(model.A.at(dS), x)
        B = model.B.at(dS)
        B_pinv = pinv_entries(B)
        # eqs 29-33 with B+, xdot_c = 0: u = B+ [-(A + A_VS) x - (K + K_hvs)(x - x_c)]
        rhs = [-(self.w[i] + self.w_hvs[i] * dS) * (x[i] - x_c[i]) - Ax[i] for i in range(3)]
        if self.smo is not None:
            d_hat, z_partial = self.smo.update(columns[self._j :], x, Ax, dS, xp)
            rhs = [rhs[i] - d_hat[i] for i in range(3)]  # eq 77: u_o = -B+ d_hat (eq 76)
        u = B_pinv[0] * rhs[0] + B_pinv[1] * rhs[1] + B_pinv[2] * rhs[2]
        new = []
        if self.mrac is None:
            delta_e = u
            u_eff = self.applied_deflection(delta_e, sig, xp)
        else:
            e1, theta1, theta2 = self.mrac.update(columns, x, u, B, dS, xp)
            feedback = theta1[0] * x[0] + theta1[1] * x[1] + theta1[2] * x[2]
            delta_e = feedback + theta2 * u
            u_eff = (self.applied_deflection(delta_e, sig, xp) - feedback) / theta2
            d_seen = d_hat if self.smo is not None else None
            new += self.mrac.finish(x, e1, theta1, theta2, u_eff, dS, d_seen)
        if self.smo is not None:
            new += self.smo.finish(z_partial, d_hat, B, u_eff)
        return delta_e, new

    def diagnostics(self, state):
        if state is None or not self.state_size:
            return {}
        out = {}
        if self.mrac is not None:
            out["reference_model"] = self._columns_of(state, self.mrac.labels[0:3])
            out["theta1"] = self._columns_of(state, self.mrac.labels[3:6])
            out["theta2"] = self._columns_of(state, self.mrac.labels[6:7])
        if self.smo is not None:
            out["disturbance_estimate"] = self._columns_of(state, self.smo.labels[3:6])
        return out


class NominalNDI(_PaperNDI):
    """Nominal variable-structure NDI, eqs 29-33 (module docstring for the deviations).

    Memoryless: ``predict`` returns ``state=None``.
    """

    label = "ndi-nominal"


class AdaptiveNDI(_PaperNDI):
    """Adaptive NDI with passive compensation of the inertia, eqs 34-56.

    The nominal NDI's command ``u`` (eq 38) goes to the plant as ``Theta1 x + Theta2 u``, with
    the model-reference laws of :mod:`baselines.adaptive` (Lyapunov P, Hurwitz reference model,
    standard MRAC laws, projection: the deviations are listed there).

    Measured against the nominal NDI (``tests/test_baselines_behaviour.py``): on
    ``paper-hybrid`` (inertia +-20 % and the disturbance) the pitch rate oscillates less, RMS
    0.016 against 0.045 rad/s, as the paper claims; but as much with the nominal inertia, so the
    gain is Theta absorbing part of the matched disturbance, not compensation of the inertia.
    With the inertia off nominal and no disturbance the two differ by under 3 %: this NDI barely
    moves the elevator, so there is little for the inertia to change.
    """

    label = "ndi-adaptive"
    adaptive = True


class SlidingModeNDI(_PaperNDI):
    """Nominal NDI with the sliding-mode observer's active compensation, eqs 59-76.

    ``u = u_nor + u_o`` with ``u_o = -(B + B_VS)+ d_hat`` (eq 76); the observer is
    :mod:`baselines.observer` (tanh boundary layer by default, ``switching="sign"`` for eq 61).
    Only the matched part of ``d_hat`` (its projection on B) can be cancelled: the theta component
    of the disturbance stays. Measured on ``paper-hybrid`` with the nominal inertia: the estimate
    follows eq 82's d in all three components (RMS error 6 % of the amplitude in q, under 1 % in
    alpha and theta), the matched projection is cancelled to 8 %, and the pitch-rate response to
    the disturbance drops sixfold; with the inertia off nominal it estimates the lumped
    disturbance (d plus the model mismatch), as it should.
    """

    label = "ndi-smo"
    observed = True


class HybridNDI(_PaperNDI):
    """The paper's hybrid controller, eq 77: passive adaptive plus active observer-based
    compensation, ``u* = (B + B_VS)+ [v - (A + A_VS) x - d_hat]`` sent as ``Theta1 x + Theta2 u*``.

    Deviations beyond those of the nominal NDI, the adaptive laws and the observer: the observer
    is driven by the command the adapted plant received (``u_eff`` of :mod:`baselines.adaptive`),
    not by the elevator deflection that eq 59 literally takes, so ``d_hat`` estimates the
    disturbance plus whatever mismatch the adaptation has not removed. Driven by the deflection,
    the wrapper's own ``Theta1 x + (Theta2 - 1) u*`` re-enters as a disturbance the observer
    chases: on ``paper-hybrid`` (seeds 0-9) the RMS pitch rate was 0.062 rad/s against 0.007
    this way. The reference model carries the observed disturbance (``x_m`` is advanced by
    ``Gamma_d d_hat`` too), so the adaptation answers only to what the observer has not
    explained. It inherits the nominal NDI's structural defect: the theta error does not reach
    the elevator.
    """

    label = "ndi-hybrid"
    adaptive = True
    observed = True
