"""Training sweeps: ``hfv-train sweep --algos ppo,sac --seeds 0-4`` trains every (algo, seed, grid
point) job, in local worker processes (``--workers N``) or on a Ray cluster (``--ray ADDRESS``).

A sweep is data (:class:`SweepSpec`, from the command line or a YAML file) turned into a list of
:class:`Job`; each job is one :func:`agents.train.train` run in the usual ``runs/<name>/`` folder,
so the benchmark and ``hfv-train ship`` find it as they find any run. The YAML file::

    algos: [ppo, sac]          # or "ppo,sac"
    seeds: 0-4                 # or [0, 1, 2] or "0-2,7"
    timesteps: 300000          # optional: default n_timesteps of each algo's zoo file
    scenario: train
    config: {n_envs: 8, eval_freq: 50000}    # any other TrainConfig field, for every job
    overrides: {ppo: {n_epochs: 5}}          # fixed zoo hyperparameters (all algos, or per algo)
    grid:                                    # zoo hyperparameters swept: the cartesian product
      learning_rate: [3.0e-4, 1.0e-4]        # every algo
      ppo: {clip_range: [0.1, 0.2]}          # ppo only

A run is named as :attr:`agents.config.TrainConfig.name` names it (``ppo_train_s0``); a grid
point adds the swept values (``ppo-learning_rate=0.0001_train_s0``), so the runs of one
algorithm and grid point share the stem before ``_s<seed>``. Fixed overrides do not change the
name; the run directory records them (``sweep_hyperparams.yml``) and a later sweep with other
values for the same name is refused.

Faults. A job whose process dies or raises is run again (locally: resubmitted, up to
``--max-attempts``; on Ray: the task's ``max_retries`` with ``retry_exceptions``), and ``train``
continues from the run's last checkpoint. A finished job (``sweep_done.json`` written, atomically,
after ``train`` returned, or a ``metadata.json`` of the same configuration and at least the
requested steps) is never run again, in this sweep or a later one. Each attempt appends a line to
``sweep_attempts.jsonl`` (host, pid, the checkpoint it resumed from); the job's output goes to
``sweep.log``. The sweep's own record is ``<runs_dir>/sweeps/<name>.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime as dt
import hashlib
import io
import itertools
import json
import os
import re
import shlex
import socket
import sys
import tarfile
import tempfile
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import yaml

from agents.atomic import atomic_write as _atomic_write
from agents.config import ALGOS, TrainConfig

MAX_ATTEMPTS = 3
DONE_MARKER = "sweep_done.json"
ATTEMPTS_LOG = "sweep_attempts.jsonl"
JOB_LOG = "sweep.log"
HYPERPARAMS_FILE = "sweep_hyperparams.yml"
#: TrainConfig fields a sweep sets itself (not allowed under ``config:``).
SWEEP_FIELDS = ("algo", "seed", "timesteps", "scenario", "run_name")
SPEC_KEYS = ("algos", "seeds", "timesteps", "scenario", "config", "overrides", "grid")


# -- the sweep as data -----------------------------------------------------------------------


def parse_seeds(text) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,3,7-8"``; an int or a list of ints is taken as is."""
    if isinstance(text, bool):
        raise ValueError(f"invalid seeds {text!r}")
    if isinstance(text, int):
        parts: list = [text]
    elif isinstance(text, (list, tuple)):
        parts = list(text)
    elif isinstance(text, str):
        parts = [p.strip() for p in text.split(",") if p.strip()]
    else:
        raise ValueError(f"invalid seeds {text!r}: use e.g. 0-4, 0,2,5 or a list of integers")
    seeds: list[int] = []
    for part in parts:
        if isinstance(part, int) and not isinstance(part, bool):
            seeds.append(part)
            continue
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", str(part))
        if not m:
            raise ValueError(f"invalid seeds {text!r}: {part!r} is not N or N-M")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise ValueError(f"invalid seeds {text!r}: range {part!r} is empty")
        seeds += range(lo, hi + 1)
    if not seeds or any(s < 0 for s in seeds):
        raise ValueError(f"invalid seeds {text!r}: need one or more integers >= 0")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"invalid seeds {text!r}: a seed appears twice")
    return tuple(seeds)


