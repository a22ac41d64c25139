"""Training sweeps with local workers: the job list, retries of dead workers, resuming, skipping."""

import json

import numpy as np
import pytest
import yaml
from distributed_support import (
    TINY_ARGS,
    always_raise,
    crash_once_mid_run,
    die_first_time,
    must_not_run,
    tiny_jobs,
)

from agents.sweep.archive import pack, unpack
from agents.sweep.cli import spec_from_args, sweep_main, sweep_parser
from agents.sweep.driver import run_sweep
from agents.sweep.jobs import is_done, make_jobs
from agents.sweep.records import ATTEMPTS_LOG, DONE_MARKER, JOB_LOG
from agents.sweep.spec import SweepSpec, parse_seeds
from hfv_gym.util.executors import TaskFailedError
from hfv_gym.util.fresh_processes import FreshProcesses


def test_seeds_and_algos_parse_or_say_what_is_wrong():
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("0,3,7-8") == (0, 3, 7, 8)
    assert parse_seeds([2, 5]) == (2, 5) and parse_seeds(3) == (3,)
    for bad in ("4-0", "a", "", "1,1", "-1", True):
        with pytest.raises(ValueError, match="invalid seeds"):
            parse_seeds(bad)
    with pytest.raises(ValueError, match="invalid algos 'ppo,dqn'; valid algos"):
        SweepSpec(algos="ppo,dqn", seeds="0")


def test_yaml_file_and_command_line_give_the_same_sweep(tmp_path):
    path = tmp_path / "sweep.yml"
    path.write_text(
        yaml.safe_dump(
            {
                "algos": "ppo,sac",
                "seeds": "0-1",
                "timesteps": "3e5",
                "config": {"n_envs": 4},
                "overrides": {"ppo": {"n_epochs": 5}},
                "grid": {"learning_rate": [3e-4, 1e-4]},
            }
        )
    )
    from_file = spec_from_args(sweep_parser().parse_args([str(path)]))
    argv = ["--algos", "ppo,sac", "--seeds", "0-1", "--timesteps", "300000", "--set", "n-envs=4",
            "--override", "ppo.n_epochs=5", "--grid", "learning_rate=3e-4,1e-4"]  # fmt: skip
    assert spec_from_args(sweep_parser().parse_args(argv)) == from_file
    assert from_file.timesteps == 300_000 and from_file.algos == ("ppo", "sac")
    # Options replace the file's keys.
    assert spec_from_args(sweep_parser().parse_args([str(path), "--seeds", "7"])).seeds == (7,)
    path.write_text("algos: ppo\nseeds: 0\nlearning_rate: 0.1\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['learning_rate'\]"):
        SweepSpec.from_yaml(path)
    with pytest.raises(ValueError, match="sweep-owned config field.*'seed'"):
        SweepSpec(algos="ppo", seeds="0", config={"seed": 3})
    with pytest.raises(ValueError, match="grid 'gamma' must be a non-empty list"):
        SweepSpec(algos="ppo", seeds="0", grid={"gamma": 0.9})


def test_jobs_are_named_like_train_runs_and_grid_points_add_their_values(tmp_path):
    spec = SweepSpec(
        algos="ppo,sac",
        seeds="0-1",
        timesteps=1000,
        overrides={"ppo": {"n_epochs": 5}},
        grid={"learning_rate": [3e-4, 1e-4], "sac": {"tau": [0.01]}},
    )
    jobs = make_jobs(spec, runs_dir=str(tmp_path))
    names = [j.name for j in jobs]
    assert names == [
        "ppo-learning_rate=0.0003_train_s0",
        "ppo-learning_rate=0.0003_train_s1",
        "ppo-learning_rate=0.0001_train_s0",
        "ppo-learning_rate=0.0001_train_s1",
        "sac-learning_rate=0.0003_train_s0",
        "sac-learning_rate=0.0003_train_s1",
        "sac-learning_rate=0.0001_train_s0",
        "sac-learning_rate=0.0001_train_s1",
    ]
    ppo, sac = jobs[0], jobs[-1]
    assert ppo.hyperparams["n_epochs"] == 5 and ppo.hyperparams["learning_rate"] == 3e-4
    assert sac.hyperparams["tau"] == 0.01 and "n_epochs" not in sac.hyperparams
    assert ppo.config.hyperparams.endswith(
        "ppo-learning_rate=0.0003_train_s0/sweep_hyperparams.yml"
    )
    # Without a swept value the names are TrainConfig's own, and the zoo file is used as it is.
    plain = make_jobs(SweepSpec(algos="td3", seeds="3"), runs_dir=str(tmp_path))
    assert [j.name for j in plain] == ["td3_train_s3"] and plain[0].hyperparams is None
    assert plain[0].total_timesteps > 0  # n_timesteps of agents/zoo/td3.yml
    with pytest.raises(ValueError, match=r"unknown ppo hyperparameter\(s\) \['tau'\]"):
        make_jobs(SweepSpec(algos="ppo", seeds="0", grid={"tau": [0.1, 0.2]}), str(tmp_path))
    with pytest.raises(ValueError, match="unknown scenario"):
        make_jobs(SweepSpec(algos="ppo", seeds="0", scenario="moon"), str(tmp_path))


