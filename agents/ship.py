"""Copy a finished run into ``agents/trained/<name>/``: the files a user needs, nothing more.

``hfv-train ship runs/ppo_train_s0 ppo`` copies the best model (``model.zip``), its VecNormalize
statistics, ``metadata.json`` (with the shipped model's held-out evaluation first), the held-out
evaluation curve and the training-return curve extracted from the TensorBoard logs.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

from agents.registry import TRAINED_DIR


def ship(run_dir: str | Path, name: str, which: str = "best", dest: Path = TRAINED_DIR) -> Path:
    run_dir = Path(run_dir)
    meta_path = run_dir / "metadata.json"
    if not meta_path.exists():
        raise ValueError(f"{run_dir} has no metadata.json: the run has not finished")
    if which == "best":
        model, normalizer = (
            run_dir / "best" / "best_model.zip",
            run_dir / "best" / "vecnormalize.pkl",
        )
    elif which == "final":
        model, normalizer = run_dir / "final_model.zip", run_dir / "final_vecnormalize.pkl"
    else:
        raise ValueError(f"which must be 'best' or 'final', got {which!r}")
    if not model.exists():
        raise ValueError(f"{model} does not exist")
    out = Path(dest) / name
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model, out / "model.zip")
    if normalizer.exists():
        shutil.copyfile(normalizer, out / "vecnormalize.pkl")
    metadata = json.loads(meta_path.read_text())
    metadata["shipped_model"] = which
    metadata["run_dir"] = str(run_dir)
    metadata["heldout_evaluation"] = {
        k: v for k, v in metadata["final_evaluation"][which].items() if k != "theta_iae"
    }
    (out / "metadata.json").write_text(json.dumps(metadata, indent=2))
    if (run_dir / "eval_curve.csv").exists():
        shutil.copyfile(run_dir / "eval_curve.csv", out / "eval_curve.csv")
    rows = _tensorboard_curve(run_dir / "tb", "rollout/ep_rew_mean")
    if rows:
        with open(out / "train_curve.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["timesteps", "ep_rew_mean"])
            writer.writerows(rows)
    return out


def _tensorboard_curve(tb_dir: Path, tag: str) -> list[tuple[int, float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    rows: dict[int, float] = {}
    for events in sorted(Path(tb_dir).glob("**/events.out.tfevents.*")):
        acc = EventAccumulator(str(events.parent), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            rows.update({e.step: float(e.value) for e in acc.Scalars(tag)})
    return sorted(rows.items())


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hfv-train ship", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a finished run directory (runs/<name>)")
    parser.add_argument("name", help="name of the shipped agent (agents/trained/<name>)")
    parser.add_argument(
        "--which",
        choices=("best", "final"),
        default="best",
        help="ship the best model on the evaluation seeds, or the final one",
    )
    args = parser.parse_args(argv)
    print(ship(args.run_dir, args.name, args.which))
    return 0
