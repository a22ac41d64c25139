"""Speed of the nonlinear winged cone (``hfv_gym/HFVWingedCone-v0``) against named anchors.

The protocol is :mod:`benchmarks.perf`'s: actions drawn in advance, our environment and its
anchor timed alternately in one process, the best of ``repeats`` rounds kept for each. Goals
(issue 16.8): the vector env at ``N = 1024`` at least half of CartPole-v1's native vector env
(random actions, autoresets included), the single step at most twice Pendulum-v1's.
"""

from __future__ import annotations

import warnings

import gymnasium as gym

import hfv_gym
from benchmarks.perf import _single_step_us, _vector_steps_per_second
from hfv_gym.perf_record import perf_record


def winged_cone_figures(repeats: int = 5, quick: bool = False,
                        scenario: str = "pitch-hybrid") -> list[dict]:  # fmt: skip
    """The records ``perf_record`` makes: single step against Pendulum-v1; vector env at
    ``N = 1024`` (default threads and one thread) against CartPole-v1's native vector env."""
    warnings.filterwarnings("ignore", module="gymnasium")
    n_single = 3_000 if quick else 20_000
    ours = min(_single_step_us(lambda: gym.make(hfv_gym.ENV_ID_WINGED_CONE, scenario=scenario),
                               n_single) for _ in range(repeats))  # fmt: skip
    anchor = min(_single_step_us(lambda: gym.make("Pendulum-v1"), n_single)
                 for _ in range(repeats))  # fmt: skip
    records = [perf_record(f"winged cone env.step via gymnasium.make ({scenario})", "us/step",
                           ours, "Pendulum-v1 via gymnasium.make", anchor, "<= 2.0")]  # fmt: skip
    n = 1024
    steps = 100 if quick else 400
    for threads in (None, 1):

        def make_ours(threads=threads):
            return gym.make_vec(
                hfv_gym.ENV_ID_WINGED_CONE,
                num_envs=n,
                scenario=scenario,
                num_threads=threads,
                vectorization_mode="vector_entry_point",
            )

        def make_anchor():
            return gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")

        best = best_anchor = 0.0
        for _ in range(repeats):
            best = max(best, _vector_steps_per_second(make_ours, steps))
            best_anchor = max(best_anchor, _vector_steps_per_second(make_anchor, steps))
        setup = "default threads" if threads is None else "1 thread"
        records.append(perf_record(
            f"winged cone vector env [{setup}], random actions, N = {n} ({scenario})", "steps/s",
            best, f"CartPole-v1 native vector env, random actions, N = {n}", best_anchor,
            ">= 0.5" if threads is None else "report",
        ))  # fmt: skip
    return records


if __name__ == "__main__":
    from benchmarks.perf import format_table

    print(format_table(winged_cone_figures(repeats=3, quick=True)))
