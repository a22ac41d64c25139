"""The training curves of the shipped agents: ``python -m agents.curves`` writes
``agents/trained/training_curves.png`` from each agent's ``train_curve.csv`` (mean training
episode return, from the TensorBoard logs) and ``eval_curve.csv`` (held-out theta IAE during
training, seeds 10000+ of the evaluation scenario). The repaired hybrid NDI's IAE on the same
seeds is computed here and drawn as the reference line.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from agents.config import EVAL_SEED
from agents.registry import TRAINED_DIR, list_agents
from hfv_gym.util.provenance import commit


def _read(path: Path) -> dict[str, list[float]]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in (rows[0] if rows else {})}


def reference_iae(scenario: str, n_episodes: int, controller: str = "repaired-hybrid-ndi",
                  plant: str = "linear") -> float:  # fmt: skip
    """Median theta IAE of a classical controller on the evaluation seeds used during training,
    on ``plant``."""
    from agents.evaluate import evaluate
    from agents.registry import design_model
    from agents.residual import make_controller

    policy = make_controller(controller, design_model(scenario, plant=plant))
    seeds = range(EVAL_SEED, EVAL_SEED + n_episodes)
    return evaluate(policy, scenario, seeds, plant=plant)["theta_iae_median"]


def plot(folder: Path = TRAINED_DIR, out: Path | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in list_agents() if (folder / n / "eval_curve.csv").exists()]
    if not names:
        raise ValueError(f"no shipped agent in {folder} has an eval_curve.csv")
    fig, (ax_r, ax_e) = plt.subplots(1, 2, figsize=(11, 4))
    scenarios = set()
    for name in names:
        meta = json.loads((folder / name / "metadata.json").read_text())
        label = (
            f"{name} ({meta['timesteps'] / 1e6:.2g} M steps, {meta['wall_seconds'] / 60:.0f} min)"
        )
        if (folder / name / "train_curve.csv").exists():
            train = _read(folder / name / "train_curve.csv")
            ax_r.plot(train["timesteps"], train["ep_rew_mean"], label=label)
        curve = _read(folder / name / "eval_curve.csv")
        ax_e.plot(curve["timesteps"], curve["theta_iae_median"], marker=".", label=label)
        config = meta["config"]
        scenarios.add((config["eval_scenario"], config["eval_episodes"],
                       meta.get("plant", "linear")))  # fmt: skip
    for scenario, n, plant in sorted(scenarios):
        ax_e.axhline(
            reference_iae(scenario, n, plant=plant),
            color="k",
            ls="--",
            lw=1,
            label=f"repaired-hybrid-ndi, same seeds ({scenario}"
            f"{'' if plant == 'linear' else ', ' + plant})",
        )
    ax_r.set(
        xscale="log",
        xlabel="environment steps",
        ylabel="mean training episode return",
        title="Training return (train scenario)",
    )
    ax_e.set(
        xscale="log",
        xlabel="environment steps",
        ylabel="median theta IAE (rad s)",
        yscale="log",
        title=f"Held-out evaluation (seeds {EVAL_SEED}+)",
    )
    for ax in (ax_r, ax_e):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.text(0.01, 0.01, f"python -m agents.curves | commit {commit()}", fontsize=7, color="0.4")
    out = out or folder / "training_curves.png"
    fig.savefig(out, dpi=110)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.curves", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output PNG (default: agents/trained/)"
    )
    args = parser.parse_args(argv)
    print(plot(out=args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
