"""The compiled backend (hfv_gym.compiled, numba) against the numpy reference it replaces."""

import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
from conftest import stabilising_action

import hfv_gym
from hfv_gym import backend, streams
from hfv_gym.integration import augmented_matrix, zoh_transition
from hfv_gym.plant import linear_model
from hfv_gym.vector_env import HFVVectorEnv

compiled = pytest.importorskip("hfv_gym.compiled", reason="numba is not installed")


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
        compiled.expm6_stack(M, out)
        ref = np.array([scipy.linalg.expm(m) for m in M])
        rel = np.abs(out - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))
        assert rel.max() < tol
    zero = np.zeros((1, 6, 6))
    compiled.expm6_stack(zero, out[:1])
    assert np.array_equal(out[0], np.eye(6))


@pytest.fixture
def numba_threads():
    """Restore numba's thread count after a test that sets it."""
    before = compiled.nb.get_num_threads()
    yield compiled.nb.config.NUMBA_NUM_THREADS
    compiled.nb.set_num_threads(before)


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
        compiled.expm6_stack(M, expected)
        got = zoh_transition(A, B, amplitude, frequencies, dt)
        assert np.array_equal(got, expected[:, :5])
    for threads in (1, numba_threads):
        records = np.full((n, 40), np.nan)
        compiled.zoh_maps(A, B, amplitude, omega, dt, records[:, 3:33].reshape(n, 5, 6), threads)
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
    compiled.expm6_stack(stack, together)
    for b in range(3):
        alone = np.empty((1, 6, 6))
        compiled.expm6_stack(stack[b : b + 1], alone)
        assert np.array_equal(together[b], alone[0])
        ref = scipy.linalg.expm(stack[b])
        assert np.abs(together[b] - ref).max() < 1e-12 * np.abs(ref).max()


def test_random_streams_are_bit_identical_to_hfv_gym_streams(numba_threads):
    keys, episodes = np.array([0, 7, 2**40 + 3]), np.array([0, 5, 123])
    expected = streams.noise_keys(keys, episodes)
    got = [compiled.noise_key(int(k), int(e)) for k, e in zip(keys, episodes)]
    assert [int(v) for v in got] == [int(v) for v in expected]
    many_keys, many_episodes = np.arange(3000) * 977 + 2**40, np.arange(3000) % 13
    expected_uniforms = streams.uniforms(many_keys, many_episodes, 11)
    for threads in (1, compiled.nb.config.NUMBA_NUM_THREADS):  # 3000 draws: threaded if > 1
        got = compiled.uniforms(many_keys, many_episodes, 11, threads)
        assert np.array_equal(got, expected_uniforms)
    steps = np.array([0, 1, 17, 1999])
    for key in expected:
        ref = streams.normals(np.full(len(steps), key, dtype=np.uint64), steps)
        for j, k in enumerate(steps):
            h_step = np.uint64(compiled._mix(np.uint64(key) ^ (np.uint64(k) + compiled._GOLDEN)))
            assert [compiled._normal(h_step, ch) for ch in range(3)] == ref[j].tolist()


