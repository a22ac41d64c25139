"""The winged cone's step, compiled once for every environment: a pass over ``N`` of them.

:class:`~hfv_gym.winged_cone.env.WingedConeEnv` is this pass at ``N = 1``. Its pieces follow
HFV-v1's (:mod:`hfv_gym.step`), for a different plant:

- :func:`initial`: the state at ``t = 0``: the trim, the draw's initial deviation and the
  flight-path error ``d_mu*`` (eq 15);
- :func:`transition`: the action through the elevator's limits (the ideal elevator, or the
  servo of :mod:`hfv_gym.actuator` as two plant states), the throttle command (autothrottle or
  trim), then fourth-order Runge-Kutta substeps of the nine states of
  :mod:`hfv_gym.winged_cone.dynamics`, time-varying ``dS(t)`` (eq 80) and ``d(t)`` (eq 82)
  evaluated at each stage; a step that overlaps the morph takes finer substeps;
- :func:`observation`, :func:`reward`, :func:`terminal`: HFV-v1's observation, reward and loss
  of control on the deviations from trim.

Arrays are env-major, ``[env, field]``, with the fields of :mod:`hfv_gym.winged_cone.layouts`.
Measurement noise is drawn from the counter-based streams of :mod:`hfv_gym.streams`, bit for bit
(the SplitMix64 hash is restated here: the compiled step inlines only this package's files, and
``tests/test_winged_cone_env.py`` holds the two equal). Arithmetic is IEEE double without
fast-math. The compiled variants are named after :func:`layouts.fingerprint`, which hashes the
physics' source too.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hfv_gym.actuator import MAX_SENSOR_DELAY
from hfv_gym.numba_tools import compiled
from hfv_gym.winged_cone import layouts
from hfv_gym.winged_cone.aero import DENSITY_EXPONENT, MACH_EXPONENT, density, mach_factor
from hfv_gym.winged_cone.dynamics import (
    SHIFT_ANGLE,
    _sin_cos,
    engine_acceleration,
    mach_terms,
    rates_of_parts,
    servo_acceleration,
    shifted_exp,
    shifted_sin_cos,
)
from hfv_gym.winged_cone.layouts import CONFIG, COUNTERS, EPISODE, INFO, OBS, STATE
from hfv_gym.winged_cone.units import IYY

RAD_TO_DEG = 180.0 / math.pi
_S, _K, _E, _C, _O, _I = STATE.at, COUNTERS.at, EPISODE.at, CONFIG.at, OBS.at, INFO.at
_CMD_TIMES = EPISODE.size
_HISTORY = MAX_SENSOR_DELAY + 1

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_DOMAIN_NOISE = np.uint64(0x6E6F697365)
_TWO_M53 = 1.0 / 2.0**53
_TWO_PI = 2.0 * np.pi
_INV_IYY = 1.0 / IYY

_inline = nb.njit(cache=True, inline="always")


@_inline
def _mix(x):
    x = x ^ (x >> _S30)
    x = x * _M1
    x = x ^ (x >> _S27)
    x = x * _M2
    return x ^ (x >> _S31)


@_inline
def noise_key(key, episode):
    """``hfv_gym.streams.noise_keys`` for one (key, episode)."""
    h = _mix(np.uint64(0) ^ (np.uint64(key) + _GOLDEN))
    h = _mix(h ^ (np.uint64(episode) + _GOLDEN))
    return _mix(h ^ (_DOMAIN_NOISE + _GOLDEN))


@_inline
def _normal(h_step, channel):
    """Standard normal of ``channel`` (0-2) from the step's hash (``hfv_gym.streams.normals``)."""
    h1 = _mix(h_step ^ (np.uint64(channel) + _GOLDEN))
    h2 = _mix(h_step ^ (np.uint64(channel + 3) + _GOLDEN))
    u1 = np.float64(h1 >> _S11) * _TWO_M53
    u2 = np.float64(h2 >> _S11) * _TWO_M53
    return math.sqrt(-2.0 * math.log1p(-u1)) * math.cos(_TWO_PI * u2)


