"""``hfv-train sweep``: the command line of a sweep."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from pathlib import Path

import yaml

from agents.config import ALGOS
from agents.sweep.driver import run_sweep
from agents.sweep.jobs import is_done, make_jobs
from agents.sweep.spec import SweepSpec
from hfv_gym.util.fresh_processes import MAX_ATTEMPTS, FreshProcesses
from hfv_gym.util.ray_tasks import RayExecutor


def sweep_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hfv-train sweep",
        description="Train every (algo, seed, grid point) job of a sweep; finished jobs are "
        "skipped, interrupted ones resume from their checkpoints.",
    )
    p.add_argument(
        "file",
        nargs="?",
        help="YAML sweep file (algos, seeds, timesteps, scenario, "
        "config, overrides, grid); the options below replace its keys",
    )
    p.add_argument("--algos", help=f"comma-separated algorithms of {list(ALGOS)}")
    p.add_argument("--seeds", help="training seeds: 0-4, 0,2,5 or 0-2,7")
    p.add_argument("--timesteps", type=int, help="environment steps per job (default: zoo file)")
    p.add_argument("--scenario", help="training scenario (default train)")
    p.add_argument("--runs-dir", help="folder of the run directories (default runs)")
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a TrainConfig field for every job, e.g. n_envs=8 (repeatable)",
    )
    p.add_argument(
        "--override",
        action="append",
        default=[],
        metavar="[ALGO.]KEY=VALUE",
        help="a fixed zoo hyperparameter, e.g. ppo.n_epochs=5 (repeatable)",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="[ALGO.]KEY=V1,V2",
        help="a swept zoo hyperparameter, e.g. learning_rate=3e-4,1e-4 (repeatable)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    where.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run on Ray: 'local' starts one here; 'auto', HOST:6379 or "
        "ray://HOST:10001 joins a cluster",
    )
    p.add_argument(
        "--max-attempts",
        type=int,
        default=MAX_ATTEMPTS,
        help=f"attempts per job before it counts as failed (default {MAX_ATTEMPTS})",
    )
    p.add_argument(
        "--ship",
        nargs="?",
        const="best",
        choices=("best", "final"),
        help="copy each finished run into agents/trained/<run name> (the best model, or 'final')",
    )
    p.add_argument("--ship-dir", help="folder to ship into (default agents/trained)")
    p.add_argument(
        "--name",
        help="name of the sweep's record <runs-dir>/sweeps/<name>.json "
        "(default: sweep-<hash of the sweep>)",
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the jobs and their status; run nothing"
    )
    return p


def spec_from_args(args) -> SweepSpec:
    changes = {
        "algos": args.algos,
        "seeds": args.seeds,
        "timesteps": args.timesteps,
        "scenario": args.scenario,
    }
    config = dict(_assignment(s, "--set") for s in args.sets)
    overrides = _nested(dict(_assignment(s, "--override") for s in args.override))
    grid = {}
    for text in args.grid:
        key, value = _assignment(text, "--grid", raw=True)
        grid[key] = [yaml.safe_load(v) for v in value.split(",")]
    grid = _nested(grid)
    if args.file:
        spec = SweepSpec.from_yaml(args.file, **changes)
        return dataclasses.replace(
            spec,
            config={**spec.config, **config},
            overrides=_merge(spec.overrides, overrides),
            grid=_merge(spec.grid, grid),
        )
    if not args.algos or not args.seeds:
        raise ValueError("give a sweep file, or --algos and --seeds")
    changes = {k: v for k, v in changes.items() if v is not None}
    return SweepSpec(**changes, config=config, overrides=overrides, grid=grid)


def _assignment(text: str, flag: str, raw: bool = False):
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"{flag} {text!r}: expected KEY=VALUE")
    key = key.strip().replace("-", "_") if flag == "--set" else key.strip()
    return key, value if raw else yaml.safe_load(value)


def _nested(flat: dict) -> dict:
    """``{"ppo.n_epochs": 5, "gamma": 0.9}`` -> ``{"ppo": {"n_epochs": 5}, "gamma": 0.9}``."""
    out: dict = {}
    for key, value in flat.items():
        algo, dot, rest = key.partition(".")
        if dot and algo in ALGOS:
            out.setdefault(algo, {})[rest] = value
        elif dot:
            raise ValueError(f"{key!r}: {algo!r} is not an algo of {list(ALGOS)}")
        else:
            out[key] = value
    return out


def _merge(a: dict, b: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in a.items()}
    for k, v in b.items():
        out[k] = {**out.get(k, {}), **v} if isinstance(v, dict) else v
    return out


def sweep_main(argv: list[str]) -> int:
    """``hfv-train sweep ...``: 0 when every job finished (and shipped, with ``--ship``), 1 when
    one failed, 2 on bad input."""
    args = sweep_parser().parse_args(argv)
    command = shlex.join(["hfv-train", "sweep", *argv])
    try:
        if args.ray is not None:
            executor = RayExecutor(args.ray, max_attempts=args.max_attempts, num_cpus=1)
        else:
            executor = FreshProcesses(
                args.workers, args.max_attempts, log=lambda m: print(m, file=sys.stderr)
            )
        spec = spec_from_args(args)
        jobs = make_jobs(spec, runs_dir=args.runs_dir)
        if args.ship == "best" and any(j.config.eval_freq <= 0 for j in jobs):
            raise ValueError(
                "--ship best needs evaluations during training (eval_freq > 0); use --ship final"
            )
    except ValueError as err:
        print(f"hfv-train sweep: error: {err}", file=sys.stderr)
        return 2
    name = args.name or f"sweep-{spec.digest()[:10]}"
    if args.dry_run:
        for job in jobs:
            status = "done" if is_done(job) else "to run"
            print(f"{job.name}\t{job.total_timesteps} steps\t{status}\t{job.run_dir}")
        return 0
    record = run_sweep(  # a Ray instance started here (--ray local) stops when the process exits
        jobs,
        executor,
        ship=args.ship,
        ship_dir=Path(args.ship_dir) if args.ship_dir else None,
        name=name,
        spec=spec.to_dict(),
        command=command,
        log=lambda m: print(m, file=sys.stderr),
    )
    for job in record["jobs"]:
        print(f"{job['name']}\t{job['status']}\t{job.get('run_dir', '')}")
    print(record.get("path", ""))
    failed = any(j["status"] == "failed" or "ship_error" in j for j in record["jobs"])
    return 1 if failed else 0
