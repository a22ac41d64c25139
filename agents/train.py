"""One training run, top to bottom: ``train(TrainConfig(...)) -> run_dir``.

Re-running the same configuration continues from the run directory's newest intact checkpoint
(:mod:`agents.checkpoints`: model, VecNormalize statistics, replay buffer, clock and the model
selection so far), up to the new ``timesteps``, and says where it resumes from; a damaged newer
checkpoint is skipped with a warning naming it. What a killed attempt did after its last
checkpoint does not carry over: its rows of ``eval_curve.csv`` are dropped, ``best/`` is the
checkpoint's, and each attempt logs to its own TensorBoard folder
``tb/attempt_<k>_from_<steps>``, whose steps continue from the checkpoint's.

The best model is chosen on the validation set of :mod:`agents.config` (the training
distribution, on seeds no benchmark suite uses); the final evaluation written into
``metadata.json`` runs the ``best`` and ``final`` models on ``eval_scenario``'s held-out seeds.
The run directory holds ``config.json``, ``tb/`` (TensorBoard), ``checkpoints/``, ``best/``,
``final_model.zip`` (+ ``final_vecnormalize.pkl``), ``eval_curve.csv`` and ``metadata.json``
(command, config, commit, timesteps, wall time, final held-out evaluation).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecNormalize

from agents.algos import algo_class
from agents.callbacks import (
    Checkpoints,
    CPUBudget,
    RunClock,
    SaveNormalizer,
    ValidationEval,
    trim_curve,
    trim_snapshots,
)
from agents.checkpoints import (
    checkpoint_every,
    load_checkpoint,
    newest_intact,
    restore_selection,
    rollout_steps,
)
from agents.config import (
    FINAL_EVAL_SEED,
    TRAIN_SEED_BASE,
    TrainConfig,
    validation_seeds,
)
from agents.envs import make_env
from agents.hyperparams import default_file, load_hyperparams, make_action_noise
from agents.registry import make_policy
from hfv_gym.observation import OBSERVATION_LABELS
from hfv_gym.plants import plant_env_id
from hfv_gym.scenarios import get_scenario
from hfv_gym.util.provenance import commit

#: Fields that may change between invocations of one run (resuming with more steps, say).
RESUMABLE_CHANGES = ("timesteps", "cpu_budget", "progress_bar", "verbose", "eval_freq",
                     "checkpoint_freq")  # fmt: skip
#: Seed offset of each resume's training environments, far from every other seed in use.
RESUME_SEED_STRIDE = 100_000_000


def train(config: TrainConfig, command: str | None = None) -> Path:
    """Train (or resume) the run of ``config``; returns its run directory."""
    code = commit()  # the code that runs, read before it runs (the tree may change meanwhile)
    # Seeding first.
    set_random_seed(config.seed)
    torch.set_num_threads(config.torch_threads)
    get_scenario(config.scenario), get_scenario(config.eval_scenario)  # fail early on a bad name

    hp_file = config.hyperparams or default_file(config.algo, residual=config.residual is not None)
    hp = load_hyperparams(hp_file, plant_env_id(config.plant))
    n_envs = config.n_envs or hp.n_envs
    total = config.timesteps or hp.n_timesteps
    run_dir = Path(config.runs_dir) / config.name
    run_dir.mkdir(parents=True, exist_ok=True)
    _check_same_run(run_dir / "config.json", config)
    (run_dir / "config.json").write_text(json.dumps(config.to_dict(), indent=2))

    env_args = dict(plant=config.plant, residual=config.residual,
                    residual_scale=config.residual_scale)  # fmt: skip
    train_seed = TRAIN_SEED_BASE + 1000 * config.seed
    env = make_env(n_envs, config.scenario, seed=train_seed, **env_args)  # not yet normalized
    val_seeds = validation_seeds(config.eval_episodes)
    eval_env = make_env(
        len(val_seeds),
        config.scenario,  # validation: the training distribution, on seeds of its own
        normalize=hp.normalize,
        eval_seeds=val_seeds.start,
        **env_args,
    )

    cls = algo_class(config.algo)
    ckpt_dir, best_dir = run_dir / "checkpoints", run_dir / "best"
    resume_from = newest_intact(ckpt_dir, warn=lambda message: print(message, flush=True))
    if resume_from is not None:
        model, env, clock_state = load_checkpoint(resume_from, cls, env, hp.normalize is not None)
        start = int(model.num_timesteps)
        print(f"resuming {run_dir} from the checkpoint at {start} steps: {resume_from}", flush=True)
        model._last_obs = None  # the environments are fresh: reset them at the start of learn()
        clock = RunClock(clock_state)
        # New episode streams for the resumed part (the first ones are not replayed): a run
        # resumed from a checkpoint made by k invocations seeds from train_seed + k * STRIDE.
        env.seed(train_seed + clock.invocations * RESUME_SEED_STRIDE)
    else:
        if hp.normalize is not None:
            env = VecNormalize(env, **hp.normalize)
        kwargs = dict(hp.algo_kwargs)
        if "action_noise" in kwargs:
            kwargs["action_noise"] = make_action_noise(kwargs["action_noise"])
        model = cls(
            hp.policy, env, seed=config.seed, device="cpu", verbose=config.verbose, **kwargs
        )
        env.seed(train_seed)  # the model's constructor seeded the envs with config.seed: undo
        start, clock = 0, RunClock()
    # Nothing the killed attempt did after the checkpoint (or an earlier run, from 0) stays.
    trim_curve(run_dir / "eval_curve.csv", start)
    trim_snapshots(run_dir, start)
    if resume_from is not None:
        restore_selection(resume_from, best_dir)
    elif best_dir.exists():
        shutil.rmtree(best_dir)
    model.set_logger(_attempt_logger(run_dir / "tb", start, config.verbose))

    every = checkpoint_every(config.checkpoint_freq, total, rollout_steps(model))
    print(f"{run_dir}: a checkpoint every {every} steps", flush=True)
    checkpoints = Checkpoints(every, ckpt_dir, clock, selection=best_dir, verbose=config.verbose)
    callbacks = [checkpoints]
    if config.cpu_budget is not None:
        callbacks.append(CPUBudget(clock, config.cpu_budget))
    if config.eval_freq > 0:
        best_dir.mkdir(exist_ok=True)
        callbacks.append(
            ValidationEval(
                eval_env,
                scenario=config.scenario,
                plant=config.plant,
                seeds=val_seeds,
                make_policy=lambda model, normalizer: make_policy(
                    model, normalizer, config.residual, config.residual_scale, config.name,
                    scenario=config.scenario, plant=config.plant,
                ),
                curve_path=run_dir / "eval_curve.csv",
                clock=clock,
                n_eval_episodes=len(val_seeds),
                eval_freq=max(config.eval_freq // n_envs, 1),
                best_model_save_path=str(best_dir),
                log_path=str(best_dir),
                deterministic=True,
                verbose=config.verbose,
                callback_on_new_best=SaveNormalizer(best_dir / "vecnormalize.pkl"),
            )
        )
    remaining = total - model.num_timesteps
    if config.cpu_budget is not None and clock.cpu_seconds() >= config.cpu_budget:
        print(f"{run_dir} has spent its CPU budget ({config.cpu_budget:.0f} s)", flush=True)
    elif remaining > 0:
        model.learn(
            remaining,
            callback=CallbackList(callbacks),
            reset_num_timesteps=False,
            progress_bar=config.progress_bar,
        )
        checkpoints.save()  # the end of the run, where a longer rerun resumes
    else:
        print(f"{run_dir} already has {model.num_timesteps} >= {total} steps", flush=True)
    model.save(run_dir / "final_model.zip")
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(run_dir / "final_vecnormalize.pkl"))
    spent = clock.state(model.num_timesteps)  # the final evaluation below is not training

    metadata = _metadata(config, command, code, hp, n_envs, model, spent, run_dir)
    (run_dir / "metadata.json").write_text(json.dumps(metadata, indent=2))
    return run_dir


def _attempt_logger(tb_dir: Path, start: int, verbose: int):
    """The logger of this invocation: TensorBoard events in ``tb/attempt_<k>_from_<start>``,
    a folder of its own, so a killed attempt's events after its checkpoint stay apart."""
    k = len(list(Path(tb_dir).glob("attempt_*"))) + 1
    folder = Path(tb_dir) / f"attempt_{k:02d}_from_{start}"
    return configure(str(folder), ["stdout", "tensorboard"] if verbose else ["tensorboard"])