@_inline
def morph_area(t, morph_time, amplitude, rate):
    """Eq 80: ``dS(t)``, m^2."""
    if t < morph_time:
        return 0.0
    return amplitude * math.tanh(rate * (t - morph_time))


@_inline
def disturbance_phase(t, rec, disturbed):
    """``sin(w t + phase)`` of eq 82 (0 where the episode has no disturbance)."""
    return math.sin(rec[_E.frequency] * t + rec[_E.phase]) if disturbed else 0.0


@_inline
def direct_parts(V, gamma, h, alpha):
    """The transcendental parts of eqs 20-24 (:func:`dynamics.rates_of_parts`) by library calls:
    ``(1 / V, M, 1 / M, rho, exp(-M / 3), sin alpha, cos alpha, sin gamma, cos gamma)``."""
    inv_V, M, inv_M = mach_terms(V, h)
    sin_a, cos_a = _sin_cos(alpha)
    sin_g, cos_g = _sin_cos(gamma)
    return inv_V, M, inv_M, density(h), mach_factor(M), sin_a, cos_a, sin_g, cos_g


@_inline
def shifted_parts(V, gamma, h, alpha, h0, gamma0, alpha0, p0):
    """:func:`direct_parts` at a Runge-Kutta stage from ``p0``, those of the substep's start
    ``(h0, gamma0, alpha0)``: the exponentials and the sines are the start's shifted by the
    stage's (small) increments (:func:`dynamics.shifted_exp`, :func:`dynamics.shifted_sin_cos`),
    equal to the direct ones to rounding."""
    inv_V, M, inv_M = mach_terms(V, h)
    rho = shifted_exp(p0[3], (h - h0) * DENSITY_EXPONENT)
    mach_exp = shifted_exp(p0[4], (M - p0[1]) * MACH_EXPONENT)
    sin_a, cos_a = shifted_sin_cos(alpha, alpha0, p0[5], p0[6])
    sin_g, cos_g = shifted_sin_cos(gamma, gamma0, p0[7], p0[8])
    return inv_V, M, inv_M, rho, mach_exp, sin_a, cos_a, sin_g, cos_g


@_inline
def derivatives(t, s, V, gamma, h, alpha, q, beta, beta_dot, delta, delta_dot, beta_c, command,
                rec, cfg, actuated, inv_inertia, p):  # fmt: skip
    """The nine state derivatives at time ``t``: eqs 20-24 with ``dS(t)``, ``d(t) = amplitude
    s`` (``s`` the disturbance's phase sine at ``t``), the engine and (``actuated``) the servo;
    ``delta`` is the deflection from trim, ``inv_inertia`` the episode's ``1 / I_yy``, ``p`` the
    transcendental parts at the state (:func:`direct_parts`)."""
    dS = morph_area(t, rec[_E.morph_time], rec[_E.morph_amplitude], cfg[_C.morph_rate])
    area_ratio = 1.0 + dS / cfg[_C.area] if dS != 0.0 else 1.0  # the same, without a division
    V_dot, gamma_dot, h_dot, alpha_dot, q_dot = rates_of_parts(
        V, h, alpha, q, beta, cfg[_C.delta_trim] + delta, area_ratio, inv_inertia,
        cfg[_C.elevator_lift], rec[_E.amplitude] * s, rec[_E.amplitude + 1] * s,
        rec[_E.amplitude + 2] * s, p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8],
    )  # fmt: skip
    beta_ddot = engine_acceleration(beta, beta_dot, beta_c)
    if actuated:
        delta_ddot = servo_acceleration(delta, delta_dot, command, rec[_E.servo_rate],
                                        rec[_E.servo_gain], rec[_E.servo_damping])  # fmt: skip
        return V_dot, gamma_dot, h_dot, alpha_dot, q_dot, beta_dot, beta_ddot, delta_dot, delta_ddot
    return V_dot, gamma_dot, h_dot, alpha_dot, q_dot, beta_dot, beta_ddot, 0.0, 0.0


