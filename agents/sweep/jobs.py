"""The sweep's jobs: one TrainConfig and its hyperparameters per (algo, grid point, seed)."""

from __future__ import annotations

import dataclasses
import inspect
import itertools
import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from agents.config import TrainConfig
from agents.sweep.naming import grid_point_name
from agents.sweep.records import DONE_MARKER, jsonable, read_json
from agents.sweep.spec import SweepSpec, per_algo
from hfv_gym.plants import DEFAULT_PLANT, plant_env_id

#: The zoo file of a job whose hyperparameters the sweep sets, in its run directory.
HYPERPARAMS_FILE = "sweep_hyperparams.yml"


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
    from agents.algos import algo_class
    from agents.hyperparams import RUN_KEYS, default_file, load_hyperparams
    from agents.train import _check_same_run
    from hfv_gym.scenarios import get_scenario

    base = {"progress_bar": False, **spec.config}
    runs = Path(runs_dir or base.pop("runs_dir", "runs"))  # as given: config.json records it
    base.pop("runs_dir", None)
    env_id = plant_env_id(base.get("plant", DEFAULT_PLANT))  # the zoo files' entry of the plant
    cwd = os.getcwd()
    jobs = []
    for algo in spec.algos:
        residual = base.get("residual")
        hp_file = Path(base.get("hyperparams") or default_file(algo, residual is not None))
        load_hyperparams(hp_file, env_id)  # ValueError naming a missing file or entry
        entry = _zoo_entry(hp_file, env_id)
        overrides = per_algo(spec.overrides, algo, "overrides")
        grid = per_algo(spec.grid, algo, "grid")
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
                    name = grid_point_name(config, point, swept)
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


def _zoo_entry(path: Path, env_id: str) -> dict:
    return dict(yaml.safe_load(Path(path).read_text())[env_id])


#: Constructor arguments that train() sets itself.
TRAIN_OWNED = ("self", "env", "seed", "verbose", "device", "tensorboard_log", "_init_setup_model")


def _constructor_args(cls) -> list[str]:
    return [p for p in inspect.signature(cls.__init__).parameters if p not in TRAIN_OWNED]


def _check_same_hyperparams(job: Job) -> None:
    path = job.run_dir / HYPERPARAMS_FILE
    if job.hyperparams is None or not path.exists():
        return
    before = yaml.safe_load(path.read_text())
    if before != hyperparams_file_content(job):
        raise ValueError(
            f"run directory {job.run_dir} was trained with other hyperparameters ({path}); "
            "give the sweep other values or remove the directory"
        )


def hyperparams_file_content(job: Job) -> dict:
    """The zoo file a job with swept or fixed hyperparameters trains from (its plant's entry)."""
    return {plant_env_id(job.config.plant): job.hyperparams}


def is_done(job: Job) -> bool:
    """Whether ``job``'s run directory holds a finished run of exactly this job."""
    marker = read_json(job.run_dir / DONE_MARKER)
    if marker is not None:
        return marker.get("job") == jsonable(job.key())
    meta = read_json(job.run_dir / "metadata.json")  # a run made by plain hfv-train
    if meta is None or not meta.get("final_evaluation") or job.hyperparams is not None:
        return False
    from agents.train import RESUMABLE_CHANGES

    same = all(
        meta.get("config", {}).get(k) == v
        for k, v in job.config.to_dict().items()
        if k not in RESUMABLE_CHANGES
    )
    return same and int(meta.get("timesteps", 0)) >= job.total_timesteps


def done_record(job: Job) -> dict:
    """What the sweep's record says of a job done before: its marker, or its run's metadata."""
    marker = read_json(job.run_dir / DONE_MARKER)
    if marker is not None:
        return {k: v for k, v in marker.items() if k != "job"}
    meta = read_json(job.run_dir / "metadata.json") or {}
    return {"run_dir": str(job.run_dir), "timesteps": meta.get("timesteps")}
