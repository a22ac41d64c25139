"""The suite as data, the unit runner, executors, and resuming with checksums."""

import dataclasses
import json

import numpy as np
import pytest

from benchmarks.runner import (
    LOCK_FILE,
    Cell,
    ResultStore,
    Unit,
    make_executor,
    make_units,
    run_unit,
    run_units,
)
from benchmarks.suite import (
    SUITES,
    Suite,
    SuiteScenario,
    get_suite,
    scenario_suite,
    sweep_scenario,
)
from hfv_gym.scenarios import SCENARIOS
from hfv_gym.util.executors import SerialExecutor
from hfv_gym.util.process_pool import ProcessPool

POLICIES = ["repaired-hybrid-ndi", "pid-cascade"]


def short(name, base, duration=1.5):
    return dataclasses.replace(SCENARIOS[base], name=name, duration=duration)


def tiny_suite(scenarios_per_unit=1):
    records = (
        SuiteScenario("a", short("a", "pitch-hybrid"), (0, 1, 2), trace=True),
        SuiteScenario("b", short("b", "paper-hybrid"), (5, 6, 7)),
    )
    return Suite("tiny", records, chunk_size=2, scenarios_per_unit=scenarios_per_unit)


class CountingExecutor(SerialExecutor):
    def __init__(self):
        self.ran = []

    def imap(self, fn, items):
        self.ran += [u.id for u in items]
        return super().imap(fn, items)


def test_the_suites_hold_their_scenarios_and_sweeps():
    quick, full = get_suite("quick"), get_suite("full")
    for suite in (quick, full):
        keys = suite.keys()
        assert {"paper-nominal", "paper-hybrid", "pitch-nominal", "pitch-hybrid", "heldout",
                "pitch-actuated", "heldout-actuated"} <= set(keys)  # fmt: skip
        sweeps = {s.sweep for s in suite.scenarios if s.sweep}
        assert sweeps == {"inertia", "disturbance", "noise", "servo_frequency", "servo_rate",
                          "delay", "theta_step", "morph_sign", "command_sign",
                          "servo_morph_sign", "servo_command_sign"}  # fmt: skip
        for s in suite.scenarios:  # the servo's envelope keeps the nominal servo: one design
            if s.sweep in ("servo_frequency", "servo_rate", "delay"):
                assert s.key.startswith("pitch-actuated/")
                assert s.scenario.actuator == "realistic" and s.scenario.sensor_delay_steps == 1
        assert [s.value for s in suite.scenarios if s.sweep == "servo_frequency"][0] == 15.0
        assert max(s.value for s in suite.scenarios if s.sweep == "servo_rate") == 120.0
        assert max(s.value for s in suite.scenarios if s.sweep == "delay") == 3
        inertia = [s.value for s in suite.scenarios if s.sweep == "inertia"]
        assert min(inertia) == -0.4 and max(inertia) == 0.4
        assert all(s.scenario.inertia_spread == 0 for s in suite.scenarios if s.sweep == "inertia")
        assert max(s.value for s in suite.scenarios if s.sweep == "disturbance") == pytest.approx(
            3 * 0.07
        )
        held = suite.get("heldout").seeds
        assert not set(held) & set(suite.get("pitch-hybrid").seeds)
    assert len(quick.get("pitch-hybrid").seeds) == 8 and len(full.get("pitch-hybrid").seeds) == 50
    with pytest.raises(ValueError, match="unknown scenario 'nope'.*pitch-hybrid"):
        quick.select(["nope"])
    with pytest.raises(ValueError, match="valid suites"):
        get_suite("huge")


def test_a_sweep_point_equal_to_the_base_shares_its_results():
    assert sweep_scenario("noise", 0.0, (0,)).same_as == "pitch-hybrid"
    assert sweep_scenario("disturbance", 0.07, (0,)).same_as == "pitch-hybrid"
    assert sweep_scenario("noise", 1e-3, (0,)).same_as is None
    assert sweep_scenario("inertia", 0.0, (0,)).same_as is None  # spread 0 differs from the base
    quick = SUITES["quick"]
    assert all(u.cells[0].scenario.name != "pitch-hybrid/noise=0" for u in make_units(quick, ["x"]))


def test_units_cover_every_seed_once_and_config_hash_tracks_the_definition():
    suite = tiny_suite()
    units = make_units(suite, POLICIES)
    cells = [(u.policy, c.scenario.name, s) for u in units for c in u.cells for s in c.seeds]
    assert len(cells) == len(set(cells)) == 2 * 2 * 3
    grouped = make_units(tiny_suite(scenarios_per_unit=2), POLICIES)
    assert len(grouped) == 2 * 2 and all(len(u.cells) == 2 for u in grouped)
    changed = dataclasses.replace(suite, chunk_size=3)
    assert changed.config_hash() != suite.config_hash() == tiny_suite().config_hash()


def rows_of(results):
    """All rows, sorted, with NaN made comparable (NaN != NaN would fail any equality)."""
    return sorted(r[:5] + ("nan" if r[5] != r[5] else r[5],) for res in results for r in res.rows)


