"""The sweep on an executor: run the jobs not done, gather and ship them, record the sweep."""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

from agents.sweep.archive import unpack, write_probe
from agents.sweep.jobs import Job, done_record, is_done
from agents.sweep.records import jsonable, now_utc
from agents.sweep.run_job import run_job
from hfv_gym.util.atomic import atomic_write
from hfv_gym.util.executors import Executor
from hfv_gym.util.provenance import commit
from hfv_gym.util.ray_tasks import RayExecutor


def run_sweep(
    jobs: list[Job],
    executor: Executor,
    *,
    job_fn: Callable[[Job], dict] = run_job,
    ship: str | None = None,
    ship_dir: Path | None = None,
    name: str = "sweep",
    spec: dict | None = None,
    command: str | None = None,
    log=print,
) -> dict:
    """Run the jobs that are not done; ship them (``ship``: "best" or "final"); record the sweep.

    Nothing is submitted when every job is done: the executor does not even start (no Ray).
    Returns the record written to ``<runs_dir>/sweeps/<name>.json``: per job its status
    (``skipped``: done before; ``trained``; ``failed``), run directory and final evaluation.
    """
    records: dict[str, dict] = {}
    todo = []
    for job in jobs:
        if is_done(job):
            records[job.name] = {"name": job.name, "status": "skipped", **done_record(job)}
        else:
            todo.append(job)
    log(f"sweep {name}: {len(jobs)} jobs, {len(jobs) - len(todo)} done before, {len(todo)} to run")
    command = command or shlex.join([os.path.basename(sys.argv[0]), *sys.argv[1:]])
    todo = [dataclasses.replace(j, command=command) for j in todo]
    probe = None
    if isinstance(executor, RayExecutor) and todo:
        probe = write_probe(Path(todo[0].config.runs_dir))
        todo = [dataclasses.replace(j, probe=probe.name) for j in todo]
    try:
        for job, result in executor.imap_items(job_fn, todo, return_errors=True):
            if isinstance(result, BaseException):
                log(f"{job.name}: FAILED: {result}")
                records[job.name] = {"name": job.name, "status": "failed", "error": str(result)}
                continue
            archive = result.pop("archive", None)
            if archive is not None:
                unpack(archive, job.run_dir)
                log(f"{job.name}: gathered from {result['host']} into {job.run_dir}")
            records[job.name] = {"name": job.name, "status": "trained", **result}
            log(f"{job.name}: trained ({_headline(result)})")
    finally:
        if probe is not None:
            probe.unlink(missing_ok=True)
    if ship is not None:
        from agents.registry import TRAINED_DIR
        from agents.ship import ship as ship_run

        for job in jobs:
            if records[job.name]["status"] == "failed":
                continue
            try:
                out = ship_run(job.run_dir, job.name, which=ship, dest=ship_dir or TRAINED_DIR)
            except ValueError as err:  # e.g. no best model: no evaluation ran during training
                records[job.name]["ship_error"] = str(err)
                log(f"{job.name}: not shipped: {err}")
                continue
            records[job.name]["shipped"] = str(out)
            log(f"{job.name}: shipped to {out}")
    record = {
        "name": name,
        "command": command,
        "commit": commit(),
        "finished_utc": now_utc(),
        "spec": spec,
        "jobs": [records[j.name] for j in jobs],
    }
    if jobs:
        path = Path(jobs[0].config.runs_dir) / "sweeps" / f"{name}.json"
        atomic_write(path, json.dumps(jsonable(record), indent=2).encode())
        record["path"] = str(path)
    return record


def _headline(result: dict) -> str:
    evals = result.get("final_evaluation", {})
    which = "best" if "best" in evals else "final"
    iae = evals.get(which, {}).get("theta_iae_median")
    return f"{result.get('timesteps')} steps; {which} theta IAE median {iae}"
