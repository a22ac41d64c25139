"""Callbacks of a training run: validation with theta IAE, checkpoints with a clock."""

from __future__ import annotations

import csv
import io
import shutil
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from agents.checkpoints import checkpoint_steps, prune, save_checkpoint
from hfv_gym.util.atomic import atomic_write

# checkpoint_steps is re-exported: agents.sweep reads the run's checkpoints through this module.
__all__ = [
    "CURVE_FIELDS",
    "CPUBudget",
    "Checkpoints",
    "RunClock",
    "SaveNormalizer",
    "ValidationEval",
    "checkpoint_steps",
    "trim_curve",
    "trim_snapshots",
]

#: Folder of a run holding the model of each validation, ``steps_<n>/`` (what the budget
#: curves of :mod:`benchmarks.budget` evaluate: the model selection at every budget).
SNAPSHOTS = "validations"

CURVE_FIELDS = (
    "timesteps",
    "wall_seconds",
    "cpu_seconds",
    "return_mean",
    "theta_iae_median",
    "theta_iae_mean",
)


class RunClock:
    """Wall and CPU time of a run summed over the invocations whose work it kept.

    CPU time is the process's (every thread: the in-process vector env, torch, the validation
    runs), the budget a run spent; wall time also counts what other processes took from it.

    ``saved`` is the state stored in the checkpoint a run resumes from (None for a new run): the
    time a killed invocation spent after its last checkpoint is not counted, as its steps are
    not either.
    """

    def __init__(self, saved: dict | None = None):
        saved = saved or {}
        self.before = float(saved.get("wall_seconds", 0.0))
        self.cpu_before = float(saved.get("cpu_seconds", 0.0))
        #: Earlier invocations that contributed to the state the run starts from.
        self.invocations = int(saved.get("invocations", 0))
        self.start = time.perf_counter()
        self.cpu_start = time.process_time()

    def seconds(self) -> float:
        return self.before + time.perf_counter() - self.start

    def cpu_seconds(self) -> float:
        return self.cpu_before + time.process_time() - self.cpu_start

    def state(self, timesteps: int) -> dict:
        """What a checkpoint stores (this invocation counted)."""
        return {
            "timesteps": int(timesteps),
            "wall_seconds": self.seconds(),
            "cpu_seconds": self.cpu_seconds(),
            "invocations": self.invocations + 1,
        }


def trim_curve(path: Path, steps: int) -> None:
    """Drop the rows of the curve CSV ``path`` after ``steps`` (made by an attempt that was killed
    after its last checkpoint: the resumed run does not descend from them)."""
    path = Path(path)
    if not path.exists():
        return
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["timesteps"]) <= steps]
    if not rows:
        path.unlink()
        return
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CURVE_FIELDS)  # an older curve's missing column: ""
    writer.writeheader()
    writer.writerows(rows)
    atomic_write(path, text.getvalue().encode())


def snapshot_folder(run_dir: Path, steps: int) -> Path:
    return Path(run_dir) / SNAPSHOTS / f"steps_{int(steps)}"


def trim_snapshots(run_dir: Path, steps: int) -> None:
    """Drop the validation snapshots after ``steps`` (as :func:`trim_curve` drops their rows)."""
    folder = Path(run_dir) / SNAPSHOTS
    for path in folder.glob("steps_*") if folder.is_dir() else ():
        if int(path.name.removeprefix("steps_")) > steps:
            shutil.rmtree(path)


def _header(path: Path) -> list[str]:
    with open(path, newline="") as f:
        return next(csv.reader(f), [])


