"""Compiled hot paths (numba): the vector environment's step and the batched matrix exponential.

Optional: ``hfv_gym`` imports this module only when numba is installed (the ``fast`` extra) and
``HFV_GYM_BACKEND`` is not ``numpy`` (:mod:`hfv_gym.backend`); the numpy code it replaces stays
the reference and the fallback. The step kernel is one loop over environments doing, in one
pass over memory, what the numpy path does in some forty passes over arrays of N: the same
arithmetic in the same order, IEEE double without fast-math, so both paths agree to round-off
(``tests/test_compiled.py``).

Arrays are indexed ``[row, env]`` as in :mod:`hfv_gym.vector_env` but stored env-major (the
vector environment hands in transposed views), so one environment's record is contiguous:

- ``pool`` ``(Q, F, N)``: whole episode records (the rows of ``vector_env.EpisodeTable``),
  episode ``e`` of environment ``i`` in slot ``e % Q``: the running one and those prefetched
  after it. ``E`` ``(H, N)``: a copy of the running episodes' first ``H = EpisodeTable.HOT``
  rows, the fields every step reads (the map, updated once the morph settles), so a step
  streams only those; the rest (initial state, commands) is read from the pool.
- ``S`` ``(N_S, N)`` float state, rows ``S_*`` below; ``K`` ``(N_K, N)`` int64 counters, rows
  ``K_*``; ``flags`` ``(2, N)`` uint8; ``nkey`` ``(N,)`` uint64 measurement-noise keys.
- ``cfg``: the configuration as floats (``CFG_*``); ``lay``: the table's row offsets (``LAY_*``),
  passed in rather than read as globals so a cached compilation never sees a stale layout.
"""

from __future__ import annotations

import math
import types

import numba as nb
import numpy as np

# State rows (S) and counter rows (K).
S_Z, S_U, S_A_PREV, S_XM_PREV, S_XC, S_DS, S_NEXT_CMD = 0, 5, 6, 7, 10, 13, 14
N_S = 15
K_STEP, K_EPISODE, K_BUILT, K_KEY = 0, 1, 2, 3
N_K = 4
F_AUTORESET, F_PENDING = 0, 1

# Configuration entries (cfg).
CFG_DT, CFG_LIMIT, CFG_DU, CFG_ALPHA_LIMIT, CFG_THETA_LIMIT, CFG_DS_MAX = 0, 1, 2, 3, 4, 5
CFG_MAX_STEPS, CFG_N_TRACKED, CFG_TRACKED = 6, 7, 8  # CFG_TRACKED: three entries
CFG_NOISY, CFG_Q, CFG_SAME_STEP, CFG_M = 11, 12, 13, 14
CFG_E_SHARP, CFG_E_WIDE, CFG_W_ACTION, CFG_W_SLEW = 15, 16, 17, 18
N_CFG = 19

# Table layout entries (lay).
(LAY_PHI, LAY_Z0, LAY_MORPH_START, LAY_MORPH_END, LAY_DS0, LAY_AMP, LAY_INERTIA, LAY_D_MU,
 LAY_NOISE, LAY_CMD_T, LAY_CMD_V) = range(11)  # fmt: skip

# Info columns (info buffer (N, N_INFO)).
I_T, I_STATE, I_ELEVATOR, I_DS, I_DISTURBANCE, I_REFERENCE, I_INERTIA, I_D_MU = (
    0, 1, 4, 5, 6, 9, 12, 13)  # fmt: skip
N_INFO = 14

RAD_TO_DEG = 180.0 / math.pi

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


# -- matrix exponential ------------------------------------------------------------------------