@_inline
def _stage(t, s, k, c, y0, y1, y2, y3, y4, y5, y6, y7, y8, beta_c, command, rec, cfg, actuated,
           inv_inertia, p0):  # fmt: skip
    """The derivatives at ``y + c k`` (a Runge-Kutta stage after the first)."""
    V = y0 + c * k[0]
    gamma = y1 + c * k[1]
    h = y2 + c * k[2]
    alpha = y3 + c * k[3]
    p = shifted_parts(V, gamma, h, alpha, y2, y1, y3, p0)
    return derivatives(t, s, V, gamma, h, alpha, y4 + c * k[4], y5 + c * k[5], y6 + c * k[6],
                       y7 + c * k[7], y8 + c * k[8], beta_c, command, rec, cfg, actuated,
                       inv_inertia, p)  # fmt: skip


@_inline
def rk4(t, dt, n, y0, y1, y2, y3, y4, y5, y6, y7, y8, beta_c, command, rec, cfg, actuated, limit,
        s_t):  # fmt: skip
    """``n`` classical Runge-Kutta substeps of ``dt / n`` from ``t``; with the servo, after each
    substep its rate is kept within ``R`` and the deflection within ``limit`` (an inelastic
    stop), as :mod:`hfv_gym.actuator` specifies. ``s_t`` is ``sin(w t + phase)`` (eq 82) at
    ``t``. Returns the state, then the time of the last stage and the phase sine there."""
    h = dt / n
    disturbed = (
        rec[_E.amplitude] != 0.0 or rec[_E.amplitude + 1] != 0.0 or rec[_E.amplitude + 2] != 0.0
    )
    s_end = s_t if disturbed else 0.0
    t_end = t
    inv_inertia = _INV_IYY / rec[_E.inertia_ratio]  # one division per step, not per stage
    # The phase sine at mid-substep from the two ends: sin(x) + sin(x + 2 d) = 2 sin(x + d)
    # cos(d), d = w h / 2 (cos d by its series, while d is small).
    d = rec[_E.frequency] * (0.5 * h)
    by_ends = -SHIFT_ANGLE <= d <= SHIFT_ANGLE
    mid_scale = 0.5 / shifted_sin_cos(d, 0.0, 0.0, 1.0)[1] if by_ends else 0.0
    for j in range(n):
        tj = t + j * h
        s_start = s_end  # the stages at t, t + h/2 (twice) and t + h share three phases
        t_end = tj + h
        s_end = disturbance_phase(t_end, rec, disturbed)
        if by_ends:
            s_mid = (s_start + s_end) * mid_scale
        else:
            s_mid = disturbance_phase(tj + 0.5 * h, rec, disturbed)
        p0 = direct_parts(y0, y1, y2, y3)
        k1 = derivatives(tj, s_start, y0, y1, y2, y3, y4, y5, y6, y7, y8, beta_c, command, rec,
                         cfg, actuated, inv_inertia, p0)  # fmt: skip
        a = 0.5 * h
        k2 = _stage(tj + a, s_mid, k1, a, y0, y1, y2, y3, y4, y5, y6, y7, y8, beta_c, command,
                    rec, cfg, actuated, inv_inertia, p0)  # fmt: skip
        k3 = _stage(tj + a, s_mid, k2, a, y0, y1, y2, y3, y4, y5, y6, y7, y8, beta_c, command,
                    rec, cfg, actuated, inv_inertia, p0)  # fmt: skip
        k4 = _stage(tj + h, s_end, k3, h, y0, y1, y2, y3, y4, y5, y6, y7, y8, beta_c, command,
                    rec, cfg, actuated, inv_inertia, p0)  # fmt: skip
        b = h / 6.0
        y0 += b * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        y1 += b * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        y2 += b * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        y3 += b * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
        y4 += b * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
        y5 += b * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        y6 += b * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
        if actuated:
            y7 += b * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
            y8 += b * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
            R = rec[_E.servo_rate]
            y8 = y8 if y8 < R else R
            y8 = y8 if y8 > -R else -R
            if y7 > limit:
                y7 = limit
                y8 = y8 if y8 < 0.0 else 0.0
            elif y7 < -limit:
                y7 = -limit
                y8 = y8 if y8 > 0.0 else 0.0
    if not disturbed:  # s_end is 0, not the sine write_info shows (times are >= 0)
        t_end = -1.0
    return y0, y1, y2, y3, y4, y5, y6, y7, y8, t_end, s_end


