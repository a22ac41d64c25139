"""hfv-bench: run, report and perf end to end, and bad input."""

import json

import pandas as pd
import pytest

from agents.manifest import write_manifest
from benchmarks.cli import main

POLICIES = "repaired-hybrid-ndi,ndi-nominal"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    argv = [
        "run",
        "--quick",
        "--scenarios",
        "pitch-hybrid,paper-hybrid",
        "--policies",
        POLICIES,
        "--out",
        str(out),
        "--no-progress",
    ]
    assert main(argv) == 0
    return out


@pytest.mark.slow
def test_run_writes_tidy_metrics_metadata_report_and_figures(results, capsys):
    df = pd.read_parquet(results / "metrics.parquet")
    assert list(df.columns) == ["scenario", "policy", "seed", "channel", "metric", "value"]
    assert set(df.policy) == set(POLICIES.split(","))
    assert set(df.scenario) == {"pitch-hybrid", "paper-hybrid"}
    assert df.groupby(["scenario", "policy"]).seed.nunique().eq(8).all()
    pd.testing.assert_frame_equal(df, pd.read_csv(results / "metrics.csv"), check_dtype=False)
    meta = json.loads((results / "metadata.json").read_text())
    for key in ("commit", "versions", "scenarios", "config_hash", "command", "wall_seconds"):
        assert key in meta
    assert meta["scenarios"]["pitch-hybrid"]["seeds"] == list(range(8))
    assert meta["command"].startswith("hfv-bench run --quick")
    report = (results / "report.md").read_text()
    assert "Table 4" in report and "30.39 %" in report and "jointly infeasible" in report
    for figure in ("fig6_disturbance.png", "fig7_paper_hybrid.png", "pitch_hybrid.png"):
        assert (results / "figures" / figure).stat().st_size > 10_000
        assert f"figures/{figure}" in report
    assert (results / "summary.csv").exists() and (results / "paired.csv").exists()


@pytest.mark.slow
def test_report_rerenders_the_same_report_without_running(results, capsys):
    before = (results / "report.md").read_text()
    (results / "report.md").unlink()
    for png in (results / "figures").glob("*.png"):
        png.unlink()
    assert main(["report", str(results)]) == 0
    after = (results / "report.md").read_text().splitlines()
    redrawn = [line for line in after if line.startswith("- redrawn from the stored results by")]
    assert len(redrawn) == 1 and f"hfv-bench report {results}" in redrawn[0]
    assert [line for line in after if line not in redrawn] == before.splitlines()
    assert (results / "figures" / "pitch_hybrid.png").exists()
    out = capsys.readouterr().out
    assert "| repaired-hybrid-ndi |" in out and "P(improvement)" in out


