"""Shared helpers of the ``test_distributed_*`` tests: a tiny sweep and jobs that fail on purpose.

Not a test module. Ray workers cannot import it (``tests`` is not installed), so the Ray tests
register it to be pickled by value.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from agents.sweep.jobs import make_jobs
from agents.sweep.run_job import run_job
from agents.sweep.spec import SweepSpec

#: 256 steps of PPO on 2 envs, a checkpoint every 128 steps, a final evaluation of 2 episodes.
TINY = dict(
    config=dict(n_envs=2, eval_episodes=2, eval_freq=0, checkpoint_freq=128),
    overrides=dict(n_steps=64, batch_size=64, n_epochs=2),
)
TINY_ARGS = [
    "--timesteps", "256",
    "--set", "n_envs=2", "--set", "eval_episodes=2", "--set", "eval_freq=0",
    "--set", "checkpoint_freq=128",
    "--override", "n_steps=64", "--override", "batch_size=64", "--override", "n_epochs=2",
]  # fmt: skip


def tiny_jobs(runs_dir, seeds=(0, 1)):
    spec = SweepSpec(algos=("ppo",), seeds=seeds, timesteps=256, **TINY)
    return make_jobs(spec, runs_dir=str(runs_dir))


def crash_once_mid_run(job):
    """Seed 1's first attempt dies (``os._exit``) inside ``learn`` once the 128-step checkpoint
    is written; every other attempt is a plain :func:`agents.sweep.run_job.run_job`."""
    marker = Path(job.config.runs_dir) / f"{job.name}.crashed"
    if job.config.seed == 1 and not marker.exists():
        marker.write_text("the first attempt died here\n")
        from agents.callbacks import Checkpoints

        on_step = Checkpoints._on_rollout_start

        def on_step_then_die(self):
            keep_going = on_step(self)
            if self.num_timesteps >= 128:
                os._exit(1)  # no exception, no cleanup: as if the worker were killed
            return keep_going

        Checkpoints._on_rollout_start = on_step_then_die  # this process only: it is about to die
    return run_job(job)


def crash_once_or_gather(job):
    """:func:`crash_once_mid_run`, and seed 0 acts as if on a node that does not share the runs
    folder: it cannot see the driver's probe file, so it sends its run back as an archive."""
    if job.config.seed == 0:
        return run_job(dataclasses.replace(job, probe=".no-such-probe"))
    return crash_once_mid_run(job)


def must_not_run(job):
    raise AssertionError(f"{job.name} was run again although it had finished")


def die_first_time(path):
    """A cheap item function: its process dies on the first call for ``path``, then returns."""
    marker = Path(str(path) + ".died")
    if not marker.exists():
        marker.write_text("died\n")
        os._exit(3)
    return Path(path).name


def always_raise(path):
    raise RuntimeError(f"broken job {Path(path).name}")
