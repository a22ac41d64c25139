"""results/leaderboard.csv: a run's rows with their provenance; duplicates and uncommitted code
refused; the file replaced whole."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from benchmarks import leaderboard


def results_folder(path, commit="abc123", policy="lqr-integral", plugins=None):
    path.mkdir(parents=True)
    rows = []
    for seed in range(4):
        for channel, metric, value in (("theta", "iae", 0.004 + 1e-4 * seed),
                                       ("constraint", "peak_load_factor", 28.0 + seed),
                                       ("episode", "loss_of_control", float(seed == 3)),
                                       ("theta", "itae", 1.0)):  # fmt: skip
            rows.append(("pitch-hybrid", policy, seed, channel, metric, value))
    pd.DataFrame(rows, columns=["scenario", "policy", "seed", "channel", "metric", "value"]).to_csv(
        path / "metrics.csv", index=False
    )
    meta = {"commit": commit, "suite": "quick", "config_hash": "f" * 64,
            "source_fingerprint": "0123456789abcdef", "command": "hfv-bench run --quick",
            "scenarios": {"pitch-hybrid": {"seeds": [0, 1, 2, 3]}},
            "versions": {"hfv-gym": "0.1.0"}, "plugins": plugins or {}}  # fmt: skip
    (path / "metadata.json").write_text(json.dumps(meta))
    return path


def test_a_run_adds_its_rows_with_provenance(tmp_path):
    board = tmp_path / "board.csv"
    n = leaderboard.add(results_folder(tmp_path / "run"), board)
    df = pd.read_csv(board)
    assert n == len(df) == 3  # itae is not a leaderboard metric
    assert list(df.columns) == leaderboard.COLUMNS
    iae = df[df.metric == "iae"].iloc[0]
    assert iae.value == pytest.approx(0.00415) and iae.low <= iae.value <= iae.high
    assert (iae.commit, iae.suite, iae.n_seeds, iae.seeds) == ("abc123", "quick", 4, "0..3")
    assert iae.origin == "hfv-gym"
    loss = df[df.metric == "loss_of_control"].iloc[0]
    assert loss.statistic == "mean" and loss.value == 0.25
    assert "| lqr-integral | 0.00415 |" in leaderboard.standings(board)


def test_the_same_rows_twice_are_refused_and_the_board_is_unchanged(tmp_path):
    board = tmp_path / "board.csv"
    run = results_folder(tmp_path / "run")
    leaderboard.add(run, board)
    before = board.read_bytes()
    with pytest.raises(ValueError, match="already holds 3 of these 3 rows"):
        leaderboard.add(run, board)
    assert board.read_bytes() == before
    leaderboard.add(results_folder(tmp_path / "other", policy="pid-cascade"), board)
    assert len(pd.read_csv(board)) == 6


def test_uncommitted_code_is_refused_unless_allowed(tmp_path):
    board = tmp_path / "board.csv"
    run = results_folder(tmp_path / "run", commit="abc123-dirty")
    with pytest.raises(ValueError, match=r"'abc123-dirty': uncommitted code.*--allow-dirty"):
        leaderboard.add(run, board)
    assert not board.exists()
    leaderboard.add(run, board, allow_dirty=True)
    assert set(pd.read_csv(board).commit) == {"abc123-dirty"}


def test_a_plugin_row_says_where_the_policy_came_from(tmp_path):
    plugins = {"mine": {"factory": "my_pkg:make", "distribution": "my-pkg", "version": "1.2",
                        "fingerprint": "feedbeef"}}  # fmt: skip
    board = tmp_path / "board.csv"
    leaderboard.add(results_folder(tmp_path / "run", policy="mine", plugins=plugins), board)
    assert set(pd.read_csv(board).origin) == {"my-pkg==1.2 my_pkg:make #feedbeef"}


def test_a_foreign_file_and_a_folder_without_provenance_are_refused(tmp_path):
    board = tmp_path / "board.csv"
    board.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a leaderboard of this version"):
        leaderboard.add(results_folder(tmp_path / "run"), board)
    with pytest.raises(ValueError, match="has no metadata.json"):
        leaderboard.add(tmp_path, tmp_path / "new.csv")