@nb.njit(cache=True, inline="always")
def _matmul6(X, Y, out, structured):
    """``out = X @ Y`` for 6x6 ``X``, ``Y``. ``structured``: both have the zero pattern of the
    augmented matrix of :mod:`hfv_gym.integration` (rows 3-4 nonzero only in columns 3-4, row 5
    only in column 5), which products keep; the products of those zeros are skipped (they add
    only signed zeros), 78 multiplications instead of 216."""
    if not structured:
        for i in range(6):
            for j in range(6):
                s = X[i, 0] * Y[0, j]
                for k in range(1, 6):
                    s += X[i, k] * Y[k, j]
                out[i, j] = s
        return
    for i in range(3):
        for j in range(3):
            out[i, j] = X[i, 0] * Y[0, j] + X[i, 1] * Y[1, j] + X[i, 2] * Y[2, j]
        for j in range(3, 5):
            out[i, j] = (
                X[i, 0] * Y[0, j] + X[i, 1] * Y[1, j] + X[i, 2] * Y[2, j]
                + X[i, 3] * Y[3, j] + X[i, 4] * Y[4, j]
            )  # fmt: skip
        out[i, 5] = X[i, 0] * Y[0, 5] + X[i, 1] * Y[1, 5] + X[i, 2] * Y[2, 5] + X[i, 5] * Y[5, 5]
    for i in range(3, 5):
        for j in range(3, 5):
            out[i, j] = X[i, 3] * Y[3, j] + X[i, 4] * Y[4, j]
        for j in (0, 1, 2, 5):
            out[i, j] = 0.0  # the structural zeros, so a reused out holds nothing stale
    for j in range(5):
        out[5, j] = 0.0
    out[5, 5] = X[5, 5] * Y[5, 5]


@nb.njit(cache=True, inline="always")
def _pow2_exponent(x):
    """``e`` with ``2**(e-1) <= x < 2**e`` for ``x > 0`` (``math.frexp``, no logarithm)."""
    return math.frexp(x)[1]


@nb.njit(cache=True, inline="always")
def _has_augmented_structure(M):
    for i in range(3, 6):
        for j in range(6):
            if M[i, j] != 0.0 and not (i < 5 and 3 <= j <= 4):
                return False
    return True


@nb.njit(cache=True, inline="always")
def _expm_scratch():
    """Work arrays of :func:`_expm6`: X, X2, X3, X4, P, T (6x6), the balancing d and 1 / d."""
    return (np.zeros((6, 6)), np.zeros((6, 6)), np.zeros((6, 6)), np.zeros((6, 6)),
            np.zeros((6, 6)), np.zeros((6, 6)), np.empty(6), np.empty(6))  # fmt: skip


