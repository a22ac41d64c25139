"""The shipped agents as Markdown tables: ``python -m agents.report [--compare N] [--reevaluate]``.

The first table comes from each agent's ``metadata.json`` (how it was made, its held-out
evaluation) and ``eval_curve.csv`` (when its best model was found). ``--compare N`` adds a
paired comparison with the repaired hybrid NDI on ``pitch-hybrid`` seeds 0..N-1, the
benchmark's seeds: per-seed differences of theta IAE, their median with a 95 % percentile
bootstrap interval, rliable's unpaired probability of improvement and the paired win rate
(:func:`hfv_gym.stats.paired_difference`; the benchmark, ``hfv-bench run``, is the reference for
the full set of metrics). ``--reevaluate`` re-runs each shipped model on its held-out seeds and
writes the numbers into its ``metadata.json``, naming this command there.
"""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np

from agents.registry import TRAINED_DIR, design_model, list_agents, load_agent
from hfv_gym.stats import paired_difference

REEVALUATE_COMMAND = "python -m agents.report --reevaluate"
NOT_REEVALUATED = (
    "the training run, with the theta IAE of agents.evaluate at its commit (a rectangle sum from "
    f"row 0, not the benchmark's trapezoid); this model was not shipped, so {REEVALUATE_COMMAND} "
    "cannot re-run it"
)

COLUMNS = (
    "agent",
    "command",
    "seed",
    "timesteps",
    "best model at",
    "wall time",
    "CPU time",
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
                _cpu_time(meta),
                meta["commit"][:12] + ("-dirty" if meta["commit"].endswith("-dirty") else ""),
                f"{ev['theta_iae_median']:.5f} ({_on(meta)}{ev['scenario']}, seeds "
                f"{first}-{last})",
                f"{ev['n_terminated']}/{ev['n_episodes']}",
            )
        )
    return out


def _cpu_time(meta: dict) -> str:
    """The CPU time a run spent; runs made before the clock recorded it say so."""
    if meta.get("cpu_seconds") is None:
        return "not recorded"
    budget = meta.get("cpu_budget")
    spent = f"{meta['cpu_seconds'] / 60:.1f} min"
    return spent + (f" (budget {budget / 60:.0f})" if budget else "")


def _on(meta: dict) -> str:
    """The plant an agent's numbers are of, where it is not the linear plant."""
    plant = meta.get("plant", "linear")
    return "" if plant == "linear" else f"{plant}, "


def compare(n_seeds: int, reference: str = "repaired-hybrid-ndi", scenario: str = "pitch-hybrid"):
    """Rows of the paired comparison of every shipped agent with ``reference`` on seeds 0..N-1
    (the linear plant's agents: ``reference`` flies the linear plant)."""
    from agents.evaluate import evaluate
    from agents.residual import make_controller

    seeds = range(n_seeds)
    from agents.registry import agent_observation_version, agent_plant
    from hfv_gym.plants import DEFAULT_PLANT
    from hfv_gym.scenarios import get_scenario

    ref = np.array(
        evaluate(make_controller(reference, design_model(scenario)), scenario, seeds)["theta_iae"]
    )
    out = [(reference, f"{np.median(ref):.5f}", "1.000", "-", "-", "-", "-")]
    for name in list_agents():
        if agent_observation_version(name) < get_scenario(scenario).min_observation_version:
            continue
        if agent_plant(name) != DEFAULT_PLANT:  # the reference flies the linear plant
            continue
        result = evaluate(load_agent(name), scenario, seeds)
        iae = np.array(result["theta_iae"])
        d = paired_difference(iae, ref)
        out.append(
            (
                name,
                f"{np.median(iae):.5f}",
                f"{np.median(iae) / np.median(ref):.3f}",
                f"{d['median']:+.5f} [{d['median_lo']:+.5f}, {d['median_hi']:+.5f}]",
                f"{d['p_improvement']:.2f}",
                f"{d['win_rate']:.2f}",
                f"{result['n_terminated']}/{len(iae)}",
            )
        )
    return out


def reevaluate(name: str) -> dict:
    """Re-run shipped agent ``name`` on its held-out seeds; write the result into its metadata.

    The shipped model is the one ``final_evaluation[shipped_model]`` describes, so that record is
    replaced too; the other one (a model that was not shipped) cannot be re-run and is marked so.
    """
    from agents.evaluate import evaluate

    path = TRAINED_DIR / name / "metadata.json"
    meta = json.loads(path.read_text())
    held = meta["heldout_evaluation"]
    first, last = held["seeds"]
    plant = meta.get("plant", "linear")
    result = evaluate(load_agent(name), held["scenario"], range(first, last + 1), plant=plant)
    result["evaluated_by"] = REEVALUATE_COMMAND
    meta["heldout_evaluation"] = {k: v for k, v in result.items() if k != "theta_iae"}
    shipped = meta.get("shipped_model", "best")
    for which, record in meta.get("final_evaluation", {}).items():
        if which == shipped:
            meta["final_evaluation"][which] = result
        else:
            record["evaluated_by"] = NOT_REEVALUATED
    path.write_text(json.dumps(meta, indent=2))
    return result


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
    parser.add_argument(
        "--scenario",
        default="pitch-hybrid",
        help="the comparison's scenario (agents of HFV-v0 are left out of an actuated one)",
    )
    parser.add_argument(
        "--reevaluate",
        action="store_true",
        help="re-run every shipped agent on its held-out seeds and update its metadata.json",
    )
    args = parser.parse_args(argv)
    if args.compare or args.reevaluate:
        import torch

        torch.set_num_threads(1)
    if args.reevaluate:
        for name in list_agents():
            reevaluate(name)
    print(table(COLUMNS, rows()))
    if args.compare:
        print()
        print(
            table(
                (
                    f"policy ({args.scenario}, seeds 0-{args.compare - 1})",
                    "median theta IAE",
                    "ratio to NDI",
                    "paired median difference [95 % CI]",
                    "P(improvement), unpaired (rliable)",
                    "paired win rate",
                    "terminated",
                ),
                compare(args.compare, scenario=args.scenario),
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