@pytest.mark.slow
def test_workers_give_the_same_results_as_one_process(tmp_path):
    units = make_units(tiny_suite(), POLICIES)
    one = run_units(units, ResultStore(tmp_path / "one"), SerialExecutor(), progress=False)
    two = run_units(units, ResultStore(tmp_path / "two"), make_executor(2), progress=False)
    assert rows_of(one) == rows_of(two)
    assert [r.unit.id for r in one] == [
        r.unit.id for r in two
    ]  # same order, whatever finished first
    traced = [r for r in one if r.traces]
    assert traced and all(set(r.traces) == {"a"} for r in traced)
    np.testing.assert_array_equal(
        traced[0].traces["a"]["state"], [r for r in two if r.traces][0].traces["a"]["state"]
    )


def test_resume_skips_done_units_and_recomputes_damaged_ones(tmp_path):
    units = make_units(tiny_suite(scenarios_per_unit=2), POLICIES)
    store = ResultStore(tmp_path)
    first = CountingExecutor()
    run_units(units[:2], store, first, progress=False)  # an interrupted run
    assert len(first.ran) == 2
    logs, again = [], CountingExecutor()
    results = run_units(units, ResultStore(tmp_path), again, progress=False, log=logs.append)
    assert again.ran == [u.id for u in units[2:]]
    assert any("2 of 4 units already done" in m for m in logs)
    reference = rows_of(results)

    # damage one file: flip bytes in the middle
    victim = ResultStore(tmp_path).path(units[1])
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    logs, third = [], CountingExecutor()
    results = run_units(units, ResultStore(tmp_path), third, progress=False, log=logs.append)
    assert third.ran == [units[1].id]
    assert any(victim.name in m and "checksum" in m and "recomputing" in m for m in logs)
    assert rows_of(results) == reference

    # an unreadable file whose checksum was (wrongly) recorded is still refused
    store = ResultStore(tmp_path)
    victim.write_bytes(b"garbage")
    manifest = json.loads(store.manifest_path.read_text())
    import hashlib

    manifest["units"][units[1].id]["sha256"] = hashlib.sha256(b"garbage").hexdigest()
    store.manifest_path.write_text(json.dumps(manifest))
    assert ResultStore(tmp_path).check(units[1]).startswith("damaged: unreadable")

    # a file missing from the manifest (killed between the two writes) is recomputed
    del manifest["units"][units[1].id]
    store.manifest_path.write_text(json.dumps(manifest))
    assert "not in the manifest" in ResultStore(tmp_path).check(units[1])
    fourth = CountingExecutor()
    assert (
        rows_of(run_units(units, ResultStore(tmp_path), fourth, progress=False, log=lambda m: None))
        == reference
    )
    assert fourth.ran == [units[1].id]


def test_run_unit_is_pure_and_returns_tidy_rows():
    unit = make_units(tiny_suite(), ["pid-cascade"])[0]
    a, b = run_unit(unit), run_unit(unit)
    assert a.rows == b.rows
    scenario, policy, seed, channel, metric, value = a.rows[0]
    assert (scenario, policy) == ("a", "pid-cascade") and seed in (0, 1)
    assert {r[3] for r in a.rows} == {"theta", "elevator", "constraint", "episode"}


HOLD_THE_LOCK = """
import sys, time
from benchmarks.runner import ResultStore
with ResultStore(sys.argv[1]).lock():
    print("held", flush=True)
    time.sleep(120)
"""


@pytest.mark.slow
def test_a_held_lock_refuses_a_second_run_and_a_dead_holders_lock_file_blocks_nobody(tmp_path):
    import signal
    import subprocess
    import sys

    assert make_executor(1).__class__ is SerialExecutor
    assert isinstance(make_executor(2), ProcessPool)
    units = make_units(tiny_suite(scenarios_per_unit=2), ["pid-cascade"])[:1]
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_THE_LOCK, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(ValueError, match="another hfv-bench run is writing to"):
            run_units(units, ResultStore(tmp_path), SerialExecutor(), progress=False)
        holder.send_signal(signal.SIGKILL)  # no clean-up: the lock file stays behind
        holder.wait()
    finally:
        holder.kill()
    assert (tmp_path / LOCK_FILE).exists()
    assert run_units(units, ResultStore(tmp_path), SerialExecutor(), progress=False)
    # A lock file just created by another process (still empty), or holding a stale pid, is no
    # lock: only a process holding the operating system's lock is.
    for content in ("", "0", str(holder.pid), "not a pid"):
        (tmp_path / LOCK_FILE).write_text(content)
        with ResultStore(tmp_path).lock():
            pass


def _contend(root, barrier, trials, held):
    """One of two processes: per trial, try the lock at the same moment as the other one."""
    import os

    store = ResultStore(root)
    for trial in range(trials):
        barrier.wait()
        try:
            with store.lock():
                held.put((trial, os.getpid()))
                barrier.wait()  # hold it until the other one has tried
        except ValueError:
            barrier.wait()


