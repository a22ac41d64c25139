"""``hfv-tune``: a classical controller's gains tuned on the training distribution, by CMA-ES.

The learned agents are trained on ``train`` (or ``train-actuated``) to maximise the env's reward
(:mod:`hfv_gym.reward`); a classical controller tuned on equal terms gets the same scenario and
the same objective: the mean episode return, here over the same :data:`TUNE_SEEDS` episodes
for every trial (common random numbers, so trials differ by their gains only). The seeds are a
block no suite, no validation and no agent training uses (a test checks it).

The optimizer is optuna's CMA-ES sampler; the search space is the controller's knobs of
:mod:`baselines.tuning` on the scenario's nominal design model, and the first trial is the
as-designed gains, so the curve starts where the hand design stands. The budget is a number of
episodes and, optionally, CPU seconds (``--cpu-budget``: the run stops at whichever it reaches
first, as ``hfv-train --cpu-budget`` does); every trial records the environment steps and the CPU
seconds it used (the sampler's work included), the axis on which tuning and learning curves are
compared, and its knobs, so the gains the tuner would ship at any budget can be rebuilt.

A run lives in its folder: ``study.db`` (optuna's SQLite storage; a killed run resumes from it,
its unfinished trial marked failed and redone), ``curve.csv`` and ``result.json`` (the best
trial's knobs with provenance). ``hfv-tune ship RUN_DIR`` copies the result into
``baselines/tuned/``, where ``<controller>@tuned`` finds it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from filelock import FileLock, Timeout

from baselines import CONTROLLERS, make_controller
from baselines.tuning import (
    KINDS,
    as_designed,
    design_kind,
    knobs,
    read_tuned,
    search_space,
    tunable,
    tuned_path,
    with_knobs,
)  # fmt: skip
from benchmarks.metrics import episode_metrics
from benchmarks.rollout import rollout
from hfv_gym.scenarios import get_scenario
from hfv_gym.util.provenance import commit
from hfv_gym.vector_env import HFVVectorEnv

#: Every trial's episodes: a block between the suites' (0.., held-out 1_000_000 + s) and the
#: agents' training streams (5_000_000 + 1000 seed + i), far from the validations' (10000..,
#: 20000.., 90000..).
TUNE_SEED_BASE = 3_000_000
TUNING_SCENARIOS = ("train", "train-actuated")
CURVE_FIELDS = (
    "trial",
    "env_steps",
    "cpu_seconds",
    "objective",
    "best",
    "lost",
    "theta_iae_median",
    "best_theta_iae_median",
)
#: Each knob's value in a trial is the curve's column ``KNOB_PREFIX + knob name``.
KNOB_PREFIX = "knob_"
STUDY = "hfv-tune"
OBJECTIVE = "mean episode return of the env's reward (hfv_gym.reward), the agents' objective"


def tune_seeds(n: int) -> tuple[int, ...]:
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 10_000:
        raise ValueError(f"episodes per trial must be an integer from 1 to 10000, got {n!r}")
    return tuple(range(TUNE_SEED_BASE, TUNE_SEED_BASE + n))


def score(policy, scenario: str, seeds) -> dict:
    """The policy on the episodes of ``seeds``: the mean return (the objective), the median
    theta IAE, the episodes lost and the environment steps taken, by the benchmark's own
    definitions (:func:`benchmarks.metrics.episode_metrics`)."""
    traj = rollout(policy, scenario, seeds)
    values: dict[tuple[str, str], list[float]] = {}
    for i in range(len(traj.seeds)):
        for channel, metric, v in episode_metrics(traj, i):
            values.setdefault((channel, metric), []).append(v)
    return {
        "objective": float(np.mean(values[("episode", "return")])),
        "theta_iae_median": float(np.median(values[("theta", "iae")])),
        "lost": int(np.sum(values[("episode", "loss_of_control")])),
        "env_steps": int(traj.alive[1:].sum()),
    }


def objective(controller: str, design, scenario: str, seeds, values: dict) -> dict:
    """One trial: the controller with ``values`` on the tuning episodes."""
    gains = with_knobs(controller, design, values)
    policy = CONTROLLERS[controller](design, gains=gains)
    return score(policy, scenario, seeds)


def _optuna():
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def open_study(run_dir: Path, seed: int, controller: str, design):
    """The run's study, created with the as-designed gains as its first trial or resumed; a
    trial left running by a killed process is marked failed (it is redone)."""
    optuna = _optuna()
    storage = optuna.storages.RDBStorage(f"sqlite:///{run_dir / 'study.db'}")
    sampler = optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    study = optuna.create_study(study_name=STUDY, storage=storage, sampler=sampler,
                                direction="maximize", load_if_exists=True)  # fmt: skip
    states = [t.state for t in study.get_trials(deepcopy=False)]
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)
    if not states:
        base = design_values(controller, design)
        study.enqueue_trial(base, user_attrs={"as_designed": True})
    return study


def design_values(controller: str, design) -> dict[str, float]:
    base = as_designed(controller, design)
    return {k.name: k.value(base) for k in knobs(controller, design)}


def complete_trials(study) -> list:
    optuna = _optuna()
    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def tune(controller: str, scenario: str, budget_episodes: int, episodes_per_trial: int,
         seed: int, run_dir: Path, log=print, cpu_budget: float | None = None) -> dict:  # fmt: skip
    """Tune (or resume tuning) until the budget of episodes, or of CPU seconds if one is given,
    is spent; write the run's files."""
    if controller not in tunable():
        raise ValueError(f"unknown tunable controller {controller!r}; valid: {tunable()}")
    if scenario not in TUNING_SCENARIOS:
        raise ValueError(f"scenario must be a training scenario {TUNING_SCENARIOS}, "
                         f"got {scenario!r}")  # fmt: skip
    get_scenario(scenario)
    seeds = tune_seeds(episodes_per_trial)
    if isinstance(budget_episodes, bool) or not isinstance(budget_episodes, int) or \
            budget_episodes < episodes_per_trial:  # fmt: skip
        raise ValueError(f"budget must be an integer number of episodes >= episodes per trial "
                         f"({episodes_per_trial}), got {budget_episodes!r}")  # fmt: skip
    if cpu_budget is not None and (isinstance(cpu_budget, bool) or
                                   not 0 < float(cpu_budget) < float("inf")):  # fmt: skip
        raise ValueError(f"cpu budget must be a positive number of seconds, got {cpu_budget!r}")
    n_trials = budget_episodes // episodes_per_trial
    run_dir.mkdir(parents=True, exist_ok=True)
    config = {"controller": controller, "scenario": scenario, "budget_episodes": budget_episodes,
              "episodes_per_trial": episodes_per_trial, "seed": seed}  # fmt: skip
    if cpu_budget is not None:  # absent, not null: a run made without it keeps its config
        config["cpu_budget"] = float(cpu_budget)
    config_file = run_dir / "config.json"
    if config_file.exists():
        previous = json.loads(config_file.read_text())
        if previous != config:
            raise ValueError(f"{run_dir} holds a tuning run of {previous}, not {config}; "
                             f"use another --run-dir")  # fmt: skip
    else:
        config_file.write_text(json.dumps(config, indent=2) + "\n")
    code = commit()  # the code that runs, read before it runs
    design = HFVVectorEnv(num_envs=1, scenario=scenario).design_model()
    space = search_space(controller, design)
    lock = FileLock(str(run_dir / "tune.lock"))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise RuntimeError(
            f"{run_dir} is being tuned by another process ({lock.lock_file})"
        ) from None
    try:
        study = open_study(run_dir, seed, controller, design)
        done = len(complete_trials(study))
        if done:
            log(f"{run_dir}: resuming after {done} of {n_trials} trials")
        def spent() -> float:
            return sum(t.user_attrs["cpu_seconds"] for t in complete_trials(study))

        while len(complete_trials(study)) < n_trials:
            if cpu_budget is not None and spent() >= cpu_budget:
                log(f"CPU budget of {cpu_budget:.0f} s spent after "
                    f"{len(complete_trials(study))} trials")  # fmt: skip
                break
            tic = time.process_time()
            trial = study.ask()
            values = {name: trial.suggest_float(name, lo, hi, log=log_scale)
                      for name, (lo, hi, log_scale) in space.items()}  # fmt: skip
            out = objective(controller, design, scenario, seeds, values)
            out["cpu_seconds"] = time.process_time() - tic  # the sampler's ask counted
            for key in ("env_steps", "lost", "cpu_seconds", "theta_iae_median"):
                trial.set_user_attr(key, out[key])
            study.tell(trial, out["objective"])
            n = len(complete_trials(study))
            if n % 10 == 0 or n == n_trials:
                log(f"trial {n}/{n_trials}: best return {study.best_value:.2f}")
        result = write_outputs(run_dir, study, config, design, code)
    finally:
        lock.release()
    return result


