"""A native batched ``gymnasium.vector.VectorEnv`` of ``HFV-v1``: a thin shell over the step.

Reached by ``gymnasium.make_vec("hfv_gym/HFV-v1", num_envs=N, vectorization_mode=
"vector_entry_point")``. Every step of every sub-environment is one pass of the compiled step
(:func:`hfv_gym.step.advance_envs`), and :class:`hfv_gym.env.HFVEnv` is this environment at
``N = 1``. Sub-environment ``i`` reset with seed ``s + i`` follows the same trajectory as
``HFVEnv`` reset with that seed: both draw the episode from the same counter-based stream.

Episodes are prefetched ``PREFETCH_DEPTH`` deep per sub-environment and built in batches when
some sub-environment has used its own, so an autoreset is a record copy inside the pass.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from hfv_gym import step as kernel
from hfv_gym.actuator import Actuator
from hfv_gym.checks import positive_int
from hfv_gym.core import DesignModel, design_model, make_config
from hfv_gym.episodes import SERVO_SUBSTEPS, EpisodeTable, hot_rows
from hfv_gym.integration import MORPH_SETTLED, morph_step
from hfv_gym.layouts import (
    CONFIG,
    COUNTERS,
    EPISODE,
    FLAGS,
    INFO,
    OBSERVATION,
    OBSERVATION_V0_SIZE,
    STATE,
)
from hfv_gym.numba_tools import use_threads
from hfv_gym.observation import OBS_BOUND, RAD_TO_DEG
from hfv_gym.reward import E_SHARP, E_WIDE, W_ACTION, W_SLEW
from hfv_gym.scenarios import DrawBatch, Scenario
from hfv_gym.vector_base import (
    BatchedVectorEnv,
    action_vector,
    episodes_to_build,
    info_rows,
    validate_autoreset_mode,
)

#: ``(key, column or columns)`` of each ``info`` entry in the info buffer.
INFO_ROWS = info_rows(INFO)


class HFVVectorEnv(BatchedVectorEnv):
    """``num_envs`` copies of :class:`hfv_gym.env.HFVEnv`, stepped together.

    Arguments are those of ``HFVEnv`` plus ``num_envs``, ``max_episode_steps`` (default: the
    scenario's duration over ``dt``), ``autoreset_mode`` (Gymnasium's ``NEXT_STEP`` by default;
    ``SAME_STEP`` puts ``final_obs`` and ``final_info`` into ``info``, as stable-baselines3
    needs) and ``num_threads`` (spread the step and the building of episodes over this many
    threads; default ``None``: :func:`default_threads`; the results do not depend on it).
    ``info`` is a dict of arrays with a leading ``num_envs`` axis (keys as in ``HFVEnv``).

    ``step`` before the first ``reset`` raises. A state that is no longer finite ends its
    episode as a loss of control (``terminated``), with a ``RuntimeWarning`` naming the
    sub-environments.
    """

    #: From this many sub-environments the step runs on numba's threads by default: below it
    #: the threads' start-up (a few microseconds a step) outweighs the work they share.
    THREADS_FROM_NUM_ENVS = 1024
    #: Prefetched episodes per sub-environment: the pool is refilled, in one batched build, when
    #: a sub-environment has used all of its own. The pool holds them and the running episode.
    PREFETCH_DEPTH = 2
    #: Ranges of sub-environments per thread in the threaded pass: more than one evens out the
    #: threads' shares of the rare, costlier steps (episode starts).
    CHUNKS_PER_THREAD = 4
    INFO_ROWS = INFO_ROWS

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario = "paper-hybrid",
        dt: float = 0.01,
        preset: str | None = None,
        params=None,
        actuator: str | Actuator | None = None,
        elevator_limit_deg: float | None = None,
        elevator_rate_limit_deg: float | None = None,
        sensor_delay_steps: int | None = None,
        sensor_noise: float | None = None,
        alpha_limit_deg: float = 30.0,
        theta_limit_deg: float = 30.0,
        morph_rate: float = 1000.0,
        observation_version: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        num_threads: int | None = None,
    ) -> None:
        self.num_envs = positive_int("num_envs", num_envs)
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use hfv-view (rerun)")
        self.config = make_config(
            scenario, dt=dt, preset=preset, params=params, actuator=actuator,
            elevator_limit_deg=elevator_limit_deg, elevator_rate_limit_deg=elevator_rate_limit_deg,
            sensor_delay_steps=sensor_delay_steps, sensor_noise=sensor_noise,
            alpha_limit_deg=alpha_limit_deg, theta_limit_deg=theta_limit_deg,
            morph_rate=morph_rate,
        )  # fmt: skip
        self.observation_version, width = observation_size(observation_version, self.config)
        self.observation_labels = OBSERVATION.names[:width]
        self.autoreset_mode = validate_autoreset_mode(autoreset_mode)
        self.metadata = {"autoreset_mode": self.autoreset_mode, "render_modes": []}
        if max_episode_steps is None:
            max_episode_steps = self.config.steps_per_episode
        self.max_episode_steps = positive_int("max_episode_steps", max_episode_steps)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.single_observation_space = gym.spaces.Box(
            -OBS_BOUND, OBS_BOUND, (len(self.observation_labels),), np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        if num_threads is None:
            num_threads = default_threads(self.num_envs)
        self.num_threads = positive_int("num_threads", num_threads)
        # What numba runs: no more than its own count.
        self._threads = min(self.num_threads, kernel.nb.config.NUMBA_NUM_THREADS)
        self._table = EpisodeTable(self.config.scenario.max_commands)
        self._allocate()

    def _allocate(self) -> None:
        """The state of the pass (the layouts of :mod:`hfv_gym.layouts`), indexed ``[row, env]``
        but stored env-major (transposed views): the pass reads each environment's record from
        one place in memory."""
        N, cfg, T = self.num_envs, self.config, self._table
        self._Q = self.PREFETCH_DEPTH + 1  # pool slots: the running episode's and the prefetched
        self._S = np.zeros((N, STATE.size)).T
        self._hot = hot_rows(cfg)
        self._E = np.ascontiguousarray(T.empty(N)[: self._hot].T).T  # the running episodes' hot rows
        self._K = np.zeros((COUNTERS.size, N), dtype=np.int64)
        self._K[COUNTERS.at.built] = -1  # no episode prefetched yet
        self._flags = np.zeros((FLAGS.size, N), dtype=np.uint8)
        self._nkey = np.zeros(N, dtype=np.uint64)
        self._no_actions = np.zeros(N)
        self._no_mask = np.zeros(N, dtype=bool)
        # (pending, done, starving, non-finite) of each range of the pass.
        self._counts = np.zeros((1, 4), dtype=np.int64)
        self._counts_threaded = np.zeros((self.CHUNKS_PER_THREAD * self._threads, 4), np.int64)
        self._pool_records = np.zeros((self._Q, N, T.n_rows))  # slot, environment, field
        self._pool = self._pool_records.transpose(0, 2, 1)
        self._started = False  # reset() has run
        self._seeded = False  # every sub-environment has a stream key
        self._noisy = cfg.scenario.sensor_noise.high > 0
        tracked = cfg.scenario.tracked
        c = np.zeros(CONFIG.size)
        at = CONFIG.at
        c[at.dt] = cfg.dt
        c[at.limit] = cfg.elevator_limit
        c[at.inv_limit] = 1.0 / cfg.elevator_limit
        rate = cfg.elevator_rate_limit
        c[at.du] = -1.0 if rate is None else rate * cfg.dt
        c[at.alpha_limit] = cfg.alpha_limit
        c[at.theta_limit] = cfg.theta_limit
        c[at.dS_max] = cfg.params.dS_max
        c[at.max_steps] = self.max_episode_steps
        c[CONFIG.slice("tracked")] = tracked
        c[at.tracking_scale] = 0.5 / sum(tracked)
        c[at.noisy] = float(self._noisy)
        c[at.slots] = self._Q
        c[at.same_step] = float(self.autoreset_mode == AutoresetMode.SAME_STEP)
        c[at.commands] = T.M
        c[at.sharp] = -1.0 / E_SHARP
        c[at.wide] = 1.0 / E_WIDE
        c[at.w_action] = W_ACTION
        c[at.w_slew] = W_SLEW
        c[at.rate_scale] = RAD_TO_DEG / cfg.dt
        c[at.actuated] = float(cfg.scenario.actuated)
        c[at.delayed] = float(cfg.scenario.max_delay > 0)
        c[at.substeps] = SERVO_SUBSTEPS
        self._cfg = c

    def design_model(self) -> DesignModel:
        """The nominal design model for classical controllers (no hidden draw)."""
        return design_model(self.config)

    @property
    def draws(self) -> DrawBatch:
        """The current episodes' draws (hidden truth: for evaluation and logging only)."""
        self._require_reset("draws")
        return self._table.draws(self._running(np.arange(self.num_envs)))

    def _running(self, idx: np.ndarray) -> np.ndarray:
        """The table columns ``(F, len(idx))`` of the running episodes of ``idx``: the hot rows
        of ``_E`` (the map changes once the morph settles) over the rest of their records."""
        slots = self._K[COUNTERS.at.episode, idx] % self._Q
        columns = self._pool[slots, :, idx].T.copy()
        columns[: self._hot] = self._E[:, idx]
        return columns

    # -- reset -------------------------------------------------------------------------------

    def _reset_arrays(self, seed, options):
        """:meth:`reset` with ``info`` as its ``(N, INFO.size)`` buffer."""
        forced = self._forced_draws(options)
        seeds = self._seeds(seed)
        K, at = self._K, COUNTERS.at
        reseeded = self._apply_seeds(seeds, K[at.key], K[at.episode])
        K[at.built, reseeded] = -1  # a new key invalidates what was prefetched
        self._flags[:] = 0
        everyone = np.arange(self.num_envs)
        running = K[at.episode] % self._Q
        # The pool is filled at once: the running episode and PREFETCH_DEPTH after it.
        if forced is not None:
            columns = self._table.build(self.config, forced, self._threads)
            kernel.store_columns(columns, self._pool_records, running, everyone, self._threads)
            self._refill(1, self._Q - 1)
        else:
            self._refill(0, self._Q - 1)
        self._E[:] = self._pool[running, : self._hot, everyone].T
        out = self._outputs()
        self._advance(kernel.MODE_BEGIN, np.ones(self.num_envs, dtype=bool), *out)
        self._started = True
        return out[0], out[4]

    def _columns(self, idx: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        """Episode-table columns of episode ``episodes[j]`` of sub-environment ``idx[j]``."""
        scenario, cfg = self.config.scenario, self.config
        keys = self._K[COUNTERS.at.key, idx]
        U = kernel.uniforms(keys, episodes, scenario.n_uniforms, self._threads)
        # Drawn episodes meet validate_draws' rules by construction (Scenario.__post_init__
        # bounds every range), so only forced draws are checked: this runs on every refill.
        draws = scenario.sample_batch(U, cfg.params)  # the servo and delay: the scenario's
        return self._table.build(cfg, draws, self._threads)

    def _refill(self, first: int, last: int) -> None:
        """Build episodes ``episodes + first`` .. ``episodes + last`` of every sub-environment
        that lacks them into the pool, in one batch (episode ``e`` goes to slot ``e % Q``)."""
        K = self._K
        envs, wanted = episodes_to_build(K[COUNTERS.at.episode], K[COUNTERS.at.built], first, last)
        if len(envs):
            kernel.store_columns(self._columns(envs, wanted), self._pool_records, wanted % self._Q,
                                 envs, self._threads)  # fmt: skip

    # -- step --------------------------------------------------------------------------------

    def _restart(self, finished: np.ndarray, out: tuple) -> int:
        """The SAME_STEP autoreset: the next episode of ``finished`` into the step's ``out``."""
        return self._advance(kernel.MODE_RESTART, finished, *out)[3]

    def _step_arrays(self, actions):
        """The step's outputs as arrays: ``(obs, reward, terminated, truncated, info buffer
        (N, INFO.size), episodes ended, sub-environments out of prefetched episodes)``, before
        any SAME_STEP restart."""
        self._require_reset("step")
        a = action_vector(actions, self.num_envs)
        out = self._outputs()
        bad, pending, done, starving = self._advance(kernel.MODE_STEP, self._no_mask, *out, a)
        if bad:
            raise ValueError(
                f"actions must be finite, got {float(a[bad - 1])!r} at index {bad - 1}"
            )
        if pending:
            self._morph()
            done += self._advance(kernel.MODE_FINISH, self._no_mask, *out)[2]
        return (*out, done, starving)

    # -- pieces ------------------------------------------------------------------------------

    def _outputs(self):
        """Fresh output arrays of one step (callers may keep what a step returned)."""
        N = self.num_envs
        obs = np.empty((N, len(self.observation_labels)), dtype=np.float32)
        flags = np.empty(N, dtype=bool), np.empty(N, dtype=bool)
        return obs, np.empty(N), *flags, np.empty((N, INFO.size))

    def _advance(self, mode, mask, obs, reward, terminated, truncated, info, actions=None):
        """One call of :func:`hfv_gym.step.advance_envs` on this environment's state."""
        if self._threads > 1:  # numba's count is per calling thread: ours for this call
            use_threads(self._threads)
            run, counts = kernel.advance_envs_threaded, self._counts_threaded
        else:
            run, counts = kernel.advance_envs, self._counts
        bad = run(
            mode, self._no_actions if actions is None else actions, mask, self._E, self._pool,
            self._S, self._K, self._flags, self._nkey, self._cfg, obs, reward, terminated,
            truncated, info, counts,
        )  # fmt: skip
        if bad:
            return bad, 0, 0, 0
        pending, done, starving, non_finite = (
            counts.sum(axis=0).tolist() if len(counts) > 1 else counts[0].tolist()
        )
        if non_finite:
            self._warn_non_finite(terminated, info)
        return 0, pending, done, starving

    def _morph(self) -> None:
        """Integrate the steps the pass left pending (they overlap the morph of eq 80) with the
        deflection the pass left in ``u_plant``; once the morph has settled, the post-morph maps
        replace the episode's (the hot rows here, the cold ones in its record of the pool)."""
        cfg, S, T = self.config, self._S, self._table
        idx = np.flatnonzero(self._flags[FLAGS.at.pending])
        t0 = self._K[COUNTERS.at.step, idx] * cfg.dt
        z = STATE.slice("z")
        draws = T.draws(self._running(idx))
        S[z, idx] = morph_step(cfg.params, draws, cfg.morph_rate, t0, cfg.dt, S[z, idx].T,
                               S[STATE.at.u_plant, idx]).T  # fmt: skip
        t1 = t0 + cfg.dt
        S[STATE.at.dS, idx] = np.where(
            t1 >= draws.morph_time,
            draws.morph_amplitude
            * np.tanh(cfg.morph_rate * np.maximum(t1 - draws.morph_time, 0.0)),
            0.0,
        )  # eq 80
        settled = t1 >= draws.morph_time + MORPH_SETTLED / cfg.morph_rate
        if settled.any():
            done = idx[settled]
            columns = self._running(done)
            after = T.draws(columns)
            T.write_maps(cfg, after, after.morph_amplitude, columns)
            columns[EPISODE.at.morph_start] = np.inf
            columns[EPISODE.at.morph_end] = np.inf
            self._E[:, done] = columns[: self._hot]
            slots = self._K[COUNTERS.at.episode, done] % self._Q
            self._pool[slots, self._hot :, done] = columns[self._hot :].T

    def _warn_non_finite(self, terminated: np.ndarray, info: np.ndarray) -> None:
        state = info[:, INFO.slice("state")]
        lost = terminated & ~np.isfinite(state).all(axis=1)
        if lost.any():  # the pass counted them: say which
            warnings.warn(
                f"sub-environment(s) {np.flatnonzero(lost).tolist()} reached a non-finite state "
                f"(state {state[lost][0].tolist()}): the episode ends as a loss of control",
                RuntimeWarning,
                stacklevel=4,
            )

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_pool", None)  # a view of _pool_records: rebuilt, not duplicated
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._pool = self._pool_records.transpose(0, 2, 1)


#: The observation versions: HFV-v0 (17 entries, the ideal undelayed elevator only) and HFV-v1
#: (18: with the measured deflection).
OBSERVATION_VERSIONS = (0, 1)


def observation_size(version, config) -> tuple[int, int]:
    """``(version, entries)`` of the observation of ``version`` for ``config``; ValueError for an
    unknown version, or for v0 with a servo or a measurement delay (v0 has no deflection
    sensor, so a policy built for it cannot see what an actuated task needs)."""
    if isinstance(version, (bool, np.bool_)) or version not in OBSERVATION_VERSIONS:
        raise ValueError(f"observation_version must be one of {OBSERVATION_VERSIONS}, "
                         f"got {version!r}")  # fmt: skip
    scenario = config.scenario
    if version == 0 and (scenario.actuated or scenario.max_delay > 0):
        raise ValueError(
            f"HFV-v0 (observation_version=0) has the ideal, undelayed elevator only; scenario "
            f"{scenario.name!r} has actuator {scenario.actuator!r} and a delay of up to "
            f"{scenario.max_delay} steps: use HFV-v1"
        )
    return int(version), OBSERVATION_V0_SIZE if version == 0 else OBSERVATION.size


def default_threads(num_envs: int) -> int:
    """The thread count of ``HFVVectorEnv(num_threads=None)``: numba's own (``NUMBA_NUM_THREADS``,
    the cores unless set lower) from ``HFVVectorEnv.THREADS_FROM_NUM_ENVS`` sub-environments on,
    else one."""
    if num_envs < HFVVectorEnv.THREADS_FROM_NUM_ENVS:
        return 1
    return kernel.nb.config.NUMBA_NUM_THREADS
