"""``hfv-bench``: run the suite, measure speed, re-render a report.

hfv-bench run --quick                      # every classical controller and shipped agent
hfv-bench run --policies ndi-hybrid,repaired-hybrid-ndi --workers 2 --out results/mine
hfv-bench run --scenario-file mine.yaml --policies lqr-integral --seeds 4   # a custom scenario
hfv-bench run --ray local                  # the same units as Ray tasks
hfv-bench perf --json perf.json            # the speed figures of every layer, one run
hfv-bench report results/quick             # re-render report.md, report.html and figures
hfv-bench screenshot results/quick/report.html report.png   # the page in headless Chromium
hfv-bench leaderboard add results/quick    # the run's rows into results/leaderboard.csv
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import hashlib
import importlib
import importlib.metadata
import inspect
import json
import os
import platform
import signal
import sys
import time
from pathlib import Path

from benchmarks import budget
from benchmarks.policies import (
    check_names,
    make_policy,
    plugin_of,
    runs_on,
    valid_names,
    winged_cone_condition,
)
from benchmarks.rollout import plant_design_model
from benchmarks.runner import (
    ResultStore,
    make_executor,
    make_units,
    run_units,
    source_fingerprint,
    winged_cone_not_buildable,
)
from benchmarks.suite import PLANTS, SWEEPS, Suite, get_suite, scenario_suite
from hfv_gym.core import design_model, make_config
from hfv_gym.scenario_file import load_scenario
from hfv_gym.util.atomic import atomic_write
from hfv_gym.util.provenance import commit

# pandas and the report (scipy.stats) are imported by the commands that use them: a spawned
# worker of `hfv-bench run` imports this module first, and ends with a killed run once it has.

DEFAULT_WORKERS = min(2, os.cpu_count() or 1)
VERSIONED = (
    "hfv-gym",
    "numpy",
    "numba",
    "scipy",
    "gymnasium",
    "torch",
    "stable-baselines3",
    "sb3-contrib",
    "control",
    "pandas",
    "pyarrow",
    "matplotlib",
)


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def _list(text: str | None) -> list[str] | None:
    return None if text is None else [s.strip() for s in text.split(",") if s.strip()]


def _terminate_as_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def chosen_suite(args) -> tuple[Suite, dict | None]:
    """The suite ``hfv-bench run`` runs: a named suite (``--scenarios`` of it, ``--seeds``
    first seeds) or the one scenario of ``--scenario-file`` on as many seeds as the named suite
    gives each scenario (or ``--seeds``); with the file's path and sha256 for the metadata."""
    suite = get_suite("quick" if args.quick else args.suite)
    if args.scenario_file is None:
        if args.scenarios:
            suite = suite.select(_list(args.scenarios))
        return (suite if args.seeds is None else suite.first_seeds(args.seeds)), None
    if args.scenarios:
        raise ValueError("--scenarios picks scenarios of a suite: not with --scenario-file")
    scenario = load_scenario(args.scenario_file)
    n_seeds = len(suite.scenarios[0].seeds) if args.seeds is None else args.seeds
    digest = hashlib.sha256(Path(args.scenario_file).read_bytes()).hexdigest()
    return scenario_suite(scenario, n_seeds), {"path": args.scenario_file, "sha256": digest}


def plugin_provenance(policies) -> dict[str, dict]:
    """Where each plugin policy of a run came from: its factory, distribution and version, and
    the fingerprint of its source (:mod:`benchmarks.plugins`)."""
    from benchmarks.plugins import fingerprint

    out = {}
    for name in policies:
        plugin = plugin_of(name)
        if plugin is not None:
            out[name] = {"factory": plugin.value, "distribution": plugin.distribution,
                         "version": plugin.version, "fingerprint": fingerprint(plugin)}  # fmt: skip
    return out


