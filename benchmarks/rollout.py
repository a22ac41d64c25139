"""Run a policy on a scenario for a list of seeds and record everything: the one evaluator loop.

Every policy goes through :func:`rollout` the same way: a native vector environment with one
sub-environment per seed, reset with exactly those seeds, so every policy meets the same inertia,
``d_mu*``, disturbance, morph and command draws (common random numbers). A policy is anything
with stable-baselines3's ``predict(observation, state, episode_start, deterministic)``.
:func:`rollout_batch` runs several (scenario, seeds) jobs in lockstep with one ``predict`` call
per step for all of them (the benchmark suite's units); each job's record is the same as alone.

A job names its plant (:data:`benchmarks.suite.PLANTS`): ``"linear"``, HFV-v1's
:class:`~hfv_gym.vector_env.HFVVectorEnv` on the scenario's preset, or ``"winged-cone"``, the
nonlinear :class:`~hfv_gym.winged_cone.vector_env.WingedConeVectorEnv` at its Mach 15 trim. Both
draw an episode from its seed by the same counter-based streams, so a seed is the same inertia,
``d_mu*``, disturbance and commands on either.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from benchmarks.suite import PLANTS, WINGED_CONE_PRESET
from hfv_gym.constraints import Constraints
from hfv_gym.core import DesignModel, EnvConfig, design_model, make_config
from hfv_gym.params import VehicleParams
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
    elevator_rate: np.ndarray  # (T+1, N) its rate, rad/s (ideal: the step's change over dt)
    dS: np.ndarray  # (T+1, N) m^2
    disturbance: np.ndarray  # (T+1, N, 3) d(t)
    action: np.ndarray  # (T, N) normalised action
    reward: np.ndarray  # (T, N)
    alive: np.ndarray  # (T+1, N) bool
    terminated: np.ndarray  # (N,) bool: loss of control
    tracked: tuple[bool, bool, bool]
    elevator_limit: float  # rad
    elevator_rate_limit: np.ndarray  # (N,) each episode's servo rate limit, rad/s; inf: none
    params: VehicleParams  # the vehicle that ran (its nominal values; the draws hold the rest)
    constraints: Constraints  # the scenario's limits of the constraint metrics
    draws: DrawBatch
    plant: str = "linear"  # the plant that ran (benchmarks.suite.PLANTS)
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T+1, N, ...)
    predict_seconds: float = 0.0  # wall time spent in policy.predict

    @property
    def n_steps(self) -> int:
        return len(self.t) - 1

    def episode_length(self) -> np.ndarray:
        """Number of recorded rows (samples) per episode, ``(N,)``."""
        return self.alive.sum(axis=0)


def _plant(plant: str) -> str:
    if plant not in PLANTS:
        raise ValueError(f"unknown plant {plant!r}; valid plants: {list(PLANTS)}")
    return plant


def plant_config(plant: str, scenario: str | Scenario) -> EnvConfig:
    """The :class:`~hfv_gym.core.EnvConfig` ``plant`` builds for ``scenario``: on the winged
    cone, the scenario on the trim's linear preset ``wc-m15`` (which the scenario must name)."""
    scenario = get_scenario(scenario)
    if _plant(plant) == "linear":
        return make_config(scenario)
    if scenario.preset != WINGED_CONE_PRESET:
        raise ValueError(f"scenario {scenario.name!r} on the winged cone must have preset "
                         f"{WINGED_CONE_PRESET!r} (its linearization at trim), got "
                         f"{scenario.preset!r}")  # fmt: skip
    from hfv_gym.winged_cone.vector_env import winged_cone_config  # numba: only when needed

    return winged_cone_config(scenario, WINGED_CONE_PRESET, False)


def plant_design_model(plant: str, scenario: str | Scenario) -> DesignModel:
    """The design model a controller is built on for ``scenario`` on ``plant``: the linear
    model it runs on, or on the winged cone its linearization at trim (the vector env's
    ``design_model()``)."""
    return design_model(plant_config(plant, scenario))


