"""The winged cone's native ``gymnasium.vector.VectorEnv``: a thin shell over its compiled step.

Reached by ``gymnasium.make_vec("hfv_gym/HFVWingedCone-v0", num_envs=N,
vectorization_mode="vector_entry_point")``. Every step of every sub-environment is one pass of
:func:`hfv_gym.winged_cone.step.advance_envs`; :class:`~hfv_gym.winged_cone.env.WingedConeEnv`
is this environment at ``N = 1``. Episodes are drawn exactly as HFV-v1 draws them (the same
scenarios, the same counter-based streams: sub-environment ``i`` reset with seed ``s + i``
meets the draw HFV-v1 meets with that seed) and prefetched ``PREFETCH_DEPTH`` deep, so an
autoreset happens inside the pass.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from hfv_gym.actuator import Actuator
from hfv_gym.checks import positive_int
from hfv_gym.core import DesignModel, EnvConfig, design_model, make_config
from hfv_gym.numba_tools import use_threads
from hfv_gym.observation import OBS_BOUND, RAD_TO_DEG
from hfv_gym.params import PRESETS
from hfv_gym.reward import E_SHARP, E_WIDE, W_ACTION, W_SLEW
from hfv_gym.scenarios import DrawBatch, Scenario
from hfv_gym.streams import uniforms
from hfv_gym.vector_base import (
    BatchedVectorEnv,
    action_vector,
    episodes_to_build,
    info_rows,
    validate_autoreset_mode,
)
from hfv_gym.winged_cone import step as kernel
from hfv_gym.winged_cone.layouts import CONFIG, COUNTERS, EPISODE, INFO, OBS, STATE
from hfv_gym.winged_cone.linearization import linear_preset
from hfv_gym.winged_cone.trim import CONDITIONS, THROTTLE_RANGE, Trim, trim

#: RK4 substeps per control step: with the ideal elevator the fastest mode is the engine's
#: (10 rad/s), with a servo the servo's (up to 60 rad/s); ``docs/winged-cone.md`` states the
#: error of each against ``solve_ivp``.
SUBSTEPS_IDEAL = 1
SUBSTEPS_SERVO = 2
#: Substeps of a step that overlaps the morph (eq 80's tanh rises in 1 / morph_rate = 1 ms).
MORPH_SUBSTEPS = 50
#: The morph is taken as settled 8 time constants after it starts (tanh(8) = 1 - 2e-7).
MORPH_SETTLED = 8.0
THROTTLE_MODES = ("autothrottle", "trim")


@dataclass(frozen=True)
class Autothrottle:
    """The PI on the airspeed error that holds the throttle: ``beta_c = beta* + kp (V* - V) +
    ki int (V* - V) dt``, within :data:`~hfv_gym.winged_cone.trim.THROTTLE_RANGE`, at the
    control rate. The gains place the airspeed loop (``dV_dot / dbeta = 27.3 ft/s^2`` at the
    Mach 15 trim, the engine ignored) at a double pole of 0.5 rad/s: slow beside the pitch
    loop, fast beside the 20 s episode."""

    kp: float = 1.0 / 27.3  # 1 per (ft/s)
    ki: float = 0.25 / 27.3  # 1 per ft


AUTOTHROTTLE = Autothrottle()
_TRIMS: dict[tuple[str, bool], Trim] = {}


def flight_trim(condition: str, elevator_lift: bool) -> Trim:
    """The (cached) trim of a named condition."""
    if not isinstance(condition, str) or condition not in CONDITIONS:
        raise ValueError(f"unknown flight condition {condition!r}; valid: {sorted(CONDITIONS)}")
    key = (condition, bool(elevator_lift))
    if key not in _TRIMS:
        _TRIMS[key] = trim(condition, elevator_lift=bool(elevator_lift))
    return _TRIMS[key]


def winged_cone_config(scenario, condition: str, elevator_lift: bool, **kwargs) -> EnvConfig:
    """The :class:`hfv_gym.core.EnvConfig` of the winged cone: the scenario and limits as for
    HFV-v1, the vehicle the linear preset of the trim (``wc-m15``, the preset of
    :mod:`hfv_gym.params`, for the Mach 15 cruise)."""
    t = flight_trim(condition, elevator_lift)
    if condition == "wc-m15" and not elevator_lift:
        params = PRESETS["wc-m15"]
    else:
        params = linear_preset(t)
    return make_config(scenario, params=params, **kwargs)


#: ``(key, column or columns)`` of each ``info`` entry in the info buffer.
INFO_ROWS = info_rows(INFO)


class WingedConeVectorEnv(BatchedVectorEnv):
    """``num_envs`` copies of :class:`~hfv_gym.winged_cone.env.WingedConeEnv`, stepped together.

    Arguments are those of ``WingedConeEnv`` plus ``num_envs``, ``max_episode_steps`` (default:
    the scenario's duration over ``dt``), ``autoreset_mode`` (Gymnasium's ``NEXT_STEP`` by
    default; ``SAME_STEP`` puts ``final_obs`` and ``final_info`` into ``info``, as
    stable-baselines3 needs; the semantics of :class:`hfv_gym.vector_env.HFVVectorEnv`) and
    ``num_threads`` (default one: on the loaded two-core machine it was measured on, numba's two
    threads ran the pass at N = 1024 six times slower than one, ``docs/winged-cone.md``; the
    results do not depend on it). ``info`` is a dict of arrays with a leading ``num_envs`` axis.
    """

    PREFETCH_DEPTH = 2
    CHUNKS_PER_THREAD = 4
    INFO_ROWS = INFO_ROWS

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario = "pitch-hybrid",
        dt: float = 0.01,
        condition: str = "wc-m15",
        throttle: str = "autothrottle",
        elevator_lift: bool = False,
        actuator: str | Actuator | None = None,
        elevator_limit_deg: float | None = None,
        elevator_rate_limit_deg: float | None = None,
        sensor_delay_steps: int | None = None,
        sensor_noise: float | None = None,
        alpha_limit_deg: float = 30.0,
        theta_limit_deg: float = 30.0,
        morph_rate: float = 1000.0,
        substeps: int | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        num_threads: int | None = None,
    ) -> None:
        self.num_envs = positive_int("num_envs", num_envs)
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported")
        self.autoreset_mode = validate_autoreset_mode(autoreset_mode)
        if throttle not in THROTTLE_MODES:
            raise ValueError(f"throttle must be one of {THROTTLE_MODES}, got {throttle!r}")
        if not isinstance(elevator_lift, (bool, np.bool_)):
            raise ValueError(f"elevator_lift must be a bool, got {elevator_lift!r}")
        self.config = winged_cone_config(
            scenario, condition, bool(elevator_lift), dt=dt, actuator=actuator,
            elevator_limit_deg=elevator_limit_deg, elevator_rate_limit_deg=elevator_rate_limit_deg,
            sensor_delay_steps=sensor_delay_steps, sensor_noise=sensor_noise,
            alpha_limit_deg=alpha_limit_deg, theta_limit_deg=theta_limit_deg,
            morph_rate=morph_rate,
        )  # fmt: skip
        self.trim = flight_trim(condition, bool(elevator_lift))
        self.condition, self.throttle, self.elevator_lift = condition, throttle, bool(elevator_lift)
        actuated = self.config.scenario.actuated
        if substeps is None:
            substeps = SUBSTEPS_SERVO if actuated else SUBSTEPS_IDEAL
        self.substeps = positive_int("substeps", substeps)
        self.observation_labels = OBS.names
        self.metadata = {"autoreset_mode": self.autoreset_mode, "render_modes": []}
        if max_episode_steps is None:
            max_episode_steps = self.config.steps_per_episode
        self.max_episode_steps = positive_int("max_episode_steps", max_episode_steps)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.single_observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (OBS.size,),
                                                       np.float32)  # fmt: skip
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        if num_threads is None:
            num_threads = 1
        self.num_threads = positive_int("num_threads", num_threads)
        self._threads = min(self.num_threads, kernel.nb.config.NUMBA_NUM_THREADS)
        self._allocate()

    def _allocate(self) -> None:
        N, cfg, t = self.num_envs, self.config, self.trim
        self._Q = self.PREFETCH_DEPTH + 1
        self._M = cfg.scenario.max_commands
        self._F = EPISODE.size + 4 * self._M
        self._pool = np.zeros((self._Q, N, self._F))
        self._S = np.zeros((N, STATE.size))
        self._K = np.zeros((N, COUNTERS.size), dtype=np.int64)
        self._K[:, COUNTERS.at.built] = -1
        self._nkey = np.zeros(N, dtype=np.uint64)
        self._no_actions = np.zeros(N)
        self._no_mask = np.zeros(N, dtype=bool)
        self._counts = np.zeros((1, 3), dtype=np.int64)
        self._counts_threaded = np.zeros((self.CHUNKS_PER_THREAD * self._threads, 3), np.int64)
        self._started = False
        self._seeded = False
        self._noisy = cfg.scenario.sensor_noise.high > 0
        c = np.zeros(CONFIG.size)
        at = CONFIG.at
        tracked = cfg.scenario.tracked
        rate = cfg.elevator_rate_limit
        values = dict(
            dt=cfg.dt, limit=cfg.elevator_limit, inv_limit=1.0 / cfg.elevator_limit,
            du=-1.0 if rate is None else rate * cfg.dt, alpha_limit=cfg.alpha_limit,
            theta_limit=cfg.theta_limit, dS_max=cfg.params.dS_max, area=cfg.params.S,
            max_steps=self.max_episode_steps, tracked_alpha=tracked[0], tracked_q=tracked[1],
            tracked_theta=tracked[2], tracking_scale=0.5 / sum(tracked), noisy=self._noisy,
            slots=self._Q, same_step=self.autoreset_mode == AutoresetMode.SAME_STEP,
            commands=self._M, sharp=-1.0 / E_SHARP, wide=1.0 / E_WIDE,
            w_action=W_ACTION, w_slew=W_SLEW, rate_scale=RAD_TO_DEG / cfg.dt,
            actuated=cfg.scenario.actuated, delayed=cfg.scenario.max_delay > 0,
            substeps=self.substeps, morph_substeps=MORPH_SUBSTEPS, morph_rate=cfg.morph_rate,
            morph_settled=MORPH_SETTLED / cfg.morph_rate, V_trim=t.V, h_trim=t.h,
            alpha_trim=t.alpha, beta_trim=t.beta, delta_trim=t.delta_e,
            elevator_lift=self.elevator_lift, autothrottle=self.throttle == "autothrottle",
            kp=AUTOTHROTTLE.kp, ki=AUTOTHROTTLE.ki, beta_min=THROTTLE_RANGE[0],
            beta_max=THROTTLE_RANGE[1],
        )  # fmt: skip
        if set(values) != set(CONFIG.names):
            raise AssertionError(f"CONFIG fields not set: {set(CONFIG.names) ^ set(values)}")
        for name, value in values.items():
            c[getattr(at, name)] = float(value)
        self._cfg = c

    def design_model(self) -> DesignModel:
        """The nominal design model: the linear preset of the trim (``wc-m15`` at Mach 15),
        nominal inertia, ``d_mu* = 0``, for the classical controllers of ``baselines``; it names
        the flight condition (and the elevator-lift option) of the trim, which a controller of
        the nonlinear model needs."""
        return dataclasses.replace(design_model(self.config), flight_condition=self.condition,
                                   elevator_lift=self.elevator_lift)  # fmt: skip

    @property
    def draws(self) -> DrawBatch:
        """The running episodes' draws (hidden truth)."""
        self._require_reset("draws")
        return self._draws_of(self._pool[self._K[:, COUNTERS.at.episode] % self._Q,
                                         np.arange(self.num_envs)])  # fmt: skip

    # -- episode records -------------------------------------------------------------------------

    def _records(self, draws: DrawBatch) -> np.ndarray:
        """Episode records ``(n, F)`` of ``draws`` (layout ``EPISODE``, then the commands)."""
        n, at, cfg = len(draws), EPISODE.at, self.config
        R = np.zeros((n, self._F))
        R[:, at.inertia] = draws.inertia
        R[:, at.inertia_ratio] = draws.inertia / cfg.params.Iy0
        R[:, at.d_mu] = draws.d_mu
        R[:, EPISODE.slice("amplitude")] = draws.disturbance_amplitude
        R[:, at.frequency] = draws.disturbance_frequency
        R[:, at.phase] = draws.disturbance_phase
        R[:, at.morph_time] = draws.morph_time
        R[:, at.morph_amplitude] = draws.morph_amplitude
        R[:, EPISODE.slice("noise")] = draws.sensor_noise
        R[:, EPISODE.slice("x0")] = draws.x0
        R[:, at.servo_rate] = draws.actuator_rate_limit
        servo = cfg.actuator
        if not servo.ideal:
            R[:, at.servo_gain] = draws.actuator_frequency / (2.0 * servo.damping)
            R[:, at.servo_damping] = 2.0 * servo.damping * draws.actuator_frequency
        R[:, at.delay] = draws.sensor_delay
        R[:, EPISODE.size : EPISODE.size + self._M] = draws.command_times
        R[:, EPISODE.size + self._M :] = draws.command_values.reshape(n, 3 * self._M)
        return R

    def _draws_of(self, R: np.ndarray) -> DrawBatch:
        at, n = EPISODE.at, len(R)
        servo = self.config.actuator
        return DrawBatch(
            inertia=R[:, at.inertia].copy(), d_mu=R[:, at.d_mu].copy(),
            disturbance_amplitude=R[:, EPISODE.slice("amplitude")].copy(),
            disturbance_frequency=R[:, at.frequency].copy(),
            disturbance_phase=R[:, at.phase].copy(), morph_time=R[:, at.morph_time].copy(),
            morph_amplitude=R[:, at.morph_amplitude].copy(),
            command_times=R[:, EPISODE.size : EPISODE.size + self._M].copy(),
            command_values=R[:, EPISODE.size + self._M :].reshape(n, self._M, 3).copy(),
            sensor_noise=R[:, EPISODE.slice("noise")].copy(), x0=R[:, EPISODE.slice("x0")].copy(),
            actuator_frequency=(np.full(n, math.inf) if servo.ideal
                                else R[:, at.servo_damping] / (2.0 * servo.damping)),
            actuator_rate_limit=R[:, at.servo_rate].copy(), sensor_delay=R[:, at.delay].copy(),
        )  # fmt: skip

    def _drawn(self, envs: np.ndarray, episodes: np.ndarray) -> np.ndarray:
        """Records of episode ``episodes[j]`` of sub-environment ``envs[j]``, drawn as HFV-v1
        draws them."""
        scenario = self.config.scenario
        U = uniforms(self._K[envs, COUNTERS.at.key], episodes, scenario.n_uniforms)
        return self._records(scenario.sample_batch(U, self.config.params))

    def _refill(self, first: int, last: int) -> None:
        """Build episodes ``episode + first`` .. ``episode + last`` of every sub-environment
        that lacks them, in one batch."""
        K = self._K
        envs, wanted = episodes_to_build(K[:, COUNTERS.at.episode], K[:, COUNTERS.at.built], first,
                                         last)  # fmt: skip
        if len(envs):
            self._pool[wanted % self._Q, envs] = self._drawn(envs, wanted)

    # -- reset and step --------------------------------------------------------------------------

    def _reset_arrays(self, seed, options):
        """:meth:`reset` with ``info`` as its ``(N, INFO.size)`` buffer."""
        forced = self._forced_draws(options)
        seeds = self._seeds(seed)
        K, at = self._K, COUNTERS.at
        self._apply_seeds(seeds, K[:, at.key], K[:, at.episode])
        K[:, at.built] = K[:, at.episode] - 1  # a reset rebuilds what it starts
        K[:, at.autoreset] = 0
        everyone = np.arange(self.num_envs)
        if forced is not None:
            self._pool[K[:, at.episode] % self._Q, everyone] = self._records(forced)
            K[:, at.built] = K[:, at.episode]
        self._refill(0, self._Q - 1)
        out = self._outputs()
        self._advance(kernel.MODE_BEGIN, np.ones(self.num_envs, dtype=bool), *out)
        self._started = True
        return out[0], out[4]

    def _step_arrays(self, actions):
        """The step's outputs as arrays: ``(obs, reward, terminated, truncated, info buffer
        (N, INFO.size), episodes ended, sub-environments out of prefetched episodes)``, before
        any SAME_STEP restart."""
        self._require_reset("step")
        a = action_vector(actions, self.num_envs)
        out = self._outputs()
        bad, done, starving = self._advance(kernel.MODE_STEP, self._no_mask, *out, a)
        if bad:
            raise ValueError(f"actions must be finite, got {float(a[bad - 1])!r} at index "
                             f"{bad - 1}")  # fmt: skip
        return (*out, done, starving)

    def _restart(self, finished: np.ndarray, out: tuple) -> int:
        """The SAME_STEP autoreset: the next episode of ``finished`` into the step's ``out``."""
        return self._advance(kernel.MODE_RESTART, finished, *out)[2]

    def _outputs(self):
        N = self.num_envs
        return (np.empty((N, OBS.size), dtype=np.float32), np.empty(N), np.empty(N, dtype=bool),
                np.empty(N, dtype=bool), np.empty((N, INFO.size)))  # fmt: skip

    def _advance(self, mode, mask, obs, reward, terminated, truncated, info, actions=None):
        if self._threads > 1:
            use_threads(self._threads)
            run, counts = kernel.advance_envs_threaded, self._counts_threaded
        else:
            run, counts = kernel.advance_envs, self._counts
        bad = run(mode, self._no_actions if actions is None else actions, mask, self._pool,
                  self._S, self._K, self._nkey, self._cfg, obs, reward, terminated, truncated,
                  info, counts)  # fmt: skip
        if bad:
            return bad, 0, 0
        done, starving, non_finite = (counts.sum(axis=0).tolist() if len(counts) > 1
                                      else counts[0].tolist())  # fmt: skip
        if non_finite:
            state = info[:, INFO.slice("state")]
            lost = terminated & ~np.isfinite(self._S[:, : STATE.at.beta]).all(axis=1)
            warnings.warn(
                f"sub-environment(s) {np.flatnonzero(lost).tolist()} reached a non-finite state "
                f"(state {state[lost][0].tolist() if lost.any() else []}): the episode ends as "
                "a loss of control", RuntimeWarning, stacklevel=4,
            )  # fmt: skip
        return 0, done, starving