def cmd_run(args) -> int:
    import pandas as pd

    from benchmarks import report

    # a plain `kill` then stops the workers too, and the next run resumes (benchmarks.runner)
    signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    suite, scenario_file = chosen_suite(args)
    # every policy by default; runs_on keeps those of baselines.NONLINEAR_ONLY to the
    # winged-cone cells
    policies = check_names(_list(args.policies)) if args.policies else valid_names()
    if not policies:
        raise ValueError(
            "no policies to run: baselines.CONTROLLERS is empty and no agents are shipped"
        )
    # Fail fast, before any work: unknown names, agents for another space, a controller that
    # cannot be built on one of the design models the cells will build it on.
    # On the winged-cone group a design method that fails on that vehicle is reported instead.
    for name in policies:
        designs = dict.fromkeys(plant_design_model(s.plant, s.scenario) for s in suite.scenarios
                                if runs_on(name, s.scenario, s.plant)
                                and not winged_cone_condition(s.scenario, s.plant))  # fmt: skip
        for design in designs:
            make_policy(name, design)
    not_run = winged_cone_not_buildable(suite, policies)
    for name, entry in not_run.items():
        print(f"{name}: not run on {len(entry['scenarios'])} winged-cone scenario(s), its design "
              f"fails there ({entry['reason']})", file=sys.stderr)  # fmt: skip
    out = Path(args.out or f"results/{suite.name}")
    out.mkdir(parents=True, exist_ok=True)
    units = make_units(suite, policies, skip={p: set(e["scenarios"]) for p, e in not_run.items()})
    print(
        f"suite {suite.name}: {len(suite.scenarios)} scenarios x {len(policies)} policies = "
        f"{len(units)} units -> {out}",
        file=sys.stderr,
    )
    store = ResultStore(out)
    reused = sum(store.check(u) == "ok" for u in units)
    tic = time.perf_counter()
    started = dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")
    executor = make_executor(args.workers, ray=args.ray)
    results = run_units(
        units,
        store,
        executor,
        progress=not args.no_progress,
        log=lambda m: print(m, file=sys.stderr),
    )
    wall = time.perf_counter() - tic
    rows = [r for res in results for r in res.rows]
    df = pd.DataFrame(rows, columns=["scenario", "policy", "seed", "channel", "metric", "value"])
    df.to_parquet(out / "metrics.parquet", index=False)
    df.to_csv(out / "metrics.csv", index=False)
    report.save_traces(
        out / "traces.npz",
        {(scenario, r.unit.policy): trace for r in results for scenario, trace in r.traces.items()},
    )
    meta = {
        "command": " ".join(["hfv-bench"] + sys.argv[1:]) if args.argv is None else args.argv,
        "commit": commit(),
        "suite": suite.name,
        "scenario_file": scenario_file,
        "config_hash": suite.config_hash(),
        "source_fingerprint": source_fingerprint(),
        "plugins": plugin_provenance(policies),
        "policies": policies,
        "scenarios": {
            s.key: {
                "seeds": list(s.seeds),
                "description": s.scenario.description,
                "constraints": dataclasses.asdict(s.scenario.constraints),
                "plant": s.plant,
            }
            for s in suite.scenarios
        },
        "seeds_summary": ", ".join(
            sorted({f"{s.seeds[0]}..{s.seeds[-1]} ({len(s.seeds)})" for s in suite.scenarios})
        ),
        "sweeps": sweeps_metadata(suite),
        "not_run": not_run,
        "versions": versions(),
        "workers": args.workers,
        "executor": f"ray at {args.ray}" if args.ray else f"{args.workers} local process(es)",
        "started_utc": started,
        "finished_utc": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "wall_seconds": wall,
        "units_reused": reused,  # finished by an earlier, interrupted run of this folder
        "unit_seconds": sum(r.seconds for r in results),
        "env_steps": sum(r.steps for r in results),
        "predict_seconds": {
            p: sum(r.predict_seconds for r in results if r.unit.policy == p) for p in policies
        },
        "platform": platform.platform(),
    }
    atomic_write(out / "metadata.json", json.dumps(meta, indent=1).encode())
    write_margins(out / "margins.csv", policies, margins_design(suite))
    print_headline(out, *report.render(out, log=lambda m: print(m, file=sys.stderr)))
    print(
        f"\n{len(units)} units, {meta['env_steps']} env steps, wall {wall:.1f} s; "
        f"report: {out / 'report.md'}"
    )
    return 0


