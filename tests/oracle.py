"""The test oracle: ``HFV-v0`` written out again on Python floats (``OracleEnv``)."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from hfv_gym.core import (
    DesignModel,
    EnvConfig,
    design_model,
    episode_map,
    initial_plant_states,
    make_config,
    validate_draws,
    nominal_servo,
)
from hfv_gym.integration import MORPH_SETTLED, morph_step
from hfv_gym.observation import OBS_BOUND, RAD_TO_DEG
from hfv_gym.reward import E_SHARP, E_WIDE, W_ACTION, W_SLEW
from hfv_gym.scenarios import DrawBatch, EpisodeDraw, Scenario
from hfv_gym.streams import noise_keys, normals, uniforms

N_OBS = 18  # HFV-v1: the ideal elevator's measured deflection is the applied one


def validate_action(action: Any, n: int | None = None) -> np.ndarray:
    """The action as float64 of shape ``(1,)`` (or ``(n, 1)``); ValueError naming a bad one."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"action must be numeric, got {action!r}") from err
    expected = (1,) if n is None else (n, 1)
    if a.shape != expected:
        if n is not None and a.shape == (n,):
            a = a[:, None]
        else:
            raise ValueError(f"action must have shape {expected}, got shape {a.shape}: {action!r}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {action!r}")
    return a