def write_outputs(run_dir: Path, study, config: dict, design, code: str) -> dict:
    """``curve.csv`` (cumulative budget and best-so-far per trial) and ``result.json``."""
    trials = sorted(complete_trials(study), key=lambda t: t.number)
    knob_names = list(trials[0].params)
    rows, steps, cpu, best, best_iae = [], 0, 0.0, -np.inf, np.nan
    for i, t in enumerate(trials, start=1):
        steps += t.user_attrs["env_steps"]
        cpu += t.user_attrs["cpu_seconds"]
        iae = t.user_attrs["theta_iae_median"]
        if t.value > best:  # the best-so-far trial's IAE: what shipping now would give
            best, best_iae = t.value, iae
        rows.append((i, steps, round(cpu, 3), t.value, best, t.user_attrs["lost"], iae, best_iae,
                     *(t.params[k] for k in knob_names)))  # fmt: skip
    with open(run_dir / "curve.csv", "w") as f:
        f.write(",".join(CURVE_FIELDS + tuple(KNOB_PREFIX + k for k in knob_names)) + "\n")
        f.writelines(",".join(str(v) for v in row) + "\n" for row in rows)
    best_trial = max(trials, key=lambda t: (t.value, -t.number))
    designed = next(t for t in trials if t.user_attrs.get("as_designed") or t.number == 0)
    result = {
        "controller": config["controller"],
        "kind": design_kind(design),
        "knobs": dict(best_trial.params),
        "as_designed": dict(designed.params),
        "objective": OBJECTIVE,
        "tuned_return": best_trial.value,
        "as_designed_return": designed.value,
        "provenance": {
            "command": "hfv-tune " + " ".join(sys.argv[1:]),
            "config": config,
            "tuning_seeds": [TUNE_SEED_BASE, TUNE_SEED_BASE + config["episodes_per_trial"] - 1],
            "trials": len(trials),
            "best_trial": best_trial.number,
            "env_steps": steps,
            "cpu_seconds": round(cpu, 1),
            "optimizer": "optuna CmaEsSampler",
            "commit": code,
        },
    }
    (run_dir / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def ship(run_dir: Path) -> Path:
    """Copy a finished run's ``result.json`` to ``baselines/tuned/<controller>_<kind>.json``
    (and its curve beside it); ValueError naming a missing or damaged file."""
    result = Path(run_dir) / "result.json"
    if not result.exists():
        raise ValueError(f"{result} does not exist: the tuning run has not finished")
    record = read_tuned(result)
    target = tuned_path(record["controller"], record["kind"])
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(result, target)
    shutil.copyfile(Path(run_dir) / "curve.csv", target.with_suffix(".curve.csv"))
    make_controller(record["controller"] + "@tuned", _design_of(record))  # it loads
    return target


def shipped_table() -> str:
    """The shipped tuned gains as a markdown table: budget, the objective as designed and tuned,
    the knobs (``hfv-tune table``)."""
    lines = ["| controller | kind | trials x episodes | env steps | CPU s | return as designed "
             "| tuned | knobs as designed -> tuned | commit |", "|---" * 9 + "|"]  # fmt: skip
    for controller in tunable():
        for kind in KINDS:
            path = tuned_path(controller, kind)
            if not path.exists():
                continue
            r = read_tuned(path)
            p = r["provenance"]
            knobs_text = ", ".join(f"{k} {r['as_designed'][k]:.3g} -> {v:.3g}"
                                   for k, v in r["knobs"].items())  # fmt: skip
            lines.append(
                f"| {controller} | {kind} | {p['trials']} x {p['config']['episodes_per_trial']} "
                f"| {p['env_steps']:,} | {p['cpu_seconds']:.0f} | {r['as_designed_return']:.1f} "
                f"| {r['tuned_return']:.1f} | {knobs_text} | {p['commit'][:12]} |"
            )
    return "\n".join(lines)


def _design_of(record: dict):
    scenario = record["provenance"]["config"]["scenario"]
    return HFVVectorEnv(num_envs=1, scenario=scenario).design_model()


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["table"]:
        print(shipped_table())
        return
    if argv[:1] == ["ship"]:
        p = argparse.ArgumentParser(prog="hfv-tune ship", description=ship.__doc__)
        p.add_argument("run_dir", type=Path)
        args = p.parse_args(argv[1:])
        print(f"shipped {ship(args.run_dir)}")
        return
    p = argparse.ArgumentParser(
        prog="hfv-tune", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Tune a classical controller's gains on a training scenario by CMA-ES "
                    "(resumes its run directory). Subcommands: ship RUN_DIR; table (the "
                    "shipped gains).",
    )  # fmt: skip
    p.add_argument("--controller", required=True, choices=tunable())
    p.add_argument("--scenario", default="train", choices=TUNING_SCENARIOS)
    p.add_argument("--budget", type=int, default=1600, help="episodes in all")
    p.add_argument("--cpu-budget", type=float, default=None,
                   help="also stop once the trials have used this many CPU seconds")  # fmt: skip
    p.add_argument("--episodes-per-trial", type=int, default=16)
    p.add_argument("--seed", type=int, default=0, help="the sampler's seed")
    p.add_argument("--run-dir", type=Path, default=None,
                   help="default runs/tune/<controller>_<scenario>_s<seed>")  # fmt: skip
    args = p.parse_args(argv)
    run_dir = args.run_dir or Path("runs/tune") / f"{args.controller}_{args.scenario}_s{args.seed}"
    try:
        result = tune(args.controller, args.scenario, args.budget, args.episodes_per_trial,
                      args.seed, run_dir, cpu_budget=args.cpu_budget)  # fmt: skip
    except ValueError as err:
        p.error(str(err))
    print(json.dumps({k: result[k] for k in ("knobs", "tuned_return", "as_designed_return")}))


if __name__ == "__main__":
    main()