def sweeps_metadata(suite: Suite) -> list[dict]:
    """The suite's sweeps for the report's envelopes: one entry per sweep and plant (the
    theta-step envelope runs on both), its points and the scenario whose results each uses."""
    out = []
    for name, (label, unit, *_) in SWEEPS.items():
        for plant in PLANTS:
            points = [s for s in suite.scenarios if s.sweep == name and s.plant == plant]
            if points:
                out.append({
                    "name": name, "label": label, "unit": unit, "plant": plant,
                    "scenarios": [{"key": s.key, "value": s.value, "source": s.same_as or s.key}
                                  for s in points],
                })  # fmt: skip
    return out


def margins_design(suite: Suite):
    """The design model the margins are computed on: the headline scenario's (its tracked
    channels decide what an NDI inverts), else the suite's first scenario's."""
    from benchmarks.report import HEADLINE_SCENARIO

    keys = suite.keys()
    record = suite.get(HEADLINE_SCENARIO) if HEADLINE_SCENARIO in keys else suite.scenarios[0]
    return record.key, design_model(make_config(record.scenario))


def write_margins(path: Path, policies, where) -> None:
    """``margins.csv``: every policy's stability margins at dS = -dS_max, 0, +dS_max
    (:mod:`benchmarks.margins`). A policy that cannot be linearized gets a row saying why: the
    run's results stand without it."""
    import pandas as pd

    from benchmarks.margins import margin_rows

    scenario, design = where
    rows = []
    for name in policies:
        try:
            policy = make_policy(name, design)
            rows += [dict(r, scenario=scenario) for r in margin_rows(name, policy, design)]
        except Exception as err:  # noqa: BLE001 - one policy's failure must not hide the others
            print(f"margins of {name}: not computed ({type(err).__name__}: {err})", file=sys.stderr)
            error = f"{type(err).__name__}: {err}"
            rows.append({"policy": name, "scenario": scenario, "error": error})
    atomic_write(path, pd.DataFrame(rows).to_csv(index=False).encode())


def print_headline(out: Path, summary, paired) -> None:
    from benchmarks import report

    meta = json.loads((out / "metadata.json").read_text())
    print(f"\ncommit {meta['commit']}; suite {meta['suite']}; command `{meta['command']}`\n")
    ran = list(dict.fromkeys(summary["scenario"]))
    # A scenario file's run has no pitch-hybrid: its own scenario heads the table then.
    headline = report.HEADLINE_SCENARIO if report.HEADLINE_SCENARIO in ran else ran[0]
    print(report.headline_table(summary, paired, headline))
    print()
    if report.ACTUATED_SCENARIO in ran and headline != report.ACTUATED_SCENARIO:
        print(report.headline_table(summary, paired, report.ACTUATED_SCENARIO))
        print()
        effect = report.actuator_effect(summary, headline)
        if effect:
            print(effect)
            print()
    print(report.scenario_lines(summary, headline))


def cmd_report(args) -> int:
    from benchmarks import report

    out = Path(args.folder or args.out or "results/quick")
    drawn_by = " ".join(["hfv-bench"] + (args.argv_list or sys.argv[1:]))
    tables = report.render(out, lambda m: print(m, file=sys.stderr), drawn_by, commit())
    print_headline(out, *tables)
    return 0


PERF_SOURCES = (
    ("benchmarks.perf", "env_figures"),  # the environment (issue 2)
    ("benchmarks.perf", "actuated_figures"),  # the servo's step beside the ideal one (issue 15)
    ("benchmarks.perf_winged_cone", "winged_cone_figures"),  # the nonlinear plant (issue 16)
    ("baselines.perf", "controller_latency_figures"),  # controllers
    ("agents.perf", "ppo_throughput_figures"),  # training
    ("benchmarks.view", "logging_figures"),  # rerun logging
)


