"""The environment's step, written once: compiled functions of an explicit state (numba).

Every environment, single or batched, steps through :func:`advance_envs`, one pass over its
``N`` sub-environments (the single environment is the batched one at ``N = 1``). The pass is
made of the pieces of a functional environment, each written once below and inlined into it:

- :func:`initial`: the state at ``t = 0`` of an episode, from its record (the draw);
- :func:`transition`: the elevator's limits and the exact zero-order-hold step of eq 57
  (:mod:`hfv_gym.integration`); a step that overlaps the morph of eq 80 is handed back to the
  caller, which integrates it with :func:`hfv_gym.integration.morph_step` (rare, batched);
- :func:`update_commands` and :func:`observation`: the references, the measurement (noise from
  the counter-based streams of :mod:`hfv_gym.streams`) and the observation of
  :mod:`hfv_gym.observation`;
- :func:`reward`: the bounded reward of :mod:`hfv_gym.reward`;
- :func:`terminal`: loss of control (a non-finite state included).

Arrays are indexed ``[row, env]`` with the rows of :mod:`hfv_gym.layouts` and stored env-major
(the environment hands in transposed views), so one environment's record is contiguous:

- ``pool`` ``(Q, F, N)``: whole episode records (``layouts.EPISODE`` and the commands), episode
  ``e`` of environment ``i`` in slot ``e % Q``: the running one and those prefetched after it.
  ``E`` ``(EPISODE_HOT, N)``: the running episodes' hot rows (the map, updated once the morph
  settles), so a step streams only those; the rest is read from the record in the pool.
- ``S`` float state (``STATE``), ``K`` int64 counters (``COUNTERS``), ``flags`` uint8
  (``FLAGS``), ``nkey`` uint64 measurement-noise keys, ``cfg`` the configuration (``CONFIG``).

Arithmetic is IEEE double without fast-math. The helpers are inlined at numba's IR level
(``inline="always"``): a real call would reference-count every array it is handed, which costs
more than the arithmetic. numba's on-disk cache tracks the file a function is defined in, so
everything the pass inlines lives in this file, and its compiled variants are named after the
layouts' fingerprint (a changed layout is never served from a stale cache).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hfv_gym import layouts
from hfv_gym.actuator import MAX_SENSOR_DELAY
from hfv_gym.layouts import CONFIG, COUNTERS, EPISODE, FLAGS, INFO, OBSERVATION, STATE
from hfv_gym.numba_tools import Batched, compiled

RAD_TO_DEG = 180.0 / math.pi
_S, _K, _F, _C, _E, _O, _I = (
    STATE.at, COUNTERS.at, FLAGS.at, CONFIG.at, EPISODE.at, OBSERVATION.at, INFO.at
)  # fmt: skip
_CMD_TIMES = EPISODE.size  # the command times follow the declared fields, then the values
_HISTORY = MAX_SENSOR_DELAY + 1  # slots of the measurement ring

# SplitMix64 constants of hfv_gym.streams, as uint64 so numba keeps unsigned arithmetic.
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_DOMAIN_NOISE = np.uint64(0x6E6F697365)
_TWO_M53 = 1.0 / 2.0**53
_TWO_PI = 2.0 * np.pi

_LONE_NORM = 1.0 / 16.0  # target norm of a row or column whose partner is zero
_TAYLOR = np.array([1.0 / math.factorial(k) for k in range(13)])


# -- random streams (bit-identical to hfv_gym.streams) ------------------------------------------


@nb.njit(cache=True, inline="always")
def _mix(x):
    x = x ^ (x >> _S30)
    x = x * _M1
    x = x ^ (x >> _S27)
    x = x * _M2
    return x ^ (x >> _S31)


@nb.njit(cache=True, inline="always")
def _episode_hash(key, episode):
    """The hash of ``(key, episode)`` that every stream of an episode continues from."""
    h = _mix(np.uint64(0) ^ (np.uint64(key) + _GOLDEN))
    return _mix(h ^ (np.uint64(episode) + _GOLDEN))


@nb.njit(cache=True)
def noise_key(key, episode):
    """``hfv_gym.streams.noise_keys`` for one (key, episode)."""
    return _mix(_episode_hash(key, episode) ^ (_DOMAIN_NOISE + _GOLDEN))


@nb.njit(cache=True, inline="always")
def _normal(h_step, channel):
    """Standard normal of ``channel`` (0-2) from the step's hash (``hfv_gym.streams.normals``)."""
    h1 = _mix(h_step ^ (np.uint64(channel) + _GOLDEN))
    h2 = _mix(h_step ^ (np.uint64(channel + 3) + _GOLDEN))
    u1 = np.float64(h1 >> _S11) * _TWO_M53
    u2 = np.float64(h2 >> _S11) * _TWO_M53
    return math.sqrt(-2.0 * math.log1p(-u1)) * math.cos(_TWO_PI * u2)