def parse_algos(text) -> tuple[str, ...]:
    algos = [a.strip() for a in text.split(",")] if isinstance(text, str) else list(text or [])
    algos = [a for a in algos if a]
    bad = [a for a in algos if a not in ALGOS]
    if bad or not algos:
        raise ValueError(f"invalid algos {text!r}; valid algos: {list(ALGOS)}")
    if len(set(algos)) != len(algos):
        raise ValueError(f"invalid algos {text!r}: an algo appears twice")
    return tuple(algos)


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep trains: every algo x seed x grid point, each a TrainConfig."""

    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    timesteps: int | None = None  # None: n_timesteps of each algo's hyperparameter file
    scenario: str = "train"
    config: dict = dataclasses.field(default_factory=dict)  # other TrainConfig fields
    overrides: dict = dataclasses.field(default_factory=dict)  # zoo key -> value, or algo -> {...}
    grid: dict = dataclasses.field(default_factory=dict)  # zoo key -> [values], or algo -> {...}

    def __post_init__(self) -> None:
        object.__setattr__(self, "algos", parse_algos(self.algos))
        object.__setattr__(self, "seeds", parse_seeds(self.seeds))
        if self.timesteps is not None:
            object.__setattr__(self, "timesteps", _as_int(self.timesteps, "timesteps"))
        fields = {f.name for f in dataclasses.fields(TrainConfig)} - set(SWEEP_FIELDS)
        bad = sorted(set(self.config) - fields)
        if bad:
            raise ValueError(
                f"unknown or sweep-owned config field(s) {bad}; valid: {sorted(fields)}"
            )
        # YAML 1.1 reads 3e-4 as a string (the zoo files write !!float 3e-4): make it a number.
        object.__setattr__(self, "overrides", _numbers(self.overrides))
        object.__setattr__(self, "grid", _numbers(self.grid))
        object.__setattr__(self, "config", _numbers(self.config))
        for algo in self.algos:  # the per-algo parts must be well formed
            _per_algo(self.overrides, algo, "overrides")
            for key, values in _per_algo(self.grid, algo, "grid").items():
                if not isinstance(values, list) or not values:
                    raise ValueError(
                        f"grid {key!r} must be a non-empty list of values, got {values!r}"
                    )

    @classmethod
    def from_yaml(cls, path: str | Path, **changes) -> SweepSpec:
        """The sweep of a YAML file (see the module docstring); ``changes`` replace its keys."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"sweep file {str(path)!r} does not exist")
        content = yaml.safe_load(path.read_text()) or {}
        if not isinstance(content, dict):
            raise ValueError(f"sweep file {str(path)!r} must hold a mapping, got {content!r}")
        bad = sorted(set(content) - set(SPEC_KEYS))
        if bad:
            raise ValueError(f"sweep file {str(path)!r}: unknown key(s) {bad}; valid: {SPEC_KEYS}")
        content.update({k: v for k, v in changes.items() if v is not None})
        for key in ("algos", "seeds"):
            if key not in content:
                raise ValueError(f"sweep file {str(path)!r} does not say {key!r}")
        return cls(**content)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _numbers(value):
    """``value`` with every string that spells a number (``"3e-4"``) turned into that float."""
    if isinstance(value, dict):
        return {k: _numbers(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_numbers(v) for v in value]
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        number = float(value)
        return int(number) if re.fullmatch(r"[+-]?\d+", value.strip()) else number
    return value


def _as_int(value, what: str) -> int:
    """``300000``, ``3e5``, ``"3e5"`` -> 300000; ValueError for anything not a whole number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if isinstance(value, bool) or not number.is_integer():
        raise ValueError(f"{what} must be a whole number, got {value!r}")
    return int(number)


def _per_algo(table: dict, algo: str, what: str) -> dict:
    """The entries of ``table`` for ``algo``: its plain keys plus those nested under ``algo``."""
    if not isinstance(table, dict):
        raise ValueError(f"{what} must be a mapping, got {table!r}")
    out = {k: v for k, v in table.items() if k not in ALGOS}
    nested = table.get(algo, {})
    if not isinstance(nested, dict):
        raise ValueError(f"{what}[{algo!r}] must be a mapping, got {nested!r}")
    return {**out, **nested}


@dataclass(frozen=True)
class Job:
    """One training run of a sweep: its TrainConfig and the hyperparameters it trains with."""

    config: TrainConfig
    hyperparams: dict | None  # the zoo entry with the sweep's overrides, or None: config's file
    total_timesteps: int  # config.timesteps, or n_timesteps of the hyperparameter file
    cwd: str = "."  # the driver's working directory: runs_dir is relative to it on every node
    probe: str | None = None  # name of the driver's probe file (shared-storage test), Ray only
    command: str | None = None  # the sweep's command line, for the run's metadata

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def run_dir(self) -> Path:
        return Path(self.config.runs_dir) / self.name

    def key(self) -> dict:
        """What makes two jobs the same run: the config (less display fields), hyperparameters."""
        from agents.train import RESUMABLE_CHANGES

        config = {
            k: v
            for k, v in self.config.to_dict().items()
            if k not in RESUMABLE_CHANGES or k == "timesteps"
        }
        config["timesteps"] = self.total_timesteps
        return {"config": config, "hyperparams": self.hyperparams}


def make_jobs(spec: SweepSpec, runs_dir: str | None = None) -> list[Job]:
    """The sweep's jobs in a fixed order (algo, grid point, seed); ValueError on a bad one.

    Checks everything a job could fail on before it runs: config values, scenario names,
    hyperparameter files and keys, and run directories that hold another run of the same name.
    """
    from agents.hyperparams import RUN_KEYS, default_file, load_hyperparams
    from agents.train import _check_same_run, algo_class
    from hfv_gym.scenarios import get_scenario

    base = {"progress_bar": False, **spec.config}
    runs = Path(runs_dir or base.pop("runs_dir", "runs"))  # as given: config.json records it
    base.pop("runs_dir", None)
    cwd = os.getcwd()
    jobs = []
    for algo in spec.algos:
        residual = base.get("residual")
        hp_file = Path(base.get("hyperparams") or default_file(algo, residual is not None))
        load_hyperparams(hp_file)  # ValueError naming a missing file or entry
        entry = _zoo_entry(hp_file)
        overrides = _per_algo(spec.overrides, algo, "overrides")
        grid = _per_algo(spec.grid, algo, "grid")
        valid = set(RUN_KEYS) | set(_constructor_args(algo_class(algo)))
        bad = sorted((set(overrides) | set(grid)) - valid)
        if bad:
            raise ValueError(f"unknown {algo} hyperparameter(s) {bad}; valid: {sorted(valid)}")
        swept = [k for k, v in grid.items() if len(v) > 1]
        for values in itertools.product(*grid.values()):
            point = dict(zip(grid, values))
            changes = {**overrides, **point}
            hyperparams = {**entry, **changes} if changes else None
            n_total = (hyperparams or entry).get("n_timesteps")
            for seed in spec.seeds:
                config = TrainConfig(
                    **base,
                    algo=algo,
                    seed=seed,
                    timesteps=spec.timesteps,
                    scenario=spec.scenario,
                    runs_dir=str(runs),
                )
                get_scenario(config.scenario), get_scenario(config.eval_scenario)
                if swept:
                    tag = "-".join(f"{k}={_fmt(point[k])}" for k in swept)
                    what = algo if config.residual is None else f"{algo}-residual-{config.residual}"
                    name = _safe(f"{what}-{tag}_{config.scenario}_s{seed}")
                    config = dataclasses.replace(config, run_name=name)
                if hyperparams is not None:
                    config = dataclasses.replace(
                        config, hyperparams=str(runs / config.name / HYPERPARAMS_FILE)
                    )
                total = int(config.timesteps or n_total)
                jobs.append(Job(config, hyperparams, total, cwd=cwd))
    names = [j.name for j in jobs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"the sweep names two jobs alike: {twice}")
    for job in jobs:
        _check_same_run(job.run_dir / "config.json", job.config)
        _check_same_hyperparams(job)
    return jobs


def _zoo_entry(path: Path) -> dict:
    from hfv_gym import ENV_ID

    return dict(yaml.safe_load(Path(path).read_text())[ENV_ID])


#: Constructor arguments that train() sets itself.
TRAIN_OWNED = ("self", "env", "seed", "verbose", "device", "tensorboard_log", "_init_setup_model")


def _constructor_args(cls) -> list[str]:
    import inspect

    return [p for p in inspect.signature(cls.__init__).parameters if p not in TRAIN_OWNED]


def _fmt(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", name)


def _check_same_hyperparams(job: Job) -> None:
    path = job.run_dir / HYPERPARAMS_FILE
    if job.hyperparams is None or not path.exists():
        return
    before = yaml.safe_load(path.read_text())
    if before != _hyperparams_file_content(job):
        raise ValueError(
            f"run directory {job.run_dir} was trained with other hyperparameters ({path}); "
            "give the sweep other values or remove the directory"
        )


def _hyperparams_file_content(job: Job) -> dict:
    from hfv_gym import ENV_ID

    return {ENV_ID: job.hyperparams}


# -- one job, in a worker ----------------------------------------------------------------------


def is_done(job: Job) -> bool:
    """Whether ``job``'s run directory holds a finished run of exactly this job."""
    marker = _read_json(job.run_dir / DONE_MARKER)
    if marker is not None:
        return marker.get("job") == _jsonable(job.key())
    meta = _read_json(job.run_dir / "metadata.json")  # a run made by plain hfv-train
    if meta is None or not meta.get("final_evaluation") or job.hyperparams is not None:
        return False
    from agents.train import RESUMABLE_CHANGES

    same = all(
        meta.get("config", {}).get(k) == v
        for k, v in job.config.to_dict().items()
        if k not in RESUMABLE_CHANGES
    )
    return same and int(meta.get("timesteps", 0)) >= job.total_timesteps


def run_job(job: Job) -> dict:
    """Train (or resume) ``job``; write its completion marker; return its summary.

    Safe to run again after any interruption: ``train`` resumes from the last checkpoint, and
    the marker is written only after ``train`` returned.
    """
    from agents.callbacks import checkpoint_steps
    from agents.provenance import commit
    from agents.train import train

    if os.path.abspath(job.cwd) != os.getcwd():  # a Ray worker: work where the driver works
        os.makedirs(job.cwd, exist_ok=True)
        os.chdir(job.cwd)
    run_dir = job.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    if job.hyperparams is not None:
        atomic_write(
            run_dir / HYPERPARAMS_FILE,
            yaml.safe_dump(_hyperparams_file_content(job), sort_keys=False).encode(),
        )
    attempts = _read_lines(run_dir / ATTEMPTS_LOG)
    steps = checkpoint_steps(run_dir / "checkpoints")
    attempt = {
        "attempt": len(attempts) + 1,
        "started_utc": _now(),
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
        "job": _jsonable(job.key()),
        "run_dir": str(run_dir),
        "timesteps": meta["timesteps"],
        "wall_seconds": meta["wall_seconds"],
        "commit": commit(),
        "finished_utc": _now(),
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
        summary["archive"] = _archive(run_dir)  # not on shared storage: send the run back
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


def _archive(run_dir: Path) -> bytes:
    """The run directory as a gzipped tar, without its checkpoints (they stay on the node)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for path in sorted(run_dir.rglob("*")):
            rel = path.relative_to(run_dir)
            if path.is_file() and rel.parts[0] != "checkpoints":
                tar.add(path, arcname=str(rel))
    return buffer.getvalue()


def _unpack(archive: bytes, run_dir: Path) -> None:
    """Replace ``run_dir`` (on the driver) by the archive's content, atomically per directory."""
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=run_dir.parent, prefix=f".{run_dir.name}."))
    with tarfile.open(fileobj=io.BytesIO(archive), mode="r:gz") as tar:
        try:
            tar.extractall(tmp, filter="data")  # no absolute paths, links out, devices
        except TypeError:  # a Python before the tarfile filters (3.10.11 and older)
            tar.extractall(tmp)
    if run_dir.exists():
        old = Path(tempfile.mkdtemp(dir=run_dir.parent, prefix=f".{run_dir.name}.old."))
        os.replace(run_dir, old / run_dir.name)
        os.replace(tmp, run_dir)
        import shutil

        shutil.rmtree(old)
    else:
        os.replace(tmp, run_dir)