def cmd_perf(args) -> int:
    from benchmarks.perf import format_table

    records: list[dict] = []
    skipped, failed = [], []
    for module, function in PERF_SOURCES:
        try:
            fn = getattr(importlib.import_module(module), function)
        except (ImportError, AttributeError) as err:
            note = f"skipped {module}.{function}: not available ({type(err).__name__}: {err})"
            print(note, file=sys.stderr)
            skipped.append(note)
            continue
        takes_quick = "quick" in inspect.signature(fn).parameters
        kwargs = {"quick": True} if args.quick and takes_quick else {}
        print(f"measuring {module}.{function}({kwargs or ''}) ...", file=sys.stderr)
        try:
            records += fn(**kwargs)
        except Exception as err:  # noqa: BLE001 - one failing layer must not hide the others
            note = f"failed {module}.{function}: {type(err).__name__}: {err}"
            print(note, file=sys.stderr)
            failed.append(note)
    print(format_table(records))
    if args.json:
        payload = {
            "commit": commit(),
            "command": " ".join(["hfv-bench"] + sys.argv[1:]),
            "versions": versions(),
            "platform": platform.platform(),
            "cpu_count": os.cpu_count(),
            "skipped": skipped,
            "failed": failed,
            "records": records,
        }
        atomic_write(Path(args.json), json.dumps(payload, indent=1).encode())
        print(f"wrote {args.json}", file=sys.stderr)
    return 1 if failed else 0


def cmd_cost(args) -> int:
    from benchmarks.perf import format_table
    from benchmarks.step_cost import cost_figures

    for name in ("num_envs", "threads"):
        bad = [v for v in getattr(args, name) if v < 1]
        if bad:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {bad[0]}")
    if args.rounds < 1:
        raise ValueError(f"--rounds must be >= 1, got {args.rounds}")
    from hfv_gym.scenarios import get_scenario

    get_scenario(args.scenario)  # an unknown name is refused before anything runs
    records = cost_figures(args.num_envs, args.threads, args.rounds, scenario=args.scenario)
    print(format_table(records))
    if args.json:
        payload = {"commit": commit(), "command": " ".join(["hfv-bench"] + sys.argv[1:]),
                   "versions": versions(), "records": records}  # fmt: skip
        atomic_write(Path(args.json), json.dumps(payload, indent=1).encode())
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


def cmd_screenshot(args) -> int:
    from benchmarks.screenshot import screenshot

    png = screenshot(args.page, args.png, args.width, args.height, args.browser)
    print(f"wrote {png}", file=sys.stderr)
    return 0


