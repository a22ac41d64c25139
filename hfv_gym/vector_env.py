"""A native batched ``gymnasium.vector.VectorEnv`` of ``HFV-v0``, with two backends.

Reached by ``gymnasium.make_vec("hfv_gym/HFV-v0", num_envs=N, vectorization_mode=
"vector_entry_point")``. Sub-environment ``i`` reset with seed ``s + i`` follows the same
trajectory as ``HFVEnv`` reset with that seed: both draw the episode from the same counter-based
stream and step with the same exact maps (:func:`hfv_gym.core.episode_map`,
:func:`hfv_gym.integration.morph_step`).

- ``backend="numpy"``: array operations over feature-major arrays (``(5, N)`` plant states,
  ``(5, 6, N)`` one-step maps), every operation over contiguous rows of N environments.
- ``backend="numba"`` (the default when numba is installed): one compiled pass over the
  environments per step (:mod:`hfv_gym.compiled`) on env-major records, the numpy path's
  arithmetic in the same order; the rare morph step is still integrated by ``morph_step``.
  Episodes are prefetched ``PREFETCH_DEPTH`` deep per environment and built in batches when
  some environment has used its own, so an autoreset is a record copy inside the pass.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from hfv_gym import backend as backends
from hfv_gym.core import (
    DesignModel,
    design_model,
    episode_map,
    initial_plant_states,
    make_config,
    validate_draws,
)
from hfv_gym.env import validate_action
from hfv_gym.integration import MORPH_SETTLED, advance, morph_step
from hfv_gym.observation import N_OBS, OBS_BOUND, RAD_TO_DEG
from hfv_gym.reward import E_SHARP, E_WIDE, W_ACTION, W_SLEW
from hfv_gym.scenarios import DrawBatch, Scenario
from hfv_gym.streams import noise_keys, normals, uniforms


class EpisodeTable:
    """The constants of ``n`` episodes as the rows of one ``(F, n)`` array, one column each.

    Rows: first (``[0, HOT)``) what every step reads, in one run of memory: the one-step map
    ``Phi`` (30, row-major 5x6), the window in which the morph still needs substeps (start and
    settle times; both inf once it has settled), disturbance amplitude (3), inertia, ``d_mu``,
    sensor noise (3); then what only a reset, a command change or the morph reads: ``z0`` (5),
    ``dS`` at t = 0, disturbance frequency and phase, morph amplitude, the morph time of the
    draw, command times (M) and values (3M, row-major Mx3).
    Copying a column starts an episode: one operation, whatever the number of fields (the
    compiled step copies the hot rows and reads the rest where the episode was built).
    """

    PHI = slice(0, 30)
    MORPH_START, MORPH_END = 30, 31
    AMP = slice(32, 35)
    INERTIA, D_MU = 35, 36
    NOISE = slice(37, 40)
    HOT = 40  # rows [0, HOT): what every step reads
    Z0 = slice(40, 45)
    DS0, FREQ, PHASE, MORPH_AMP, MORPH_TIME = 45, 46, 47, 48, 49

    def __init__(self, max_commands: int):
        self.M = max_commands
        self.CMD_T = slice(50, 50 + self.M)
        self.CMD_V = slice(50 + self.M, 50 + 4 * self.M)
        self.n_rows = 50 + 4 * self.M

    def empty(self, n: int) -> np.ndarray:
        E = np.zeros((self.n_rows, n))
        E[[self.MORPH_START, self.MORPH_END, self.MORPH_TIME]] = np.inf
        E[self.CMD_T] = np.inf
        return E

    def build(self, config, draws: DrawBatch, threads: int = 1) -> np.ndarray:
        """Columns for ``draws``: the exact one-step maps at dS = 0 (post-morph maps come later),
        computed on ``threads`` threads with numba.

        A C-ordered ``(F, n)``: every field is written as one contiguous row.
        """
        n = len(draws)
        E = np.empty((self.n_rows, n))
        maps = E[self.PHI].reshape(5, 6, n).transpose(2, 0, 1)  # a view: (n, 5, 6)
        episode_map(config, draws, 0.0, out=maps, threads=threads)
        E[self.Z0] = initial_plant_states(draws).T
        E[self.MORPH_START] = draws.morph_time
        E[self.MORPH_END] = draws.morph_time + MORPH_SETTLED / config.morph_rate
        E[self.DS0] = np.where(draws.morph_time <= 0.0, draws.morph_amplitude, 0.0)
        E[self.AMP] = draws.disturbance_amplitude.T
        E[self.INERTIA] = draws.inertia
        E[self.D_MU] = draws.d_mu
        E[self.FREQ] = draws.disturbance_frequency
        E[self.PHASE] = draws.disturbance_phase
        E[self.MORPH_AMP] = draws.morph_amplitude
        E[self.NOISE] = draws.sensor_noise.T
        E[self.MORPH_TIME] = draws.morph_time
        E[self.CMD_T] = draws.command_times.T
        E[self.CMD_V] = draws.command_values.reshape(n, 3 * self.M).T
        return E

    def draws(self, E: np.ndarray) -> DrawBatch:
        """The draws behind columns ``E`` (morph time restored from the settle time)."""
        n = E.shape[1]
        return DrawBatch(
            inertia=E[self.INERTIA].copy(),
            d_mu=E[self.D_MU].copy(),
            disturbance_amplitude=E[self.AMP].T.copy(),
            disturbance_frequency=E[self.FREQ].copy(),
            disturbance_phase=E[self.PHASE].copy(),
            morph_time=E[self.MORPH_TIME].copy(),
            morph_amplitude=E[self.MORPH_AMP].copy(),
            command_times=E[self.CMD_T].T.copy(),
            command_values=E[self.CMD_V].T.reshape(n, self.M, 3).copy(),
            sensor_noise=E[self.NOISE].T.copy(),
            x0=E[self.Z0][:3].T.copy(),
        )


class HFVVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` copies of :class:`hfv_gym.env.HFVEnv`, stepped together.

    Arguments are those of ``HFVEnv`` plus ``num_envs``, ``max_episode_steps`` (default: the
    scenario's duration over ``dt``) and ``autoreset_mode`` (Gymnasium's ``NEXT_STEP`` by default;
    ``SAME_STEP`` puts ``final_obs`` and ``final_info`` into ``info``, as stable-baselines3 needs),
    ``backend`` (``"numba"``: the compiled step of :mod:`hfv_gym.compiled`; ``"numpy"``: array
    operations; default: :func:`hfv_gym.backend.resolve`, numba when installed) and
    ``num_threads`` (numba only: spread the step and the building of episodes over this many
    threads; default ``None``: :func:`default_threads`, numba's thread count from
    ``THREADS_FROM_NUM_ENVS`` sub-environments on, one below; the results do not depend on it).
    ``info`` is a dict of arrays with a leading ``num_envs`` axis (keys as in ``HFVEnv``).
    """

    #: From this many sub-environments the compiled step runs on numba's threads by default:
    #: below it the threads' start-up (a few microseconds a step) outweighs the work they share.
    THREADS_FROM_NUM_ENVS = 1024

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario = "paper-hybrid",
        dt: float = 0.01,
        preset: str | None = None,
        params=None,
        elevator_limit_deg: float = 10.0,
        elevator_rate_limit_deg: float | None = None,
        sensor_noise: float | None = None,
        alpha_limit_deg: float = 30.0,
        theta_limit_deg: float = 30.0,
        morph_rate: float = 1000.0,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        backend: str | None = None,
        num_threads: int | None = None,
    ) -> None:
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use hfv-view (rerun)")
        self.config = make_config(
            scenario, dt=dt, preset=preset, params=params,
            elevator_limit_deg=elevator_limit_deg, elevator_rate_limit_deg=elevator_rate_limit_deg,
            sensor_noise=sensor_noise, alpha_limit_deg=alpha_limit_deg,
            theta_limit_deg=theta_limit_deg, morph_rate=morph_rate,
        )  # fmt: skip
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        if self.autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(
                f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}"
            )
        self.metadata = {"autoreset_mode": self.autoreset_mode, "render_modes": []}
        self.num_envs = int(num_envs)
        if max_episode_steps is None:
            max_episode_steps = self.config.steps_per_episode
        if not (isinstance(max_episode_steps, (int, np.integer)) and max_episode_steps >= 1):
            raise ValueError(
                f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}"
            )
        self.max_episode_steps = int(max_episode_steps)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.single_observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (N_OBS,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None

        scenario = self.config.scenario
        self._tracked_indices = tuple(i for i in (0, 1, 2) if scenario.tracked[i])
        self._noisy = scenario.sensor_noise.high > 0
        self._seeded = False
        self._table = EpisodeTable(scenario.max_commands)
        self._kernels = backends.kernels(backend)
        self.backend = "numpy" if self._kernels is None else "numba"
        if num_threads is None:
            num_threads = default_threads(self.num_envs, self.backend)
        if not (isinstance(num_threads, (int, np.integer)) and num_threads >= 1):
            raise ValueError(f"num_threads must be an integer >= 1 or None, got {num_threads!r}")
        if num_threads > 1 and self._kernels is None:
            raise ValueError(f"num_threads = {num_threads} needs backend 'numba', got 'numpy'")
        self.num_threads = int(num_threads)
        self._threads = (
            1
            if self._kernels is None
            else min(self.num_threads, self._kernels.nb.config.NUMBA_NUM_THREADS)
        )  # what numba runs: no more than its own count
        if self._kernels is None:
            self._init_numpy()
        else:
            self._init_compiled()

    def _init_numpy(self) -> None:
        """State of the numpy step: feature-major arrays, one column per sub-environment."""
        N, tracked = self.num_envs, self.config.scenario.tracked
        self._keys = np.zeros(N, dtype=np.int64)  # stream key of each sub-environment
        self._episodes = np.zeros(N, dtype=np.int64)  # episode counter since its last seeding
        # Per-episode constants, one column per sub-environment (EpisodeTable): the running
        # episodes' and, prefetched, each sub-environment's next one, so an autoreset is a copy.
        self._E = self._table.empty(N)
        self._next_E = self._table.empty(N)
        self._next_ready = np.zeros(N, dtype=bool)
        self._consumed = np.zeros(N, dtype=bool)  # autoreset since the last prefetch
        self._Phi = self._E[self._table.PHI].reshape(5, 6, N)  # a view: columns follow resets
        # Arrays handed out in info are replaced, never written in place.
        self._z = np.zeros((5, N))
        self._k = np.zeros(N, dtype=np.int64)
        self._u = np.zeros(N)
        self._a_prev = np.zeros(N)
        self._dS = np.zeros(N)
        self._x_c = np.zeros((3, N))
        self._next_cmd_time = np.full(N, np.inf)
        self._noise_keys = np.zeros(N, dtype=np.uint64)
        self._noise_std = np.zeros((3, N))
        self._x_meas_prev = np.zeros((3, N))
        self._autoreset = np.zeros(N, dtype=bool)
        # Feature-major observation buffer, handed out as a transposed copy: every write is a
        # contiguous row. Slow rows (references, dS, mask) are written only when they change.
        self._obs = np.zeros((N_OBS, N), dtype=np.float32)
        self._obs[14:17] = np.array(tracked, dtype=np.float32)[:, None]
        self._zu = np.zeros((6, N))
        self._next_event = 0.0  # earliest pending command or morph time over all envs
        self._refill_batch = max(1, N // 4)  # prefetch next episodes this many at a time

    def design_model(self) -> DesignModel:
        """The nominal design model for classical controllers (no hidden draw)."""
        return design_model(self.config)

    @property
    def draws(self) -> DrawBatch:
        """The current episodes' draws (hidden truth: for evaluation and logging only)."""
        return self._table.draws(self._running(np.arange(self.num_envs)))

    def _running(self, idx: np.ndarray) -> np.ndarray:
        """The table columns ``(F, len(idx))`` of the running episodes of ``idx``: the numpy
        path's ``_E``; the compiled path's hot rows ``_E`` over the rest of their records."""
        if self._kernels is None:
            return self._E[:, idx]
        columns = self._pool[self._episodes[idx] % self._Q, :, idx].T.copy()
        columns[: self._table.HOT] = self._E[:, idx]
        return columns

    @property
    def _morph_start(self) -> np.ndarray:
        return self._E[self._table.MORPH_START]

    @property
    def _morph_end(self) -> np.ndarray:
        return self._E[self._table.MORPH_END]

    # -- reset -------------------------------------------------------------------------------

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every sub-environment: sub-environment ``i`` gets ``seed + i`` (or ``seed[i]``).

        ``options={"draws": [EpisodeDraw, ...]}`` (or a ``DrawBatch``) forces the episodes' draws.
        """
        forced = self._forced_draws(options)  # validated before any state changes
        reseeded = self._apply_seeds(seed)
        if self._kernels is not None:
            return self._reset_compiled(reseeded, forced)
        N = self.num_envs
        everyone = np.arange(N)
        self._next_ready[:] = False
        self._consumed[:] = False
        if forced is not None:
            self._next_E[:, everyone] = self._table.build(self.config, forced)
            self._next_ready[:] = True
        self._seeded_once = False  # a full reset builds only the current episodes
        self._reset_envs(everyone)
        self._seeded_once = True
        self._autoreset = np.zeros(N, dtype=bool)
        return self._observe(), self._info()

    def _apply_seeds(self, seed) -> np.ndarray:
        """Set each sub-environment's stream key and episode counter; True where the key changed."""
        N = self.num_envs
        if seed is None:
            seeds = [None] * N
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(N)]
        else:
            seeds = [None if s is None else int(s) for s in seed]  # raises before any change
            if len(seeds) != N:
                raise ValueError(f"seed list must have num_envs = {N} entries, got {len(seeds)}")
        reseeded = np.zeros(N, dtype=bool)
        for i, s in enumerate(seeds):
            if s is not None:
                self._keys[i], self._episodes[i] = int(s), 0
                reseeded[i] = True
            elif not self._seeded:
                self._keys[i] = int(seeding.np_random(None)[0].integers(2**62))
                reseeded[i] = True
            else:
                self._episodes[i] += 1
        self._seeded = True
        return reseeded

    def _forced_draws(self, options: dict | None) -> DrawBatch | None:
        forced = (options or {}).get("draws")
        if forced is None:
            return None
        if not isinstance(forced, DrawBatch):
            forced = DrawBatch.from_draws(list(forced), self.config.scenario.max_commands)
        if len(forced) != self.num_envs:
            raise ValueError(
                f"options['draws'] must have num_envs = {self.num_envs} entries, got {len(forced)}"
            )
        validate_draws(self.config, forced)
        return forced

    def _columns(self, idx: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        """Episode-table columns of episode ``episodes[j]`` of sub-environment ``idx[j]``."""
        scenario, kc, n_u = self.config.scenario, self._kernels, self.config.scenario.n_uniforms
        if kc is None:
            U = uniforms(self._keys[idx], episodes, n_u)
        else:  # the same bits, compiled
            U = kc.uniforms(self._keys[idx], episodes, n_u, self._threads)
        draws = scenario.sample_batch(U)
        validate_draws(self.config, draws)
        return self._table.build(self.config, draws, self._threads)

    def _prefetch(self, idx: np.ndarray, ahead: int) -> None:
        """Build the episode ``episodes + ahead`` of sub-environments ``idx`` into ``_next_E``."""
        self._next_E[:, idx] = self._columns(idx, self._episodes[idx] + ahead)
        self._next_ready[idx] = True

    def _reset_envs(self, idx: np.ndarray) -> None:
        """Start the next episode of sub-environments ``idx`` (its draw: ``_episodes[idx]``)."""
        cfg, T = self.config, self._table
        missing = idx[~self._next_ready[idx]]
        after = None
        if len(missing):
            # Build this episode and, in the same batch, the one after it.
            both = np.concatenate([missing, missing])
            episodes = np.concatenate([self._episodes[missing], self._episodes[missing] + 1])
            columns = self._columns(both, episodes)
            self._next_E[:, missing] = columns[:, : len(missing)]
            after = columns[:, len(missing) :]
        E = self._E
        E[:, idx] = self._next_E[:, idx]
        self._next_ready[idx] = False
        if after is not None and self._seeded_once:
            self._next_E[:, missing] = after
            self._next_ready[missing] = True
        z = self._z.copy()
        z[:, idx] = E[T.Z0][:, idx]
        self._z = z
        dS = self._dS.copy()
        dS[idx] = E[T.DS0, idx]
        self._dS = dS
        x_c = self._x_c.copy()
        x_c[:, idx] = 0.0
        self._x_c = x_c
        self._next_cmd_time[idx] = E[T.CMD_T.start, idx]
        self._k[idx] = 0
        u = self._u.copy()
        u[idx] = 0.0
        self._u = u
        self._a_prev[idx] = 0.0
        self._obs[3:6, idx] = 0.0
        self._obs[12, idx] = dS[idx] / cfg.params.dS_max
        self._next_event = min(self._next_cmd_time.min(), E[T.MORPH_START].min())
        if self._noisy:
            self._noise_keys[idx] = noise_keys(self._keys[idx], self._episodes[idx])
            self._noise_std[:, idx] = E[T.NOISE][:, idx]
        self._x_meas_prev[:, idx] = self._measure()[:, idx]  # zero rate estimate at reset

    # -- step --------------------------------------------------------------------------------

    def step(self, actions):
        if self._kernels is not None:
            return self._step_compiled(actions)
        N, cfg = self.num_envs, self.config
        a = np.asarray(actions).reshape(-1)
        if a.shape != (N,) or a.dtype.kind != "f" or not math.isfinite(a.sum()):
            a = validate_action(actions, N)[:, 0]  # raises with the details
        u = np.minimum(np.maximum(a.astype(np.float64), -1.0), 1.0) * cfg.elevator_limit
        if cfg.elevator_rate_limit is not None:
            du = cfg.elevator_rate_limit * cfg.dt
            u = np.clip(u, self._u - du, self._u + du)
        zu = self._zu
        zu[:5] = self._z
        zu[5] = u
        z = advance(self._Phi, zu)  # exact zero-order-hold step
        t_last = self._k.max() * cfg.dt
        if t_last + cfg.dt > self._next_event:
            t0 = self._k * cfg.dt
            crossing = (t0 + cfg.dt > self._morph_start) & (t0 < self._morph_end)
            if crossing.any():
                self._morph(np.flatnonzero(crossing), t0, z, u)
        self._z = z
        self._k += 1
        self._u = u
        just_reset = self._autoreset
        any_reset = just_reset.any()
        if any_reset:
            self._episodes[just_reset] += 1
            self._reset_envs(np.flatnonzero(just_reset))
        if any_reset:
            # Prefetch only for sub-environments that do reset, in batches: long episodes never
            # pay for it, crashing ones share one batched build per refill_batch resets.
            self._consumed |= just_reset
            if self._consumed.sum() >= self._refill_batch:
                todo = np.flatnonzero(self._consumed & ~self._next_ready)
                self._consumed[:] = False
                if len(todo):
                    self._prefetch(todo, ahead=1)
        obs = self._observe()
        a_applied = u * (1.0 / cfg.elevator_limit)
        err = np.abs(self._e)
        terms = np.exp(err * (-1.0 / E_SHARP))
        terms += np.maximum(0.0, 1.0 - err * (1.0 / E_WIDE))
        slew = a_applied - self._a_prev
        reward = terms.sum(axis=0) * (0.5 / len(self._tracked_indices))
        reward -= W_ACTION * a_applied**2 + W_SLEW * slew**2  # hfv_gym.reward.step_reward
        self._a_prev = a_applied
        terminated = (np.abs(z[0]) > cfg.alpha_limit) | (np.abs(z[2]) > cfg.theta_limit)
        truncated = self._k >= self.max_episode_steps
        if any_reset:
            reward[just_reset] = 0.0
            terminated[just_reset] = False
            truncated[just_reset] = False
            self._a_prev[just_reset] = 0.0
        info = self._info()
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if done.any():
                final = {
                    "final_obs": obs,
                    "final_info": info,
                    "_final_obs": done,
                    "_final_info": done,
                }
                self._episodes[done] += 1
                self._reset_envs(np.flatnonzero(done))
                obs = self._observe(update_rate=False)
                info = {**self._info(), **final}
        else:
            self._autoreset = done
        return obs, reward, terminated, truncated, info

    # -- pieces ------------------------------------------------------------------------------

    def _morph(self, idx: np.ndarray, t0: np.ndarray, z: np.ndarray, u: np.ndarray) -> None:
        """Integrate the episodes ``idx`` whose step overlaps the morph (rare; batched)."""
        z_new, dS_new = self._morph_update(idx, t0[idx], self._z[:, idx].T, u[idx])
        z[:, idx] = z_new.T
        dS = self._dS.copy()
        dS[idx] = dS_new
        self._dS = dS
        self._obs[12, idx] = dS[idx] / self.config.params.dS_max
        self._next_event = min(self._next_cmd_time.min(), self._E[self._table.MORPH_START].min())

    def _morph_update(self, idx, t0, z, u) -> tuple[np.ndarray, np.ndarray]:
        """``z`` (``(n, 5)``) of episodes ``idx`` after a step from ``t0`` that overlaps the morph,
        and ``dS`` at its end (eq 80); once the morph has settled, the post-morph one-step map
        replaces the episode's map in the table (both backends)."""
        cfg, T = self.config, self._table
        draws = T.draws(self._running(idx))
        z_new = morph_step(cfg.params, draws, cfg.morph_rate, t0, cfg.dt, z, u)
        t1 = t0 + cfg.dt
        dS = np.where(
            t1 >= draws.morph_time,
            draws.morph_amplitude
            * np.tanh(cfg.morph_rate * np.maximum(t1 - draws.morph_time, 0.0)),
            0.0,
        )  # eq 80
        settled = t1 >= draws.morph_time + MORPH_SETTLED / cfg.morph_rate
        if settled.any():
            done = idx[settled]
            after = T.draws(self._running(done))
            Phi = episode_map(cfg, after, after.morph_amplitude)
            self._E[T.PHI.start : T.PHI.stop, done] = Phi.reshape(len(done), 30).T
            self._E[T.MORPH_START, done] = np.inf
            self._E[T.MORPH_END, done] = np.inf
        return z_new, dS

    def _update_commands(self, due: np.ndarray, t: np.ndarray) -> None:
        T = self._table
        idx = np.flatnonzero(due)
        times = self._E[T.CMD_T][:, idx].T  # (n, M)
        j = (times <= t[idx, None] + 1e-9).sum(axis=1) - 1
        values = self._E[T.CMD_V][:, idx].T.reshape(len(idx), -1, 3)
        x_c = self._x_c.copy()
        x_c[:, idx] = values[np.arange(len(idx)), j].T
        self._x_c = x_c
        nxt = np.minimum(j + 1, times.shape[1] - 1)
        self._next_cmd_time[idx] = np.where(
            j + 1 < times.shape[1], times[np.arange(len(idx)), nxt], np.inf
        )
        self._obs[3:6, idx] = x_c[:, idx] * RAD_TO_DEG
        self._next_event = min(self._next_cmd_time.min(), self._E[T.MORPH_START].min())

    def _measure(self) -> np.ndarray:
        x = self._z[:3]
        if not self._noisy:
            return x
        return x + normals(self._noise_keys, self._k).T * self._noise_std

    def _observe(self, update_rate: bool = True) -> np.ndarray:
        """Observations ``(N, 17)``, the layout of :mod:`hfv_gym.observation`.

        Also leaves the tracking errors of the tracked channels in ``self._e`` for the reward.
        """
        cfg = self.config
        if self._k.max() * cfg.dt >= self._next_event - 1e-9:
            t = self._k * cfg.dt
            due = t >= self._next_cmd_time - 1e-9
            if due.any():
                self._update_commands(due, t)
        x = self._measure()
        obs = self._obs
        rows = self._tracked_indices
        if len(rows) == 3:
            e = x - self._x_c
            np.multiply(e, RAD_TO_DEG, out=obs[6:9])
        else:
            e = x[rows, :] - self._x_c[rows, :]
            for j, i in enumerate(rows):
                np.multiply(e[j], RAD_TO_DEG, out=obs[6 + i])
        self._e = e
        np.multiply(x, RAD_TO_DEG, out=obs[0:3])
        if update_rate:
            rate = x - self._x_meas_prev
            np.multiply(rate, RAD_TO_DEG / cfg.dt, out=obs[9:12])
            self._x_meas_prev = x
        else:
            obs[9:12, self._k == 0] = 0.0
        np.multiply(self._u, 1.0 / cfg.elevator_limit, out=obs[13])
        return obs.copy().T

    def _info(self) -> dict:
        return {
            "t": self._k * self.config.dt,
            "state": self._z[:3].T,
            "elevator": self._u,
            "dS": self._dS,
            "disturbance": (self._E[self._table.AMP] * self._z[3]).T,
            "reference": self._x_c.T,
            "inertia": self._E[self._table.INERTIA].copy(),
            "d_mu": self._E[self._table.D_MU].copy(),
        }

    # -- compiled backend (hfv_gym.compiled) -------------------------------------------------

    #: Prefetched episodes per sub-environment: the pool is refilled, in one batched build, when
    #: a sub-environment has used all of its own. The pool holds them and the running episode.
    PREFETCH_DEPTH = 2

    def _init_compiled(self) -> None:
        """State of the compiled step: the layouts of :mod:`hfv_gym.compiled`."""
        kc, N, cfg, T = self._kernels, self.num_envs, self.config, self._table
        self._Q = self.PREFETCH_DEPTH + 1  # pool slots: the running episode's and the prefetched
        threaded = self.num_threads > 1
        self._kernel = kc.advance_envs_threaded if threaded else kc.advance_envs
        # Indexed [row, env] like the numpy path's arrays but stored env-major (transposed
        # views): the kernel then reads each environment's record from one place in memory.
        self._S = np.zeros((N, kc.N_S)).T
        self._E = np.ascontiguousarray(T.empty(N)[: T.HOT].T).T  # the running episodes' hot rows
        self._K = np.zeros((kc.N_K, N), dtype=np.int64)
        self._K[kc.K_BUILT] = -1  # no episode prefetched yet
        self._keys = self._K[kc.K_KEY]  # views: the seeding code writes through them
        self._episodes = self._K[kc.K_EPISODE]
        self._flags = np.zeros((2, N), dtype=np.uint8)
        self._nkey = np.zeros(N, dtype=np.uint64)
        self._no_actions = np.zeros(N)
        self._no_mask = np.zeros(N, dtype=bool)
        self._pool_records = np.zeros((self._Q, N, T.n_rows))  # slot, environment, field
        self._pool = self._pool_records.transpose(0, 2, 1)
        c = np.zeros(kc.N_CFG)
        c[kc.CFG_DT] = cfg.dt
        c[kc.CFG_LIMIT] = cfg.elevator_limit
        rate = cfg.elevator_rate_limit
        c[kc.CFG_DU] = -1.0 if rate is None else rate * cfg.dt
        c[kc.CFG_ALPHA_LIMIT] = cfg.alpha_limit
        c[kc.CFG_THETA_LIMIT] = cfg.theta_limit
        c[kc.CFG_DS_MAX] = cfg.params.dS_max
        c[kc.CFG_MAX_STEPS] = self.max_episode_steps
        c[kc.CFG_N_TRACKED] = len(self._tracked_indices)
        c[kc.CFG_TRACKED : kc.CFG_TRACKED + 3] = cfg.scenario.tracked
        c[kc.CFG_NOISY] = float(self._noisy)
        c[kc.CFG_Q] = self._Q
        c[kc.CFG_SAME_STEP] = float(self.autoreset_mode == AutoresetMode.SAME_STEP)
        c[kc.CFG_M] = T.M
        c[kc.CFG_E_SHARP], c[kc.CFG_E_WIDE] = E_SHARP, E_WIDE
        c[kc.CFG_W_ACTION], c[kc.CFG_W_SLEW] = W_ACTION, W_SLEW
        self._cfg = c
        self._lay = np.array(
            [T.PHI.start, T.Z0.start, T.MORPH_START, T.MORPH_END, T.DS0, T.AMP.start, T.INERTIA,
             T.D_MU, T.NOISE.start, T.CMD_T.start, T.CMD_V.start], dtype=np.int64,
        )  # fmt: skip

    def _refill(self, first: int, last: int) -> None:
        """Build episodes ``episodes + first`` .. ``episodes + last`` of every sub-environment
        that lacks them into the pool, in one batch (episode ``e`` goes to slot ``e % Q``)."""
        kc, K = self._kernels, self._K
        episodes, built = K[kc.K_EPISODE], K[kc.K_BUILT]
        lo = np.maximum(built + 1, episodes + first)
        hi = episodes + last
        count = np.maximum(hi - lo + 1, 0)
        total = int(count.sum())
        if total:
            envs = np.repeat(np.arange(self.num_envs), count)
            offsets = np.cumsum(count) - count
            wanted = lo[envs] + (np.arange(total) - offsets[envs])
            kc.store_columns(self._columns(envs, wanted), self._pool_records, wanted % self._Q,
                             envs, self._threads)  # fmt: skip
        np.maximum(built, hi, out=built)

    def _reset_compiled(self, reseeded: np.ndarray, forced: DrawBatch | None):
        kc, N, K = self._kernels, self.num_envs, self._K
        K[kc.K_BUILT, reseeded] = -1  # a new key invalidates what was prefetched
        self._flags[:] = 0
        everyone = np.arange(N)
        running = K[kc.K_EPISODE] % self._Q
        # The pool is filled at once: the running episode and PREFETCH_DEPTH after it (not
        # topped up by the first step that ends an episode).
        if forced is not None:
            kc.store_columns(self._table.build(self.config, forced, self._threads),
                             self._pool_records, running, everyone, self._threads)  # fmt: skip
            self._refill(1, self._Q - 1)
        else:
            self._refill(0, self._Q - 1)
        self._E[:] = self._pool[running, : self._table.HOT, everyone].T
        obs, reward, terminated, truncated, info = self._outputs()
        self._advance(kc.MODE_BEGIN, np.ones(N, dtype=bool), obs, reward, terminated, truncated,
                      info)  # fmt: skip
        return obs, self._info_from(info)

    def _outputs(self):
        """Fresh output arrays of one step (callers may keep what a step returned)."""
        N = self.num_envs
        return (np.empty((N, N_OBS), dtype=np.float32), np.empty(N), np.empty(N, dtype=bool),
                np.empty(N, dtype=bool), np.empty((N, self._kernels.N_INFO)))  # fmt: skip

    def _advance(self, mode, mask, obs, reward, terminated, truncated, info, actions=None):
        """One call of :func:`hfv_gym.compiled.advance_envs` on this environment's state."""
        if self._threads > 1:  # numba's count is per calling thread: ours for this call
            self._kernels.use_threads(self._threads)
        return self._kernel(
            mode, self._no_actions if actions is None else actions, mask, self._E, self._pool,
            self._S, self._K, self._flags, self._nkey, self._cfg, self._lay, obs, reward,
            terminated, truncated, info,
        )  # fmt: skip

    def _step_compiled(self, actions):
        kc, N = self._kernels, self.num_envs
        a = np.asarray(actions)
        if a.dtype not in _KERNEL_DTYPES or a.shape not in ((N, 1), (N,)):
            a = validate_action(actions, N)  # raises for a wrong shape or non-numeric entries
        a = np.ascontiguousarray(a.reshape(N))  # the layout the kernel is compiled for
        obs, reward, terminated, truncated, info = self._outputs()
        out = (obs, reward, terminated, truncated, info)
        bad, pending, done, starving = self._advance(kc.MODE_STEP, self._no_mask, *out, a)
        if bad:
            validate_action(actions, N)
            raise ValueError(f"action must be finite, got {a[bad - 1]!r} at index {bad - 1}")
        if pending:
            self._morph_compiled()
            done += self._advance(kc.MODE_FINISH, self._no_mask, *out)[2]
        result = self._info_from(info)
        if done and self.autoreset_mode == AutoresetMode.SAME_STEP:
            finished = terminated | truncated
            final = {"final_obs": obs.copy(), "final_info": self._info_from(info.copy()),
                     "_final_obs": finished, "_final_info": finished}  # fmt: skip
            starving += self._advance(kc.MODE_RESTART, finished, *out)[3]
            result = {**self._info_from(info), **final}
        if starving:
            self._refill(1, self._Q - 1)
        return obs, reward, terminated, truncated, result

    def _morph_compiled(self) -> None:
        """Integrate the steps the kernel left pending (they overlap the morph)."""
        kc, cfg, S = self._kernels, self.config, self._S
        idx = np.flatnonzero(self._flags[kc.F_PENDING])
        t0 = self._K[kc.K_STEP, idx] * cfg.dt
        z_new, dS_new = self._morph_update(idx, t0, S[kc.S_Z : kc.S_Z + 5, idx].T, S[kc.S_U, idx])
        S[kc.S_Z : kc.S_Z + 5, idx] = z_new.T
        S[kc.S_DS, idx] = dS_new

    def _info_from(self, buffer: np.ndarray) -> dict:
        """``info`` (the keys of ``_info``) as views of one ``(N, N_INFO)`` buffer."""
        kc = self._kernels
        return {
            "t": buffer[:, kc.I_T],
            "state": buffer[:, kc.I_STATE : kc.I_STATE + 3],
            "elevator": buffer[:, kc.I_ELEVATOR],
            "dS": buffer[:, kc.I_DS],
            "disturbance": buffer[:, kc.I_DISTURBANCE : kc.I_DISTURBANCE + 3],
            "reference": buffer[:, kc.I_REFERENCE : kc.I_REFERENCE + 3],
            "inertia": buffer[:, kc.I_INERTIA],
            "d_mu": buffer[:, kc.I_D_MU],
        }


def default_threads(num_envs: int, backend: str | None = None) -> int:
    """The thread count of ``HFVVectorEnv(num_threads=None)``: numba's own (``NUMBA_NUM_THREADS``,
    the cores unless set lower) from ``HFVVectorEnv.THREADS_FROM_NUM_ENVS`` sub-environments on
    with the numba backend, else one."""
    kernels = backends.kernels(backend)
    if kernels is None or num_envs < HFVVectorEnv.THREADS_FROM_NUM_ENVS:
        return 1
    return kernels.nb.config.NUMBA_NUM_THREADS


_KERNEL_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))  # compiled action types


def _autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """Accept the enum, its value ("SameStep") or its name in any case ("same_step")."""
    if isinstance(mode, AutoresetMode):
        return mode
    for member in AutoresetMode:
        if mode in (member.value, member.name) or str(mode).upper() == member.name:
            return member
    raise ValueError(f"unknown autoreset_mode {mode!r}; valid: {[m.value for m in AutoresetMode]}")
