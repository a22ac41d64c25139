"""The compiled matrix exponential and one-step maps (hfv_gym.expm) against scipy."""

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
