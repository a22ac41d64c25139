"""Speed figures against named anchors, measured in one run: ``hfv-bench perf``.

Two protocols for the vector environment: random actions (the usual throughput measure; both
environments crash and autoreset every few dozen steps, so the cost of starting an episode, an
exact matrix exponential per episode here, weighs heavily) and a stabilising feedback that keeps
episodes long (the policy is not timed), which measures the stepping itself. With random
actions the vector environment is timed in two configurations: the default (on numba's threads
from ``HFVVectorEnv.THREADS_FROM_NUM_ENVS`` sub-environments on) is judged against the goal; one
thread, the like-for-like match for CartPole's single-threaded numpy step, is reported beside it.

Every figure is a record ``{"figure", "unit", "ours", "anchor_name", "anchor", "ratio", "goal"}``
with ``ratio = ours / anchor``. Our environment and its anchor are timed alternately in the same
process with the same protocol (actions drawn in advance from the action space, so the policy
costs nothing), and the best of ``repeats`` rounds is kept for each, which filters out the
other core's noise without favouring either side.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import hfv_gym
from hfv_gym.perf_record import perf_record
from hfv_gym.vector_env import HFVVectorEnv, default_threads

Record = dict


record = perf_record  # hfv_gym.perf_record, by the short name the benchmark modules use


def _single_step_us(make: Callable[[], gym.Env], n_steps: int) -> float:
    """Mean wall time of ``env.step`` (wrappers included), resets excluded, in microseconds."""
    env = make()
    actions = np.random.default_rng(0).uniform(-1, 1, (n_steps,) + env.action_space.shape)
    actions = actions.astype(env.action_space.dtype)
    env.reset(seed=0)
    spent = 0.0
    clock = time.perf_counter
    for a in actions:
        tic = clock()
        _, _, terminated, truncated, _ = env.step(a)
        spent += clock() - tic
        if terminated or truncated:
            env.reset()
    return spent / n_steps * 1e6


def _vector_steps_per_second(make: Callable[[], gym.vector.VectorEnv], n_steps: int) -> float:
    """Environment steps per second of ``venv.step`` with random actions, autoresets included."""
    venv = make()
    space = venv.action_space
    rng = np.random.default_rng(0)
    if isinstance(space, gym.spaces.Box):
        actions = rng.uniform(-1, 1, (n_steps,) + space.shape).astype(space.dtype)
    else:
        actions = rng.integers(0, 2, (n_steps,) + space.shape)
    venv.reset(seed=0)
    tic = time.perf_counter()
    for a in actions:
        venv.step(a)
    return n_steps * venv.num_envs / (time.perf_counter() - tic)


def _vector_flying_steps_per_second(make, policy, n_steps: int) -> float:
    """Steps per second of ``venv.step`` alone while ``policy`` (untimed) keeps episodes long."""
    venv = make()
    obs, _ = venv.reset(seed=0)
    spent = 0.0
    clock = time.perf_counter
    for _ in range(n_steps):
        a = policy(obs)
        tic = clock()
        obs, *_ = venv.step(a)
        spent += clock() - tic
    return n_steps * venv.num_envs / spent


def _cartpole_balance(obs: np.ndarray) -> np.ndarray:
    """Push toward the side the pole falls to: balances CartPole for hundreds of steps."""
    return (obs[:, 2] + 0.5 * obs[:, 3] > 0).astype(np.int64)


def _hfv_pole_placement():
    """State feedback placing the nominal closed-loop poles at -4, -5, -6 (keeps the plant up)."""
    from scipy.signal import place_poles

    A, B = hfv_gym.linear_model(hfv_gym.make_params())
    K = place_poles(A, B, [-4.0, -5.0, -6.0]).gain_matrix[0]
    limit = np.deg2rad(10.0)

    def policy(obs: np.ndarray) -> np.ndarray:
        e = np.deg2rad(np.stack([obs[:, 0], obs[:, 1], obs[:, 2] - obs[:, 5]], axis=1))
        return np.clip(-(e @ K) / limit, -1, 1)[:, None].astype(np.float32)

    return policy


def _best_pair(
    n: int,
    scenario: str,
    repeats: int,
    quick: bool,
    measure,
    num_threads: int | None = None,
) -> tuple[float, float]:
    """Best of ``repeats`` alternating rounds for our vector env and CartPole's, ``N = n``."""
    steps = max(100 if quick else 300, (50_000 if quick else 400_000) // n)
    flying = measure is _vector_flying_steps_per_second
    ours_args = (_hfv_pole_placement(),) if flying else ()
    anchor_args = (_cartpole_balance,) if flying else ()

    def make_ours():
        return gym.make_vec(hfv_gym.ENV_ID, num_envs=n, scenario=scenario,
                            num_threads=num_threads,
                            vectorization_mode="vector_entry_point")  # fmt: skip

    def make_anchor():
        return gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")

    ours = anchor = 0.0
    for _ in range(repeats):
        ours = max(ours, measure(make_ours, *ours_args, steps))
        anchor = max(anchor, measure(make_anchor, *anchor_args, steps))
    return ours, anchor


def env_figures(
    scenario: str = "paper-hybrid", repeats: int = 5, quick: bool = False
) -> list[Record]:
    """The environment's figures: single step against Pendulum-v1, vector against CartPole-v1."""
    warnings.filterwarnings("ignore", module="gymnasium")
    n_single = 5_000 if quick else 20_000
    ours_single = min(
        _single_step_us(lambda: gym.make(hfv_gym.ENV_ID, scenario=scenario), n_single)
        for _ in range(repeats)
    )
    anchor_single = min(
        _single_step_us(lambda: gym.make("Pendulum-v1"), n_single) for _ in range(repeats)
    )
    records = [
        record(f"env.step via gymnasium.make ({scenario})", "us/step", ours_single,
               "Pendulum-v1 via gymnasium.make", anchor_single, "<= 1.0"),
    ]  # fmt: skip
    # The goal is judged on the default configuration: on numba's threads from
    # HFVVectorEnv.THREADS_FROM_NUM_ENVS sub-environments on (CartPole's numpy step uses one
    # core); one thread is reported beside it.
    for threads in (None, 1):
        default = threads is None
        for n in (1, 64, 1024, 8192):
            if not default and n < HFVVectorEnv.THREADS_FROM_NUM_ENVS:
                continue  # the same configuration as the default's below its thread threshold
            ours, anchor = _best_pair(
                n, scenario, repeats, quick, _vector_steps_per_second, threads
            )
            used = default_threads(n) if threads is None else threads
            setup = f"{used} thread{'s' if used > 1 else ''}" + (", default" if default else "")
            records.append(
                record(f"vector env [{setup}], random actions, N = {n} ({scenario})", "steps/s",
                       ours, f"CartPole-v1 native vector env, random actions, N = {n}", anchor,
                       ">= 1.0" if n >= 1024 and default else "report"),
            )  # fmt: skip
    for n in (1024, 8192):
        ours, anchor = _best_pair(n, scenario, repeats, quick, _vector_flying_steps_per_second)
        used = default_threads(n)
        records.append(
            record(f"vector env [default, {used} thread{'s' if used > 1 else ''}], stabilising "
                   f"feedback, N = {n} ({scenario})", "steps/s", ours,
                   f"CartPole-v1 native vector env, balancing heuristic, N = {n}", anchor,
                   "report"),
        )  # fmt: skip
    return records


def actuated_figures(repeats: int = 5, quick: bool = False) -> list[Record]:
    """The step with the elevator servo (``pitch-actuated``) beside the ideal one (``pitch-hybrid``,
    the same flight), timed in alternating rounds of one run: single and vector. Random actions
    are the servo's worst case (its mode changes in most steps, which are then taken in pieces);
    a stabilising feedback is the flying case."""
    warnings.filterwarnings("ignore", module="gymnasium")
    ideal, actuated = "pitch-hybrid", "pitch-actuated"
    n_single = 5_000 if quick else 20_000
    single = {sc: min(_single_step_us(lambda sc=sc: gym.make(hfv_gym.ENV_ID, scenario=sc),
                                      n_single) for _ in range(repeats))
              for sc in (ideal, actuated)}  # fmt: skip
    records = [
        record(f"env.step via gymnasium.make ({actuated})", "us/step", single[actuated],
               f"the same, ideal elevator ({ideal})", single[ideal], "<= 1.5"),
    ]  # fmt: skip

    def make(sc, n):
        return lambda: gym.make_vec(hfv_gym.ENV_ID, num_envs=n, scenario=sc,
                                    vectorization_mode="vector_entry_point")  # fmt: skip

    for n in (1024, 8192):
        steps = max(100 if quick else 300, (50_000 if quick else 400_000) // n)
        for label, measure, args in (
            ("random actions", _vector_steps_per_second, ()),
            ("stabilising feedback", _vector_flying_steps_per_second, (_hfv_pole_placement(),)),
        ):
            rate = {ideal: 0.0, actuated: 0.0}
            for _ in range(repeats):
                for sc in rate:
                    rate[sc] = max(rate[sc], measure(make(sc, n), *args, steps))
            records.append(
                record(f"vector env [default], {label}, N = {n} ({actuated})", "ns/env-step",
                       1e9 / rate[actuated], f"the same, ideal elevator ({ideal})",
                       1e9 / rate[ideal], "<= 1.5"),
            )  # fmt: skip
    return records


def format_table(records: list[Record]) -> str:
    lines = [f"{'figure':58s} {'ours':>12s} {'anchor':>12s} {'ratio':>7s}  goal   anchor name"]
    for r in records:
        lines.append(
            f"{r['figure'][:58]:58s} {r['ours']:12.4g} {r['anchor']:12.4g} {r['ratio']:7.3f}  "
            f"{r['goal']:6s} {r['anchor_name']} [{r['unit']}]"
        )
    return "\n".join(lines)