# -- executors ---------------------------------------------------------------------------------


class JobFailedError(RuntimeError):
    """A job that failed on every attempt."""


class LocalJobs:
    """Runs items in up to ``workers`` fresh local processes, one process per attempt.

    An attempt whose process dies (killed, ``os._exit``, out of memory) or raises is started
    again, up to ``max_attempts`` in all; ``imap_items`` then yields ``(item, JobFailedError)``.
    """

    def __init__(self, workers: int = 1, max_attempts: int = MAX_ATTEMPTS, log=print) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {max_attempts}")
        self.workers, self.max_attempts, self.log = workers, max_attempts, log

    def imap_items(self, fn: Callable, items: list) -> Iterator[tuple[object, object]]:
        import multiprocessing as mp
        from multiprocessing.connection import wait

        ctx = mp.get_context("spawn")  # a fresh interpreter: no threads or torch state inherited
        queue = deque((i, 1) for i in range(len(items)))  # (item index, attempt number)
        running: dict[int, _Attempt] = {}  # by process sentinel
        try:
            while queue or running:
                while queue and len(running) < self.workers:
                    i, n = queue.popleft()
                    receive, send = ctx.Pipe(duplex=False)
                    process = ctx.Process(target=_child, args=(fn, items[i], send), daemon=True)
                    process.start()
                    send.close()
                    running[process.sentinel] = _Attempt(process, i, n, receive)
                # Read results as they come (a large one would block its sender), reap exits.
                waiting = [a.connection for a in running.values() if a.message is None]
                for ready in wait(waiting + list(running)):
                    for a in running.values():
                        if a.message is None and a.connection.poll():
                            a.receive()
                    if ready not in running:
                        continue
                    a = running.pop(ready)
                    a.process.join()
                    if a.message is None and a.connection.poll():
                        a.receive()
                    a.connection.close()
                    if a.message is not None and a.message[0] == "ok":
                        yield items[a.index], a.message[1]
                        continue
                    why = (
                        f"raised:\n{a.message[1]}"
                        if a.message is not None and a.message[0] == "error"
                        else f"its process died (exit code {a.process.exitcode})"
                    )
                    label = getattr(items[a.index], "name", a.index)
                    if a.number < self.max_attempts:
                        self.log(
                            f"{label}: attempt {a.number} of {self.max_attempts} {why}; retrying"
                        )
                        queue.append((a.index, a.number + 1))
                    else:
                        failed = JobFailedError(
                            f"{label}: {self.max_attempts} attempts; last {why}"
                        )
                        yield items[a.index], failed
        finally:
            for a in running.values():
                a.process.kill()
                a.process.join()

    def imap(self, fn: Callable, items: list) -> Iterator:
        for _item, value in self.imap_items(fn, items):
            if isinstance(value, JobFailedError):
                raise value
            yield value