@_inline
def initial(i, rec, S, K, nkey, cfg, noisy):
    """Start environment ``i``'s episode ``rec``: the trim, ``gamma = d_mu* + theta0 - alpha0``
    (the actual trim flight path is ``d_mu*``; deviations are measured from it), q = 0, the
    throttle and the elevator at trim, references 0 until the first command, step 0."""
    a0 = rec[_E.x0]
    th0 = rec[_E.x0 + 2]
    S[i, _S.V] = cfg[_C.V_trim]
    S[i, _S.h] = cfg[_C.h_trim]
    S[i, _S.alpha] = cfg[_C.alpha_trim] + a0
    S[i, _S.gamma] = rec[_E.d_mu] + th0 - a0
    S[i, _S.q] = rec[_E.x0 + 1]
    S[i, _S.beta] = cfg[_C.beta_trim]
    S[i, _S.beta_c] = cfg[_C.beta_trim]
    S[i, _S.beta_dot] = 0.0
    S[i, _S.delta] = 0.0
    S[i, _S.delta_dot] = 0.0
    S[i, _S.v_int] = 0.0
    S[i, _S.x] = a0
    S[i, _S.x + 1] = rec[_E.x0 + 1]
    S[i, _S.x + 2] = th0
    S[i, _S.u_cmd] = 0.0
    S[i, _S.a_prev] = 0.0
    for ch in range(3):
        S[i, _S.x_c + ch] = 0.0
    S[i, _S.next_cmd] = rec[_CMD_TIMES]
    S[i, _S.dS] = morph_area(0.0, rec[_E.morph_time], rec[_E.morph_amplitude], cfg[_C.morph_rate])
    K[i, _K.step] = 0
    if noisy:
        nkey[i] = noise_key(K[i, _K.key], K[i, _K.episode])


@_inline
def transition(i, a, rec, S, K, cfg, actuated):
    """Apply action ``a`` (a fraction of the position limit) and advance environment ``i`` by
    one step of ``dt``."""
    dt = cfg[_C.dt]
    limit = cfg[_C.limit]
    c = np.float64(a)
    c = c if c > -1.0 else -1.0
    c = (c if c < 1.0 else 1.0) * limit
    delta = S[i, _S.delta]
    delta_dot = S[i, _S.delta_dot]
    if not actuated:  # the ideal elevator: the clipped command, held, rate-limited per step
        du = cfg[_C.du]
        if du >= 0.0:
            lo = delta - du
            hi = delta + du
            c = c if c > lo else lo
            c = c if c < hi else hi
        delta_dot = (c - delta) / dt
        delta = c
    S[i, _S.u_cmd] = c
    # The throttle: a PI on the airspeed error at the control rate (held over the step), its
    # integral frozen while the command is at a throttle limit; or the trim setting.
    V = S[i, _S.V]
    beta_c = cfg[_C.beta_trim]
    if cfg[_C.autothrottle] > 0.0:
        err = cfg[_C.V_trim] - V
        beta_c = beta_c + cfg[_C.kp] * err + cfg[_C.ki] * S[i, _S.v_int]
        if beta_c > cfg[_C.beta_max]:
            beta_c = cfg[_C.beta_max]
        elif beta_c < cfg[_C.beta_min]:
            beta_c = cfg[_C.beta_min]
        else:
            S[i, _S.v_int] += err * dt
    S[i, _S.beta_c] = beta_c
    t0 = K[i, _K.step] * dt
    n = np.int64(cfg[_C.substeps])
    tm = rec[_E.morph_time]
    if t0 + dt > tm and t0 < tm + cfg[_C.morph_settled]:
        n = np.int64(cfg[_C.morph_substeps])
    # S[i, _S.phase_sine] is the sine write_info took at this step's t, which is t0 (k dt).
    y = rk4(t0, dt, n, V, S[i, _S.gamma], S[i, _S.h], S[i, _S.alpha], S[i, _S.q], S[i, _S.beta],
            S[i, _S.beta_dot], delta, delta_dot, beta_c, c, rec, cfg, actuated, limit,
            S[i, _S.phase_sine])  # fmt: skip
    S[i, _S.V] = y[0]
    S[i, _S.gamma] = y[1]
    S[i, _S.h] = y[2]
    S[i, _S.alpha] = y[3]
    S[i, _S.q] = y[4]
    S[i, _S.beta] = y[5]
    S[i, _S.beta_dot] = y[6]
    S[i, _S.delta] = y[7]
    S[i, _S.delta_dot] = y[8]
    t1 = t0 + dt
    S[i, _S.dS] = morph_area(t1, tm, rec[_E.morph_amplitude], cfg[_C.morph_rate])
    S[i, _S.x] = y[3] - cfg[_C.alpha_trim]
    S[i, _S.x + 1] = y[4]
    S[i, _S.x + 2] = y[3] + y[1] - cfg[_C.alpha_trim] - rec[_E.d_mu]
    return y[9], y[10]


