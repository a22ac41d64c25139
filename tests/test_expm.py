"""The compiled matrix exponential and one-step maps (hfv_gym.expm) against scipy."""

import math

import numba
import numpy as np
import pytest
import scipy.linalg

import hfv_gym
from hfv_gym import expm
from hfv_gym.integration import augmented_matrix, zoh_transition
from hfv_gym.plant import linear_model


def test_expm6_matches_scipy_on_plant_maps_and_general_matrices():
    p = hfv_gym.make_params()
    rng = np.random.default_rng(0)
    n = 300
    A, B = linear_model(p, rng.uniform(-p.dS_max, p.dS_max, n), p.Iy0 * rng.uniform(0.6, 1.4, n),
                        rng.uniform(-0.02, 0.02, n))  # fmt: skip
    plant = augmented_matrix(A, B, rng.uniform(-0.15, 0.15, (n, 3)), rng.uniform(0.5, 3, n))
    general = rng.normal(size=(n, 6, 6)) * rng.uniform(1e-3, 3.0, (n, 1, 1))
    for stack, dt, tol in ((plant, 0.01, 1e-14), (plant, 0.3, 1e-13), (general, 1.0, 1e-12)):
        M = stack * dt
        out = np.empty_like(M)
        expm.expm6_stack(M, out)
        ref = np.array([scipy.linalg.expm(m) for m in M])
        rel = np.abs(out - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))
        assert rel.max() < tol
    zero = np.zeros((1, 6, 6))
    expm.expm6_stack(zero, out[:1])
    assert np.array_equal(out[0], np.eye(6))


def test_zoh_maps_are_the_exponential_of_the_augmented_matrix_written_in_place(numba_threads):
    """The fused maps (zoh_transition with numba, computed ZOH_LANES at a time) equal
    expm6_stack on the augmented matrix bit for bit, on one thread or all, written into a
    strided view (rows of a table); n is not a multiple of the lanes, and in the second case
    the lanes of one batch need different numbers of squarings (omega over four decades)."""
    p = hfv_gym.make_params()
    rng = np.random.default_rng(1)
    n = 1000
    A, B = linear_model(p, rng.uniform(-p.dS_max, p.dS_max, n), p.Iy0 * rng.uniform(0.6, 1.4, n),
                        rng.uniform(-0.02, 0.02, n))  # fmt: skip
    amplitude, omega = rng.uniform(-0.15, 0.15, (n, 3)), rng.uniform(0.5, 3, n)
    spread = rng.permutation(np.geomspace(0.1, 1000.0, n))
    for frequencies, dt in ((spread, 0.3), (omega, 0.01)):
        M = augmented_matrix(A, B, amplitude, frequencies) * dt
        expected = np.empty_like(M)
        expm.expm6_stack(M, expected)
        got = zoh_transition(A, B, amplitude, frequencies, dt)
        assert np.array_equal(got, expected[:, :5])
    for threads in (1, numba_threads):
        records = np.full((n, 40), np.nan)
        expm.zoh_maps(A, B, amplitude, omega, dt, records[:, 3:33].reshape(n, 5, 6), threads)
        assert np.array_equal(records[:, 3:33].reshape(n, 5, 6), expected[:, :5])
        assert np.isnan(records[:, :3]).all() and np.isnan(records[:, 33:]).all()
        got = zoh_transition(A, B, amplitude, omega, dt, threads=threads)
        assert np.array_equal(got, expected[:, :5])
    with pytest.raises(ValueError, match=r"out must be float64 of shape \(1000, 5, 6\)"):
        zoh_transition(A, B, amplitude, omega, dt, out=np.empty((n, 6, 6)))
    # One matrix broadcast to a batch (B of shape (1, 3, 1)), as the numpy path allows.
    one = zoh_transition(A[:1].repeat(3, 0), B[:1], amplitude[0], omega[0], dt)
    assert np.array_equal(one, np.repeat(expected[:1, :5], 3, axis=0))


def test_zoh_levels_are_the_shortest_map_and_its_powers(numba_threads):
    """zoh_transition with levels: the shortest level is the plain map over its time, bit for
    bit; each longer one is the exponential over its own time to round-off; one plant gives the
    levels of one plant; a count below one is refused by name."""
    p = hfv_gym.make_params()
    rng = np.random.default_rng(3)
    n, dt, substeps = 300, 0.01, 10
    A, B = linear_model(p, rng.uniform(-p.dS_max, p.dS_max, n), p.Iy0 * rng.uniform(0.6, 1.4, n),
                        rng.uniform(-0.02, 0.02, n))  # fmt: skip
    amplitude, omega = rng.uniform(-0.15, 0.15, (n, 3)), rng.uniform(0.5, 3, n)
    for threads in (1, numba_threads):
        levels = zoh_transition(A, B, amplitude, omega, dt, threads=threads, substeps=substeps,
                                levels=3)  # fmt: skip
        assert levels.shape == (3, n, 5, 6)
        shortest = zoh_transition(A, B, amplitude, omega, dt / substeps**2, threads=threads)
        assert np.array_equal(levels[2], shortest)
    for b in rng.choice(n, 10, replace=False):
        M = augmented_matrix(A[b], B[b], amplitude[b], omega[b])
        for level, h in enumerate((dt, dt / substeps)):
            exact = scipy.linalg.expm(M * h)[:5]
            np.testing.assert_allclose(levels[level, b], exact, rtol=1e-11,
                                       atol=1e-13 * np.abs(exact).max())  # fmt: skip
    one = zoh_transition(A[0], B[0], amplitude[0], omega[0], dt, substeps=substeps, levels=3)
    assert np.array_equal(one, levels[:, 0])
    for name in ("substeps", "levels"):
        with pytest.raises(ValueError, match=rf"{name} must be an integer >= 1, got 0"):
            zoh_transition(A, B, amplitude, omega, dt, **{name: 0})


