"""Equal budgets: classical tuning and learning on one axis, and who wins at 15 CPU-minutes.

Every method gets the same budget, :data:`CPU_BUDGET` CPU seconds of one process, on the same
training distribution: ``hfv-train --cpu-budget`` for the learned agents (training, validations
and checkpoints counted; the model selection sees the validation set only) and
``hfv-tune --cpu-budget`` for the classical controllers (every trial counted, the sampler's work
included). A *track* is a training scenario with the scenarios it is judged on
(:data:`TRACKS`).

``hfv-bench budget curves RUNS`` draws theta IAE against budget. A point of a learned run is a
validation: the model the selection held at that CPU time (the best validation return so far);
a point of a tuning is a trial: the gains the tuner held then (the best tuning return so far).
Each point is evaluated on the track's evaluation scenario on the held-out seeds of
:data:`agents.config.FINAL_EVAL_SEED` (never used to select), by the benchmark's own rollout and
metrics. ``RUNS`` holds the runs named as :func:`agent_run` and :func:`tuning_run` say. Beside the
study's methods the curves show every other method shipped for the track: the other tuned
controllers (their tunings in ``RUNS/tune`` too) and every other agent trained on the track's
scenario, from its run in ``RUNS`` (the folder name of its metadata's ``run_dir``) or, where that
run is not there, as one point: the shipped agent at the CPU seconds it recorded.

``hfv-bench budget verdict RESULTS`` reads a suite run of the shipped equal-budget policies
(:func:`policies`) and says which family wins on each judged scenario, with paired intervals.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from baselines import make_controller
from baselines.tuning import TUNED_SUFFIX, with_knobs
from benchmarks.tune import CURVE_FIELDS, KNOB_PREFIX, score
from hfv_gym.stats import bootstrap_ci, paired_difference
from hfv_gym.util.provenance import commit
from hfv_gym.vector_env import HFVVectorEnv

#: The budget of every method, CPU seconds (15 CPU-minutes).
CPU_BUDGET = 900.0
#: The learned methods, by hfv-train's algorithm names.
LEARNED = ("ppo", "sac")
#: The classical methods, by controller name: those with a theta loop that hfv-tune tunes (the
#: paper's literal four have none: they are tuned, but not a method of this study).
CLASSICAL = ("lqr-integral", "pid-cascade", "indi", "repaired-hybrid-ndi")
#: Episodes of each curve point (held-out seeds FINAL_EVAL_SEED + i).
CURVE_EPISODES = 16


@dataclass(frozen=True)
class Track:
    train: str  # the training (and tuning) scenario
    evaluate: str  # the scenario of the budget curve
    judged: tuple[str, ...]  # the scenarios of the verdict
    run_tag: str  # the learned runs' directory is <algo>_budget_<run_tag>_s0


TRACKS = {
    "ideal": Track("train", "pitch-hybrid", ("pitch-hybrid", "heldout"), "train"),
    "actuated": Track("train-actuated", "pitch-actuated", ("pitch-actuated", "heldout-actuated"),
                      "actuated"),
}


def agent_run(runs: Path, algo: str, track: str) -> Path:
    return Path(runs) / f"{algo}_budget_{TRACKS[track].run_tag}_s0"


def tuning_run(runs: Path, controller: str, track: str) -> Path:
    return Path(runs) / "tune" / f"{controller}_{TRACKS[track].train}_s0"


def agent_name(algo: str, track: str) -> str:
    """The shipped agent of a learned method's equal-budget run."""
    return f"{algo}_budget" + ("" if track == "ideal" else f"_{track}")


def policies(track: str) -> dict[str, str]:
    """method -> the policy name the suite runs for it on ``track``."""
    out = {c: c + TUNED_SUFFIX for c in CLASSICAL}
    out.update({a: agent_name(a, track) for a in LEARNED})
    return out


