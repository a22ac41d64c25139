"""One job, in a worker: train or resume it, and leave its marker when it is done."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shlex
import socket
from pathlib import Path

import yaml

from agents.config import TrainConfig
from agents.sweep.archive import pack
from agents.sweep.jobs import HYPERPARAMS_FILE, Job, hyperparams_file_content
from agents.sweep.records import ATTEMPTS_LOG, DONE_MARKER, JOB_LOG, jsonable, now_utc, read_lines
from hfv_gym.util.atomic import atomic_write
from hfv_gym.util.provenance import commit


def run_job(job: Job) -> dict:
    """Train (or resume) ``job``; write its completion marker; return its summary.

    Safe to run again after any interruption: ``train`` resumes from the last checkpoint, and
    the marker is written only after ``train`` returned.
    """
    from agents.callbacks import checkpoint_steps
    from agents.train import train

    if os.path.abspath(job.cwd) != os.getcwd():  # a Ray worker: work where the driver works
        os.makedirs(job.cwd, exist_ok=True)
        os.chdir(job.cwd)
    run_dir = job.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    if job.hyperparams is not None:
        atomic_write(
            run_dir / HYPERPARAMS_FILE,
            yaml.safe_dump(hyperparams_file_content(job), sort_keys=False).encode(),
        )
    attempts = read_lines(run_dir / ATTEMPTS_LOG)
    steps = checkpoint_steps(run_dir / "checkpoints")
    attempt = {
        "attempt": len(attempts) + 1,
        "started_utc": now_utc(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "resumed_from_steps": steps[-1] if steps else 0,
    }
    with open(run_dir / ATTEMPTS_LOG, "a") as f:
        f.write(json.dumps(attempt) + "\n")
    config = dataclasses.replace(job.config, timesteps=job.total_timesteps)
    command = shlex.join(["hfv-train", *_train_argv(config)])  # the same run, by hand
    if job.command:
        command = f"{job.command} [job {job.name}: {command}]"
    with open(run_dir / JOB_LOG, "a") as log:
        log.write(f"--- attempt {attempt['attempt']} {attempt['started_utc']}: {command}\n")
        log.flush()
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            train(config, command=command)
    meta = json.loads((run_dir / "metadata.json").read_text())
    summary = {
        "name": job.name,
        "job": jsonable(job.key()),
        "run_dir": str(run_dir),
        "timesteps": meta["timesteps"],
        "wall_seconds": meta["wall_seconds"],
        "commit": commit(),
        "finished_utc": now_utc(),
        "host": attempt["host"],
        "attempts": attempt["attempt"],
        "resumed_from_steps": attempt["resumed_from_steps"],
        "final_evaluation": {
            k: {kk: vv for kk, vv in v.items() if kk != "theta_iae"}
            for k, v in meta["final_evaluation"].items()
        },
    }
    atomic_write(run_dir / DONE_MARKER, json.dumps(summary, indent=2).encode())
    if job.probe is not None and not (Path(job.config.runs_dir) / job.probe).exists():
        summary["archive"] = pack(run_dir)  # not on shared storage: send the run back
    return summary


def _train_argv(config: TrainConfig) -> list[str]:
    """The ``hfv-train`` options that reproduce ``config`` (for the record in metadata.json)."""
    argv = []
    defaults = TrainConfig()
    for field in dataclasses.fields(TrainConfig):
        value = getattr(config, field.name)
        if value == getattr(defaults, field.name):
            continue
        if field.name == "progress_bar":
            argv.append("--no-progress-bar")
        else:
            argv += ["--" + field.name.replace("_", "-"), str(value)]
    return argv