class ValidationEval(EvalCallback):
    """EvalCallback that also measures theta IAE on the validation seeds and writes a curve.

    After each of EvalCallback's evaluations (mean return, best-model selection), the current
    model is run by :func:`agents.evaluate.evaluate` on the same scenario, plant and seeds, through
    ``make_policy(model, vec_normalize)`` (the deployable policy, residual controller included),
    so the curve's theta IAE is the one of ``metadata.json`` and of the benchmark. Each row of
    ``curve_path`` (CSV) is one evaluation, and the model it evaluated is kept in the run's
    ``validations/steps_<n>/`` (model and VecNormalize statistics): the best row up to any
    budget names the model the selection had chosen by then. The best model is saved by
    EvalCallback; a ``callback_on_new_best`` saves its VecNormalize statistics.
    """

    def __init__(
        self,
        eval_env,
        *,
        scenario: str,
        plant: str = "linear",
        seeds,
        make_policy,
        curve_path: Path,
        clock: RunClock,
        **kwargs,
    ):
        super().__init__(eval_env, **kwargs)
        self.scenario = scenario
        self.plant = plant
        self.seeds = list(seeds)
        self.make_policy = make_policy
        self.curve_path = Path(curve_path)
        self.clock = clock
        if self.curve_path.exists():  # resumed: the checkpoint's best stays the best to beat
            with open(self.curve_path) as f:
                rows = list(csv.DictReader(f))
            if rows:
                self.best_mean_reward = max(float(r["return_mean"]) for r in rows)

    def _on_step(self) -> bool:
        evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        keep_going = super()._on_step()
        if evaluating:
            from agents.evaluate import evaluate

            policy = self.make_policy(self.model, self.model.get_vec_normalize_env())
            result = evaluate(policy, self.scenario, self.seeds, plant=self.plant)
            row = {
                "timesteps": self.num_timesteps,
                "wall_seconds": round(self.clock.seconds(), 1),
                "cpu_seconds": round(self.clock.cpu_seconds(), 1),
                "return_mean": self.last_mean_reward,
                "theta_iae_median": result["theta_iae_median"],
                "theta_iae_mean": result["theta_iae_mean"],
            }
            self.logger.record("eval/theta_iae_median", row["theta_iae_median"])
            snapshot = snapshot_folder(self.curve_path.parent, self.num_timesteps)
            snapshot.mkdir(parents=True, exist_ok=True)
            self.model.save(snapshot / "model.zip")
            if self.model.get_vec_normalize_env() is not None:
                self.model.get_vec_normalize_env().save(str(snapshot / "vecnormalize.pkl"))
            if self.curve_path.exists() and _header(self.curve_path) != list(CURVE_FIELDS):
                trim_curve(self.curve_path, self.num_timesteps)  # rewritten with today's columns
            new = not self.curve_path.exists()
            with open(self.curve_path, "a", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
                if new:
                    writer.writeheader()
                writer.writerow(row)
        return keep_going


class CPUBudget(BaseCallback):
    """Stops the run once its clock has spent ``seconds`` of CPU (every invocation counted)."""

    def __init__(self, clock: RunClock, seconds: float):
        super().__init__()
        self.clock = clock
        self.seconds = float(seconds)

    def _on_step(self) -> bool:
        if self.clock.cpu_seconds() < self.seconds:
            return True
        print(f"CPU budget of {self.seconds:.0f} s spent at {self.num_timesteps} steps",
              flush=True)  # fmt: skip
        return False


class SaveNormalizer(BaseCallback):
    """On a new best model: save the VecNormalize statistics beside it."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            vn.save(str(self.path))
        return True


class Checkpoints(BaseCallback):
    """A checkpoint (:mod:`agents.checkpoints`) every ``every`` steps; the last ``keep`` are kept.

    A checkpoint is taken where a rollout starts: the algorithm has just updated on everything it
    collected (PPO's whole rollout, every transition in SAC's buffer), so a resume repeats or
    loses nothing. ``selection`` is the run's ``best/`` folder, saved with the checkpoint.
    """

    def __init__(
        self,
        every: int,
        folder: Path,
        clock: RunClock,
        selection: Path | None,
        keep: int = 2,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        self.every = int(every)
        self.folder = Path(folder)
        self.clock = clock
        self.selection = selection
        self.keep = keep
        self.last_saved: int | None = None

    def _init_callback(self) -> None:
        self.last_saved = self.model.num_timesteps  # the steps it starts from are saved already

    def _on_rollout_start(self) -> None:
        if self.model.num_timesteps - self.last_saved >= self.every:
            self.save()

    def save(self) -> Path:
        path = save_checkpoint(
            self.folder, self.model, self.clock.state(self.model.num_timesteps), self.selection
        )
        prune(self.folder, self.keep)
        self.last_saved = self.model.num_timesteps
        if self.verbose:
            print(f"checkpoint {path}", flush=True)
        return path

    def _on_step(self) -> bool:
        return True