@dataclass
class _Attempt:
    """One attempt of an item in its own process, and what the process sent back."""

    process: object
    index: int
    number: int
    connection: object
    message: tuple | None = None  # ("ok", value), ("error", traceback) or ("died", None)

    def receive(self) -> None:
        try:
            self.message = self.connection.recv()
        except EOFError:  # the process ended without sending anything
            self.message = ("died", None)


def _child(fn, item, connection) -> None:
    try:
        value = fn(item)
    except BaseException:  # noqa: BLE001 - reported to the parent, which decides about retries
        connection.send(("error", traceback.format_exc()))
        connection.close()
        sys.exit(1)
    connection.send(("ok", value))
    connection.close()


class RayJobs:
    """The jobs as Ray tasks at ``address`` (one CPU each), retried by Ray."""

    def __init__(self, address: str, max_attempts: int = MAX_ATTEMPTS) -> None:
        from agents.ray_support import RayTasks

        if max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {max_attempts}")
        self.tasks = RayTasks(address, max_retries=max_attempts - 1, num_cpus=1)

    def imap_items(self, fn: Callable, items: list) -> Iterator[tuple[object, object]]:
        for item, value in self.tasks.imap_items(fn, items, return_errors=True):
            if isinstance(value, BaseException):
                value = JobFailedError(f"{item.name}: failed on every attempt: {value}")
            yield item, value


