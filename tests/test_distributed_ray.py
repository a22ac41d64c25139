"""Sweeps and benchmark units on a local Ray instance that this module starts (once) and stops.

Ray takes several seconds to start, so one module-scoped instance with 2 CPUs serves every test.
"""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

ray = pytest.importorskip("ray")

import distributed_support  # noqa: E402
from distributed_support import TINY_ARGS, crash_once_or_gather, must_not_run, tiny_jobs  # noqa: E402

from agents.sweep.cli import sweep_main  # noqa: E402
from agents.sweep.driver import run_sweep  # noqa: E402
from agents.sweep.jobs import is_done  # noqa: E402
from agents.sweep.records import ATTEMPTS_LOG, JOB_LOG  # noqa: E402
from benchmarks.runner import ResultStore, make_executor, make_units, run_unit, run_units  # noqa: E402
from benchmarks.suite import Suite, SuiteScenario  # noqa: E402
from hfv_gym.scenarios import SCENARIOS  # noqa: E402
from hfv_gym.util.executors import SerialExecutor  # noqa: E402
from hfv_gym.util.ray_tasks import RayExecutor, check_address, connect, shutdown  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", autouse=True)
def ray_instance():
    # Ray workers cannot import the tests folder: send the helpers' functions by value.
    ray.cloudpickle.register_pickle_by_value(distributed_support)
    connect("local", num_cpus=2)
    yield
    shutdown()
    ray.cloudpickle.unregister_pickle_by_value(distributed_support)


def test_addresses_are_checked_and_connecting_twice_reuses_the_session():
    for bad in ("", "localhost", "http://x:1", "head:port"):
        with pytest.raises(ValueError, match="invalid Ray address"):
            check_address(bad)
    for good in ("local", "auto", "10.0.0.1:6379", "head-node:6379", "ray://head:10001"):
        assert check_address(good) == good
    before = ray.get_runtime_context().get_node_id()
    assert connect("local") is ray and ray.get_runtime_context().get_node_id() == before
    assert ray.cluster_resources()["CPU"] == 2
    with pytest.raises(ValueError, match="max_attempts must be an integer >= 1, got 0"):
        RayExecutor("local", max_attempts=0)
    assert isinstance(make_executor(1, ray="local"), RayExecutor)
    assert isinstance(make_executor(1), SerialExecutor)


def _short(name, base):
    return dataclasses.replace(SCENARIOS[base], name=name, duration=1.5)


def test_benchmark_units_on_ray_give_the_serial_tables(tmp_path):
    # 2 scenarios x 2 classical policies x 2 seeds, one seed per unit: 8 units over 2 workers.
    suite = Suite(
        "tiny",
        (
            SuiteScenario("a", _short("a", "pitch-hybrid"), (0, 1), trace=True),
            SuiteScenario("b", _short("b", "paper-hybrid"), (5, 6)),
        ),
        chunk_size=1,
        scenarios_per_unit=1,
    )
    units = make_units(suite, ["repaired-hybrid-ndi", "pid-cascade"])
    assert len(units) == 8
    serial = run_units(units, ResultStore(tmp_path / "serial"), SerialExecutor(), progress=False)
    distributed = run_units(units, ResultStore(tmp_path / "ray"), RayExecutor("local"),
                            progress=False)  # fmt: skip
    columns = ["scenario", "policy", "seed", "channel", "metric", "value"]
    a = pd.DataFrame([r for res in serial for r in res.rows], columns=columns)
    b = pd.DataFrame([r for res in distributed for r in res.rows], columns=columns)
    assert len(a) > 0 and a.equals(b)  # same rows, same order, values bit for bit (NaN == NaN)
    assert set(a["policy"]) == {"repaired-hybrid-ndi", "pid-cascade"} and set(a["seed"]) == {
        0, 1, 5, 6,
    }  # fmt: skip
    for x, y in zip(serial, distributed):
        assert x.traces.keys() == y.traces.keys()
        for scenario in x.traces:
            for key, value in x.traces[scenario].items():
                np.testing.assert_array_equal(value, y.traces[scenario][key])
    # The Ray run stored each unit like a local run: a rerun finds them all, checksums intact.
    store = ResultStore(tmp_path / "ray")
    assert all(store.check(u) == "ok" for u in units)
    # A unit that raises on every attempt surfaces its error instead of a partial table.
    broken = dataclasses.replace(units[0], policy="no-such-policy")
    with pytest.raises(ValueError, match="unknown policy 'no-such-policy'"):
        list(RayExecutor("local", max_attempts=1).imap(run_unit, [broken]))


def test_sweep_on_ray_retries_a_killed_worker_resumes_gathers_and_skips_finished_jobs(tmp_path):
    jobs = tiny_jobs(tmp_path)
    logs = []
    record = run_sweep(jobs, RayExecutor("local"), job_fn=crash_once_or_gather, log=logs.append)
    assert [j["status"] for j in record["jobs"]] == ["trained", "trained"], logs
    for job in jobs:
        assert is_done(job)
        meta = json.loads((job.run_dir / "metadata.json").read_text())
        assert meta["timesteps"] == 256 and meta["final_evaluation"]["final"]["n_episodes"] == 2
    # Ray re-ran the task whose worker died; the new attempt resumed from the 128-step checkpoint.
    attempts = [json.loads(line) for line in (jobs[1].run_dir / ATTEMPTS_LOG).open()]
    assert [a["resumed_from_steps"] for a in attempts] == [0, 128]
    assert attempts[0]["pid"] != attempts[1]["pid"]
    assert "from the checkpoint at 128 steps" in (jobs[1].run_dir / JOB_LOG).read_text()
    # Seed 0 played a node without shared storage: its run came back without its checkpoints.
    assert [m.split(":")[0] for m in logs if "gathered from" in m] == ["ppo_train_s0"]
    assert not (jobs[0].run_dir / "checkpoints").exists()
    assert (jobs[0].run_dir / "final_model.zip").exists() and any(jobs[0].run_dir.glob("tb/*"))
    assert (jobs[1].run_dir / "checkpoints").is_dir()  # seed 1 saw the probe: nothing copied
    assert not list(tmp_path.glob(".sweep-probe-*"))
    # Run again: every job is finished, nothing is submitted.
    again = run_sweep(jobs, RayExecutor("local"), job_fn=must_not_run, log=logs.append)
    assert [j["status"] for j in again["jobs"]] == ["skipped", "skipped"]
    # The command line on Ray finds them finished too (and reuses this module's Ray session).
    argv = ["--algos", "ppo", "--seeds", "0-1", "--runs-dir", str(tmp_path), *TINY_ARGS]
    assert sweep_main(argv + ["--ray", "local", "--name", "again"]) == 0
    saved = json.loads((tmp_path / "sweeps" / "again.json").read_text())
    assert [j["status"] for j in saved["jobs"]] == ["skipped", "skipped"]
    assert ray.is_initialized()