@nb.njit(cache=True, inline="always")
def _balance_structured(M, d):
    """``d``: powers of two balancing ``M`` of the augmented matrix's zero pattern. The held
    input's column (its row is zero) shrunk alone; then q and theta together against the rest
    (alpha' = q, q' = M_alpha alpha: the plant's scales differ there)."""
    for i in range(6):
        d[i] = 1.0
    col = abs(M[0, 5]) + abs(M[1, 5]) + abs(M[2, 5])
    if col > _LONE_NORM:
        d[5] = math.ldexp(1.0, -_pow2_exponent(col / _LONE_NORM))
    r = abs(M[1, 0]) + abs(M[1, 3]) + abs(M[1, 4]) + abs(M[1, 5]) * d[5]
    col = abs(M[0, 1])
    if r > 0.0 and col > 0.0:
        d[1] = d[2] = math.ldexp(1.0, _pow2_exponent(r / col) // 2)


@nb.njit(cache=True, inline="always")
def _balance_general(M, d):
    """``d``: two sweeps of the Parlett-Reinsch iteration in powers of two; a row or column
    whose partner is zero is shrunk alone."""
    for i in range(6):
        d[i] = 1.0
    for _sweep in range(2):
        for i in range(6):
            r = 0.0
            col = 0.0
            for j in range(6):
                if j != i:
                    r += abs(M[i, j]) * d[j]
                    col += abs(M[j, i]) / d[j]
            r /= d[i]
            col *= d[i]
            if r > 0.0 and col > 0.0:
                d[i] = math.ldexp(d[i], _pow2_exponent(r / col) // 2)
            elif col > _LONE_NORM:
                d[i] = math.ldexp(d[i], -_pow2_exponent(col / _LONE_NORM))
            elif r > _LONE_NORM:
                d[i] = math.ldexp(d[i], _pow2_exponent(r / _LONE_NORM))


@nb.njit(cache=True, inline="always")
def _balanced_and_scaled(M, X, d, inv_d):
    """``X = 2**-s D^-1 M D`` with ``D = diag(d)`` and the least ``s >= 0`` that brings its 1-norm
    to <= 1/4; returns ``s`` (the squarings), leaves ``1 / d`` in ``inv_d``."""
    # d holds powers of two: d[j] / d[i] == d[j] * (1 / d[i]) exactly, without 72 divisions.
    for i in range(6):
        inv_d[i] = 1.0 / d[i]
    norm = 0.0
    for j in range(6):
        s = 0.0
        for i in range(6):
            X[i, j] = M[i, j] * (d[j] * inv_d[i])
            s += abs(X[i, j])
        norm = max(norm, s)
    squarings = 0
    if norm > 0.25:
        squarings = _pow2_exponent(norm / 0.25)
        for i in range(6):
            for j in range(6):
                X[i, j] = math.ldexp(X[i, j], -squarings)
    return squarings


@nb.njit(cache=True, inline="always")
def _expm6(M, out, rows, X, X2, X3, X4, P, T, d, inv_d):
    """``out[:rows] = expm(M)[:rows]`` for one 6x6 ``M``: the algorithm of
    :func:`hfv_gym.integration.expm_batched` (degree-12 Taylor, Paterson-Stockmeyer, scaling to
    a 1-norm <= 1/4, squaring), with two additions. ``M`` is first balanced by a diagonal
    similarity ``D^-1 M D`` of powers of two (exact in floating point), which for the plant's
    maps brings the 1-norm from ~4 (the elevator column) to ~0.2 and so saves about four
    squarings; and a matrix with the augmented matrix's zero pattern is multiplied without its
    structural zeros. Both depend on ``M`` alone. The other arguments are work arrays.
    """
    c = _TAYLOR
    structured = _has_augmented_structure(M)
    if structured:
        _balance_structured(M, d)
    else:
        _balance_general(M, d)
    squarings = _balanced_and_scaled(M, X, d, inv_d)
    _matmul6(X, X, X2, structured)
    _matmul6(X2, X, X3, structured)
    _matmul6(X2, X2, X4, structured)
    for i in range(6):
        for j in range(6):
            P[i, j] = c[9] * X[i, j] + c[10] * X2[i, j] + c[11] * X3[i, j] + c[12] * X4[i, j]
        P[i, i] += c[8]
    _matmul6(X4, P, T, structured)
    for i in range(6):
        for j in range(6):
            P[i, j] = c[5] * X[i, j] + c[6] * X2[i, j] + c[7] * X3[i, j] + T[i, j]
        P[i, i] += c[4]
    _matmul6(X4, P, T, structured)
    for i in range(6):
        for j in range(6):
            T[i, j] = c[1] * X[i, j] + c[2] * X2[i, j] + c[3] * X3[i, j] + T[i, j]
        T[i, i] += c[0]
    for _ in range(squarings):
        _matmul6(T, T, P, structured)
        for i in range(6):
            for j in range(6):
                T[i, j] = P[i, j]
    for i in range(rows):
        for j in range(6):
            out[i, j] = T[i, j] * (d[i] * inv_d[j])


@nb.njit(cache=True)
def expm6_stack(Ms, out):
    """``out[b] = expm(Ms[b])`` for a stack of 6x6 matrices ``(n_b, 6, 6)`` (:func:`_expm6`)."""
    X, X2, X3, X4, P, T, d, inv_d = _expm_scratch()
    for b in range(Ms.shape[0]):
        _expm6(Ms[b], out[b], 6, X, X2, X3, X4, P, T, d, inv_d)


#: Maps per iteration of the parallel loop (numba hoists the work arrays: one set per thread).
ZOH_CHUNK = 64
#: Maps computed side by side: the work arrays are ``(6, 6, ZOH_LANES)``, so every entry of a
#: product is one loop over the lanes, which the compiler turns into vector instructions.
ZOH_LANES = 16


@nb.njit(cache=True, inline="always")
def _matmul6_lanes(X, Y, out, lanes):
    """``out[:, :, l] = X[:, :, l] @ Y[:, :, l]`` for ``l < lanes``: :func:`_matmul6`'s
    structured product (same terms, same order), lane by lane."""
    for i in range(3):
        for j in range(3):
            for l in range(lanes):
                out[i, j, l] = X[i, 0, l] * Y[0, j, l] + X[i, 1, l] * Y[1, j, l] + X[i, 2, l] * Y[2, j, l]
        for j in range(3, 5):
            for l in range(lanes):
                out[i, j, l] = (
                    X[i, 0, l] * Y[0, j, l] + X[i, 1, l] * Y[1, j, l] + X[i, 2, l] * Y[2, j, l]
                    + X[i, 3, l] * Y[3, j, l] + X[i, 4, l] * Y[4, j, l]
                )  # fmt: skip
        for l in range(lanes):
            out[i, 5, l] = (
                X[i, 0, l] * Y[0, 5, l] + X[i, 1, l] * Y[1, 5, l] + X[i, 2, l] * Y[2, 5, l]
                + X[i, 5, l] * Y[5, 5, l]
            )  # fmt: skip
    for i in range(3, 5):
        for j in range(3, 5):
            for l in range(lanes):
                out[i, j, l] = X[i, 3, l] * Y[3, j, l] + X[i, 4, l] * Y[4, j, l]
    for l in range(lanes):
        out[5, 5, l] = X[5, 5, l] * Y[5, 5, l]


@nb.njit(cache=True, inline="always")
def _taylor_terms_lanes(out, X, X2, X3, Y, a, b, c, w, diagonal, lanes):
    """``out = a X + b X2 + c X3 + w Y + diagonal I`` lane by lane, summed in that order (``w``
    = 1 leaves ``Y`` exact; ``out`` may be ``Y``): one Paterson-Stockmeyer step of
    :func:`_expm6`."""
    for i in range(6):
        for j in range(6):
            for l in range(lanes):
                out[i, j, l] = a * X[i, j, l] + b * X2[i, j, l] + c * X3[i, j, l] + w * Y[i, j, l]
        for l in range(lanes):
            out[i, i, l] += diagonal


@nb.njit(cache=True, inline="always")
def _zoh_lanes(A, B, amplitude, omega, dt, out, first, lanes, W, d, inv_d, squarings):
    """``out[first + l] = zoh_transition(...)[first + l]`` for ``l < lanes``: :func:`_expm6` on
    the augmented matrix times ``dt``, lane-wise. Each lane is balanced, scaled and squared as
    :func:`_expm6` does it alone (a lane that needs fewer squarings than another keeps its
    value), with the same operations in the same order: the same bits. ``W`` ``(8, 6, 6,
    ZOH_LANES)`` holds M, X, X2, X3, X4, P, T and a squaring's product; structural zeros are
    never written, so ``W`` must start zeroed."""
    c = _TAYLOR
    M, X, X2, X3, X4, P, T, T2 = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[7]
    most = 0
    for l in range(lanes):  # the augmented matrix, its balancing and scaling, lane by lane
        b = first + l
        for i in range(3):
            for j in range(3):
                M[i, j, l] = A[b, i, j] * dt
            M[i, 3, l] = amplitude[b, i] * dt
            M[i, 5, l] = B[b, i, 0] * dt
        M[3, 4, l] = omega[b] * dt
        M[4, 3, l] = -omega[b] * dt
        _balance_structured(M[:, :, l], d[:, l])
        k = _balanced_and_scaled(M[:, :, l], X[:, :, l], d[:, l], inv_d[:, l])
        squarings[l] = k
        most = max(most, k)
    # Degree-12 Taylor by Paterson-Stockmeyer, as in _expm6, every lane at once.
    _matmul6_lanes(X, X, X2, lanes)
    _matmul6_lanes(X2, X, X3, lanes)
    _matmul6_lanes(X2, X2, X4, lanes)
    _taylor_terms_lanes(P, X, X2, X3, X4, c[9], c[10], c[11], c[12], c[8], lanes)
    _matmul6_lanes(X4, P, T, lanes)
    _taylor_terms_lanes(P, X, X2, X3, T, c[5], c[6], c[7], 1.0, c[4], lanes)
    _matmul6_lanes(X4, P, T, lanes)
    _taylor_terms_lanes(T, X, X2, X3, T, c[1], c[2], c[3], 1.0, c[0], lanes)
    for s in range(most):
        _matmul6_lanes(T, T, T2, lanes)
        for i in range(6):
            for j in range(6):
                for l in range(lanes):
                    T[i, j, l] = T2[i, j, l] if s < squarings[l] else T[i, j, l]
    for l in range(lanes):
        for i in range(5):
            for j in range(6):
                out[first + l, i, j] = T[i, j, l] * (d[i, l] * inv_d[j, l])


def _zoh_maps(A, B, amplitude, omega, dt, out):
    """``out[b] = zoh_transition(...)[b]`` (``(n, 5, 6)``, any strides) from ``A`` ``(n, 3, 3)``,
    ``B`` ``(n, 3, 1)``, ``amplitude`` ``(n, 3)``, ``omega`` ``(n,)``: the augmented matrix of
    :func:`hfv_gym.integration.augmented_matrix` times ``dt`` and its exponential
    (:func:`_zoh_lanes`), written straight into ``out`` (rows of the episode table)."""
    n = A.shape[0]
    for chunk in nb.prange((n + ZOH_CHUNK - 1) // ZOH_CHUNK):  # a plain range on one thread
        W = np.zeros((8, 6, 6, ZOH_LANES))
        d = np.empty((6, ZOH_LANES))
        inv_d = np.empty((6, ZOH_LANES))
        squarings = np.empty(ZOH_LANES, dtype=np.int64)
        stop = min(n, (chunk + 1) * ZOH_CHUNK)
        for first in range(chunk * ZOH_CHUNK, stop, ZOH_LANES):
            lanes = min(ZOH_LANES, stop - first)
            _zoh_lanes(A, B, amplitude, omega, dt, out, first, lanes, W, d, inv_d, squarings)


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


def _compiled(func, name: str, **options):
    """``func`` compiled under its own ``name`` (numba caches by name: one entry per variant)."""
    f = types.FunctionType(func.__code__, func.__globals__, name)
    f.__qualname__ = name
    f.__doc__ = func.__doc__
    return nb.njit(cache=True, **options)(f)


class _Batched:
    """A batch loop compiled twice, serial and parallel; calling it picks the parallel one for
    ``threads > 1`` when each thread gets at least ``per_thread`` items (the loop's iterations
    depend on their own items alone: both give the same results)."""

    def __init__(self, func, name: str, per_thread: int):
        self.serial = _compiled(func, f"{name}_serial")
        self.parallel = _compiled(func, f"{name}_parallel", parallel=True)
        self.per_thread = per_thread

    def __call__(self, n: int, threads: int, *args) -> None:
        if threads > 1 and n >= self.per_thread * threads:
            use_threads(threads)
            self.parallel(*args)
        else:
            self.serial(*args)


def use_threads(threads: int) -> None:
    """Set numba's thread count (per calling thread, shared with any other numba code) to
    ``threads``, capped at ``NUMBA_NUM_THREADS``; read first, since reading costs a quarter of
    setting."""
    threads = min(threads, nb.config.NUMBA_NUM_THREADS)
    if nb.get_num_threads() != threads:
        nb.set_num_threads(threads)


_zoh_batch = _Batched(_zoh_maps, "zoh_maps", per_thread=2 * ZOH_CHUNK)
_uniforms_batch = _Batched(_uniforms, "uniforms", per_thread=512)
_store_batch = _Batched(_store_columns, "store_columns", per_thread=128)


def zoh_maps(A, B, amplitude, omega, dt: float, out, threads: int = 1) -> None:
    """:func:`_zoh_maps` on ``threads`` threads (one unless asked; the same bits either way).
    Arrays as there: float64, ``A``, ``B``, ``amplitude``, ``omega`` C-contiguous."""
    _zoh_batch(A.shape[0], threads, A, B, amplitude, omega, dt, out)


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


# -- the vector environment's step -------------------------------------------------------------

#: What :func:`advance_envs` does to each environment it visits.
MODE_STEP = 0  # every environment: autoreset, or apply the action and step (not the morph's)
MODE_FINISH = 1  # environments left pending by MODE_STEP, whose z the caller has advanced
MODE_BEGIN = 2  # environments in mask: t = 0 of the episode already in column i of E
MODE_RESTART = 3  # environments in mask: the next episode from the pool (SAME_STEP autoreset)


def _advance_envs(mode, a, mask, E, pool, S, K, flags, nkey, cfg, lay, obs, reward, term, trunc,
                 info):  # fmt: skip
    """One pass over the environments (``mode``: ``MODE_*``); returns ``(bad, pending, done,
    starving)``.

    The loop body is written out in full, without helper calls: numba reference-counts the
    arrays it hands to a helper on every call, which cost five times the arithmetic here.
    ``bad``: index + 1 of the first non-finite action (nothing changed then), else 0.
    ``pending``: steps that overlap the morph (``flags[F_PENDING]``; only the action is applied;
    the caller integrates them and calls again with ``MODE_FINISH``). ``done``: episodes that
    ended. ``starving``: environments that used their last prefetched episode.
    """
    N = S.shape[1]
    if mode == MODE_STEP:
        for i in range(N):
            if not math.isfinite(a[i]):
                return i + 1, 0, 0, 0
    # Configuration and layout, hoisted; the reciprocals are those the numpy path multiplies by.
    dt = cfg[CFG_DT]
    limit = cfg[CFG_LIMIT]
    inv_limit = 1.0 / limit
    du = cfg[CFG_DU]
    alpha_limit = cfg[CFG_ALPHA_LIMIT]
    theta_limit = cfg[CFG_THETA_LIMIT]
    dS_max = cfg[CFG_DS_MAX]
    max_steps = cfg[CFG_MAX_STEPS]
    tracking_scale = 0.5 / cfg[CFG_N_TRACKED]
    tracked0 = cfg[CFG_TRACKED]
    tracked1 = cfg[CFG_TRACKED + 1]
    tracked2 = cfg[CFG_TRACKED + 2]
    noisy = cfg[CFG_NOISY] > 0.0
    Q = np.int64(cfg[CFG_Q])
    same_step = cfg[CFG_SAME_STEP] > 0.0
    M = np.int64(cfg[CFG_M])
    sharp = -1.0 / cfg[CFG_E_SHARP]
    wide = 1.0 / cfg[CFG_E_WIDE]
    w_action = cfg[CFG_W_ACTION]
    w_slew = cfg[CFG_W_SLEW]
    rate_scale = RAD_TO_DEG / dt
    phi = lay[LAY_PHI]
    z0_row = lay[LAY_Z0]
    morph_start_row = lay[LAY_MORPH_START]
    morph_end_row = lay[LAY_MORPH_END]
    ds0_row = lay[LAY_DS0]
    amp_row = lay[LAY_AMP]
    inertia_row = lay[LAY_INERTIA]
    d_mu_row = lay[LAY_D_MU]
    noise_row = lay[LAY_NOISE]
    cmd_t_row = lay[LAY_CMD_T]
    cmd_v_row = lay[LAY_CMD_V]
    H = E.shape[0]  # the hot fields; the rest is read from the episode's record in the pool
    pending = 0
    done = 0
    starving = 0
    for i in nb.prange(N):  # a plain range on one thread
        # -- start an episode, or advance the plant -------------------------------------------
        at_reset = False
        if mode == MODE_FINISH:
            if flags[F_PENDING, i] == 0:
                continue
            flags[F_PENDING, i] = 0
        elif mode == MODE_BEGIN or mode == MODE_RESTART or flags[F_AUTORESET, i]:
            if mode == MODE_BEGIN or mode == MODE_RESTART:
                if not mask[i]:
                    continue
            if mode != MODE_BEGIN:
                flags[F_AUTORESET, i] = 0
                e = K[K_EPISODE, i] + 1
                K[K_EPISODE, i] = e
                slot = e % Q
                for f in range(H):
                    E[f, i] = pool[slot, f, i]
                if K[K_BUILT, i] < e + 1:
                    starving += 1
            at_reset = True
        else:
            # Clips written as selects: a policy's actions sit on the bounds unpredictably.
            u = np.float64(a[i])
            u = u if u > -1.0 else -1.0
            u = (u if u < 1.0 else 1.0) * limit
            if du >= 0.0:
                lo = S[S_U, i] - du
                hi = S[S_U, i] + du
                u = u if u > lo else lo
                u = u if u < hi else hi
            S[S_U, i] = u
            t0 = K[K_STEP, i] * dt
            if t0 + dt > E[morph_start_row, i] and t0 < E[morph_end_row, i]:
                flags[F_PENDING, i] = 1
                pending += 1
                continue
            # Exact zero-order-hold step z <- Phi [z; u], summed in the order of advance_one.
            # The exosystem rows of Phi are [0 0 0 c s 0] and [0 0 0 -s c 0] exactly (M is block
            # triangular): their zero products add only signed zeros, so they are left out.
            z0 = S[S_Z, i]
            z1 = S[S_Z + 1, i]
            z2 = S[S_Z + 2, i]
            z3 = S[S_Z + 3, i]
            z4 = S[S_Z + 4, i]
            for r in range(3):
                p = phi + 6 * r
                S[S_Z + r, i] = (
                    E[p, i] * z0 + E[p + 1, i] * z1 + E[p + 2, i] * z2 + E[p + 3, i] * z3
                    + E[p + 4, i] * z4 + E[p + 5, i] * u
                )  # fmt: skip
            S[S_Z + 3, i] = E[phi + 21, i] * z3 + E[phi + 22, i] * z4
            S[S_Z + 4, i] = E[phi + 27, i] * z3 + E[phi + 28, i] * z4
        record = K[K_EPISODE, i] % Q  # the running episode's slot in the pool
        if at_reset:  # the state of HFVVectorEnv._reset_envs
            for r in range(5):
                S[S_Z + r, i] = pool[record, z0_row + r, i]
            S[S_DS, i] = pool[record, ds0_row, i]
            S[S_U, i] = 0.0
            S[S_A_PREV, i] = 0.0
            for ch in range(3):
                S[S_XC + ch, i] = 0.0
            S[S_NEXT_CMD, i] = pool[record, cmd_t_row, i]
            k = 0
            if noisy:
                nkey[i] = noise_key(K[K_KEY, i], K[K_EPISODE, i])
        else:
            k = K[K_STEP, i] + 1
        K[K_STEP, i] = k
        t = k * dt
        # -- commands (HFVVectorEnv._update_commands) -------------------------------------------
        if t >= S[S_NEXT_CMD, i] - 1e-9:
            j = -1
            for m in range(M):
                if pool[record, cmd_t_row + m, i] <= t + 1e-9:
                    j += 1
            for ch in range(3):
                S[S_XC + ch, i] = pool[record, cmd_v_row + 3 * j + ch, i]
            S[S_NEXT_CMD, i] = pool[record, cmd_t_row + j + 1, i] if j + 1 < M else np.inf
        # -- measurement, observation, info (HFVVectorEnv._observe, _info) --------------------
        h_step = _mix(nkey[i] ^ (np.uint64(k) + _GOLDEN)) if noisy else np.uint64(0)
        tracking = 0.0
        for ch in range(3):
            x = S[S_Z + ch, i]
            if noisy:
                x = x + _normal(h_step, ch) * E[noise_row + ch, i]
            xc = S[S_XC + ch, i]
            tracked = tracked0 if ch == 0 else (tracked1 if ch == 1 else tracked2)
            obs[i, ch] = x * RAD_TO_DEG
            obs[i, 3 + ch] = xc * RAD_TO_DEG
            if tracked > 0.0:
                err = x - xc
                obs[i, 6 + ch] = err * RAD_TO_DEG
                err = abs(err)
                ramp = 1.0 - err * wide
                ramp = ramp if ramp > 0.0 else 0.0  # a select, not a branch: random actions
                tracking += math.exp(err * sharp) + ramp  # put err on both sides of E_WIDE
            else:
                obs[i, 6 + ch] = 0.0
            obs[i, 9 + ch] = 0.0 if at_reset else (x - S[S_XM_PREV + ch, i]) * rate_scale
            S[S_XM_PREV + ch, i] = x
            obs[i, 14 + ch] = tracked
        u = S[S_U, i]
        obs[i, 12] = S[S_DS, i] / dS_max
        obs[i, 13] = u * inv_limit
        info[i, I_T] = t
        for ch in range(3):
            info[i, I_STATE + ch] = S[S_Z + ch, i]
            info[i, I_DISTURBANCE + ch] = E[amp_row + ch, i] * S[S_Z + 3, i]
            info[i, I_REFERENCE + ch] = S[S_XC + ch, i]
        info[i, I_ELEVATOR] = u
        info[i, I_DS] = S[S_DS, i]
        info[i, I_INERTIA] = E[inertia_row, i]
        info[i, I_D_MU] = E[d_mu_row, i]
        # -- reward, termination (HFVVectorEnv.step) -------------------------------------------
        if at_reset:
            if mode == MODE_STEP:  # a NEXT_STEP autoreset step
                reward[i] = 0.0
                term[i] = False
                trunc[i] = False
            continue
        a_applied = u * inv_limit
        slew = a_applied - S[S_A_PREV, i]
        reward[i] = tracking * tracking_scale - (
            w_action * (a_applied * a_applied) + w_slew * (slew * slew)
        )
        S[S_A_PREV, i] = a_applied
        terminated = abs(S[S_Z, i]) > alpha_limit or abs(S[S_Z + 2, i]) > theta_limit
        truncated = k >= max_steps
        term[i] = terminated
        trunc[i] = truncated
        if terminated or truncated:
            done += 1
            if not same_step:
                flags[F_AUTORESET, i] = 1
    return 0, pending, done, starving


#: The pass on one thread, and spread over ``numba.get_num_threads()`` threads (each
#: environment's update touches only its own record: the results do not depend on the count).
advance_envs = _compiled(_advance_envs, "advance_envs", error_model="numpy")
advance_envs_threaded = _compiled(
    _advance_envs, "advance_envs_threaded", error_model="numpy", parallel=True
)