# -- batch helpers: the episodes' uniforms and their records -------------------------------------


def _uniforms(keys, episodes, out):
    """``out[j] = hfv_gym.streams.uniforms(keys, episodes, count)[j]`` (``out`` ``(n, count)``),
    bit for bit: the same hash chain per entry, one pass."""
    count = out.shape[1]
    for j in nb.prange(out.shape[0]):  # a plain range on one thread
        h = _episode_hash(keys[j], episodes[j])
        for c in range(count):
            out[j, c] = np.float64(_mix(h ^ (np.uint64(c) + _GOLDEN)) >> _S11) * _TWO_M53


def _store_columns(columns, records, slots, envs):
    """``records[slots[j], envs[j]] = columns[:, j]``: episode-table columns ``(F, n)`` into the
    env-major pool ``(Q, N, F)``, one record per iteration."""
    F = columns.shape[0]
    for j in nb.prange(columns.shape[1]):  # a plain range on one thread
        slot, env = slots[j], envs[j]
        for f in range(F):
            records[slot, env, f] = columns[f, j]


_uniforms_batch = Batched(_uniforms, "uniforms", per_thread=512)
_store_batch = Batched(_store_columns, "store_columns", per_thread=128)


def uniforms(keys, episodes, count: int, threads: int = 1) -> np.ndarray:
    """:func:`hfv_gym.streams.uniforms`, compiled, on ``threads`` threads."""
    keys = np.array(keys, dtype=np.int64)  # copies: writable and contiguous, one compilation
    episodes = np.array(episodes, dtype=np.int64)
    out = np.empty((len(keys), count))
    _uniforms_batch(len(keys), threads, keys, episodes, out)
    return out


def store_columns(columns, records, slots, envs, threads: int = 1) -> None:
    """:func:`_store_columns` on ``threads`` threads."""
    _store_batch(columns.shape[1], threads, columns, records, np.array(slots, dtype=np.int64),
                 np.array(envs, dtype=np.int64))  # fmt: skip


# -- the pieces of the step ------------------------------------------------------------------------

_inline = nb.njit(cache=True, inline="always")


@_inline
def initial(i, record, pool, S, K, nkey, noisy):
    """Start the episode in ``pool[record]`` in environment ``i``: ``z0`` of the draw, ``dS`` at
    t = 0, the elevator at trim, references 0 until the first command, step 0."""
    for r in range(5):
        S[_S.z + r, i] = pool[record, _E.z0 + r, i]
    S[_S.dS, i] = pool[record, _E.dS0, i]
    S[_S.u, i] = 0.0
    S[_S.u_cmd, i] = 0.0
    S[_S.u_rate, i] = 0.0
    S[_S.a_prev, i] = 0.0
    for ch in range(3):
        S[_S.x_c + ch, i] = 0.0
    S[_S.next_cmd, i] = pool[record, _CMD_TIMES, i]
    K[_K.step, i] = 0
    if noisy:
        nkey[i] = noise_key(K[_K.key, i], K[_K.episode, i])