@pytest.mark.slow
def test_two_processes_racing_for_the_lock_never_both_hold_it(tmp_path):
    import multiprocessing

    trials = 20
    context = multiprocessing.get_context("spawn")
    barrier, held = context.Barrier(2), context.Queue()
    racers = [
        context.Process(target=_contend, args=(str(tmp_path), barrier, trials, held))
        for _ in range(2)
    ]
    for racer in racers:
        racer.start()
    for racer in racers:
        racer.join(timeout=120)
        assert racer.exitcode == 0
    winners: dict[int, list[int]] = {}
    while not held.empty():
        trial, pid = held.get()
        winners.setdefault(trial, []).append(pid)
    assert sorted(winners) == list(range(trials))  # someone got it every time...
    assert all(len(pids) == 1 for pids in winners.values()), winners  # ... never two at once


class HoldStill:
    """Zero elevator, built on a design model it keeps (the classical controllers of baselines
    cannot all be built on every preset)."""

    def __init__(self, design):
        self.design = design

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(observation), 1), dtype=np.float32), state


def test_each_cell_runs_a_policy_built_on_its_own_design_model(monkeypatch):
    from benchmarks import runner
    from hfv_gym.params import PRESETS

    remark1 = dataclasses.replace(short("r", "pitch-hybrid", 0.2), preset="remark1")
    table2 = short("t", "pitch-hybrid", 0.2)
    unit = Unit("hold-still", (Cell(table2, (0,)), Cell(remark1, (1,)), Cell(table2, (2,))))
    built, ran = [], []

    def recording_make_policy(name, design):
        built.append(design.params.V)
        return HoldStill(design)

    def recording_rollout_batch(policy, jobs, **kwargs):
        ran.extend((policy.design.params.V, scenario.preset) for scenario, *_ in jobs)
        return real_rollout_batch(policy, jobs, **kwargs)

    real_rollout_batch = runner.rollout_batch
    monkeypatch.setattr(runner, "make_policy", recording_make_policy)
    monkeypatch.setattr(runner, "rollout_batch", recording_rollout_batch)
    result = run_unit(unit)
    assert PRESETS["remark1"].V != PRESETS["table2"].V
    assert sorted(built) == sorted([PRESETS["table2"].V, PRESETS["remark1"].V])  # one per model
    assert sorted(ran) == sorted((PRESETS[p].V, p) for p in ("table2", "remark1", "table2"))
    assert {(r[0], r[2]) for r in result.rows} == {("t", 0), ("r", 1), ("t", 2)}  # cells in place


@pytest.mark.parametrize(
    "content, complaint",
    [
        ('{"units": []}', "must hold"),
        ("[]", "must hold"),
        ("{not json", "not readable JSON"),
        ('{"units": {"a": 3}}', "entry of unit 'a'"),
        ("", "not readable JSON"),
    ],
)
def test_a_manifest_that_is_not_one_is_refused_naming_the_file(tmp_path, content, complaint):
    (tmp_path / "manifest.json").write_text(content)
    with pytest.raises(ValueError, match=complaint) as caught:
        ResultStore(tmp_path)
    assert str(tmp_path / "manifest.json") in str(caught.value)
    assert (tmp_path / "manifest.json").read_text() == content  # refused, not overwritten


def test_the_cli_reports_a_broken_manifest_naming_it(tmp_path, capsys):
    from benchmarks.cli import main

    (tmp_path / "manifest.json").write_text('{"units": []}')
    argv = ["run", "--quick", "--scenarios", "pitch-hybrid", "--policies", "pid-cascade"]
    assert main([*argv, "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "hfv-bench: error: results manifest" in err and str(tmp_path / "manifest.json") in err


def test_first_seeds_and_a_one_scenario_suite():
    quick = get_suite("quick").first_seeds(2)
    assert {s.seeds for s in quick.scenarios if not s.key.startswith("heldout")} == {(0, 1)}
    assert quick.get("heldout").seeds == (1_000_000, 1_000_001)  # still its own seeds
    assert quick.get("heldout-actuated").seeds == (1_000_000, 1_000_001)
    assert quick.keys() == get_suite("quick").keys()
    for bad in (0, 9, 2.0, True):
        with pytest.raises(ValueError, match="seeds must be an integer from 1 to 8"):
            get_suite("quick").first_seeds(bad)
    one = scenario_suite(short("mine", "pitch-hybrid"), 3)
    assert one.name == "mine" and one.keys() == ["mine"]
    assert one.get("mine").seeds == (0, 1, 2) and one.get("mine").trace
    assert [len(u.cells) for u in make_units(one, ["x"])] == [1]


def test_the_source_fingerprint_moves_with_a_source_an_agent_or_tuned_gains(tmp_path):
    from benchmarks.runner import tree_fingerprint as source_fingerprint

    files = {"hfv_gym/a.py": "x = 1\n", "agents/trained/ppo/model.zip": "weights",
             "baselines/tuned/lqr-integral_ideal.json": '{"knobs": {"R": 1.0}}'}  # fmt: skip
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    before = source_fingerprint(tmp_path)
    assert source_fingerprint(tmp_path) == before
    for name in files:
        (tmp_path / name).write_text((tmp_path / name).read_text() + " ")
        after = source_fingerprint(tmp_path)
        assert after != before, name
        before = after
