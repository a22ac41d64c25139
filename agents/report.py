"""The shipped agents as Markdown tables: ``python -m agents.report [--compare N]``.

The first table comes from each agent's ``metadata.json`` (how it was made, its held-out
evaluation) and ``eval_curve.csv`` (when its best model was found). ``--compare N`` adds a
paired comparison with the repaired hybrid NDI on ``pitch-hybrid`` seeds 0..N-1, the
benchmark's seeds: per-seed differences of theta IAE, their median and a 95 % bootstrap
interval of that median (the benchmark, ``hfv-bench run``, is the reference for the full set of
metrics; this is the quick check of an agent against the repair).
"""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np

from agents.registry import TRAINED_DIR, design_model, list_agents, load_agent

COLUMNS = (
    "agent",
    "command",
    "seed",
    "timesteps",
    "best model at",
    "wall time",
    "commit",
    "held-out theta IAE (median, rad s)",
    "terminated",
)


def _best_at(name: str) -> str:
    path = TRAINED_DIR / name / "eval_curve.csv"
    if not path.exists():
        return "-"
    with open(path) as f:
        rows = list(csv.DictReader(f))
    best = max(rows, key=lambda r: float(r["return_mean"]))  # EvalCallback's choice: first max
    return f"{int(best['timesteps']):,}"


def rows() -> list[tuple[str, ...]]:
    out = []
    for name in list_agents():
        meta = json.loads((TRAINED_DIR / name / "metadata.json").read_text())
        ev = meta["heldout_evaluation"]
        first, last = ev["seeds"]
        out.append(
            (
                name,
                f"`{meta['command']}`",
                str(meta["seed"]),
                f"{meta['timesteps']:,}",
                _best_at(name) if meta.get("shipped_model") == "best" else "final",
                f"{meta['wall_seconds'] / 60:.1f} min",
                meta["commit"][:12] + ("-dirty" if meta["commit"].endswith("-dirty") else ""),
                f"{ev['theta_iae_median']:.5f} ({ev['scenario']}, seeds {first}-{last})",
                f"{ev['n_terminated']}/{ev['n_episodes']}",
            )
        )
    return out


def compare(n_seeds: int, reference: str = "repaired-hybrid-ndi", scenario: str = "pitch-hybrid"):
    """Rows of the paired comparison of every shipped agent with ``reference`` on seeds 0..N-1."""
    from agents.evaluate import evaluate
    from agents.residual import make_controller

    seeds = range(n_seeds)
    ref = np.array(
        evaluate(make_controller(reference, design_model()), scenario, seeds)["theta_iae"]
    )
    rng = np.random.default_rng(0)
    out = [(reference, f"{np.median(ref):.5f}", "1.000", "-", "-")]
    for name in list_agents():
        result = evaluate(load_agent(name), scenario, seeds)
        iae = np.array(result["theta_iae"])
        d = iae - ref
        boot = np.median(d[rng.integers(0, len(d), (4000, len(d)))], axis=1)
        lo, hi = np.percentile(boot, [2.5, 97.5])
        out.append(
            (
                name,
                f"{np.median(iae):.5f}",
                f"{np.median(iae) / np.median(ref):.3f}",
                f"{np.median(d):+.5f} [{lo:+.5f}, {hi:+.5f}]",
                f"{result['n_terminated']}/{len(d)}",
            )
        )
    return out


def table(columns, body) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in body])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.report", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--compare",
        type=int,
        default=0,
        metavar="N",
        help="add the paired comparison with the repaired hybrid NDI on seeds 0..N-1",
    )
    args = parser.parse_args(argv)
    print(table(COLUMNS, rows()))
    if args.compare:
        import torch

        torch.set_num_threads(1)
        print()
        print(
            table(
                (
                    f"policy (pitch-hybrid, seeds 0-{args.compare - 1})",
                    "median theta IAE",
                    "ratio to NDI",
                    "paired median difference [95 % CI]",
                    "terminated",
                ),
                compare(args.compare),
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