@_inline
def transition(i, a, S, E, K, limit, du, dt):
    """Apply action ``a`` (a fraction of the position limit) and advance environment ``i`` by one
    exact zero-order-hold step ``z <- Phi [z; u]`` (eq 57, :mod:`hfv_gym.integration`).

    The deflection is clipped to the position limit and, where ``du >= 0``, moves at most ``du``
    per step. Returns True, without advancing ``z``, where the step overlaps the morph: its
    map varies within the step, and the caller integrates it (``morph_step``).
    """
    # Clips written as selects: a policy's actions sit on the bounds unpredictably.
    u = np.float64(a)
    u = u if u > -1.0 else -1.0
    u = (u if u < 1.0 else 1.0) * limit
    if du >= 0.0:
        lo = S[_S.u, i] - du
        hi = S[_S.u, i] + du
        u = u if u > lo else lo
        u = u if u < hi else hi
    S[_S.u_rate, i] = (u - S[_S.u, i]) / dt
    S[_S.u, i] = u
    S[_S.u_cmd, i] = u
    S[_S.u_plant, i] = u
    t0 = K[_K.step, i] * dt
    if t0 + dt > E[_E.morph_start, i] and t0 < E[_E.morph_end, i]:
        return True
    # The exosystem rows of Phi are [0 0 0 c s 0] and [0 0 0 -s c 0] exactly (M is block
    # triangular): their zero products add only signed zeros, so they are left out.
    z0 = S[_S.z, i]
    z1 = S[_S.z + 1, i]
    z2 = S[_S.z + 2, i]
    z3 = S[_S.z + 3, i]
    z4 = S[_S.z + 4, i]
    for r in range(3):
        p = _E.phi + 6 * r
        S[_S.z + r, i] = (
            E[p, i] * z0 + E[p + 1, i] * z1 + E[p + 2, i] * z2 + E[p + 3, i] * z3
            + E[p + 4, i] * z4 + E[p + 5, i] * u
        )  # fmt: skip
    S[_S.z + 3, i] = E[_E.phi + 21, i] * z3 + E[_E.phi + 22, i] * z4
    S[_S.z + 4, i] = E[_E.phi + 27, i] * z3 + E[_E.phi + 28, i] * z4
    return False


@_inline
def _servo_mode(delta, rate, command, R, g):
    """The servo's mode at ``(delta, rate)`` for ``command``: ``(saturated, v)``, ``v`` the
    mode's input: ``command`` unsaturated, ``+-R`` where the rate command ``g (command -
    delta)`` exceeds the rate limit."""
    # Selects, not branches: random actions put s on either side of +-R unpredictably.
    s = g * (command - delta)
    v = R if s > R else command
    v = -R if s < -R else v
    return abs(s) > R, v


@_inline
def _servo_piece(i, src, col, free, sat, phi, z0, z1, z2, z3, z4, delta, rate, command, R, g,
                 S, advance_plant):  # fmt: skip
    """One piece of a servo step: the mode at its start, the mode's exact map for the servo
    (from rows ``free`` or ``sat`` of ``src[:, col]``) and, if ``advance_plant``, for the plant
    ``[alpha, q, theta]`` (``phi``: the plant-and-exosystem map of the piece). Returns the
    servo's new ``(delta, rate)`` and whether the mode held to the piece's end (checked there:
    unsaturated, the rate command and the rate within ``R``; saturated, still beyond it)."""
    saturated, v = _servo_mode(delta, rate, command, R, g)
    m = sat if saturated else free
    d1 = src[m, col] * delta + src[m + 1, col] * rate + src[m + 4, col] * v
    r1 = src[m + 2, col] * delta + src[m + 3, col] * rate + src[m + 5, col] * v
    if advance_plant:
        for r in range(3):
            p = phi + 6 * r
            q = m + 6 + 2 * r
            S[_S.z + r, i] = (
                src[p, col] * z0 + src[p + 1, col] * z1 + src[p + 2, col] * z2
                + src[p + 3, col] * z3 + src[p + 4, col] * z4
                + src[q, col] * delta + src[q + 1, col] * rate + src[m + 12 + r, col] * v
            )  # fmt: skip
        S[_S.z + 3, i] = src[phi + 21, col] * z3 + src[phi + 22, col] * z4
        S[_S.z + 4, i] = src[phi + 27, col] * z3 + src[phi + 28, col] * z4
    s1 = g * (command - d1)
    held_free = (abs(s1) <= R) & (abs(r1) <= R)
    held = (s1 * v >= R * R) if saturated else held_free
    return d1, r1, held