def test_unknown_names_fail_with_the_valid_ones(tmp_path, capsys):
    assert main(["run", "--quick", "--policies", "ndi-nominal,nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown policy 'nope'" in err and "repaired-hybrid-ndi" in err
    assert main(["run", "--quick", "--scenarios", "pitch-hybrid,mars", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'mars'" in err and "pitch-hybrid" in err
    assert main(["run", "--suite", "huge", "--out", str(tmp_path)]) == 2
    assert "valid suites" in capsys.readouterr().err


def test_an_agent_for_another_observation_space_fails_with_a_message(tmp_path, capsys):
    folder = tmp_path / "old-agent"
    folder.mkdir()
    (folder / "model.zip").write_bytes(b"x")
    meta = {
        "algo": "ppo",
        "seed": 0,
        "normalize": None,
        "residual": None,
        "observation_labels": ["alpha", "q"],
        "observation_shape": [2],
    }
    (folder / "metadata.json").write_text(json.dumps(meta))
    write_manifest(folder)  # a well-formed agent, only for another observation space
    assert main(["run", "--quick", "--policies", str(folder), "--out", str(tmp_path / "r")]) == 2
    assert "another observation space" in capsys.readouterr().err


def test_report_on_an_empty_folder_says_what_to_do(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "hfv-bench run" in capsys.readouterr().err


def test_perf_runs_every_layer_it_finds_and_skips_the_missing_ones(tmp_path, capsys, monkeypatch):
    import sys
    import types

    from benchmarks import cli
    from benchmarks.perf import record

    fake = types.ModuleType("fake_layer_perf")
    fake.figures = lambda quick=False: [record("fake figure", "us", 2.0, "anchor", 4.0, "<= 1.0")]
    monkeypatch.setitem(sys.modules, "fake_layer_perf", fake)
    monkeypatch.setattr(
        cli, "PERF_SOURCES", (("fake_layer_perf", "figures"), ("no_such_layer.perf", "f"))
    )
    out = tmp_path / "perf.json"
    assert main(["perf", "--quick", "--json", str(out)]) == 0
    captured = capsys.readouterr()
    assert "fake figure" in captured.out and "skipped no_such_layer.perf.f" in captured.err
    payload = json.loads(out.read_text())
    assert [r["ratio"] for r in payload["records"]] == [0.5]
    assert payload["skipped"] and "commit" in payload


@pytest.mark.slow
def test_a_saved_agent_runs_on_worker_processes_without_hanging(tmp_path):
    """The CLI loads every agent before the run (to fail fast); forked workers of a process that
    has loaded an SB3 model hung (reproduced with the fork start method). The run goes through
    a subprocess so that a regression fails on the timeout instead of hanging the tests."""
    import subprocess
    import sys

    from stable_baselines3 import PPO

    from hfv_gym import OBSERVATION_LABELS
    from hfv_gym.sb3 import HFVSB3VecEnv

    folder = tmp_path / "untrained-ppo"
    folder.mkdir()
    venv = HFVSB3VecEnv(num_envs=2, scenario="train")
    PPO("MlpPolicy", venv, n_steps=8, batch_size=16, seed=0, device="cpu").save(
        folder / "model.zip"
    )
    meta = {
        "algo": "ppo",
        "seed": 0,
        "normalize": None,
        "residual": None,
        "observation_labels": list(OBSERVATION_LABELS),
        "observation_shape": [len(OBSERVATION_LABELS)],
    }
    (folder / "metadata.json").write_text(json.dumps(meta))
    write_manifest(folder)
    out = tmp_path / "results"
    argv = ["run", "--quick", "--scenarios", "pitch-hybrid,paper-hybrid", "--workers", "2"]
    argv += ["--policies", f"{folder},pid-cascade"]
    argv += ["--out", str(out), "--no-progress"]
    done = subprocess.run([sys.executable, "-m", "benchmarks.cli", *argv], timeout=150,
                          capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    df = pd.read_parquet(out / "metrics.parquet")
    assert set(df.policy) == {str(folder), "pid-cascade"}
    # an untrained policy loses control: the evaluator says so rather than hiding it
    lost = df[(df.policy == str(folder)) & (df.metric == "loss_of_control")].value
    assert lost.mean() > 0.5


SHORT_SCENARIO = """
name: short-steep
description: pitch-hybrid, 2 s, morph at 1 s
base: pitch-hybrid
duration: 2.0
morph_time: 1.0
"""


def test_a_scenario_file_runs_as_a_one_scenario_suite(tmp_path, capsys):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_SCENARIO)
    out = tmp_path / "r"
    argv = ["run", "--scenario-file", str(path), "--policies", "lqr-integral", "--seeds", "2"]
    assert main([*argv, "--out", str(out), "--no-progress", "--workers", "1"]) == 0
    df = pd.read_parquet(out / "metrics.parquet")
    assert set(df.scenario) == {"short-steep"} and set(df.seed) == {0, 1}
    assert set(df.policy) == {"lqr-integral"}
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["scenario_file"]["path"] == str(path) and len(meta["scenario_file"]["sha256"]) == 64
    assert meta["scenarios"]["short-steep"]["description"] == "pitch-hybrid, 2 s, morph at 1 s"
    assert "**short-steep**" in capsys.readouterr().out  # it heads the printed table


@pytest.mark.parametrize(
    "line, message",
    [
        ("durration: 2.0", "unknown field 'durration'"),
        ("duration: soon", "field 'duration' must be a number, got 'soon'"),
        ("sensor_noise: -1.0", "sensor_noise must be >= 0, got Range(low=-1.0, high=-1.0)"),
    ],
)
def test_a_bad_scenario_file_is_refused_naming_the_field_or_value(tmp_path, capsys, line, message):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nbase: pitch-hybrid\n" + line + "\n")
    argv = ["run", "--scenario-file", str(path), "--policies", "lqr-integral", "--seeds", "2"]
    assert main([*argv, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert f"hfv-bench: error: scenario file {path}" in err and message in err
    assert not (tmp_path / "r").exists()  # refused before any work


def test_seeds_and_scenarios_are_checked(tmp_path, capsys):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_SCENARIO)
    argv = ["run", "--scenario-file", str(path), "--scenarios", "pitch-hybrid"]
    assert main([*argv, "--out", str(tmp_path / "r")]) == 2
    assert "not with --scenario-file" in capsys.readouterr().err
    assert main(["run", "--quick", "--seeds", "9", "--out", str(tmp_path / "r")]) == 2
    assert (
        "seeds must be an integer from 1 to 8 for suite 'quick', got 9" in capsys.readouterr().err
    )
    assert main(["run", "--scenario-file", str(path), "--seeds", "0"]) == 2
    assert "seeds must be an integer >= 1, got 0" in capsys.readouterr().err