def make_vector_env(plant: str, num_envs: int, scenario: Scenario, max_steps: int | None,
                    observation_version: int = 1, **kwargs):  # fmt: skip
    """The native vector environment of ``plant``; the winged cone observes HFV-v1's layout
    only, so a policy of another observation version is refused by name."""
    if _plant(plant) == "linear":
        return HFVVectorEnv(num_envs=num_envs, scenario=scenario, max_episode_steps=max_steps,
                            observation_version=observation_version, **kwargs)  # fmt: skip
    if observation_version != 1:
        raise ValueError(f"the winged cone has HFV-v1's observation only; the policy observes "
                         f"HFV-v{observation_version}")  # fmt: skip
    plant_config(plant, scenario)  # the preset check
    from hfv_gym.winged_cone.vector_env import WingedConeVectorEnv

    return WingedConeVectorEnv(num_envs=num_envs, scenario=scenario, condition=WINGED_CONE_PRESET,
                               max_episode_steps=max_steps, **kwargs)  # fmt: skip


def rollout(
    policy: Policy,
    scenario: str | Scenario,
    seeds,
    *,
    policy_name: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
    plant: str = "linear",
) -> Trajectory:
    """Run ``policy`` deterministically on ``scenario``, one episode per seed, and record it."""
    return rollout_batch(policy, [(scenario, seeds, plant)], policy_name=policy_name,
                         env_kwargs=env_kwargs, max_steps=max_steps)[0]  # fmt: skip


def rollout_batch(
    policy: Policy,
    jobs,
    *,
    policy_name: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
) -> list[Trajectory]:
    """:func:`rollout` of several ``(scenario, seeds)`` or ``(scenario, seeds, plant)`` jobs in
    lockstep, one trajectory each (the plant is ``"linear"`` where not named).

    Each job has its own vector environment, reset with its own seeds, exactly as in
    :func:`rollout`; only the policy is shared: every step it gets the stacked observations of all
    jobs in one ``predict`` call. A controller's per-call overhead then counts once per step,
    not once per job. Rows are independent (a policy's state is per environment), so each
    trajectory equals what :func:`rollout` records for that job alone, up to floating-point
    summation order in batched matrix products.
    """
    jobs = [_job(job) for job in jobs]
    if not jobs:
        raise ValueError("rollout_batch needs at least one (scenario, seeds) job")
    kwargs = {"observation_version": getattr(policy, "observation_version", 1), **(env_kwargs or {})}
    plants = [plant for _, _, plant in jobs]
    jobs = [(sc, seeds) for sc, seeds, _ in jobs]
    venvs = [make_vector_env(plant, len(seeds), sc, max_steps, **kwargs)
             for (sc, seeds), plant in zip(jobs, plants)]  # fmt: skip
    sizes = [len(seeds) for _, seeds in jobs]
    bounds = np.cumsum([0] + sizes)
    slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
    N, T = int(bounds[-1]), max(v.max_episode_steps for v in venvs)
    recs, obs_parts, draws = [], [], []
    for venv, (_, seeds) in zip(venvs, jobs):
        obs, info = venv.reset(seed=[int(s) for s in seeds])
        draws.append(venv.draws)  # before any autoreset replaces a finished episode's column
        rec = _Recorder(venv.max_episode_steps, len(seeds), obs.shape[1])
        rec.record(0, obs, info)
        recs.append(rec)
        obs_parts.append(obs)
    obs = np.concatenate(obs_parts)
    state, episode_start = None, np.ones(N, dtype=bool)
    diagnostics: dict[str, np.ndarray] = {}
    has_diagnostics = callable(getattr(policy, "diagnostics", None))
    spent = 0.0
    for k in range(T):
        active = [j for j, rec in enumerate(recs) if rec.last is None]
        if not active:
            break
        tic = time.perf_counter()
        action, state = policy.predict(obs, state=state, episode_start=episode_start,
                                       deterministic=True)  # fmt: skip
        spent += time.perf_counter() - tic
        if has_diagnostics:
            running = np.zeros(N, dtype=bool)
            for j in active:
                running[slices[j]] = True
            _store(diagnostics, k, T, policy.diagnostics(state), running)
        episode_start = np.zeros(N, dtype=bool)
        action = np.asarray(action, dtype=np.float32).reshape(N, 1)
        for j in active:
            rec, sl = recs[j], slices[j]
            obs_j, reward, terminated, truncated, info = venvs[j].step(action[sl])
            rec.step(k, action[sl, 0], obs_j, reward, terminated, truncated, info)
            obs[sl] = obs_j
            if rec.last is not None:  # its final row repeats the last controller state
                for value in diagnostics.values():
                    value[k + 1, sl] = value[k, sl]
    name = policy_name or getattr(policy, "label", type(policy).__name__)
    out = []
    for j, ((scenario, seeds), venv, rec, sl) in enumerate(zip(jobs, venvs, recs, slices)):
        last = rec.last if rec.last is not None else venv.max_episode_steps
        cut = last + 1
        out.append(Trajectory(
            scenario=scenario.name,
            policy=name,
            seeds=seeds,
            dt=venv.config.dt,
            t=np.arange(cut) * venv.config.dt,
            state=rec.state[:cut],
            reference=rec.reference[:cut],
            observation=rec.observation[:cut],
            elevator=rec.elevator[:cut],
            elevator_rate=rec.elevator_rate[:cut],
            dS=rec.dS[:cut],
            disturbance=rec.disturbance[:cut],
            action=rec.action[:last],
            reward=rec.reward[:last],
            alive=rec.alive[:cut],
            terminated=rec.terminated_any,
            tracked=scenario.tracked,
            elevator_limit=venv.config.elevator_limit,
            elevator_rate_limit=np.asarray(draws[j].actuator_rate_limit, dtype=float),
            params=venv.config.params,
            constraints=scenario.constraints,
            draws=draws[j],
            plant=plants[j],
            diagnostics={key: v[:cut, sl] for key, v in diagnostics.items()},
            predict_seconds=spent * len(seeds) / N,  # shared calls, split by rows
        ))  # fmt: skip
    return out