@_inline
def update_commands(i, t, rec, S, M):
    """The references at ``t``: the last command slot whose time has come (1e-9 s early)."""
    if t >= S[i, _S.next_cmd] - 1e-9:
        j = -1
        for m in range(M):
            if rec[_CMD_TIMES + m] <= t + 1e-9:
                j += 1
        for ch in range(3):
            S[i, _S.x_c + ch] = rec[_CMD_TIMES + M + 3 * j + ch]
        S[i, _S.next_cmd] = rec[_CMD_TIMES + j + 1] if j + 1 < M else np.inf


@_inline
def observation(i, k, at_reset, rec, S, nkey, cfg, noisy, delayed, obs):
    """HFV-v1's observation of environment ``i`` at step ``k`` into ``obs[i]``
    (:mod:`hfv_gym.observation`); returns the absolute measured tracking errors."""
    h_step = _mix(nkey[i] ^ (np.uint64(k) + _GOLDEN)) if noisy else np.uint64(0)
    source = _S.x
    if delayed:
        slot = _S.history + 4 * (k % _HISTORY)
        for ch in range(3):
            S[i, slot + ch] = S[i, _S.x + ch]
        S[i, slot + 3] = S[i, _S.delta]
        back = k - np.int64(rec[_E.delay])
        source = _S.history + 4 * ((back if back > 0 else 0) % _HISTORY)
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    rate_scale = cfg[_C.rate_scale]
    for ch in range(3):
        x = S[i, source + ch]
        if noisy:
            x = x + _normal(h_step, ch) * rec[_E.noise + ch]
        xc = S[i, _S.x_c + ch]
        tracked = cfg[_C.tracked_alpha + ch]
        obs[i, _O.alpha + ch] = x * RAD_TO_DEG
        obs[i, _O.alpha_c + ch] = xc * RAD_TO_DEG
        if tracked > 0.0:
            err = x - xc
            obs[i, _O.e_alpha + ch] = err * RAD_TO_DEG
            err = abs(err)
            if ch == 0:
                e0 = err
            elif ch == 1:
                e1 = err
            else:
                e2 = err
        else:
            obs[i, _O.e_alpha + ch] = 0.0
        rate = 0.0 if at_reset else (x - S[i, _S.x_meas_prev + ch]) * rate_scale
        obs[i, _O.alpha_rate + ch] = rate
        S[i, _S.x_meas_prev + ch] = x
        obs[i, _O.tracked_alpha + ch] = tracked
    inv_limit = cfg[_C.inv_limit]
    obs[i, _O.dS] = S[i, _S.dS] / cfg[_C.dS_max]
    obs[i, _O.elevator_prev] = S[i, _S.u_cmd] * inv_limit
    measured = S[i, source + 3] if delayed else S[i, _S.delta]
    obs[i, _O.elevator] = measured * inv_limit
    return e0, e1, e2