@_inline
def servo_transition(i, a, S, E, pool, record, K, limit, dt, substeps):
    """:func:`transition` with the second-order servo of :mod:`hfv_gym.actuator`: the command
    ``a`` (a fraction of the position limit, clipped) is held over the step; the servo and the
    plant advance together by the exact map of the servo's mode at the step's start.

    Where the mode does not hold to the step's end, the step is redone in ``substeps`` pieces,
    each in the mode at its own start, and a piece whose mode does not hold is redone in
    ``substeps`` finer pieces (the maps of the record's cold rows): the error of a mode change
    inside the finest piece is what remains (``docs/model.md`` states it). Then the rate is
    kept within ``R`` and the deflection within the position limit (an inelastic stop).

    Returns True, with only the servo advanced, where the step overlaps the morph; the caller
    integrates the plant with ``u_plant``, the mean of the deflection at the step's ends."""
    c = np.float64(a)
    c = c if c > -1.0 else -1.0
    c = (c if c < 1.0 else 1.0) * limit
    S[_S.u_cmd, i] = c
    R = E[_E.servo_rate, i]
    g = E[_E.servo_gain, i]
    delta = S[_S.u, i]
    rate = S[_S.u_rate, i]
    t0 = K[_K.step, i] * dt
    plant = not (t0 + dt > E[_E.morph_start, i] and t0 < E[_E.morph_end, i])
    z0 = S[_S.z, i]
    z1 = S[_S.z + 1, i]
    z2 = S[_S.z + 2, i]
    z3 = S[_S.z + 3, i]
    z4 = S[_S.z + 4, i]
    d1, r1, held = _servo_piece(i, E, i, _E.servo_free, _E.servo_saturated, _E.phi, z0, z1, z2,
                                z3, z4, delta, rate, c, R, g, S, plant)  # fmt: skip
    if not held:  # again from the step's start, in pieces
        _put_z(S, i, z0, z1, z2, z3, z4)
        rec = pool[record]
        d1 = delta
        r1 = rate
        for _ in range(substeps):
            y0 = S[_S.z, i]
            y1 = S[_S.z + 1, i]
            y2 = S[_S.z + 2, i]
            y3 = S[_S.z + 3, i]
            y4 = S[_S.z + 4, i]
            d0 = d1
            r0 = r1
            d1, r1, held = _servo_piece(i, rec, i, _E.servo_free_sub, _E.servo_saturated_sub,
                                        _E.phi_sub, y0, y1, y2, y3, y4, d0, r0, c, R, g, S,
                                        plant)  # fmt: skip
            if not held:  # this piece again, in finer pieces
                _put_z(S, i, y0, y1, y2, y3, y4)
                d1 = d0
                r1 = r0
                for _ in range(substeps):
                    d1, r1, held = _servo_piece(
                        i, rec, i, _E.servo_free_fine, _E.servo_saturated_fine, _E.phi_fine,
                        S[_S.z, i], S[_S.z + 1, i], S[_S.z + 2, i], S[_S.z + 3, i],
                        S[_S.z + 4, i], d1, r1, c, R, g, S, plant,
                    )  # fmt: skip
                    r1 = r1 if r1 < R else R
                    r1 = r1 if r1 > -R else -R
            r1 = r1 if r1 < R else R
            r1 = r1 if r1 > -R else -R
    r1 = r1 if r1 < R else R
    r1 = r1 if r1 > -R else -R
    if d1 > limit:
        d1 = limit
        r1 = r1 if r1 < 0.0 else 0.0
    elif d1 < -limit:
        d1 = -limit
        r1 = r1 if r1 > 0.0 else 0.0
    S[_S.u_plant, i] = 0.5 * (delta + d1)
    S[_S.u, i] = d1
    S[_S.u_rate, i] = r1
    return not plant


@_inline
def _put_z(S, i, z0, z1, z2, z3, z4):
    S[_S.z, i] = z0
    S[_S.z + 1, i] = z1
    S[_S.z + 2, i] = z2
    S[_S.z + 3, i] = z3
    S[_S.z + 4, i] = z4