def test_a_run_directory_with_other_settings_is_refused_before_anything_runs(tmp_path):
    (job,) = tiny_jobs(tmp_path, seeds=(0,))
    job.run_dir.mkdir(parents=True)
    (job.run_dir / "sweep_hyperparams.yml").write_text(
        yaml.safe_dump({"hfv_gym/HFV-v1": {**job.hyperparams, "n_epochs": 9}})
    )
    with pytest.raises(ValueError, match="trained with other hyperparameters"):
        tiny_jobs(tmp_path, seeds=(0,))
    (job.run_dir / "sweep_hyperparams.yml").unlink()
    (job.run_dir / "config.json").write_text(json.dumps({**job.config.to_dict(), "n_envs": 8}))
    with pytest.raises(ValueError, match="other settings.*n_envs: 8 -> 2"):
        tiny_jobs(tmp_path, seeds=(0,))


def test_local_workers_resubmit_a_job_whose_process_died(tmp_path):
    items = [str(tmp_path / "a"), str(tmp_path / "b")]
    logs = []
    got = dict(FreshProcesses(workers=2, max_attempts=2, log=logs.append).imap_items(die_first_time,
                                                                               items))  # fmt: skip
    assert got == {items[0]: "a", items[1]: "b"}
    assert len(logs) == 2 and all("process died (exit code 3); retrying" in m for m in logs)
    # One attempt only: the death is final.
    (tmp_path / "c.died").unlink(missing_ok=True)
    (result,) = FreshProcesses(max_attempts=1, log=logs.append).imap_items(
        die_first_time, [str(tmp_path / "c")], return_errors=True
    )
    assert isinstance(result[1], TaskFailedError) and "exit code 3" in str(result[1])
    # An exception is retried too, and reported with its traceback when it persists.
    with pytest.raises(TaskFailedError, match="(?s)2 attempts; last raised.*broken job x"):
        list(
            FreshProcesses(max_attempts=2, log=logs.append).imap(
                always_raise, [str(tmp_path / "x")]
            )
        )
    with pytest.raises(ValueError, match="workers must be an integer >= 1, got 0"):
        FreshProcesses(workers=0)