class OracleEnv(gym.Env):
    """An independent implementation of ``HFV-v0``'s step on Python floats, for tests only.

    It shares the episode's draw and maps with the package (``core.episode_map``,
    ``integration.morph_step``, ``streams``) but writes the transition, observation, reward and
    termination out again, term by term: the compiled step (:mod:`hfv_gym.step`) must agree with
    it (observations and states bit for bit, rewards to round-off: the sums are grouped
    differently).
    """

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(
        self,
        scenario: str | Scenario = "paper-hybrid",
        dt: float = 0.01,
        preset: str | None = None,
        params=None,
        elevator_limit_deg: float | None = None,
        elevator_rate_limit_deg: float | None = None,
        sensor_noise: float | None = None,
        alpha_limit_deg: float = 30.0,
        theta_limit_deg: float = 30.0,
        morph_rate: float = 1000.0,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use hfv-view (rerun)")
        self.config: EnvConfig = make_config(
            scenario,
            dt=dt,
            preset=preset,
            params=params,
            elevator_limit_deg=elevator_limit_deg,
            elevator_rate_limit_deg=elevator_rate_limit_deg,
            sensor_noise=sensor_noise,
            alpha_limit_deg=alpha_limit_deg,
            theta_limit_deg=theta_limit_deg,
            morph_rate=morph_rate,
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (N_OBS,), np.float32)
        self._tracked = tuple(float(m) for m in self.config.scenario.tracked)
        self._tracked_indices = tuple(i for i in (0, 1, 2) if self._tracked[i])
        self.draw: EpisodeDraw | None = None

    def design_model(self) -> DesignModel:
        """The nominal design model for classical controllers (no hidden draw)."""
        return design_model(self.config)

    # -- episode -----------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Episode k after reset(seed=s) draws from the counter stream (s, k): nothing that happened
        # in earlier episodes changes it (hfv_gym.streams).
        if seed is not None or not hasattr(self, "_key"):
            self._key = int(seed) if seed is not None else int(self.np_random.integers(2**62))
            self._episode = 0
        else:
            self._episode += 1
        forced = (options or {}).get("draw")
        scenario = self.config.scenario
        if forced is not None:
            draws = DrawBatch.from_draws([forced], scenario.max_commands,
                                         nominal_servo(self.config))
        else:
            draws = scenario.sample_batch(
                uniforms([self._key], [self._episode], scenario.n_uniforms), self.config.params
            )
        self._begin(draws)
        return self._observe()[0], self._info()

    def _begin(self, draws: DrawBatch) -> None:
        cfg = self.config
        validate_draws(cfg, draws)
        self._draws = draws
        self.draw = draws.draw(0)
        self._set_map(episode_map(cfg, draws, 0.0)[0])
        self._morph_start = float(draws.morph_time[0])
        self._morph_end = self._morph_start + MORPH_SETTLED / cfg.morph_rate
        self._morph_pending = math.isfinite(self._morph_start)
        self._z = initial_plant_states(draws)[0].tolist()
        self._k = 0
        self._u = 0.0
        self._u_rate = 0.0
        self._a_prev = 0.0
        self._amplitude = draws.disturbance_amplitude[0]
        self._cmd_index = -1
        self._x_c = (0.0, 0.0, 0.0)
        self._x_meas_prev = None
        self._noise_std = draws.sensor_noise[0]
        self._noise_key = (
            noise_keys([self._key], [self._episode]) if self._noise_std.any() else None
        )

    def step(self, action):
        if type(action) is np.ndarray and action.shape == (1,):
            a = float(action[0])  # fast path for the common case
        else:
            a = float(validate_action(action)[0])
        if not math.isfinite(a):
            raise ValueError(f"action must be finite, got {action!r}")
        cfg = self.config
        u = a * cfg.elevator_limit
        if cfg.elevator_rate_limit is not None:
            du = cfg.elevator_rate_limit * cfg.dt
            u = min(max(u, self._u - du), self._u + du)
        u = min(max(u, -cfg.elevator_limit), cfg.elevator_limit)
        t0 = self._k * cfg.dt
        if self._morph_pending and t0 + cfg.dt > self._morph_start and t0 < self._morph_end:
            draws = self._draws
            z = np.array(self._z)[None]
            self._z = morph_step(cfg.params, draws, cfg.morph_rate, t0, cfg.dt, z, [u])[0].tolist()
            if t0 + cfg.dt >= self._morph_end:
                self._set_map(episode_map(cfg, draws, draws.morph_amplitude)[0])
                self._morph_pending = False
        else:
            self._z = advance_one(self._Phi_rows, self._z, u)
        self._k += 1
        self._u_rate = (u - self._u) / cfg.dt
        self._u = u
        obs, abs_error = self._observe()
        a_applied = u / cfg.elevator_limit
        tracking = 0.0
        for i in self._tracked_indices:
            err = abs_error[i]
            tracking += 0.5 * math.exp(-err / E_SHARP) + 0.5 * max(0.0, 1.0 - err / E_WIDE)
        reward = (
            tracking / len(self._tracked_indices)
            - W_ACTION * a_applied**2
            - W_SLEW * (a_applied - self._a_prev) ** 2
        )  # hfv_gym.reward.step_reward, unrolled on floats for speed
        self._a_prev = a_applied
        alpha, _, theta = self._x_true
        terminated = abs(alpha) > cfg.alpha_limit or abs(theta) > cfg.theta_limit
        return obs, reward, terminated, False, self._info()

    # -- pieces ------------------------------------------------------------------------------

    def _set_map(self, Phi: np.ndarray) -> None:
        """Hold the one-step map as rows of floats for :func:`advance_one`."""
        self._Phi_rows = Phi.tolist()

    def _update_command(self, t: float) -> None:
        times = self.draw.command_times
        j = self._cmd_index
        while j + 1 < len(times) and t >= times[j + 1] - 1e-9:
            j += 1
        if j != self._cmd_index:
            self._cmd_index = j
            self._x_c = tuple(self.draw.command_values[j])

    def _measure(self) -> list[float]:
        x = self._z[:3]
        self._x_true = x
        if self._noise_key is None:
            return x
        n = (normals(self._noise_key, [self._k])[0] * self._noise_std).tolist()
        return [x[0] + n[0], x[1] + n[1], x[2] + n[2]]

    def _dS(self, t: float) -> float:
        if t < self._morph_start:
            return 0.0
        amplitude = self.draw.morph_amplitude
        return amplitude * math.tanh(self.config.morph_rate * (t - self._morph_start))

    def _observe(self) -> tuple[np.ndarray, list[float]]:
        """The observation of :mod:`hfv_gym.observation` (on floats: the step's hot path)."""
        cfg = self.config
        t = self._k * cfg.dt
        self._update_command(t)
        x = self._measure()
        prev, self._x_meas_prev = self._x_meas_prev, x
        x_c, m = self._x_c, self._tracked
        e = [(x[i] - x_c[i]) * m[i] for i in (0, 1, 2)]
        if self._k > 0:
            rate = [(x[i] - prev[i]) / cfg.dt for i in (0, 1, 2)]
        else:
            rate = [0.0, 0.0, 0.0]
        self._dS_now = self._dS(t)
        c = RAD_TO_DEG
        obs = np.array(
            [
                x[0] * c, x[1] * c, x[2] * c,
                x_c[0] * c, x_c[1] * c, x_c[2] * c,
                e[0] * c, e[1] * c, e[2] * c,
                rate[0] * c, rate[1] * c, rate[2] * c,
                self._dS_now / cfg.params.dS_max, self._u / cfg.elevator_limit, *m,
                self._u / cfg.elevator_limit,
            ],
            dtype=np.float32,
        )  # fmt: skip
        return obs, [abs(v) for v in e]

    def _info(self) -> dict:
        t = self._k * self.config.dt
        return {
            "t": t,
            "state": np.array(self._x_true),
            "elevator": self._u,
            "elevator_command": self._u,
            "elevator_rate": self._u_rate,
            "dS": self._dS_now,
            "disturbance": self._amplitude * self._z[3],  # d(t) = a sin(omega t + phase)
            "reference": np.array(self._x_c),
            "inertia": self.draw.inertia,
            "d_mu": self.draw.d_mu,
        }


def advance_one(rows: list[list[float]], z: list[float], u: float) -> list[float]:
    """``z_next = Phi [z; u]`` for one plant on Python floats, the products summed in order."""
    z0, z1, z2, z3, z4 = z
    return [r[0] * z0 + r[1] * z1 + r[2] * z2 + r[3] * z3 + r[4] * z4 + r[5] * u for r in rows]


class OracleVector:
    """``n`` :class:`OracleEnv` stepped side by side with a vector environment's conventions:
    sub-environment ``i`` reset with ``seed + i``, truncation at ``max_episode_steps``, and
    Gymnasium's NEXT_STEP or SAME_STEP autoreset."""

    def __init__(self, n: int, scenario: str, max_episode_steps: int, same_step: bool = False):
        self.envs = [OracleEnv(scenario=scenario) for _ in range(n)]
        self.max_episode_steps = max_episode_steps
        self.same_step = same_step
        self._ended = [False] * n

    def reset(self, seed=None, options=None):
        n = len(self.envs)
        seeds = [seed + i for i in range(n)] if isinstance(seed, int) else seed or [None] * n
        draws = (options or {}).get("draws")
        out = []
        for i, env in enumerate(self.envs):
            forced = None if draws is None else {"draw": draws.draw(i)}
            out.append(env.reset(seed=seeds[i], options=forced))
        self._ended = [False] * n
        return np.array([o for o, _ in out]), [info for _, info in out]

    def step(self, actions):
        rows = []
        for i, env in enumerate(self.envs):
            if self._ended[i] and not self.same_step:
                obs, info = env.reset()
                self._ended[i] = False
                rows.append((obs, 0.0, False, False, info))
                continue
            obs, reward, terminated, _, info = env.step(np.asarray(actions[i], dtype=np.float32))
            truncated = env._k >= self.max_episode_steps
            if (terminated or truncated) and self.same_step:
                obs, info = env.reset()
            self._ended[i] = terminated or truncated
            rows.append((obs, reward, terminated, truncated, info))
        obs, reward, terminated, truncated, infos = zip(*rows)
        return np.array(obs), np.array(reward), np.array(terminated), np.array(truncated), infos