@_inline
def update_commands(i, t, record, pool, S, M):
    """The references at time ``t``: the last command slot whose time has come (1e-9 s early, so
    a command at a multiple of ``dt`` is not missed by round-off)."""
    if t >= S[_S.next_cmd, i] - 1e-9:
        j = -1
        for m in range(M):
            if pool[record, _CMD_TIMES + m, i] <= t + 1e-9:
                j += 1
        for ch in range(3):
            S[_S.x_c + ch, i] = pool[record, _CMD_TIMES + M + 3 * j + ch, i]
        S[_S.next_cmd, i] = pool[record, _CMD_TIMES + j + 1, i] if j + 1 < M else np.inf


@_inline
def observation(
    i,
    k,
    at_reset,
    S,
    E,
    nkey,
    noisy,
    delayed,
    tracked0,
    tracked1,
    tracked2,
    rate_scale,
    dS_max,
    inv_limit,
    obs,
):
    """Write environment ``i``'s observation at step ``k`` into ``obs[i]``
    (:mod:`hfv_gym.observation`); returns the absolute measured tracking errors of the three
    channels (those of untracked channels are not used).

    The measurement is the true state ``delay`` steps ago (the episode's; the state at t = 0
    until then) plus Gaussian noise of the episode's standard deviation, drawn from the stream of
    ``(noise key, step)``; the deflection sensor has the same delay and no noise. The rates are
    backward differences of the measurements, zero at the episode's start. An observation of
    HFV-v0's width has no deflection entry.
    """
    h_step = _mix(nkey[i] ^ (np.uint64(k) + _GOLDEN)) if noisy else np.uint64(0)
    source = _S.z
    if delayed:  # keep this step's truth in the ring, read the one `delay` steps back
        slot = _S.history + 4 * (k % _HISTORY)
        for ch in range(3):
            S[slot + ch, i] = S[_S.z + ch, i]
        S[slot + 3, i] = S[_S.u, i]
        back = k - np.int64(E[_E.delay, i])
        source = _S.history + 4 * ((back if back > 0 else 0) % _HISTORY)
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    for ch in range(3):
        x = S[source + ch, i]
        if noisy:
            x = x + _normal(h_step, ch) * E[_E.noise + ch, i]
        xc = S[_S.x_c + ch, i]
        tracked = tracked0 if ch == 0 else (tracked1 if ch == 1 else tracked2)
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
        rate = 0.0 if at_reset else (x - S[_S.x_meas_prev + ch, i]) * rate_scale
        obs[i, _O.alpha_rate + ch] = rate
        S[_S.x_meas_prev + ch, i] = x
        obs[i, _O.tracked_alpha + ch] = tracked
    obs[i, _O.dS] = S[_S.dS, i] / dS_max
    obs[i, _O.elevator_prev] = S[_S.u_cmd, i] * inv_limit
    if obs.shape[1] > _O.elevator:
        measured = S[source + 3, i] if delayed else S[_S.u, i]
        obs[i, _O.elevator] = measured * inv_limit
    return e0, e1, e2


@_inline
def write_info(i, t, S, E, info):
    """The hidden truth of environment ``i`` at time ``t`` into ``info[i]`` (``layouts.INFO``)."""
    info[i, _I.t] = t
    for ch in range(3):
        info[i, _I.state + ch] = S[_S.z + ch, i]
        info[i, _I.disturbance + ch] = E[_E.amplitude + ch, i] * S[_S.z + 3, i]
        info[i, _I.reference + ch] = S[_S.x_c + ch, i]
    info[i, _I.elevator] = S[_S.u, i]
    info[i, _I.elevator_command] = S[_S.u_cmd, i]
    info[i, _I.elevator_rate] = S[_S.u_rate, i]
    info[i, _I.dS] = S[_S.dS, i]
    info[i, _I.inertia] = E[_E.inertia, i]
    info[i, _I.d_mu] = E[_E.d_mu, i]


@_inline
def reward(
    e0,
    e1,
    e2,
    tracked0,
    tracked1,
    tracked2,
    a_applied,
    a_prev,
    sharp,
    wide,
    tracking_scale,
    w_action,
    w_slew,
):
    """The reward of :mod:`hfv_gym.reward` from the absolute tracking errors ``e0..e2`` of the
    tracked channels (``tracked*`` 1.0), the applied and previous actions;
    ``sharp = -1 / E_SHARP``, ``wide = 1 / E_WIDE``, ``tracking_scale = 0.5 / n_tracked``."""
    tracking = 0.0
    if tracked0 > 0.0:
        tracking += _tracking_term(e0, sharp, wide)
    if tracked1 > 0.0:
        tracking += _tracking_term(e1, sharp, wide)
    if tracked2 > 0.0:
        tracking += _tracking_term(e2, sharp, wide)
    slew = a_applied - a_prev
    return tracking * tracking_scale - (w_action * (a_applied * a_applied) + w_slew * (slew * slew))


