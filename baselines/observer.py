"""The sliding-mode disturbance observer of eqs 59-75, stepped at the control rate.

Continuous form (eq 59, with the observer's switching term written ``v_s``, not ``v``: the paper
uses ``v`` for both it and the NDI's virtual control, ``docs/model.md`` 4.5)::

    s = x - z,    zdot = (B + B_VS) u - v_s,    d_hat = -(v_s + (A + A_VS) x)        (eqs 59, 75)
    v_s,i = -(phi_i + k_i dS) sign(s_i)        or  -(phi_i + k_i dS) tanh(s_i / eps_i)  (eqs 60-66)

so ``sdot = (A + A_VS) x + d + v_s`` (eq 68) and, while ``phi_i + k_i dS > |xi_i|`` (eq 69),
``v_s`` balances ``A x + d`` and ``d_hat`` converges to ``d``.

Discretisation (a deviation the paper does not discuss): ``z`` is advanced by forward Euler over
each control step, ``z_{k+1} = z_k + dt (B(dS_k) u_k - v_s,k)``, with ``u_k`` the deflection the
actuator applies (the command after the position and rate limits of the design model). With the
paper's ``tanh(s)`` the observer is linear near ``s = 0`` with gain ``g_i = (phi_i + k_i dS) /
eps_i`` and the Euler step is stable only for ``g_i dt < 2``; this is checked at construction
(over ``|dS| <= dS_max``). ``sign`` makes ``s`` chatter by ``(phi_i + k_i dS) dt`` per step and
``d_hat`` by ``phi_i``; the same bound, with ``eps = 1``, is enforced on it. Kept for
literalness only.

``d_hat`` estimates everything the nominal model does not explain: the external disturbance
``d`` of eq 82 plus the effect of the hidden inertia and of ``d_mu*`` (a lumped disturbance).
"""

from __future__ import annotations

from baselines.gains import ObserverGains
from baselines.model import NominalModel

#: Largest ``gain * dt`` accepted; the Euler step diverges at 2.
MAX_GAIN_DT = 2.0


class SlidingModeObserver:
    """State block ``[z (3), d_hat (3)]`` per environment; :meth:`update` returns ``d_hat``."""

    labels = ("z_alpha", "z_q", "z_theta", "d_hat_alpha", "d_hat_q", "d_hat_theta")

    def __init__(self, model: NominalModel, gains: ObserverGains) -> None:
        self.model = model
        self.gains = gains
        self.phi = tuple(float(p) for p in gains.phi)
        self.k_hvs = tuple(float(k) for k in gains.k_hvs)
        self.inv_eps = tuple(1.0 / e for e in gains.boundary_layer)
        self.smooth = gains.switching == "tanh"
        dt, dS_max = model.dt, model.dS_max
        lowest = [p - k * dS_max for p, k in zip(self.phi, self.k_hvs, strict=True)]
        if min(lowest) <= 0:
            raise ValueError(
                f"ObserverGains: phi - k_hvs dS_max must stay > 0 over |dS| <= {dS_max}, "
                f"got {lowest}"
            )
        # sign: the boundary layer does not enter; the bound then limits the per-step jump of s
        inv_eps = self.inv_eps if self.smooth else (1.0, 1.0, 1.0)
        channels = zip(self.phi, self.k_hvs, inv_eps, strict=True)
        gain_dt = [(p + k * dS_max) * ie * dt for p, k, ie in channels]
        if max(gain_dt) >= MAX_GAIN_DT:
            raise ValueError(
                "ObserverGains: (phi + k_hvs dS_max) / boundary_layer * dt must be < 2 for a "
                f"stable Euler step, got {gain_dt} (phi={gains.phi}, dt={dt})"
            )

    def fresh(self, x) -> list:
        """Fresh block: ``z = x`` (``s = 0``), ``d_hat = 0``."""
        return [x[0], x[1], x[2], 0.0, 0.0, 0.0]

    def update(self, block, x, Ax, dS, xp):
        """``(d_hat, z_partial)``: the estimate at this step (eq 75) and ``z - dt v_s``, to which
        :meth:`finish` adds the applied input."""
        dt = self.model.dt
        d_hat, z_partial = [], []
        for i in range(3):
            s = x[i] - block[i]
            sw = xp.tanh(s * self.inv_eps[i]) if self.smooth else xp.sign(s)
            v_s = -(self.phi[i] + self.k_hvs[i] * dS) * sw  # eq 65
            d_hat.append(-(v_s + Ax[i]))  # eq 75
            z_partial.append(block[i] - dt * v_s)
        return d_hat, z_partial

    def finish(self, z_partial, d_hat, B, u) -> list:
        """Next block, given the applied deflection ``u`` and ``B(dS)``."""
        du = self.model.dt * u
        return [
            z_partial[0] + du * B[0],
            z_partial[1] + du * B[1],
            z_partial[2] + du * B[2],
            *d_hat,
        ]
