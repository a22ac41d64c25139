"""Callbacks of a training run: held-out evaluation with theta IAE, checkpoints with a clock."""

from __future__ import annotations

import csv
import glob
import json
import os
import re
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

CURVE_FIELDS = ("timesteps", "wall_seconds", "return_mean", "theta_iae_median", "theta_iae_mean")


class RunClock:
    """Wall time of a run summed over its invocations (a resumed run keeps its earlier time)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        saved = json.loads(self.path.read_text()) if self.path.exists() else {}
        self.before = saved.get("wall_seconds", 0.0)
        #: Earlier invocations of the run that saved the clock.
        self.invocations = saved.get("invocations", 1 if saved else 0)
        self.start = time.perf_counter()

    def seconds(self) -> float:
        return self.before + time.perf_counter() - self.start

    def save(self, timesteps: int) -> None:
        state = {
            "timesteps": int(timesteps),
            "wall_seconds": self.seconds(),
            "invocations": self.invocations + 1,
        }
        self.path.write_text(json.dumps(state))


class HeldOutEval(EvalCallback):
    """EvalCallback that also measures theta IAE on the evaluation seeds and writes a curve.

    After each of EvalCallback's evaluations (mean return, best-model selection), the current
    model is run by :func:`agents.evaluate.evaluate` on the same scenario and seeds, through
    ``make_policy(model, vec_normalize)`` (the deployable policy, residual controller included),
    so the curve's theta IAE is the one of ``metadata.json`` and of the benchmark. Each row of
    ``curve_path`` (CSV) is one evaluation. The best model is saved by EvalCallback; a
    ``callback_on_new_best`` saves its VecNormalize statistics.
    """

    def __init__(
        self,
        eval_env,
        *,
        scenario: str,
        seeds,
        make_policy,
        curve_path: Path,
        clock: RunClock,
        **kwargs,
    ):
        super().__init__(eval_env, **kwargs)
        self.scenario = scenario
        self.seeds = list(seeds)
        self.make_policy = make_policy
        self.curve_path = Path(curve_path)
        self.clock = clock
        if self.curve_path.exists():  # resumed: the best so far stays the best to beat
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
            result = evaluate(policy, self.scenario, self.seeds)
            row = {
                "timesteps": self.num_timesteps,
                "wall_seconds": round(self.clock.seconds(), 1),
                "return_mean": self.last_mean_reward,
                "theta_iae_median": result["theta_iae_median"],
                "theta_iae_mean": result["theta_iae_mean"],
            }
            self.logger.record("eval/theta_iae_median", row["theta_iae_median"])
            new = not self.curve_path.exists()
            with open(self.curve_path, "a", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
                if new:
                    writer.writeheader()
                writer.writerow(row)
        return keep_going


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


class Checkpoints(CheckpointCallback):
    """CheckpointCallback (model, VecNormalize, replay buffer) that keeps the last ``keep``."""

    def __init__(self, save_freq: int, save_path: Path, clock: RunClock, keep: int = 2):
        super().__init__(save_freq, str(save_path), save_replay_buffer=True, save_vecnormalize=True)
        self.clock = clock
        self.keep = keep

    def _on_step(self) -> bool:
        saving = self.n_calls % self.save_freq == 0
        super()._on_step()
        if saving:
            self.clock.save(self.num_timesteps)
            for steps in checkpoint_steps(self.save_path)[: -self.keep]:
                for kind, ext in (("", "zip"), ("replay_buffer_", "pkl"), ("vecnormalize_", "pkl")):
                    path = os.path.join(self.save_path, f"rl_model_{kind}{steps}_steps.{ext}")
                    if os.path.exists(path):
                        os.remove(path)
        return True


def checkpoint_steps(folder) -> list[int]:
    """Timesteps of the model checkpoints in ``folder``, ascending."""
    steps = []
    for path in glob.glob(os.path.join(str(folder), "rl_model_*_steps.zip")):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", os.path.basename(path))
        if m:
            steps.append(int(m.group(1)))
    return sorted(steps)