def _read_csv(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        raise ValueError(f"{path} does not exist: the run has not made its curve")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows")
    return rows


def _best_so_far(rows: list[dict[str, str]], value: str) -> list[int]:
    """Index of the row holding the best ``value`` up to each row (the first of equals)."""
    best, out = 0, []
    for i, row in enumerate(rows):
        if float(row[value]) > float(rows[best][value]):
            best = i
        out.append(best)
    return out


def _evaluate(policy, scenario: str) -> dict:
    from agents.config import FINAL_EVAL_SEED

    seeds = range(FINAL_EVAL_SEED, FINAL_EVAL_SEED + CURVE_EPISODES)
    out = score(policy, scenario, seeds)
    return {"theta_iae_median": out["theta_iae_median"], "lost": out["lost"]}


def agent_curve(run_dir: Path, scenario: str) -> list[dict]:
    """One point per validation of a learned run: the selection's model at that budget."""
    from agents.config import TrainConfig
    from agents.registry import load_run_policy

    rows = _read_csv(Path(run_dir) / "eval_curve.csv")
    config = TrainConfig(**json.loads((Path(run_dir) / "config.json").read_text()))
    cache: dict[int, dict] = {}
    points = []
    for row, best in zip(rows, _best_so_far(rows, "return_mean")):
        steps = int(rows[best]["timesteps"])
        if steps not in cache:
            cache[steps] = _evaluate(load_run_policy(run_dir, steps, config), scenario)
        points.append({"cpu_seconds": float(row["cpu_seconds"]),
                       "env_steps": int(row["timesteps"]), **cache[steps]})  # fmt: skip
    return points


def tuning_curve(run_dir: Path, controller: str, scenario: str) -> list[dict]:
    """One point per trial of a tuning where its best changes, and its last trial."""
    rows = _read_csv(Path(run_dir) / "curve.csv")
    knob_columns = [k for k in rows[0] if k.startswith(KNOB_PREFIX)]
    if list(rows[0])[: len(CURVE_FIELDS)] != list(CURVE_FIELDS) or not knob_columns:
        raise ValueError(f"{run_dir}/curve.csv has no knob columns: made before hfv-tune "
                         "recorded them; re-run the tuning")  # fmt: skip
    design = HFVVectorEnv(num_envs=1, scenario=scenario).design_model()
    bests = _best_so_far(rows, "objective")
    points, result = [], {}
    for i, (row, best) in enumerate(zip(rows, bests)):
        changed = i == 0 or best != bests[i - 1]
        if changed:
            knobs = {k.removeprefix(KNOB_PREFIX): float(rows[best][k]) for k in knob_columns}
            gains = with_knobs(controller, design, knobs)
            result = _evaluate(make_controller(controller, design, gains=gains), scenario)
        if changed or i == len(rows) - 1:
            points.append({"cpu_seconds": float(row["cpu_seconds"]),
                           "env_steps": int(row["env_steps"]), **result})  # fmt: skip
    return points


CURVE_COLUMNS = ("track", "method", "family", "study", "source", "cpu_seconds", "env_steps",
                 "theta_iae_median", "lost")  # fmt: skip


def other_tunings(track: str) -> list[str]:
    """The tuned controllers shipped for ``track`` beside the study's (the paper's literal four)."""
    from baselines.tuning import tunable, tuned_path

    return [c for c in tunable() if c not in CLASSICAL and tuned_path(c, track).exists()]


def other_agents(track: str) -> list[str]:
    """The shipped agents trained on ``track``'s training scenario of the paper's vehicle,
    beside the study's (other algorithms, seeds and step budgets)."""
    from agents.registry import TRAINED_DIR, agent_plant, list_agents
    from hfv_gym.plants import DEFAULT_PLANT

    study = {agent_name(a, track) for a in LEARNED}
    out = []
    for name in list_agents():
        meta = json.loads((TRAINED_DIR / name / "metadata.json").read_text())
        if name not in study and meta["config"]["scenario"] == TRACKS[track].train \
                and agent_plant(name) == DEFAULT_PLANT:  # fmt: skip
            out.append(name)
    return out


def shipped_agent_curve(runs: Path, name: str, scenario: str) -> tuple[str, list[dict]]:
    """A shipped agent's curve from its run in ``runs`` (named as its metadata's ``run_dir``) if
    that run kept its validations' models; else one point: the shipped model at the budget it
    recorded. Returns ``(source, points)``; ValueError if the agent recorded no CPU seconds."""
    from agents.registry import TRAINED_DIR, load_agent

    meta = json.loads((TRAINED_DIR / name / "metadata.json").read_text())
    if meta.get("cpu_seconds") is None:
        raise ValueError(f"agent {name} recorded no CPU seconds: retrain it by its metadata's "
                         f"command ({meta['command']})")  # fmt: skip
    run_dir = Path(runs) / Path(meta["run_dir"]).name
    if (run_dir / "validations").is_dir():
        return "validations", agent_curve(run_dir, scenario)
    point = {"cpu_seconds": float(meta["cpu_seconds"]), "env_steps": int(meta["timesteps"]),
             **_evaluate(load_agent(name), scenario)}  # fmt: skip
    return "shipped", [point]


def curves(runs: Path) -> list[dict]:
    """Every method's budget curve on every track (ValueError naming a missing run): the study's
    (``study`` True: the runs of :func:`tuning_run` and :func:`agent_run`), then every other
    tuned controller and shipped agent of the track."""
    out = []
    for track, spec in TRACKS.items():
        lines = []  # (method, family, study, source, points)
        for c in CLASSICAL:
            points = tuning_curve(tuning_run(runs, c, track), c, spec.evaluate)
            lines.append((c, "classical", True, "trials", points))
        for algo in LEARNED:
            points = agent_curve(agent_run(runs, algo, track), spec.evaluate)
            lines.append((algo, "learned", True, "validations", points))
        for c in other_tunings(track):
            points = tuning_curve(tuning_run(runs, c, track), c, spec.evaluate)
            lines.append((c, "classical", False, "trials", points))
        for name in other_agents(track):
            lines.append((name, "learned", False, *shipped_agent_curve(runs, name, spec.evaluate)))
        for method, family, study, source, points in lines:
            out.extend({"track": track, "method": method, "family": family, "study": study,
                        "source": source, **p} for p in points)  # fmt: skip
    return out


def write_curves(points: list[dict], out: Path, command: str) -> tuple[Path, Path]:
    """``budget_curves.csv`` and ``budget_curves.png`` in ``out``, each naming its command and
    commit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    stamp = f"{command} | commit {commit()}"
    table = out / "budget_curves.csv"
    with open(table, "w", newline="") as f:
        f.write(f"# {stamp}\n")
        writer = csv.DictWriter(f, fieldnames=CURVE_COLUMNS)
        writer.writeheader()
        writer.writerows({k: p[k] for k in CURVE_COLUMNS} for p in points)
    # Top: the study's methods at equal budgets; bottom: every other shipped method of the track.
    fig, axes = plt.subplots(2, len(TRACKS), figsize=(12, 9))
    for row, study in enumerate((True, False)):
        for ax, (track, spec) in zip(axes[row], TRACKS.items()):
            shown = [p for p in points if p["track"] == track and p["study"] == study]
            for method in dict.fromkeys(p["method"] for p in shown):
                _draw(ax, [p for p in shown if p["method"] == method], method)
            ax.axvline(CPU_BUDGET, color="k", lw=0.8, ls=":")
            ax.set(xscale="log", yscale="log", xlabel="CPU seconds spent (one process)",
                   ylabel="median theta IAE (rad s)",
                   title=f"{spec.evaluate} (trained/tuned on {spec.train}): "
                         + ("the study" if study else "every other method"))  # fmt: skip
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6.5, ncol=2)
    fig.text(0.01, 0.01, stamp + f" | held-out seeds, {CURVE_EPISODES} episodes; "
             "solid: tuned, dashed: learned; o: a shipped agent whose run kept no validations "
             "(its final budget only); x: a lost episode", fontsize=6.5, color="0.4")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    figure = out / "budget_curves.png"
    fig.savefig(figure, dpi=110)
    plt.close(fig)
    return table, figure


def _draw(ax, rows: list[dict], method: str) -> None:
    x = [p["cpu_seconds"] for p in rows]
    # A point with a lost episode has an infinite median IAE only if most are lost; a lost
    # episode is marked by a cross either way.
    y = [p["theta_iae_median"] for p in rows]
    if rows[0]["source"] == "shipped":
        (line,) = ax.plot(x, y, "o", label=method)
    else:
        style = "-" if rows[0]["family"] == "classical" else "--"
        (line,) = ax.step(x, y, where="post", ls=style, label=method)
    lost = [(a, b) for a, b, p in zip(x, y, rows) if p["lost"] and math.isfinite(b)]
    if lost:
        ax.plot(*zip(*lost), "x", color=line.get_color())


def _per_seed(metrics, scenario: str, policy: str) -> dict[int, float]:
    rows = metrics[(metrics.scenario == scenario) & (metrics.policy == policy)
                   & (metrics.channel == "theta") & (metrics.metric == "iae")]  # fmt: skip
    return dict(zip(rows.seed.astype(int), rows.value.astype(float)))


def _lost(metrics, scenario: str, policy: str) -> int:
    rows = metrics[(metrics.scenario == scenario) & (metrics.policy == policy)
                   & (metrics.channel == "episode") & (metrics.metric == "loss_of_control")]
    return int(rows.value.sum())


def _budget_used(track: str, method: str) -> float:
    """CPU seconds the shipped policy of ``method`` recorded (its metadata or tuning record)."""
    if method in LEARNED:
        from agents.registry import TRAINED_DIR

        meta = json.loads((TRAINED_DIR / agent_name(method, track) / "metadata.json").read_text())
        return float(meta["cpu_seconds"])
    from baselines.tuning import read_tuned, tuned_path

    return float(read_tuned(tuned_path(method, track))["provenance"]["cpu_seconds"])


def verdict(results: Path) -> str:
    """The verdict table (markdown) of a suite run of :func:`policies` on the judged scenarios."""
    from benchmarks.report import load_metrics

    metrics = load_metrics(results)
    lines = []
    for track, spec in TRACKS.items():
        names = policies(track)
        for scenario in spec.judged:
            seeds = {m: _per_seed(metrics, scenario, p) for m, p in names.items()}
            missing = [names[m] for m, s in seeds.items() if not s]
            if missing:
                raise ValueError(f"{results} has no {scenario} episodes of {missing}")
            lines += [f"**{scenario}** (trained or tuned on `{spec.train}`, "
                      f"{len(seeds[next(iter(seeds))])} seeds)", "",
                      "| method | policy | family | CPU s used | theta IAE median [95 % CI] "
                      "| lost |", "|---|---|---|---|---|---|"]  # fmt: skip
            rank = {}  # the best of a family loses fewest episodes, then has the lowest median
            for method, policy in names.items():
                x = np.array(list(seeds[method].values()))
                lost = _lost(metrics, scenario, policy)
                rank[method] = (lost, float(np.median(x)))
                lo, hi = bootstrap_ci(x)
                family = "learned" if method in LEARNED else "classical"
                lines.append(f"| {method} | `{policy}` | {family} | "
                             f"{_budget_used(track, method):.0f} | {rank[method][1]:.3g} "
                             f"[{lo:.3g}, {hi:.3g}] | {lost} |")
            best_c = min(CLASSICAL, key=lambda m: rank[m])
            best_l = min(LEARNED, key=lambda m: rank[m])
            common = sorted(set(seeds[best_c]) & set(seeds[best_l]))
            d = paired_difference([seeds[best_l][s] for s in common],
                                  [seeds[best_c][s] for s in common])  # fmt: skip
            winner = best_l if d["median_hi"] < 0 else best_c if d["median_lo"] > 0 else None
            lines += ["", f"Best learned (`{names[best_l]}`, {rank[best_l][0]} lost) minus best "
                      f"classical (`{names[best_c]}`, {rank[best_c][0]} lost), paired over "
                      f"{len(common)} seeds (a lost episode's IAE is inf): median "
                      f"{d['median']:.3g} [{d['median_lo']:.3g}, {d['median_hi']:.3g}] rad s; "
                      f"learned wins on {d['win_rate']:.0%} of the seeds. "
                      + (f"**{'learned' if winner == best_l else 'classical'} wins** "
                         f"(the interval excludes 0)." if winner else
                         "**No winner**: the interval contains 0."), ""]  # fmt: skip
    return "\n".join(lines)


def add_parser(sub) -> None:
    """``hfv-bench budget curves|verdict``, on the subparsers ``sub`` of ``hfv-bench``."""
    p = sub.add_parser("budget", help="equal CPU budgets: the curves, and who wins")
    what = p.add_subparsers(dest="what", required=True)
    c = what.add_parser("curves", help="theta IAE against CPU budget, every method, every track")
    c.add_argument("runs", type=Path, help="folder of the equal-budget runs (tune/ inside)")
    c.add_argument("--out", type=Path, default=Path("docs/benchmarks"),
                   help="folder of budget_curves.csv and .png (default docs/benchmarks)")
    v = what.add_parser("verdict", help="who wins at the budget, from a suite run")
    v.add_argument("results", type=Path, help="results folder of hfv-bench run")
    p.set_defaults(func=cmd_budget)


def cmd_budget(args) -> int:
    if args.what == "curves":
        command = " ".join(["hfv-bench", *sys.argv[1:]])
        for path in write_curves(curves(args.runs), args.out, command):
            print(path)
    else:
        print(verdict(args.results))
    return 0