def _check_same_run(path: Path, config: TrainConfig) -> None:
    if not path.exists():
        return
    # A field the saved config predates (plant, say) ran with that field's default.
    before = {**TrainConfig.defaults(), **json.loads(path.read_text())}
    now = config.to_dict()
    changed = [k for k in now if k not in RESUMABLE_CHANGES and before.get(k) != now[k]]
    if changed:
        diff = ", ".join(f"{k}: {before.get(k)!r} -> {now[k]!r}" for k in changed)
        raise ValueError(
            f"run directory {path.parent} holds a run with other settings ({diff}); "
            "pass another --run-name or remove the directory"
        )


def _metadata(config, command, code: str, hp, n_envs, model, spent: dict, run_dir: Path
              ) -> dict:  # fmt: skip
    """Everything needed to say what made the run, and how it did on held-out seeds."""
    from agents.evaluate import evaluate
    from agents.registry import load_run_policy

    seeds = list(range(FINAL_EVAL_SEED, FINAL_EVAL_SEED + config.eval_episodes))
    validation = validation_seeds(config.eval_episodes)

    final_eval = {}
    for which in ("best", "final"):
        try:
            policy = load_run_policy(run_dir, which, config)
        except FileNotFoundError:
            continue
        result = evaluate(policy, config.eval_scenario, seeds, plant=config.plant)
        final_eval[which] = result
    return {
        "command": command or " ".join([os.path.basename(sys.argv[0])] + sys.argv[1:]),
        "config": config.to_dict(),
        "seed": config.seed,
        "algo": config.algo,
        "plant": config.plant,
        "env_id": plant_env_id(config.plant),
        "residual": config.residual,
        "residual_scale": config.residual_scale if config.residual else None,
        "commit": code,  # of the last invocation, as the command
        "timesteps": int(model.num_timesteps),
        "n_envs": n_envs,
        "wall_seconds": round(spent["wall_seconds"], 1),
        "cpu_seconds": round(spent["cpu_seconds"], 1),
        "cpu_budget": config.cpu_budget,
        "invocations": spent["invocations"],  # > 1: resumed; the command is the last one
        "hyperparams_file": os.path.relpath(hp.source),
        "hyperparams": hp.raw,
        "normalize": hp.normalize,
        "observation_labels": list(OBSERVATION_LABELS[: model.observation_space.shape[0]]),
        "observation_shape": list(model.observation_space.shape),
        "train_seeds": f"{TRAIN_SEED_BASE + 1000 * config.seed} + i",
        "validation": {"scenario": config.scenario, "plant": config.plant,
                       "seeds": [validation[0], validation[-1]]},  # fmt: skip
        "final_evaluation": final_eval,
        "versions": _versions(),
    }


def _versions() -> dict:
    import gymnasium
    import sb3_contrib
    import stable_baselines3

    return {
        "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": sb3_contrib.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
    }