@pytest.mark.parametrize("scenario", ["paper-hybrid", "train", "heldout"])
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_numba_and_numpy_backends_agree(scenario, mode):
    """Same seeds, each side closing the loop on its own observations, across the morph and
    autoresets (max_episode_steps forces several): states to 1e-12, everything else exactly
    or to float32 round-off."""
    n, steps = 6, 1300
    envs = [HFVVectorEnv(num_envs=n, scenario=scenario, max_episode_steps=400,
                         autoreset_mode=mode, backend=b) for b in ("numpy", "numba")]  # fmt: skip
    assert [e.backend for e in envs] == ["numpy", "numba"]
    outs = [e.reset(seed=5) for e in envs]
    np.testing.assert_allclose(outs[0][0], outs[1][0], rtol=1e-6, atol=1e-6)
    obs = [o[0] for o in outs]
    for _ in range(steps):
        results = [e.step(stabilising_action(o)) for e, o in zip(envs, obs)]
        (o0, r0, te0, tr0, i0), (o1, r1, te1, tr1, i1) = results
        np.testing.assert_allclose(o0, o1, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(r0, r1, rtol=0, atol=1e-12)
        assert np.array_equal(te0, te1) and np.array_equal(tr0, tr1)
        for key in ("t", "state", "elevator", "dS", "disturbance", "reference", "inertia", "d_mu"):
            np.testing.assert_allclose(i0[key], i1[key], rtol=0, atol=1e-12, err_msg=key)
        if "final_obs" in i0 or "final_obs" in i1:
            assert np.array_equal(i0["_final_obs"], i1["_final_obs"])
            np.testing.assert_allclose(i0["final_obs"], i1["final_obs"], rtol=1e-5, atol=1e-5)
        obs = [o0, o1]
    assert envs[1]._episodes.min() >= 2  # every sub-environment went through autoresets


def _same_draws(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)


def _assert_steps_agree(ref, env, rng, steps):
    """Step both environments with the same random actions: the compiled one to the numpy
    one's round-off, its commands and hidden truth included (they come from the pool)."""
    n = env.num_envs
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        _, r0, t0, _, i0 = ref.step(a)
        _, r1, t1, _, i1 = env.step(a)
        assert np.array_equal(t0, t1)
        np.testing.assert_allclose(r1, r0, rtol=0, atol=1e-12)
        for key in ("reference", "inertia", "d_mu", "state"):
            np.testing.assert_allclose(i1[key], i0[key], rtol=0, atol=1e-12, err_msg=key)
    assert _same_draws(ref.draws, env.draws)


@pytest.mark.parametrize("scenario", ["paper-hybrid", "train"])
def test_random_actions_crash_and_refill_the_episode_pool(scenario):
    """Random actions crash episodes every few dozen steps: the pool, full from the reset on
    (the running episode and PREFETCH_DEPTH after it), is refilled in batches and every episode
    still comes from its own (seed, episode) stream: its commands (read from the pool's record
    of the running episode) as well as its map (the step's hot rows)."""
    n = 16
    env = HFVVectorEnv(num_envs=n, scenario=scenario, backend="numba")
    ref = HFVVectorEnv(num_envs=n, scenario=scenario, backend="numpy")
    rng = np.random.default_rng(1)
    env.reset(seed=3), ref.reset(seed=3)
    built = env._K[compiled.K_BUILT]
    assert np.array_equal(built, env._episodes + env.PREFETCH_DEPTH)
    assert _same_draws(ref.draws, env.draws)
    _assert_steps_agree(ref, env, rng, 600)
    assert env._episodes.min() >= env.PREFETCH_DEPTH + 1  # the pool ran dry and was refilled


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_every_kind_of_reset_agrees_with_the_numpy_backend(mode):
    """Full seeds, no seed, a partial seed list, forced draws (with a partial seed list), and
    resets that fail on bad input, which change nothing: the compiled pool keeps each running
    episode's record where the step reads its commands."""
    n, scenario = 5, "train"
    envs = [HFVVectorEnv(num_envs=n, scenario=scenario, backend=b, max_episode_steps=60,
                         autoreset_mode=mode) for b in ("numpy", "numba")]  # fmt: skip
    donor = HFVVectorEnv(num_envs=n, scenario=scenario, backend="numpy")
    donor.reset(seed=99)
    rng = np.random.default_rng(2)
    resets = [
        {"seed": 2},
        {},
        {"seed": [None, 7, None, 8, None]},
        {"seed": [None, None, 3, None, None], "options": {"draws": donor.draws}},
        {"options": {"draws": donor.draws}},
    ]
    for kwargs in resets:
        for e in envs:
            e.reset(**kwargs)
        assert _same_draws(envs[0].draws, envs[1].draws)
        _assert_steps_agree(*envs, rng, 150)
        for e in envs:
            before = (e.draws, e._episodes.copy(), e._keys.copy())
            with pytest.raises(ValueError, match="draws"):
                e.reset(options={"draws": []})
            with pytest.raises(ValueError, match="'x'"):
                e.reset(seed=[1, 2, "x", 4, 5])
            assert _same_draws(before[0], e.draws)
            assert np.array_equal(before[1], e._episodes) and np.array_equal(before[2], e._keys)
        _assert_steps_agree(*envs, rng, 30)


def test_compiled_bad_actions_raise_and_leave_the_state_alone():
    env = HFVVectorEnv(num_envs=3, backend="numba")
    env.reset(seed=0)
    before = env._S.copy()
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0.0], [np.inf], [0.0]], dtype=np.float32))
    assert np.array_equal(before, env._S)
    for bad in (np.zeros((3, 2)), np.zeros((4, 1)), [["a"], ["b"], ["c"]]):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)


def test_backend_choice_is_validated():
    with pytest.raises(ValueError, match="valid"):
        HFVVectorEnv(num_envs=1, backend="cuda")
    assert backend.resolve("numpy") == "numpy"
    assert backend.resolve("auto") == "numba"  # numba is installed here


def test_import_hfv_gym_does_not_import_numba():
    code = "import hfv_gym, hfv_gym.env, hfv_gym.vector_env, sys; assert 'numba' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


@pytest.mark.parametrize("n, steps", [(64, 300), (1200, 120)])  # 1200: threaded refills too
def test_threaded_step_gives_the_serial_results(n, steps):
    """Each environment's update touches only its own record: the thread count cannot matter."""
    envs = [HFVVectorEnv(num_envs=n, scenario="train", backend="numba", num_threads=t)
            for t in (1, 2)]  # fmt: skip
    rng = np.random.default_rng(2)
    for e in envs:
        e.reset(seed=9)
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) = (e.step(a) for e in envs)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(t1, t2) and np.array_equal(u1, u2)
        assert np.array_equal(i1["state"], i2["state"])


def test_threads_by_default_only_for_large_batches(numba_threads):
    large = HFVVectorEnv.THREADS_FROM_NUM_ENVS
    assert HFVVectorEnv(num_envs=large - 1, backend="numba").num_threads == 1
    assert HFVVectorEnv(num_envs=large, backend="numba").num_threads == numba_threads
    assert HFVVectorEnv(num_envs=large, backend="numba", num_threads=1).num_threads == 1
    assert HFVVectorEnv(num_envs=large, backend="numpy").num_threads == 1
    # A one-thread environment leaves numba's thread count (the user's) as it found it.
    compiled.nb.set_num_threads(numba_threads)
    env = HFVVectorEnv(num_envs=large, backend="numba", num_threads=1)
    env.reset(seed=0)
    for _ in range(100):
        env.step(np.zeros((large, 1), dtype=np.float32))
    assert compiled.nb.get_num_threads() == numba_threads


def test_num_threads_is_validated():
    with pytest.raises(ValueError, match="num_threads"):
        HFVVectorEnv(num_envs=2, num_threads=0)
    with pytest.raises(ValueError, match="numba"):
        HFVVectorEnv(num_envs=2, backend="numpy", num_threads=2)