def _job(job) -> tuple[Scenario, np.ndarray, str]:
    if not isinstance(job, (tuple, list)) or len(job) not in (2, 3):
        raise ValueError(f"a job is (scenario, seeds) or (scenario, seeds, plant), got {job!r}")
    plant = job[2] if len(job) == 3 else "linear"
    return get_scenario(job[0]), _seeds(job[1]), _plant(plant)


def _seeds(seeds) -> np.ndarray:
    seeds = np.asarray(list(seeds), dtype=np.int64)
    if seeds.ndim != 1 or len(seeds) == 0:
        raise ValueError(f"seeds must be a non-empty list of integers, got {seeds!r}")
    return seeds


class _Recorder:
    def __init__(self, T: int, N: int, n_obs: int):
        self.state = np.zeros((T + 1, N, 3))
        self.reference = np.zeros((T + 1, N, 3))
        self.observation = np.zeros((T + 1, N, n_obs), dtype=np.float32)
        self.elevator = np.zeros((T + 1, N))
        self.elevator_rate = np.zeros((T + 1, N))
        self.dS = np.zeros((T + 1, N))
        self.disturbance = np.zeros((T + 1, N, 3))
        self.action = np.zeros((T, N), dtype=np.float32)
        self.reward = np.zeros((T, N))
        self.done = np.zeros(N, dtype=bool)
        self.alive = np.ones((T + 1, N), dtype=bool)
        self.terminated_any = np.zeros(N, dtype=bool)
        self.T = T
        self.last: int | None = None  # number of steps taken, once every episode has ended

    def step(self, k: int, action, obs, reward, terminated, truncated, info) -> None:
        """Record step ``k`` (from row ``k`` to ``k + 1``)."""
        self.action[k], self.reward[k] = action, reward
        self.record(k + 1, obs, info)
        self.alive[k + 1] = self.alive[k] & ~self.done
        self.terminated_any |= terminated & self.alive[k]
        self.done = self.done | terminated | truncated
        if self.done.all() or k + 1 >= self.T:
            self.last = k + 1

    def record(self, k: int, obs, info) -> None:
        # Rows of finished episodes are frozen at their last value (the autoreset is not recorded).
        keep = ~self.done
        everyone = k == 0 or not self.done.any()  # the common case: a plain copy
        for name, value in (("state", info["state"]), ("reference", info["reference"]),
                            ("observation", obs), ("elevator", info["elevator"]),
                            ("elevator_rate", info["elevator_rate"]),
                            ("dS", info["dS"]), ("disturbance", info["disturbance"])):  # fmt: skip
            row = getattr(self, name)
            if everyone:
                row[k] = value
            else:
                row[k] = np.where(_expand(keep, value), value, row[k - 1])


def _expand(mask: np.ndarray, value: np.ndarray) -> np.ndarray:
    return mask.reshape(mask.shape + (1,) * (np.ndim(value) - 1))


def _store(diagnostics: dict, k: int, T: int, values: dict, rows: np.ndarray) -> None:
    """Write row ``k`` of each diagnostic for the environments ``rows`` (a mask) still running."""
    for name, value in values.items():
        value = np.asarray(value)
        if name not in diagnostics:
            diagnostics[name] = np.full((T + 1,) + value.shape, np.nan)
        diagnostics[name][k, rows] = value[rows]