# -- the sweep ---------------------------------------------------------------------------------


def run_sweep(
    jobs: list[Job],
    executor,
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

    Returns the record written to ``<runs_dir>/sweeps/<name>.json``: per job its status
    (``skipped``: done before; ``trained``; ``failed``), run directory and final evaluation.
    """
    from agents.provenance import commit

    records: dict[str, dict] = {}
    todo = []
    for job in jobs:
        if is_done(job):
            records[job.name] = {"name": job.name, "status": "skipped", **_done_record(job)}
        else:
            todo.append(job)
    log(f"sweep {name}: {len(jobs)} jobs, {len(jobs) - len(todo)} done before, {len(todo)} to run")
    command = command or shlex.join([os.path.basename(sys.argv[0]), *sys.argv[1:]])
    todo = [dataclasses.replace(j, command=command) for j in todo]
    probe = None
    if isinstance(executor, RayJobs) and todo:
        probe = _write_probe(Path(todo[0].config.runs_dir))
        todo = [dataclasses.replace(j, probe=probe.name) for j in todo]
    try:
        for job, result in executor.imap_items(job_fn, todo):
            if isinstance(result, BaseException):
                log(f"{job.name}: FAILED: {result}")
                records[job.name] = {"name": job.name, "status": "failed", "error": str(result)}
                continue
            archive = result.pop("archive", None)
            if archive is not None:
                _unpack(archive, job.run_dir)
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
        "finished_utc": _now(),
        "spec": spec,
        "jobs": [records[j.name] for j in jobs],
    }
    if jobs:
        path = Path(jobs[0].config.runs_dir) / "sweeps" / f"{name}.json"
        atomic_write(path, json.dumps(_jsonable(record), indent=2).encode())
        record["path"] = str(path)
    return record


def _done_record(job: Job) -> dict:
    marker = _read_json(job.run_dir / DONE_MARKER)
    if marker is not None:
        return {k: v for k, v in marker.items() if k != "job"}
    meta = _read_json(job.run_dir / "metadata.json") or {}
    return {"run_dir": str(job.run_dir), "timesteps": meta.get("timesteps")}


def _headline(result: dict) -> str:
    evals = result.get("final_evaluation", {})
    which = "best" if "best" in evals else "final"
    iae = evals.get(which, {}).get("theta_iae_median")
    return f"{result.get('timesteps')} steps; {which} theta IAE median {iae}"


def _write_probe(runs_dir: Path) -> Path:
    runs_dir.mkdir(parents=True, exist_ok=True)
    probe = runs_dir / f".sweep-probe-{os.getpid()}-{os.urandom(4).hex()}"
    probe.write_text("a worker that sees this file shares the driver's runs folder\n")
    return probe


# -- small file helpers ------------------------------------------------------------------------


atomic_write = _atomic_write  # agents.atomic, shared with the benchmark's result store


def _read_json(path: Path) -> dict | None:
    try:
        value = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def _read_lines(path: Path) -> list[str]:
    try:
        return [line for line in Path(path).read_text().splitlines() if line.strip()]
    except OSError:
        return []


def _jsonable(value):
    return json.loads(json.dumps(value, default=str))


def _now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


# -- hfv-train sweep ---------------------------------------------------------------------------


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
            executor = RayJobs(args.ray, max_attempts=args.max_attempts)
        else:
            executor = LocalJobs(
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
