"""The compiled matrix exponential of the one-step maps (numba).

:func:`zoh_maps` computes the exact zero-order-hold maps of :mod:`hfv_gym.integration` for a
batch of episodes, ``ZOH_LANES`` at a time; :func:`expm6_stack` is the same algorithm for any
stack of 6x6 matrices (the morph's Magnus substeps). Both are bit-identical to each other
(``tests/test_expm.py``) and agree with ``scipy.linalg.expm`` to round-off. This module is
self-contained on purpose: numba's on-disk cache tracks the file a function is defined in, not
the files of the functions it inlines.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from llvmlite import ir
from numba.extending import intrinsic

from hfv_gym.numba_tools import Batched

_LONE_NORM = 1.0 / 16.0  # target norm of a row or column whose partner is zero
_TAYLOR = np.array([1.0 / math.factorial(k) for k in range(13)])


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


@intrinsic
def _float_bits(typingctx, x):
    """The IEEE-754 bits of a float64 as an int64 (a bit cast, no conversion)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return nb.int64(nb.float64), codegen


@intrinsic
def _bits_float(typingctx, b):
    """The float64 whose IEEE-754 bits are the int64 ``b``."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return nb.float64(nb.int64), codegen


# The balancing and the scaling take about 40 exponents and powers of two per matrix; from the
# bits they cost a cycle, where math.frexp and math.ldexp are library calls of 8-13 ns, which
# made the balancing most of a small exponential's time.


@nb.njit(cache=True, inline="always")
def _pow2_exponent(x):
    """``e`` with ``2**(e-1) <= |x| < 2**e`` (``math.frexp(x)[1]``, read from the bits of a
    normal ``x``; the library for zero, subnormals, infinities and NaN)."""
    biased = (_float_bits(x) >> 52) & 0x7FF
    if 0 < biased < 0x7FF:
        return biased - 1022
    return math.frexp(x)[1]


@nb.njit(cache=True, inline="always")
def _times_pow2(x, k):
    """``math.ldexp(x, k)``: the product by the power of two built from its bits, correctly
    rounded as ldexp is (the library where ``2**k`` is not a normal number)."""
    if -1022 <= k <= 1023:
        return x * _bits_float((k + 1023) << 52)
    return math.ldexp(x, k)


@nb.njit(cache=True, inline="always")
def _has_augmented_structure(M):
    for i in range(3, 6):
        for j in range(6):
            if M[i, j] != 0.0 and not (i < 5 and 3 <= j <= 4):
                return False
    return True


@nb.njit(cache=True, inline="always")
def _expm_scratch():
    """Work arrays of :func:`_expm6`: X, X2, X3, X4, P, T (6x6), the balancing d and 1 / d,
    and the one-lane work space of the balancing and the scaling."""
    return (np.zeros((6, 6)), np.zeros((6, 6)), np.zeros((6, 6)), np.zeros((6, 6)),
            np.zeros((6, 6)), np.zeros((6, 6)), np.empty(6), np.empty(6), np.empty((3, 1)),
            np.empty(1, dtype=np.int64))  # fmt: skip


@nb.njit(cache=True, inline="always")
def _balance_structured(M, d):
    """``d``: powers of two balancing ``M`` of the augmented matrix's zero pattern. The held
    input's column (its row is zero) shrunk alone; then q and theta together against the rest
    (alpha' = q, q' = M_alpha alpha: the plant's scales differ there)."""
    for i in range(6):
        d[i] = 1.0
    col = abs(M[0, 5]) + abs(M[1, 5]) + abs(M[2, 5])
    if col > _LONE_NORM:
        d[5] = _times_pow2(1.0, -_pow2_exponent(col / _LONE_NORM))
    r = abs(M[1, 0]) + abs(M[1, 3]) + abs(M[1, 4]) + abs(M[1, 5]) * d[5]
    col = abs(M[0, 1])
    if r > 0.0 and col > 0.0:
        d[1] = d[2] = _times_pow2(1.0, _pow2_exponent(r / col) // 2)


@nb.njit(cache=True, inline="always")
def _balancing_step(r, col):
    """The Parlett-Reinsch exponent for a row of off-diagonal sum ``r`` and a column of sum
    ``col``; a row or column whose partner is zero is shrunk alone; 0 leaves it."""
    if r > 0.0 and col > 0.0:
        return _pow2_exponent(r / col) // 2
    if col > _LONE_NORM:
        return -_pow2_exponent(col / _LONE_NORM)
    if r > _LONE_NORM:
        return _pow2_exponent(r / _LONE_NORM)
    return 0


@nb.njit(cache=True, inline="always")
def _balance_general_lanes(M, d, inv_d, acc, lanes):
    """``d[:, l]``: two sweeps of the Parlett-Reinsch iteration in powers of two for ``M[:, :,
    l]``, ``l < lanes``. ``inv_d`` holds ``1 / d`` as it goes: ``d`` holds powers of two, so
    multiplying by it divides exactly, without 144 divisions. The sums run over the lanes in the
    innermost loop, which the compiler vectorizes; ``acc`` ``(3, lanes)`` is work space."""
    r, col = acc[0], acc[1]
    for i in range(6):
        for l in range(lanes):
            d[i, l] = 1.0
            inv_d[i, l] = 1.0
    for _sweep in range(2):
        for i in range(6):
            for l in range(lanes):
                r[l] = 0.0
                col[l] = 0.0
            for j in range(6):
                if j != i:
                    for l in range(lanes):
                        r[l] += abs(M[i, j, l]) * d[j, l]
                        col[l] += abs(M[j, i, l]) * inv_d[j, l]
            for l in range(lanes):
                k = _balancing_step(r[l] * inv_d[i, l], col[l] * d[i, l])
                d[i, l] = _times_pow2(d[i, l], k)
                inv_d[i, l] = _times_pow2(inv_d[i, l], -k)


@nb.njit(cache=True, inline="always")
def _balanced_and_scaled_lanes(M, X, d, inv_d, squarings, acc, lanes):
    """``X[:, :, l] = 2**-s D^-1 M[:, :, l] D`` with ``D = diag(d[:, l])`` and the least ``s >=
    0`` that brings its 1-norm to <= 1/4, in ``squarings[l]``; returns the largest ``s``, leaves
    ``1 / d`` in ``inv_d``. ``acc`` ``(3, lanes)`` is work space."""
    norm, column, scale = acc[0], acc[1], acc[2]
    # d holds powers of two: d[j] / d[i] == d[j] * (1 / d[i]) exactly, without 72 divisions.
    for i in range(6):
        for l in range(lanes):
            inv_d[i, l] = 1.0 / d[i, l]
    for l in range(lanes):
        norm[l] = 0.0
    for j in range(6):
        for l in range(lanes):
            column[l] = 0.0
        for i in range(6):
            for l in range(lanes):
                X[i, j, l] = M[i, j, l] * (d[j, l] * inv_d[i, l])
                column[l] += abs(X[i, j, l])
        for l in range(lanes):
            norm[l] = max(norm[l], column[l])
    most = 0
    for l in range(lanes):
        s = _pow2_exponent(norm[l] / 0.25) if norm[l] > 0.25 else 0
        squarings[l] = s
        scale[l] = _times_pow2(1.0, -s)  # a power of two: the product is ldexp's, bit for bit
        most = max(most, s)
    if most > 0:
        for i in range(6):
            for j in range(6):
                for l in range(lanes):
                    X[i, j, l] *= scale[l]
    return most


@nb.njit(cache=True, inline="always")
def _expm6(M, out, rows, X, X2, X3, X4, P, T, d, inv_d, acc, squarings):
    """``out[:rows] = expm(M)[:rows]`` for one 6x6 ``M``: the algorithm of
    :func:`hfv_gym.integration.expm_batched` (degree-12 Taylor, Paterson-Stockmeyer, scaling to
    a 1-norm <= 1/4, squaring), with two additions. ``M`` is first balanced by a diagonal
    similarity ``D^-1 M D`` of powers of two (exact in floating point), which for the plant's
    maps brings the 1-norm from ~4 (the elevator column) to ~0.2 and so saves about four
    squarings; and a matrix with the augmented matrix's zero pattern is multiplied without its
    structural zeros. Both depend on ``M`` alone. The other arguments are work arrays; the
    balancing and the scaling are those of the lanes of :func:`_exponential_lanes`, one lane.
    """
    c = _TAYLOR
    structured = _has_augmented_structure(M)
    if structured:
        _balance_structured(M, d)
    else:
        _balance_general_lanes(M.reshape((6, 6, 1)), d.reshape((6, 1)), inv_d.reshape((6, 1)),
                               acc, 1)  # fmt: skip
    _balanced_and_scaled_lanes(M.reshape((6, 6, 1)), X.reshape((6, 6, 1)), d.reshape((6, 1)),
                               inv_d.reshape((6, 1)), squarings, acc, 1)  # fmt: skip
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
    for _ in range(squarings[0]):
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
    X, X2, X3, X4, P, T, d, inv_d, acc, squarings = _expm_scratch()
    for b in range(Ms.shape[0]):
        _expm6(Ms[b], out[b], 6, X, X2, X3, X4, P, T, d, inv_d, acc, squarings)


#: Maps per iteration of the parallel loop (numba hoists the work arrays: one set per thread).
ZOH_CHUNK = 64
#: Maps computed side by side: the work arrays are ``(6, 6, ZOH_LANES)``, so every entry of a
#: product is one loop over the lanes, which the compiler turns into vector instructions. Each
#: such loop pays a fixed cost (its aliasing checks): 64 lanes built the servo's and the
#: plant's maps in about 0.7 of the time 16 did, the same bits (docs/performance.md).
ZOH_LANES = 64


@nb.njit(cache=True)  # called, not inlined: it is used many times, and compiling inlined
# copies took minutes
def _matmul6_lanes(X, Y, out, lanes):
    """``out[:, :, l] = X[:, :, l] @ Y[:, :, l]`` for ``l < lanes``, for matrices whose rows 3-5
    are zero in columns 0-2 and row 5 in columns 3-4 (the servo's augmented matrix; the plant's
    of :mod:`hfv_gym.integration` has these zeros and more), which products keep: the general
    product's terms in its order, less those that are structurally zero (90 multiplications
    instead of 216; skipping them changes at most the sign of a zero). Structural zeros are
    never written."""
    for i in range(3):
        for j in range(3):
            for l in range(lanes):
                out[i, j, l] = (
                    X[i, 0, l] * Y[0, j, l] + X[i, 1, l] * Y[1, j, l] + X[i, 2, l] * Y[2, j, l]
                )
        for j in range(3, 5):
            for l in range(lanes):
                out[i, j, l] = (
                    X[i, 0, l] * Y[0, j, l] + X[i, 1, l] * Y[1, j, l] + X[i, 2, l] * Y[2, j, l]
                    + X[i, 3, l] * Y[3, j, l] + X[i, 4, l] * Y[4, j, l]
                )  # fmt: skip
        for l in range(lanes):
            out[i, 5, l] = (
                X[i, 0, l] * Y[0, 5, l] + X[i, 1, l] * Y[1, 5, l] + X[i, 2, l] * Y[2, 5, l]
                + X[i, 3, l] * Y[3, 5, l] + X[i, 4, l] * Y[4, 5, l] + X[i, 5, l] * Y[5, 5, l]
            )  # fmt: skip
    for i in range(3, 5):
        for j in range(3, 5):
            for l in range(lanes):
                out[i, j, l] = X[i, 3, l] * Y[3, j, l] + X[i, 4, l] * Y[4, j, l]
        for l in range(lanes):
            out[i, 5, l] = (
                X[i, 3, l] * Y[3, 5, l] + X[i, 4, l] * Y[4, 5, l] + X[i, 5, l] * Y[5, 5, l]
            )
    for l in range(lanes):
        out[5, 5, l] = X[5, 5, l] * Y[5, 5, l]


@nb.njit(cache=True)
def _copy_lanes(src, dst, lanes):
    for i in range(6):
        for j in range(6):
            for l in range(lanes):
                dst[i, j, l] = src[i, j, l]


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
def _exponential_lanes(M, W, d, inv_d, squarings, acc, lanes, general, Y):
    """``Y[:, :, l] = expm(M[:, :, l])`` for ``l < lanes``: :func:`_expm6` lane by lane, with the
    same operations in the same order (the same bits). Each lane is balanced (``general``: the
    Parlett-Reinsch sweeps, else the plant's structured balancing), scaled and squared as
    :func:`_expm6` does it alone (a lane that needs fewer squarings than another keeps its
    value); the Taylor polynomial is summed for every lane at once. ``W`` ``(8, 6, 6, lanes or
    more)`` holds X, X2, X3, X4, P, T and a squaring's product (``W[7]`` is spare; after the
    exponential :func:`_powers_lanes` uses ``W[5:8]``); its structural zeros are never
    written, so it must start zeroed."""
    c = _TAYLOR
    X, X2, X3, X4, P, T, T2 = W[0], W[1], W[2], W[3], W[4], W[5], W[6]
    if general:
        _balance_general_lanes(M, d, inv_d, acc, lanes)
    else:
        for l in range(lanes):
            _balance_structured(M[:, :, l], d[:, l])
    most = _balanced_and_scaled_lanes(M, X, d, inv_d, squarings, acc, lanes)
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
    for i in range(6):
        for j in range(6):
            for l in range(lanes):
                Y[i, j, l] = T[i, j, l] * (d[i, l] * inv_d[j, l])


@nb.njit(cache=True, inline="always")
def _free_buffer(a, b):
    """The first of the work buffers 5, 6, 7 of ``W`` that is neither ``a`` nor ``b``."""
    k = 5
    while k == a or k == b:
        k += 1
    return k


@nb.njit(cache=True, inline="always")
def _powers_lanes(Lv, p, W, lanes):
    """``Lv[level] = Lv[level - 1]**p`` (``p >= 1``) for every level after the first, lane by
    lane, by binary powering (four products for ``p = 10``). The squares and the partial
    products go to the work buffers ``W[5:8]`` in turn, the last product straight to
    ``Lv[level]``: no copies, the same products in the same order."""
    for level in range(1, Lv.shape[0]):
        base = Lv[level - 1]
        base_k = -1  # -1: the input level
        result = Lv[level]
        result_k = -2  # -2: no factor yet; -3: in Lv[level]
        q = p
        while True:
            if q & 1:
                if result_k == -2:  # the first factor, by reference
                    result = base
                    result_k = base_k
                else:
                    last = (q >> 1) == 0
                    k = _free_buffer(base_k, result_k)
                    dest = Lv[level] if last else W[k]
                    _matmul6_lanes(result, base, dest, lanes)
                    result = dest
                    result_k = -3 if last else k
            q >>= 1
            if q == 0:
                break
            k = _free_buffer(base_k, result_k)
            _matmul6_lanes(base, base, W[k], lanes)
            base = W[k]
            base_k = k
        if result_k != -3:  # p a power of two: the result is a square or the input
            _copy_lanes(result, Lv[level], lanes)


def _zoh_maps(A, B, amplitude, omega, h, p, out):
    """``out[level, b]`` (``(levels, n, 5, 6)``, any strides): ``zoh_transition(...)[b]`` over
    ``h p**(levels - 1 - level)`` s (level 0 the longest) from ``A`` ``(n, 3, 3)``, ``B`` ``(n, 3,
    1)``, ``amplitude`` ``(n, 3)``, ``omega`` ``(n,)``: the augmented matrix of
    :func:`hfv_gym.integration.augmented_matrix` times ``h``, its exponential
    (:func:`_exponential_lanes`) and each longer level as the ``p``-th power of the next
    shorter (:func:`_powers_lanes`), ``ZOH_LANES`` episodes at a time, written straight into
    ``out`` (rows of the episode table)."""
    n = A.shape[0]
    levels = out.shape[0]
    width = min(ZOH_LANES, n)  # a lone episode's work arrays are a lane wide
    for chunk in nb.prange((n + ZOH_CHUNK - 1) // ZOH_CHUNK):  # a plain range on one thread
        M = np.zeros((6, 6, width))
        W = np.zeros((8, 6, 6, width))
        Lv = np.zeros((levels, 6, 6, width))
        d = np.empty((6, width))
        inv_d = np.empty((6, width))
        squarings = np.empty(width, dtype=np.int64)
        acc = np.empty((3, width))
        stop = min(n, (chunk + 1) * ZOH_CHUNK)
        for first in range(chunk * ZOH_CHUNK, stop, ZOH_LANES):
            lanes = min(ZOH_LANES, stop - first)
            for l in range(lanes):
                b = first + l
                for i in range(3):
                    for j in range(3):
                        M[i, j, l] = A[b, i, j] * h
                    M[i, 3, l] = amplitude[b, i] * h
                    M[i, 5, l] = B[b, i, 0] * h
                M[3, 4, l] = omega[b] * h
                M[4, 3, l] = -omega[b] * h
            _exponential_lanes(M, W, d, inv_d, squarings, acc, lanes, False, Lv[0])
            _powers_lanes(Lv, p, W, lanes)
            for level in range(levels):  # out's level 0 is the longest
                Y = Lv[levels - 1 - level]
                for i in range(5):  # the lanes innermost: rows of the episode table
                    for j in range(6):
                        for l in range(lanes):
                            out[level, first + l, i, j] = Y[i, j, l]


_zoh_batch = Batched(_zoh_maps, "zoh_maps", per_thread=2 * ZOH_CHUNK)


def zoh_maps(A, B, amplitude, omega, h: float, out, threads: int = 1, p: int = 1) -> None:
    """:func:`_zoh_maps` on ``threads`` threads (one unless asked; the same bits either way).
    Arrays as there: float64, ``A``, ``B``, ``amplitude``, ``omega`` C-contiguous; ``out``
    ``(n, 5, 6)`` (one level, over ``h``) or ``(levels, n, 5, 6)``."""
    levels = out if out.ndim == 4 else out[None]
    _zoh_batch(A.shape[0], threads, A, B, amplitude, omega, float(h), int(p), levels)


# -- the servo's mode maps ---------------------------------------------------------------------


#: Where the 15 entries the step reads per mode sit in the servo-and-plant exponential, in the
#: order of ``layouts.EPISODE``'s servo fields: the servo's F (row-major 2 x 2) and f, then the
#: plant's P (row-major 3 x 2) and p.
_SERVO_ENTRIES = np.array(
    [(3, 3), (3, 4), (4, 3), (4, 4), (3, 5), (4, 5), (0, 3), (0, 4), (1, 3), (1, 4), (2, 3), (2, 4),
     (0, 5), (1, 5), (2, 5)]  # fmt: skip
)


def _servo_maps(A, B, omega_n, zeta, h, p, out):
    """``out`` ``(levels, n, 2, 15)``: :func:`hfv_gym.integration.servo_maps`'s maps for ``A``
    ``(n, 3, 3)``, ``B`` ``(n, 3, 1)``, ``omega_n`` ``(n,)``, ``h`` the shortest level's time:
    per mode, the servo-and-plant matrix times ``h``, its exponential as :func:`_expm6`
    computes it (general balancing; :func:`_exponential_lanes`) and each longer level as the
    ``p``-th power of the next shorter (:func:`_powers_lanes`), ``ZOH_LANES`` episodes at a
    time."""
    n = A.shape[0]
    levels = out.shape[0]
    width = min(ZOH_LANES, n)  # a lone episode's work arrays are a lane wide
    for chunk in nb.prange((n + ZOH_CHUNK - 1) // ZOH_CHUNK):  # a plain range on one thread
        d = np.empty((6, width))
        inv_d = np.empty((6, width))
        squarings = np.empty(width, dtype=np.int64)
        acc = np.empty((3, width))
        M = np.zeros((6, 6, width))
        W = np.zeros((8, 6, 6, width))
        Lv = np.zeros((levels, 6, 6, width))
        stop = min(n, (chunk + 1) * ZOH_CHUNK)
        for first in range(chunk * ZOH_CHUNK, stop, ZOH_LANES):
            lanes = min(ZOH_LANES, stop - first)
            for mode in range(2):  # the two modes share the zero pattern: W stays valid
                for l in range(lanes):
                    b = first + l
                    w = omega_n[b]
                    damping = 2.0 * zeta * w
                    for i in range(3):
                        for j in range(3):
                            M[i, j, l] = A[b, i, j] * h
                        M[i, 3, l] = B[b, i, 0] * h
                    M[3, 4, l] = 1.0 * h
                    if mode == 0:  # unsaturated: delta_ddot = w^2 (v - delta) - 2 zeta w delta_dot
                        M[4, 3, l] = -(w * w) * h
                        M[4, 5, l] = (w * w) * h
                    else:  # saturated: delta_ddot = 2 zeta w (v - delta_dot)
                        M[4, 3, l] = 0.0
                        M[4, 5, l] = damping * h
                    M[4, 4, l] = -damping * h
                _exponential_lanes(M, W, d, inv_d, squarings, acc, lanes, True, Lv[0])
                _powers_lanes(Lv, p, W, lanes)
                for level in range(levels):  # out's level 0 is the longest
                    o = out[level, first : first + lanes, mode]  # the lanes innermost
                    Y = Lv[levels - 1 - level]
                    for k in range(15):
                        i = _SERVO_ENTRIES[k, 0]
                        j = _SERVO_ENTRIES[k, 1]
                        for l in range(lanes):
                            o[l, k] = Y[i, j, l]


_servo_batch = Batched(_servo_maps, "servo_maps", per_thread=2 * ZOH_CHUNK)


def servo_maps_lanes(A, B, omega_n, zeta: float, h: float, p: int, out, threads: int = 1) -> None:
    """:func:`_servo_maps` on ``threads`` threads (the same bits either way); ``A``, ``B``,
    ``omega_n`` float64 C-contiguous, ``out`` float64 ``(levels, n, 2, 15)``."""
    _servo_batch(A.shape[0], threads, A, B, omega_n, float(zeta), float(h), int(p), out)
