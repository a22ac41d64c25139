"""Run a policy on a scenario for a list of seeds and record everything: the one evaluator loop.

Every policy goes through :func:`rollout` the same way: a native vector environment with one
sub-environment per seed, reset with exactly those seeds, so every policy meets the same inertia,
``d_mu*``, disturbance, morph and command draws (common random numbers). A policy is anything
with stable-baselines3's ``predict(observation, state, episode_start, deterministic)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from hfv_gym.scenarios import DrawBatch, Scenario, get_scenario
from hfv_gym.vector_env import HFVVectorEnv


class Policy(Protocol):
    def predict(self, observation, state=None, episode_start=None, deterministic=True): ...


@dataclass
class Trajectory:
    """Episodes of one policy on one scenario, one column per seed; time on the first axis.

    Arrays with ``T + 1`` rows hold values at ``t = 0, dt, ..., T dt``; ``action`` and ``reward``
    (``T`` rows) belong to the step from row ``k`` to ``k + 1``. ``alive[k, i]`` is False once
    episode ``i`` has ended (terminated at or before row ``k - 1``); rows past the end repeat
    nothing meaningful and must be masked.
    """

    scenario: str
    policy: str
    seeds: np.ndarray  # (N,)
    dt: float
    t: np.ndarray  # (T+1,) s
    state: np.ndarray  # (T+1, N, 3) true [alpha, q, theta], rad, rad/s, rad
    reference: np.ndarray  # (T+1, N, 3) rad
    observation: np.ndarray  # (T+1, N, 17) what the policy saw
    elevator: np.ndarray  # (T+1, N) deflection held over the previous step, rad
    dS: np.ndarray  # (T+1, N) m^2
    disturbance: np.ndarray  # (T+1, N, 3) d(t)
    action: np.ndarray  # (T, N) normalised action
    reward: np.ndarray  # (T, N)
    alive: np.ndarray  # (T+1, N) bool
    terminated: np.ndarray  # (N,) bool: loss of control
    tracked: tuple[bool, bool, bool]
    elevator_limit: float  # rad
    draws: DrawBatch
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T+1, N, ...)
    predict_seconds: float = 0.0  # wall time spent in policy.predict

    @property
    def n_steps(self) -> int:
        return len(self.t) - 1

    def episode_length(self) -> np.ndarray:
        """Number of recorded rows (samples) per episode, ``(N,)``."""
        return self.alive.sum(axis=0)


def rollout(
    policy: Policy,
    scenario: str | Scenario,
    seeds,
    *,
    policy_name: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
) -> Trajectory:
    """Run ``policy`` deterministically on ``scenario``, one episode per seed, and record it."""
    scenario = get_scenario(scenario)
    seeds = np.asarray(list(seeds), dtype=np.int64)
    if seeds.ndim != 1 or len(seeds) == 0:
        raise ValueError(f"seeds must be a non-empty list of integers, got {seeds!r}")
    venv = HFVVectorEnv(num_envs=len(seeds), scenario=scenario, max_episode_steps=max_steps,
                        **(env_kwargs or {}))  # fmt: skip
    N, T = len(seeds), venv.max_episode_steps
    obs, info = venv.reset(seed=[int(s) for s in seeds])
    draws = venv.draws  # before any autoreset replaces a finished episode's column
    rec = _Recorder(T, N, obs.shape[1])
    rec.record(0, obs, info)
    alive = np.ones((T + 1, N), dtype=bool)
    terminated_any = np.zeros(N, dtype=bool)
    state, episode_start = None, np.ones(N, dtype=bool)
    diagnostics: dict[str, np.ndarray] = {}
    has_diagnostics = callable(getattr(policy, "diagnostics", None))
    spent = 0.0
    last = T
    for k in range(T):
        tic = time.perf_counter()
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        spent += time.perf_counter() - tic
        if has_diagnostics:
            _store(diagnostics, k, T, policy.diagnostics(state))
        episode_start = np.zeros(N, dtype=bool)
        action = np.asarray(action, dtype=np.float32).reshape(N, 1)
        obs, reward, terminated, truncated, info = venv.step(action)
        rec.action[k], rec.reward[k] = action[:, 0], reward
        rec.record(k + 1, obs, info)
        alive[k + 1] = alive[k] & ~rec.done
        terminated_any |= terminated & alive[k]
        rec.done = rec.done | terminated | truncated
        if rec.done.all():
            last = k + 1
            break
    if has_diagnostics:
        _store(diagnostics, last, T, policy.diagnostics(state))
    cut = last + 1
    return Trajectory(
        scenario=scenario.name,
        policy=policy_name or getattr(policy, "label", type(policy).__name__),
        seeds=seeds,
        dt=venv.config.dt,
        t=np.arange(cut) * venv.config.dt,
        state=rec.state[:cut],
        reference=rec.reference[:cut],
        observation=rec.observation[:cut],
        elevator=rec.elevator[:cut],
        dS=rec.dS[:cut],
        disturbance=rec.disturbance[:cut],
        action=rec.action[:last],
        reward=rec.reward[:last],
        alive=alive[:cut],
        terminated=terminated_any,
        tracked=scenario.tracked,
        elevator_limit=venv.config.elevator_limit,
        draws=draws,
        diagnostics={k: v[:cut] for k, v in diagnostics.items()},
        predict_seconds=spent,
    )


class _Recorder:
    def __init__(self, T: int, N: int, n_obs: int):
        self.state = np.zeros((T + 1, N, 3))
        self.reference = np.zeros((T + 1, N, 3))
        self.observation = np.zeros((T + 1, N, n_obs), dtype=np.float32)
        self.elevator = np.zeros((T + 1, N))
        self.dS = np.zeros((T + 1, N))
        self.disturbance = np.zeros((T + 1, N, 3))
        self.action = np.zeros((T, N), dtype=np.float32)
        self.reward = np.zeros((T, N))
        self.done = np.zeros(N, dtype=bool)

    def record(self, k: int, obs, info) -> None:
        # Rows of finished episodes are frozen at their last value (the autoreset is not recorded).
        keep = ~self.done
        if k == 0:
            keep = np.ones_like(keep)
        for name, value in (("state", info["state"]), ("reference", info["reference"]),
                            ("observation", obs), ("elevator", info["elevator"]),
                            ("dS", info["dS"]), ("disturbance", info["disturbance"])):  # fmt: skip
            row = getattr(self, name)
            row[k] = np.where(_expand(keep, value), value, row[k - 1] if k else value)


def _expand(mask: np.ndarray, value: np.ndarray) -> np.ndarray:
    return mask.reshape(mask.shape + (1,) * (np.ndim(value) - 1))


def _store(diagnostics: dict, k: int, T: int, values: dict) -> None:
    for name, value in values.items():
        value = np.asarray(value)
        if name not in diagnostics:
            diagnostics[name] = np.full((T + 1,) + value.shape, np.nan)
        diagnostics[name][k] = value
