"""Design choices made on validation episodes, never on the benchmark's: ``python -m
benchmarks.validation``.

A gain chosen on the seeds a suite reports would be tuned to its own test set. The validation
seeds :data:`VALIDATION_SEEDS` (90000-90015) are disjoint from every suite's seeds (0..49 and the
held-out 1_000_000 + s, :mod:`benchmarks.suite`) and from the learned agents' (training
5_000_000 + ..., selection 10000-10015, held-out 20000-20015, :mod:`agents.config`).

:func:`choose_lqr_integral_weight` re-runs the choice of the LQR's integral weight
(:class:`baselines.gains.LQRGains`): each candidate on ``pitch-hybrid`` at the validation seeds,
scored by :mod:`hfv_gym.metrics`: the lowest median theta IAE among the weights whose theta
overshoot stays within :data:`MAX_OVERSHOOT` % on :data:`OVERSHOOT_QUANTILE` of the episodes
(a larger integral weight keeps lowering the IAE while the overshoot of some inertia draws grows).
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
LQR_INTEGRAL_WEIGHTS = (10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0)
#: A chosen gain keeps the theta overshoot within MAX_OVERSHOOT % on this fraction of episodes.
OVERSHOOT_QUANTILE = 0.9
MAX_OVERSHOOT = 1.0


def validation_values(
    policy, scenario: str = VALIDATION_SCENARIO, seeds=VALIDATION_SEEDS
) -> dict[tuple[str, str], np.ndarray]:
    """Per-episode values of the benchmark's metrics (:mod:`hfv_gym.metrics`) of ``policy`` on
    ``scenario`` at ``seeds``, keyed by ``(channel, metric)``."""
    traj = rollout(policy, scenario, seeds)
    values: dict[tuple[str, str], list[float]] = {}
    for i in range(len(traj.seeds)):
        for channel, metric, value in episode_metrics(traj, i):
            values.setdefault((channel, metric), []).append(value)
    return {key: np.array(v) for key, v in values.items()}


def lqr_scores(values: dict[tuple[str, str], np.ndarray]) -> dict[str, float]:
    """What the choice looks at: the median theta IAE (rad s) and the theta overshoot (%), its
    median and its :data:`OVERSHOOT_QUANTILE` quantile over the episodes."""
    overshoot = values[("theta", "overshoot")]
    return {
        "theta_iae": float(np.median(values[("theta", "iae")])),
        "overshoot_median": float(np.median(overshoot)),
        "overshoot_quantile": float(np.quantile(overshoot, OVERSHOOT_QUANTILE)),
        "elevator_tv": float(np.median(values[("elevator", "control_tv")])),
    }


def choose_lqr_integral_weight(
    weights=LQR_INTEGRAL_WEIGHTS, scenario: str = VALIDATION_SCENARIO, seeds=VALIDATION_SEEDS
) -> tuple[float, dict[float, dict[str, float]]]:
    """The integral weight (``LQRGains.Q[3]``) with the lowest median theta IAE among those that
    keep the overshoot within :data:`MAX_OVERSHOOT` on :data:`OVERSHOOT_QUANTILE` of the
    episodes, and every weight's :func:`lqr_scores`.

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
        scores[w] = lqr_scores(validation_values(LQRIntegral(design, gains), scenario, seeds))
    admissible = [w for w in sorted(scores) if scores[w]["overshoot_quantile"] <= MAX_OVERSHOOT]
    if not admissible:
        raise ValueError(
            f"no integral weight in {weights} keeps the theta overshoot within {MAX_OVERSHOOT} % "
            f"on {OVERSHOOT_QUANTILE * 100:g} % of the episodes: "
            f"{[scores[w]['overshoot_quantile'] for w in weights]}"
        )
    best = min(admissible, key=lambda w: scores[w]["theta_iae"])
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
    print(f"LQR integral weight on {args.scenario}, seeds {first}-{last}:")
    q = f"{OVERSHOOT_QUANTILE * 100:g} %"
    print(
        "| weight | median theta IAE (rad s) | median overshoot (%) | "
        f"{q} quantile of overshoot (%) | median elevator total variation (rad) |"
    )
    print("|---:|---:|---:|---:|---:|")
    for w, m in scores.items():
        print(
            f"| {w:g}{' (chosen)' if w == best else ''} | {m['theta_iae']:.5f} | "
            f"{m['overshoot_median']:.2f} | {m['overshoot_quantile']:.2f} | "
            f"{m['elevator_tv']:.4f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