@_inline
def write_info(i, t, rec, S, info, t_known, s_known):
    """The hidden truth of environment ``i`` at ``t`` into ``info[i]`` (``layouts.INFO``);
    ``s_known`` is the disturbance's phase sine at ``t_known`` (reused if that is ``t``: the
    same argument, the same sine). Keeps the phase sine at ``t`` for the next step's RK4."""
    info[i, _I.t] = t
    if t_known == t:
        s = s_known
    else:
        s = math.sin(rec[_E.frequency] * t + rec[_E.phase])
    S[i, _S.phase_sine] = s
    for ch in range(3):
        info[i, _I.state + ch] = S[i, _S.x + ch]
        info[i, _I.disturbance + ch] = rec[_E.amplitude + ch] * s
        info[i, _I.reference + ch] = S[i, _S.x_c + ch]
    info[i, _I.elevator] = S[i, _S.delta]
    info[i, _I.elevator_command] = S[i, _S.u_cmd]
    info[i, _I.elevator_rate] = S[i, _S.delta_dot]
    info[i, _I.dS] = S[i, _S.dS]
    info[i, _I.inertia] = rec[_E.inertia]
    info[i, _I.d_mu] = rec[_E.d_mu]
    V = S[i, _S.V]
    h = S[i, _S.h]
    info[i, _I.airspeed] = V
    info[i, _I.altitude] = h
    info[i, _I.mach] = V / ((8.99e-9 * h - 9.16e-4) * h + 996.0)  # A5
    info[i, _I.flight_path_angle] = S[i, _S.gamma]
    info[i, _I.throttle] = S[i, _S.beta]


@_inline
def _tracking_term(e, sharp, wide):
    ramp = 1.0 - e * wide
    ramp = ramp if ramp > 0.0 else 0.0
    return math.exp(e * sharp) + ramp


@_inline
def reward(e0, e1, e2, a_applied, a_prev, cfg):
    """The reward of :mod:`hfv_gym.reward` (HFV-v1's, term for term)."""
    sharp = cfg[_C.sharp]
    wide = cfg[_C.wide]
    tracking = 0.0
    if cfg[_C.tracked_alpha] > 0.0:
        tracking += _tracking_term(e0, sharp, wide)
    if cfg[_C.tracked_q] > 0.0:
        tracking += _tracking_term(e1, sharp, wide)
    if cfg[_C.tracked_theta] > 0.0:
        tracking += _tracking_term(e2, sharp, wide)
    slew = a_applied - a_prev
    return tracking * cfg[_C.tracking_scale] - (
        cfg[_C.w_action] * (a_applied * a_applied) + cfg[_C.w_slew] * (slew * slew)
    )


@_inline
def terminal(i, S, cfg):
    """Loss of control: ``|alpha|`` or ``|theta|`` from trim beyond its limit, or any state not
    finite (written as "not within": a comparison with NaN is False)."""
    ok = abs(S[i, _S.x]) <= cfg[_C.alpha_limit] and abs(S[i, _S.x + 2]) <= cfg[_C.theta_limit]
    return not (ok and math.isfinite(S[i, _S.V] + S[i, _S.h] + S[i, _S.q] + S[i, _S.beta]))


MODE_STEP = 0  # every environment: autoreset, or apply the action and step
MODE_BEGIN = 1  # environments in ``mask``: t = 0 of their running episode
MODE_RESTART = 2  # environments in ``mask``: t = 0 of the next episode (SAME_STEP autoreset)


