"""Copy a finished run into ``agents/trained/<name>/``: the files a user needs, nothing more.

``hfv-train ship runs/ppo_train_s0 ppo`` copies the best model (``model.zip``), its VecNormalize
statistics, ``metadata.json`` (with the shipped model's held-out evaluation first), the held-out
evaluation curve and the training-return curve extracted from the TensorBoard logs, and writes
``manifest.json`` (:mod:`agents.manifest`) over them. The folder is replaced as a whole: no file
of an earlier agent of the same name stays behind.

``hfv-train ship --manifest-only agents/trained/<name> ...`` (or ``python -m agents.ship``) writes
the manifest of folders already shipped, after their files have been checked by hand.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

from agents.manifest import write_manifest
from agents.registry import TRAINED_DIR
from hfv_gym.util.atomic import replace_folder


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
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{name}.shipping."))
    try:
        _copy_run(run_dir, which, model, normalizer, meta_path, staging)
        write_manifest(staging)
        _replace_folder(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out


def _copy_run(run_dir: Path, which: str, model: Path, normalizer: Path, meta_path, out: Path):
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


def _replace_folder(new: Path, out: Path) -> None:
    """Put the folder ``new`` at ``out``; an existing ``out`` is moved aside first, then removed."""
    os.chmod(new, 0o755)  # mkdtemp makes it private
    replace_folder(new, out)


def _tensorboard_curve(tb_dir: Path, tag: str) -> list[tuple[int, float]]:
    """The scalar ``tag`` over the run's attempts (``tb/attempt_<k>_from_<steps>``).

    An attempt's events count up to the steps a later attempt resumed from: a killed attempt's
    events after its last checkpoint belong to steps the run redid.
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    attempts = []
    for folder in Path(tb_dir).glob("*"):
        m = re.fullmatch(r"attempt_(\d+)_from_(\d+)", folder.name)
        if folder.is_dir():  # a folder of another layout: one attempt from 0
            key = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
            attempts.append((key, folder))
    attempts.sort()
    rows: dict[int, float] = {}
    for i, (_, folder) in enumerate(attempts):
        until = min((later for (_, later), _ in attempts[i + 1 :]), default=None)
        for events in sorted(folder.glob("**/events.out.tfevents.*")):
            acc = EventAccumulator(str(events.parent), size_guidance={"scalars": 0})
            acc.Reload()
            if tag in acc.Tags().get("scalars", []):
                rows.update(
                    {
                        e.step: float(e.value)
                        for e in acc.Scalars(tag)
                        if until is None or e.step <= until
                    }
                )
    return sorted(rows.items())


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hfv-train ship", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", nargs="?", help="a finished run directory (runs/<name>)")
    parser.add_argument("name", nargs="?", help="name of the shipped agent (agents/trained/<name>)")
    parser.add_argument(
        "--which",
        choices=("best", "final"),
        default="best",
        help="ship the best model on the validation seeds, or the final one",
    )
    parser.add_argument(
        "--manifest-only",
        nargs="+",
        metavar="FOLDER",
        help="write the manifest.json of these shipped agents' folders (no run is copied)",
    )
    args = parser.parse_args(argv)
    if args.manifest_only:
        if args.run_dir is not None:
            parser.error("--manifest-only takes agent folders, not a run directory and a name")
        for folder in args.manifest_only:
            print(write_manifest(Path(folder)))
        return 0
    if args.name is None:
        parser.error("give a run directory and a name (or --manifest-only FOLDER...)")
    print(ship(args.run_dir, args.name, args.which))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
