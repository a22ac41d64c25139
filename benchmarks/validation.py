"""Design choices made on validation episodes, never on the benchmark's: ``python -m
benchmarks.validation``.

A gain chosen on the seeds a suite reports would be tuned to its own test set. The validation
seeds :data:`VALIDATION_SEEDS` (90000-90015) are disjoint from every suite's seeds (0..49 and the
held-out 1_000_000 + s, :mod:`benchmarks.suite`) and from the learned agents' (training
5_000_000 + ..., selection 10000-10015, held-out 20000-20015, :mod:`agents.config`).

:func:`choose_lqr_integral_weight` re-runs the choice of the LQR's integral weight
(:class:`baselines.gains.LQRGains`): each candidate on ``pitch-hybrid`` at the validation seeds,
scored by the medians of :mod:`hfv_gym.metrics`: the lowest theta IAE among the weights whose
overshoot stays within :data:`MAX_OVERSHOOT`.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from baselines.gains import LQRGains
from baselines.lqr import LQRIntegral
from benchmarks.metrics import episode_metrics
from benchmarks.rollout import rollout
from hfv_gym.vector_env import HFVVectorEnv

VALIDATION_SEEDS = tuple(range(90_000, 90_016))
VALIDATION_SCENARIO = "pitch-hybrid"
#: Integral weights tried: a half-decade ladder.
LQR_INTEGRAL_WEIGHTS = (10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0, 10000.0, 30000.0)
#: Largest median theta overshoot (%) a chosen gain may cause.
MAX_OVERSHOOT = 1.0
THETA_IAE = ("theta", "iae")
THETA_OVERSHOOT = ("theta", "overshoot")
ELEVATOR_TV = ("elevator", "control_tv")


def validation_medians(
    policy, scenario: str = VALIDATION_SCENARIO, seeds=VALIDATION_SEEDS
) -> dict[tuple[str, str], float]:
    """Medians over ``seeds`` of the benchmark's metrics of ``policy`` on ``scenario``, keyed by
    ``(channel, metric)`` (:mod:`hfv_gym.metrics`)."""
    traj = rollout(policy, scenario, seeds)
    values: dict[tuple[str, str], list[float]] = {}
    for i in range(len(traj.seeds)):
        for channel, metric, value in episode_metrics(traj, i):
            values.setdefault((channel, metric), []).append(value)
    return {key: float(np.median(v)) for key, v in values.items()}


def choose_lqr_integral_weight(
    weights=LQR_INTEGRAL_WEIGHTS, scenario: str = VALIDATION_SCENARIO, seeds=VALIDATION_SEEDS
) -> tuple[float, dict[float, dict[tuple[str, str], float]]]:
    """The integral weight (``LQRGains.Q[3]``) with the lowest median theta IAE among those whose
    median theta overshoot is at most :data:`MAX_OVERSHOOT`, and every weight's medians.

    The other weights stay those of :class:`LQRGains`. Ties go to the smaller weight.
    """
    weights = [float(w) for w in weights]
    if not weights or any(not np.isfinite(w) or w <= 0 for w in weights):
        raise ValueError(f"weights must be a non-empty list of positive numbers, got {weights!r}")
    design = HFVVectorEnv(num_envs=1, scenario=scenario).design_model()
    base = LQRGains()
    scores = {}
    for w in weights:
        gains = dataclasses.replace(base, Q=(*base.Q[:3], w))
        scores[w] = validation_medians(LQRIntegral(design, gains), scenario, seeds)
    admissible = [w for w in sorted(scores) if scores[w][THETA_OVERSHOOT] <= MAX_OVERSHOOT]
    if not admissible:
        raise ValueError(
            f"no integral weight in {weights} keeps the median theta overshoot within "
            f"{MAX_OVERSHOOT} %: {[scores[w][THETA_OVERSHOOT] for w in weights]}"
        )
    best = min(admissible, key=lambda w: scores[w][THETA_IAE])
    return best, scores


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.validation", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--scenario",
        default=VALIDATION_SCENARIO,
        help=f"scenario of the validation episodes (default {VALIDATION_SCENARIO})",
    )
    args = parser.parse_args(argv)
    first, last = VALIDATION_SEEDS[0], VALIDATION_SEEDS[-1]
    best, scores = choose_lqr_integral_weight(scenario=args.scenario)
    print(f"LQR integral weight on {args.scenario}, seeds {first}-{last} (medians):")
    print("| weight | theta IAE (rad s) | theta overshoot (%) | elevator total variation (rad) |")
    print("|---:|---:|---:|---:|")
    for w, m in scores.items():
        print(
            f"| {w:g}{' (chosen)' if w == best else ''} | {m[THETA_IAE]:.5f} | "
            f"{m[THETA_OVERSHOOT]:.3f} | {m[ELEVATOR_TV]:.4f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