def _advance_range(mode, lo, hi, a, mask, pool, S, K, nkey, cfg, obs, rewards, term, trunc, info):
    """One pass over environments ``lo`` .. ``hi - 1`` (``mode``: ``MODE_*``); returns
    ``(done, starving, non_finite)``: episodes that ended, environments that started their last
    prefetched episode, episodes ended by a non-finite state. In SAME_STEP mode an episode that
    ends is not flagged for the next step's autoreset: the caller restarts it at once
    (``MODE_RESTART``), which rewrites only its observation and info."""
    noisy = cfg[_C.noisy] > 0.0
    same_step = cfg[_C.same_step] > 0.0
    delayed = cfg[_C.delayed] > 0.0
    actuated = cfg[_C.actuated] > 0.0
    Q = np.int64(cfg[_C.slots])
    M = np.int64(cfg[_C.commands])
    dt = cfg[_C.dt]
    max_steps = cfg[_C.max_steps]
    inv_limit = cfg[_C.inv_limit]
    done = 0
    starving = 0
    non_finite = 0
    for i in range(lo, hi):
        at_reset = False
        if mode == MODE_BEGIN:
            if not mask[i]:
                continue
            at_reset = True
        elif mode == MODE_RESTART or K[i, _K.autoreset] != 0:
            if mode == MODE_RESTART and not mask[i]:
                continue
            K[i, _K.autoreset] = 0
            e = K[i, _K.episode] + 1
            K[i, _K.episode] = e
            if K[i, _K.built] < e + 1:
                starving += 1
            at_reset = True
        rec = pool[K[i, _K.episode] % Q, i]
        t_known = -1.0  # no phase sine known (times are >= 0)
        s_known = 0.0
        if at_reset:
            initial(i, rec, S, K, nkey, cfg, noisy)
            k = 0
        else:
            t_known, s_known = transition(i, a[i], rec, S, K, cfg, actuated)
            k = K[i, _K.step] + 1
            K[i, _K.step] = k
        t = k * dt
        update_commands(i, t, rec, S, M)
        e0, e1, e2 = observation(i, k, at_reset, rec, S, nkey, cfg, noisy, delayed, obs)
        write_info(i, t, rec, S, info, t_known, s_known)
        if at_reset:
            if mode == MODE_STEP:  # a NEXT_STEP autoreset step
                rewards[i] = 0.0
                term[i] = False
                trunc[i] = False
            continue
        a_applied = S[i, _S.u_cmd] * inv_limit
        rewards[i] = reward(e0, e1, e2, a_applied, S[i, _S.a_prev], cfg)
        S[i, _S.a_prev] = a_applied
        terminated = terminal(i, S, cfg)
        truncated = k >= max_steps
        term[i] = terminated
        trunc[i] = truncated
        if terminated or truncated:
            done += 1
            if not same_step:
                K[i, _K.autoreset] = 1
            if terminated and not math.isfinite(S[i, _S.V] + S[i, _S.gamma] + S[i, _S.h]
                                                + S[i, _S.alpha] + S[i, _S.q]):  # fmt: skip
                non_finite += 1
    return done, starving, non_finite


_advance_range_inline = nb.njit(cache=True, inline="always")(_advance_range)


def _advance_envs(mode, a, mask, pool, S, K, nkey, cfg, obs, rewards, term, trunc, info, counts):
    """:func:`_advance_range` over every environment in ``len(counts)`` ranges (in parallel in
    the threaded variant). Returns the index + 1 of the first non-finite action (then nothing
    has changed), else 0."""
    N = S.shape[0]
    if mode == MODE_STEP:
        for i in range(N):
            if not math.isfinite(a[i]):
                return i + 1
    chunks = counts.shape[0]
    size = (N + chunks - 1) // chunks
    for c in nb.prange(chunks):  # a plain range on one thread
        lo = c * size
        hi = min(N, lo + size)
        done, starving, non_finite = _advance_range_inline(
            mode, lo, hi, a, mask, pool, S, K, nkey, cfg, obs, rewards, term, trunc, info
        )
        counts[c, 0] = done
        counts[c, 1] = starving
        counts[c, 2] = non_finite
    return 0


_VARIANT = f"wc_advance_envs_{layouts.fingerprint()}"
#: The pass on one thread, and spread over numba's threads (each environment's update touches
#: only its own rows: the results do not depend on the count).
advance_envs = compiled(_advance_envs, _VARIANT, error_model="numpy", _nrt=False)
advance_envs_threaded = compiled(
    _advance_envs, f"{_VARIANT}_threaded", error_model="numpy", parallel=True, _nrt=False
)