@pytest.mark.slow
def test_local_sweep_retries_a_killed_job_resumes_it_and_never_reruns_finished_jobs(
    tmp_path, capsys
):
    jobs = tiny_jobs(tmp_path)
    logs = []
    record = run_sweep(
        jobs, FreshProcesses(workers=2, log=logs.append), job_fn=crash_once_mid_run, log=logs.append
    )
    assert [j["status"] for j in record["jobs"]] == ["trained", "trained"]
    assert any("ppo_train_s1: attempt 1 of 3 its process died (exit code 1)" in m for m in logs)
    for job in jobs:
        assert is_done(job)
        meta = json.loads((job.run_dir / "metadata.json").read_text())
        assert meta["timesteps"] == 256 and meta["final_evaluation"]["final"]["n_episodes"] == 2
        assert f"[job {job.name}: hfv-train " in meta["command"]
        assert "--timesteps 256" in meta["command"]
    # The killed job ran twice; the second attempt resumed from the first one's checkpoint.
    attempts = [json.loads(line) for line in (jobs[1].run_dir / ATTEMPTS_LOG).open()]
    assert [a["resumed_from_steps"] for a in attempts] == [0, 128]
    assert "from the checkpoint at 128 steps" in (jobs[1].run_dir / JOB_LOG).read_text()
    assert len((jobs[0].run_dir / ATTEMPTS_LOG).read_text().splitlines()) == 1
    saved = json.loads(open(record["path"]).read())
    assert [j["attempts"] for j in saved["jobs"]] == [1, 2]

    # A second sweep submits nothing: a job function that fails if called is never called.
    stamps = {j.name: (j.run_dir / DONE_MARKER).stat().st_mtime_ns for j in jobs}
    again = run_sweep(jobs, FreshProcesses(workers=2), job_fn=must_not_run, log=logs.append)
    assert [j["status"] for j in again["jobs"]] == ["skipped", "skipped"]
    # ... and neither does the command line, which finds the same jobs finished.
    argv = ["--algos", "ppo", "--seeds", "0-1", "--runs-dir", str(tmp_path), *TINY_ARGS]
    shipped = tmp_path / "trained"
    assert sweep_main(argv + ["--workers", "2", "--ship", "final", "--ship-dir", str(shipped)]) == 0
    out = capsys.readouterr().out
    assert out.count("\tskipped\t") == 2
    assert stamps == {j.name: (j.run_dir / DONE_MARKER).stat().st_mtime_ns for j in jobs}
    # --ship lays the runs out as agents/trained/<run name>, where the benchmark finds agents.
    assert sorted(p.name for p in shipped.iterdir()) == ["ppo_train_s0", "ppo_train_s1"]
    from agents.registry import load_agent

    agent = load_agent(shipped / "ppo_train_s1")
    assert agent.predict(np.zeros((1, 18), np.float32))[0].shape == (1, 1)
    shipped_meta = json.loads((shipped / "ppo_train_s1" / "metadata.json").read_text())
    assert shipped_meta["shipped_model"] == "final" and shipped_meta["seed"] == 1
    assert sweep_main(argv + ["--seeds", "0-1,x"]) == 2
    assert "invalid seeds" in capsys.readouterr().err


def test_a_run_from_a_node_without_shared_storage_is_gathered_without_its_checkpoints(tmp_path):
    worker = tmp_path / "worker" / "ppo_train_s0"
    (worker / "checkpoints").mkdir(parents=True)
    (worker / "tb" / "tb_1").mkdir(parents=True)
    (worker / "metadata.json").write_text('{"timesteps": 256}')
    (worker / "tb" / "tb_1" / "events.out.tfevents.1").write_bytes(b"\x00\x01")
    (worker / "checkpoints" / "rl_model_256_steps.zip").write_bytes(b"big")
    driver = tmp_path / "driver" / "ppo_train_s0"
    driver.mkdir(parents=True)
    (driver / "stale.txt").write_text("from an earlier, interrupted attempt")
    unpack(pack(worker), driver)
    files = sorted(str(p.relative_to(driver)) for p in driver.rglob("*") if p.is_file())
    assert files == ["metadata.json", "tb/tb_1/events.out.tfevents.1"]
    assert (driver / "tb" / "tb_1" / "events.out.tfevents.1").read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in driver.parent.iterdir()) == ["ppo_train_s0"]  # no leftovers


def test_a_sweep_whose_jobs_are_all_done_does_not_start_ray(tmp_path, monkeypatch):
    from agents.sweep.records import jsonable
    from hfv_gym.util import ray_tasks

    def no_ray(*args, **kwargs):
        raise AssertionError("Ray was started although no job was left to run")

    monkeypatch.setattr(ray_tasks, "connect", no_ray)
    jobs = tiny_jobs(tmp_path)
    for job in jobs:  # as a finished sweep leaves them
        job.run_dir.mkdir(parents=True)
        (job.run_dir / DONE_MARKER).write_text(json.dumps({"job": jsonable(job.key())}))
    record = run_sweep(jobs, ray_tasks.RayExecutor("local"), job_fn=must_not_run, log=print)
    assert [j["status"] for j in record["jobs"]] == ["skipped", "skipped"]
    # The check can fail: with a job left, the same executor does reach for Ray.
    (jobs[0].run_dir / DONE_MARKER).unlink()
    with pytest.raises(AssertionError, match="Ray was started"):
        run_sweep(jobs, ray_tasks.RayExecutor("local"), job_fn=must_not_run, log=print)
