"""Gain, phase and delay margins with the loop broken at the elevator, on the design model.

The loop, discrete at the control step ``dt`` (the controllers are discrete, and the plant is
held over each step): the zero-order-hold plant of ``design.linear_model(dS)``, the memory the
observation keeps (the previous state for the rate estimates, the previous deflection), and the
policy linearized at trim (:mod:`benchmarks.linearize`). Broken at the actuator's input, with
python-control's sign convention (negative feedback, ``1 + L``)::

    L(z) = -C(z) P(z),   P: command u_k -> m_k = [x_k, x_{k-1}, u_{k-1}, delta_k],   C: m_k -> u_k

With a servo (``design.actuator`` not ideal) the plant includes it, unsaturated
(``design.actuated_model``). Not in the loop: the limits (the loop is linear at trim) and the
measurement delay (``design.sensor_delay_steps``; 0 for every built-in scenario but the
actuated ones, whose margins are then those of the undelayed loop).

Margins, from the frequency response ``L(e^{j w dt})`` over ``0 < w <= pi / dt``:

- gain margins: ``1 / |L|`` where ``L`` is real and negative (the phase crossings); the plant is
  open-loop unstable (the short period, eigenvalue +2.4), so a loop can have a *lower* gain
  margin (the factor below 1 that destabilises it) besides the usual upper one; both, in dB;
- phase margin: ``180 deg + arg L`` at the gain crossings (``|L| = 1``), the smallest;
- delay margin: ``PM / w_gc`` (s), the smallest over the gain crossings, also in samples of ``dt``;
- whether the closed loop is stable (every eigenvalue inside the unit circle): margins of an
  unstable loop mean nothing, and the table says so.

python-control builds the loop (``control.ss``) and gives its frequency response; the crossings
are found here, because ``control.stability_margins`` misses a phase crossing at ``z = -1``
(``w = pi / dt``; for ``1 / (z - 1)`` it returns an infinite gain margin instead of 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from baselines.model import zoh_maps
from benchmarks.linearize import LinearController, linearize
from hfv_gym.core import DesignModel

N_FREQUENCIES = 2000  # log-spaced points of the response before the crossings are refined


@dataclass(frozen=True)
class Margins:
    gain_margin_db: float  # upper gain margin, dB (inf: no upper limit)
    lower_gain_margin_db: float  # lower gain margin, dB (<= 0; -inf: no lower limit)
    phase_margin_deg: float  # deg (inf: no gain crossing)
    crossover: float  # gain-crossover frequency of the phase margin, rad/s
    delay_margin: float  # s (inf: no gain crossing)
    delay_margin_samples: float  # delay margin / dt
    stable: bool  # closed loop stable
    spectral_radius: float  # largest |eigenvalue| of the closed loop


def loop(controller: LinearController, design: DesignModel, dS: float):
    """``L(z)`` of the module docstring as a python-control state-space system.

    Its states: the plant ``z`` (``[alpha, q, theta]``, with a servo also ``[delta,
    delta_dot]``: ``design.actuated_model``), ``x_{k-1}``, ``u_{k-1}``, the controller's ``s``.
    """
    import control

    A, B = design.linear_model(dS) if design.actuator.ideal else design.actuated_model(dS)
    Phi, Gamma, _ = zoh_maps(A, B, design.dt)
    nz, ns = len(Phi), controller.F.shape[0]
    u_prev = nz + 3
    n = u_prev + 1 + ns
    M = np.zeros((8, n))  # m = M [z, x_{k-1}, u_{k-1}, s]
    M[0:3, 0:3] = np.eye(3)
    M[3:6, nz : nz + 3] = np.eye(3)
    M[6, u_prev] = 1.0
    M[7, u_prev if design.actuator.ideal else 3] = 1.0  # the deflection: the command, or delta
    AL = np.zeros((n, n))
    AL[:nz, :nz] = Phi
    AL[nz : nz + 3, 0:3] = np.eye(3)  # x_{k-1}
    AL[u_prev + 1 :] = controller.G @ M
    AL[u_prev + 1 :, u_prev + 1 :] += controller.F
    BL = np.zeros((n, 1))
    BL[:nz] = Gamma
    BL[u_prev, 0] = 1.0  # u_{k-1}
    CL = -(controller.D @ M)
    CL[:, u_prev + 1 :] -= controller.H
    return control.ss(AL, BL, CL, np.zeros((1, 1)), design.dt)


def loop_margins(L) -> Margins:
    """:class:`Margins` of a discrete SISO loop ``L`` (python-control system, ``L.dt`` set)."""
    dt = float(L.dt)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (L.A, L.B, L.C, L.D))

    def response(w):
        z = np.exp(1j * w * dt)
        return complex(np.asarray(L(z)).reshape(-1)[0])

    nyquist = math.pi / dt
    w = np.geomspace(nyquist * 1e-6, nyquist, N_FREQUENCIES)
    H = np.asarray(L(np.exp(1j * w * dt))).reshape(-1)
    phase_crossings = _roots(lambda x: response(x).imag, w, H.imag)
    if abs(H[-1].imag) < 1e-9 * max(1.0, abs(H[-1])):  # z = -1: the response is real there
        phase_crossings.append(nyquist)
    gains = [-1.0 / response(x).real for x in phase_crossings if response(x).real < 0]
    upper = [g for g in gains if g > 1.0]
    lower = [g for g in gains if g < 1.0]
    gain_crossings = _roots(lambda x: abs(response(x)) - 1.0, w, np.abs(H) - 1.0)
    pm, wgc, delay = math.inf, math.nan, math.inf
    for x in gain_crossings:
        margin = math.degrees(math.pi + np.angle(response(x)))
        margin = (margin + 180.0) % 360.0 - 180.0
        if margin < pm:
            pm, wgc = margin, x
        if margin > 0:
            delay = min(delay, math.radians(margin) / x)
    A_cl = A - B @ C / (1.0 + D[0, 0])  # u = -y: the loop closed
    radius = float(np.max(np.abs(np.linalg.eigvals(A_cl)))) if len(A_cl) else 0.0
    return Margins(
        gain_margin_db=20 * math.log10(min(upper)) if upper else math.inf,
        lower_gain_margin_db=20 * math.log10(max(lower)) if lower else -math.inf,
        phase_margin_deg=pm,
        crossover=wgc,
        delay_margin=delay,
        delay_margin_samples=delay / dt,
        stable=radius < 1.0,
        spectral_radius=radius,
    )


def _roots(f, w: np.ndarray, values: np.ndarray) -> list[float]:
    """Sign changes of ``values`` on the grid ``w``, refined on ``f`` by Brent's method."""
    out = []
    for k in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]:
        out.append(brentq(f, w[k], w[k + 1], xtol=1e-12 * w[k + 1]))
    return out


def policy_margins(policy, design: DesignModel, dS: float) -> tuple[Margins, LinearController]:
    """The margins of ``policy`` at trim at area change ``dS`` (m^2), and its linearization."""
    controller = linearize(policy, design, dS)
    return loop_margins(loop(controller, design, dS)), controller


def margin_rows(name: str, policy, design: DesignModel) -> list[dict]:
    """One row per ``dS`` in ``(-dS_max, 0, +dS_max)``: the margins and the linearization's
    operating point, for ``margins.csv``."""
    rows = []
    dS_max = design.params.dS_max
    for dS in (-dS_max, 0.0, dS_max):
        m, c = policy_margins(policy, design, dS)
        rows.append({
            "policy": name, "dS": dS, **m.__dict__,
            "trim_deflection_deg": math.degrees(c.trim_deflection),
            "state_residual": c.state_residual, "controller_states": c.F.shape[0],
        })  # fmt: skip
    return rows