def cmd_leaderboard(args) -> int:
    from benchmarks import leaderboard

    board = Path(args.board)
    if args.action == "add":
        if not args.folder:
            raise ValueError("leaderboard add needs the results folder to add")
        scenarios = _list(args.scenarios) or leaderboard.SCENARIOS
        n = leaderboard.add(Path(args.folder), board, args.allow_dirty, scenarios)
        print(f"added {n} rows of {args.folder} to {board}", file=sys.stderr)
    else:
        print(leaderboard.standings(board))
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hfv-bench", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the benchmark suite (resumes an interrupted run)")
    run.add_argument(
        "--quick", action="store_true", help="the quick suite (8 seeds, coarse sweeps)"
    )
    run.add_argument("--suite", default="full", help="suite name: full or quick (default full)")
    run.add_argument(
        "--policies",
        help="comma-separated policy names, or module:factory for a policy factory that is not "
        "installed (default: every classical controller, registered plugin and shipped agent)",
    )
    run.add_argument(
        "--scenarios", help="comma-separated scenario keys of the suite (default: all)"
    )
    run.add_argument("--scenario-file", metavar="PATH",
                     help="run the one scenario of this YAML or JSON file (keys: the fields "
                     "of hfv_gym.Scenario; see hfv_gym.scenario_file)")  # fmt: skip
    run.add_argument("--seeds", type=int, metavar="N",
                     help="the first N seeds of each scenario (default: the suite's 8 or 50; a "
                     "scenario file runs on seeds 0 .. N - 1)")  # fmt: skip
    run.add_argument("--out", help="results folder (default results/<suite or scenario name>)")
    run.add_argument("--workers", type=int, default=DEFAULT_WORKERS,
                     help=f"local worker processes (default {DEFAULT_WORKERS}); results do not "
                     "depend on it")  # fmt: skip
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--ray", metavar="ADDRESS", help="run the units as Ray tasks at ADDRESS "
                     "('local' for a local Ray instance) instead of local processes")  # fmt: skip
    run.set_defaults(func=cmd_run, argv=None)
    perf = sub.add_parser(
        "perf", help="speed figures of the environment, controllers, agents, logging"
    )
    perf.add_argument("--json", help="also write the records to this JSON file")
    perf.add_argument("--quick", action="store_true", help="fewer steps per figure")
    perf.set_defaults(func=cmd_perf)
    cost = sub.add_parser(
        "cost", help="where a step of the compiled vector environment goes, in ns per env-step"
    )
    cost.add_argument("--num-envs", type=int, nargs="+", default=[1024, 8192],
                      help="the N to measure (default 1024 8192)")  # fmt: skip
    cost.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                      help="thread counts to measure (default 1 2)")  # fmt: skip
    cost.add_argument("--rounds", type=int, default=5, help="best of this many rounds")
    cost.add_argument("--scenario", default="paper-hybrid",
                      help="the scenario stepped (default paper-hybrid, as hfv-bench perf)")  # fmt: skip
    cost.add_argument("--json", help="also write the records to this JSON file")
    cost.set_defaults(func=cmd_cost)
    rep = sub.add_parser("report", help="re-render report.md and figures from a results folder")
    rep.add_argument("folder", nargs="?", help="results folder (default results/quick)")
    rep.add_argument("--out", help="results folder (same as the positional argument)")
    rep.set_defaults(func=cmd_report, argv_list=None)
    shot = sub.add_parser("screenshot", help="render a report.html to a PNG in headless Chromium")
    shot.add_argument("page", help="the HTML page (e.g. results/quick/report.html)")
    shot.add_argument("png", help="the PNG to write")
    shot.add_argument("--width", type=int, default=1280, help="window width, px (default 1280)")
    shot.add_argument("--height", type=int, default=1800, help="window height, px (default 1800)")
    shot.add_argument("--browser", help="Chromium or Chrome binary (default: found on PATH)")
    shot.set_defaults(func=cmd_screenshot)
    board = sub.add_parser("leaderboard", help="add a run's rows to results/leaderboard.csv, or "
                           "show its standings")  # fmt: skip
    board.add_argument("action", choices=["add", "show"])
    board.add_argument("folder", nargs="?", help="results folder of hfv-bench run (for add)")
    board.add_argument("--board", default="results/leaderboard.csv",
                       help="the leaderboard file (default results/leaderboard.csv)")  # fmt: skip
    board.add_argument("--allow-dirty", action="store_true",
                       help="add results of uncommitted code, marked -dirty")  # fmt: skip
    board.add_argument("--scenarios", help="scenarios to add (default pitch-hybrid,heldout)")
    board.set_defaults(func=cmd_leaderboard)
    budget.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if getattr(args, "workers", 1) < 1:
        print(f"hfv-bench: error: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    if argv is not None and args.command == "run":
        args.argv = " ".join(["hfv-bench"] + list(argv))
    if argv is not None and args.command == "report":
        args.argv_list = list(argv)
    try:
        return args.func(args)
    except ValueError as err:
        print(f"hfv-bench: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hfv-bench: interrupted; finished units are stored: rerun the same command to "
              "resume", file=sys.stderr)  # fmt: skip
        return 130


if __name__ == "__main__":
    sys.exit(main())