def test_expm6_of_a_matrix_does_not_depend_on_the_rest_of_the_stack():
    """A structured matrix after a general one in the same stack: the products skip the
    structural zeros, so the work arrays must not carry the general matrix's entries over."""
    p = hfv_gym.make_params()
    A, B = linear_model(p, 0.0, p.Iy0, 0.01)
    plant = augmented_matrix(A, B, np.full(3, 0.07), 1.0) * 0.01
    general = np.random.default_rng(4).normal(size=(6, 6))
    stack = np.stack([general, plant, plant * 3.0])
    together = np.empty_like(stack)
    expm.expm6_stack(stack, together)
    for b in range(3):
        alone = np.empty((1, 6, 6))
        expm.expm6_stack(stack[b : b + 1], alone)
        assert np.array_equal(together[b], alone[0])
        ref = scipy.linalg.expm(stack[b])
        assert np.abs(together[b] - ref).max() < 1e-12 * np.abs(ref).max()


def _servo_matrix(A, B, omega_n, zeta, mode):
    """The servo-and-plant matrix of hfv_gym.integration.servo_maps (mode 0 free, 1 saturated)."""
    M = np.zeros((6, 6))
    M[:3, :3], M[:3, 3], M[3, 4] = A, B[:, 0], 1.0
    c = 2 * zeta * omega_n
    w2 = omega_n * omega_n  # as the kernel forms it (omega_n**2 may differ in the last bit)
    M[4, 3], M[4, 4], M[4, 5] = (-w2, -c, w2) if mode == 0 else (0.0, -c, c)
    return M


def _servo_rows(X):
    """The 15 entries of a servo map that the step reads, in the layout's order."""
    return np.r_[X[3:5, 3:5].ravel(), X[3:5, 5], X[0:3, 3:5].ravel(), X[0:3, 5]]


def test_servo_maps_are_the_exponential_of_each_mode_and_its_powers(numba_threads):
    """servo_maps (ZOH_LANES episodes at a time, structural zeros skipped) equals expm6_stack on
    the shortest level, value for value, on one thread or all; each longer level is the
    exponential over its own time to round-off; n is not a multiple of the lanes."""
    from hfv_gym.integration import servo_maps

    p = hfv_gym.make_params()
    rng = np.random.default_rng(2)
    n, zeta, dt, substeps = 1000, 0.7, 0.01, 10
    A, B = linear_model(p, rng.uniform(-p.dS_max, p.dS_max, n), p.Iy0 * rng.uniform(0.6, 1.4, n),
                        rng.uniform(-0.02, 0.02, n))  # fmt: skip
    omega_n = rng.uniform(15.0, 60.0, n)
    maps = [servo_maps(A, B, omega_n, zeta, dt, substeps, 3, threads)
            for threads in (1, numba_threads)]  # fmt: skip
    assert maps[0].shape == (3, n, 2, 15)
    assert maps[0].tobytes() == maps[1].tobytes()
    for mode in (0, 1):
        M = np.stack([_servo_matrix(A[b], B[b], omega_n[b], zeta, mode) for b in range(n)])
        shortest = np.empty_like(M)
        expm.expm6_stack(M * (dt / substeps**2), shortest)
        assert np.array_equal(maps[0][2, :, mode], np.stack([_servo_rows(X) for X in shortest]))
        for b in rng.choice(n, 20, replace=False):
            for level, h in enumerate((dt, dt / substeps)):
                exact = _servo_rows(scipy.linalg.expm(M[b] * h))
                np.testing.assert_allclose(maps[0][level, b, mode], exact, rtol=1e-11,
                                           atol=1e-13 * np.abs(exact).max())  # fmt: skip


def test_powers_of_two_from_the_bits_are_the_library_s():
    @numba.njit
    def exponents(xs, ks):
        e = np.empty(xs.size, dtype=np.int64)
        products = np.empty((xs.size, ks.size))
        for i in range(xs.size):
            e[i] = expm._pow2_exponent(xs[i])
            for j in range(ks.size):
                products[i, j] = expm._times_pow2(xs[i], ks[j])
        return e, products

    tiny = np.nextafter(0.0, 1.0)
    xs = np.array([1.0, 0.75, -3.0, 2.0**-1022, 2.0**-1030, tiny, 1e308, 0.0, -0.0, np.inf, -np.inf,
                   np.nan, 0.1, 7.3e-200])  # fmt: skip
    ks = np.array([0, 1, -1, 52, -60, 1023, -1022, 1024, -1074, -1080, 2000, -2000])
    e, products = exponents(xs, ks)
    finite = np.isfinite(xs)
    assert list(e[finite]) == [math.frexp(x)[1] for x in xs[finite]]
    with np.errstate(over="ignore", under="ignore"):
        expected = np.ldexp(xs[:, None], ks[None, :])  # C's ldexp, as numba's math.ldexp
    same = (products == expected) | (np.isnan(products) & np.isnan(expected))
    assert same.all()
    assert (np.signbit(products) == np.signbit(expected)).all()
