"""``hfv-train``: train one agent (``hfv-train --algo sac --seed 3 --timesteps 200000``), or a
subcommand: ``hfv-train ship <run_dir> <name>`` copies a finished run into ``agents/trained``.

The first word routes: a word of :data:`SUBCOMMANDS` goes to its handler with the remaining
arguments (``ship``, ``sweep``); anything else is the options of one training run, which
map one to one onto the fields of :class:`agents.config.TrainConfig`.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from collections.abc import Callable

from agents.config import ALGOS, TrainConfig
from hfv_gym.plants import PLANTS


def _ship(argv: list[str]) -> int:
    from agents.ship import main as ship_main

    return ship_main(argv)


#: First positional word -> handler of the remaining arguments.
def _sweep(argv: list[str]) -> int:
    from agents.sweep.cli import sweep_main

    return sweep_main(argv)


SUBCOMMANDS: dict[str, Callable[[list[str]], int]] = {"ship": _ship, "sweep": _sweep}


def train_parser() -> argparse.ArgumentParser:
    """One option per field of TrainConfig, its docstring as help."""
    parser = argparse.ArgumentParser(
        prog="hfv-train",
        description="Train a stable-baselines3 agent on HFV-v1, or with --plant winged-cone on "
        "HFVWingedCone-v0 (resumes its run directory). "
        f"Subcommands: {', '.join(SUBCOMMANDS)}.",
    )
    helps = TrainConfig.fields_help()
    for field in dataclasses.fields(TrainConfig):
        flag = "--" + field.name.replace("_", "-")
        default = field.default
        kind = {"int": int, "float": float, "str": str}.get(str(field.type).split(" |")[0], str)
        if field.name == "progress_bar":
            parser.add_argument(
                "--no-progress-bar",
                dest="progress_bar",
                action="store_false",
                help="hide the progress bar",
            )
        elif field.name in ("algo", "plant"):
            choices = ALGOS if field.name == "algo" else tuple(PLANTS)
            parser.add_argument(flag, choices=choices, default=default,
                                help=f"{helps[field.name]} (default: {default})")  # fmt: skip
        else:
            parser.add_argument(
                flag,
                type=kind,
                default=default,
                help=f"{helps.get(field.name, '')} (default: {default})",
            )
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:
        return SUBCOMMANDS[argv[0]](argv[1:])
    args = train_parser().parse_args(argv)
    try:
        config = TrainConfig(**vars(args))
    except ValueError as e:
        print(f"hfv-train: error: {e}", file=sys.stderr)
        return 2
    from agents.train import train

    run_dir = train(config, command=shlex.join(["hfv-train", *argv]))
    print(run_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