@_inline
def _tracking_term(e, sharp, wide):
    """``exp(-e / E_SHARP) + max(0, 1 - e / E_WIDE)``: twice one channel's tracking reward."""
    ramp = 1.0 - e * wide
    ramp = ramp if ramp > 0.0 else 0.0  # a select, not a branch: random actions put e on
    return math.exp(e * sharp) + ramp  # both sides of E_WIDE


@_inline
def terminal(i, S, alpha_limit, theta_limit):
    """Loss of control: ``|alpha|`` or ``|theta|`` beyond its limit, or a non-finite state (a
    comparison with NaN is False, so the test is written as "not within")."""
    return not (abs(S[_S.z, i]) <= alpha_limit and abs(S[_S.z + 2, i]) <= theta_limit)


# -- the pass ----------------------------------------------------------------------------------

#: What :func:`advance_envs` does to each environment it visits.
MODE_STEP = 0  # every environment: autoreset, or apply the action and step (not the morph's)
MODE_FINISH = 1  # environments left pending by MODE_STEP, whose z the caller has advanced
MODE_BEGIN = 2  # environments in mask: t = 0 of the episode already in column i of E
MODE_RESTART = 3  # environments in mask: the next episode from the pool (SAME_STEP autoreset)


def _advance_range(mode, lo, hi, a, mask, E, pool, S, K, flags, nkey, cfg, obs, rewards, term,
                   trunc, info):  # fmt: skip
    """One pass over environments ``lo`` .. ``hi - 1`` (``mode``: ``MODE_*``); returns
    ``(pending, done, starving, non_finite)``: steps that overlap the morph (``flags[pending]``;
    only the action is applied; the caller integrates them and calls again with
    ``MODE_FINISH``), episodes that ended, environments that used their last prefetched episode,
    episodes that ended because their state is no longer finite."""
    # The configuration, hoisted out of the loop.
    dt = cfg[_C.dt]
    limit = cfg[_C.limit]
    inv_limit = cfg[_C.inv_limit]
    du = cfg[_C.du]
    alpha_limit = cfg[_C.alpha_limit]
    theta_limit = cfg[_C.theta_limit]
    dS_max = cfg[_C.dS_max]
    max_steps = cfg[_C.max_steps]
    tracking_scale = cfg[_C.tracking_scale]
    tracked0 = cfg[_C.tracked]
    tracked1 = cfg[_C.tracked + 1]
    tracked2 = cfg[_C.tracked + 2]
    noisy = cfg[_C.noisy] > 0.0
    Q = np.int64(cfg[_C.slots])
    same_step = cfg[_C.same_step] > 0.0
    M = np.int64(cfg[_C.commands])
    sharp = cfg[_C.sharp]
    wide = cfg[_C.wide]
    w_action = cfg[_C.w_action]
    w_slew = cfg[_C.w_slew]
    rate_scale = cfg[_C.rate_scale]
    actuated = cfg[_C.actuated] > 0.0
    delayed = cfg[_C.delayed] > 0.0
    substeps = np.int64(cfg[_C.substeps])
    H = E.shape[0]  # the hot fields; the rest is read from the episode's record in the pool
    pending = 0
    done = 0
    starving = 0
    non_finite = 0
    for i in range(lo, hi):
        # -- start an episode, or advance the plant -------------------------------------------
        at_reset = False
        if mode == MODE_FINISH:
            if flags[_F.pending, i] == 0:
                continue
            flags[_F.pending, i] = 0
        elif mode == MODE_BEGIN or mode == MODE_RESTART or flags[_F.autoreset, i]:
            if mode == MODE_BEGIN or mode == MODE_RESTART:
                if not mask[i]:
                    continue
            if mode != MODE_BEGIN:
                flags[_F.autoreset, i] = 0
                e = K[_K.episode, i] + 1
                K[_K.episode, i] = e
                slot = e % Q
                for f in range(H):
                    E[f, i] = pool[slot, f, i]
                if K[_K.built, i] < e + 1:
                    starving += 1
            at_reset = True
        elif (
            servo_transition(i, a[i], S, E, pool, K[_K.episode, i] % Q, K, limit, dt, substeps)
            if actuated
            else transition(i, a[i], S, E, K, limit, du, dt)
        ):
            flags[_F.pending, i] = 1
            pending += 1
            continue
        record = K[_K.episode, i] % Q  # the running episode's slot in the pool
        if at_reset:
            initial(i, record, pool, S, K, nkey, noisy)
            k = 0
        else:
            k = K[_K.step, i] + 1
            K[_K.step, i] = k
        t = k * dt
        update_commands(i, t, record, pool, S, M)
        e0, e1, e2 = observation(i, k, at_reset, S, E, nkey, noisy, delayed, tracked0, tracked1,
                                 tracked2, rate_scale, dS_max, inv_limit, obs)  # fmt: skip
        write_info(i, t, S, E, info)
        if at_reset:
            if mode == MODE_STEP:  # a NEXT_STEP autoreset step
                rewards[i] = 0.0
                term[i] = False
                trunc[i] = False
            continue
        a_applied = S[_S.u_cmd, i] * inv_limit  # the command after the limits
        rewards[i] = reward(e0, e1, e2, tracked0, tracked1, tracked2, a_applied,
                            S[_S.a_prev, i], sharp, wide, tracking_scale, w_action,
                            w_slew)  # fmt: skip
        S[_S.a_prev, i] = a_applied
        terminated = terminal(i, S, alpha_limit, theta_limit)
        truncated = k >= max_steps
        term[i] = terminated
        trunc[i] = truncated
        if terminated or truncated:
            done += 1
            if terminated and not (math.isfinite(S[_S.z, i]) and math.isfinite(S[_S.z + 2, i])):
                non_finite += 1
            if not same_step:
                flags[_F.autoreset, i] = 1
    return pending, done, starving, non_finite


_advance_range_inline = nb.njit(cache=True, inline="always")(_advance_range)


def _advance_envs(mode, a, mask, E, pool, S, K, flags, nkey, cfg, obs, rewards, term, trunc,
                  info, counts):  # fmt: skip
    """:func:`_advance_range` over every environment, in ``len(counts)`` ranges (in parallel in
    the threaded variant); range ``c`` leaves its ``(pending, done, starving, non_finite)`` in
    ``counts[c]``.
    Returns the index + 1 of the first non-finite action (then nothing has changed), else 0."""
    N = S.shape[1]
    if mode == MODE_STEP:
        for i in range(N):
            if not math.isfinite(a[i]):
                return i + 1
    chunks = counts.shape[0]
    size = (N + chunks - 1) // chunks
    for c in nb.prange(chunks):  # a plain range on one thread
        lo = c * size
        hi = min(N, lo + size)
        pending, done, starving, non_finite = _advance_range_inline(
            mode, lo, hi, a, mask, E, pool, S, K, flags, nkey, cfg, obs, rewards, term, trunc, info
        )
        counts[c, 0] = pending
        counts[c, 1] = done
        counts[c, 2] = starving
        counts[c, 3] = non_finite
    return 0


_VARIANT = f"advance_envs_{layouts.fingerprint()}"
#: The pass on one thread, and spread over ``numba.get_num_threads()`` threads in ``chunks``
#: ranges (each environment's update touches only its own record: the results do not depend on
#: the count). The range pass is compiled without numba's reference counting (``_nrt=False``):
#: it allocates nothing, and the counting that the inlined pieces' array arguments would
#: otherwise add (an atomic increment and decrement per array and piece, where the pruning of
#: reference counts cannot pair them across the pieces' branches) cost 1.6-2.4x the pass,
#: measured against the same pass written out without pieces.
advance_envs = compiled(_advance_envs, _VARIANT, error_model="numpy", _nrt=False)
advance_envs_threaded = compiled(
    _advance_envs, f"{_VARIANT}_threaded", error_model="numpy", parallel=True, _nrt=False
)
