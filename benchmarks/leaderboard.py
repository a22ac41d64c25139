"""``results/leaderboard.csv``: one table of every run anyone has added, with its provenance.

``hfv-bench leaderboard add <results folder>`` appends the folder's rows: per policy, scenario
(by default the headline ``pitch-hybrid`` and ``heldout``, those the run has) and metric of
:data:`METRICS`, the median over seeds and its 95 % bootstrap interval (the loss-of-control rate:
its mean, no interval), with what reproduces it: the suite and its config hash, the commit and
the source fingerprint of the code that ran, where each plugin policy came from, the command.

What it refuses, saying why (nothing is written then):

- results of a work tree with uncommitted changes (commit ``...-dirty``) or of an unknown
  commit: no commit reproduces them. ``--allow-dirty`` adds them anyway, their commit column
  keeping the ``-dirty`` mark.
- rows the leaderboard already has (same policy, suite, config hash, code and plugin
  fingerprint, scenario, metric): the same code on the same suite gives the same numbers, and
  a second copy would count twice.
- a leaderboard file whose header is not :data:`COLUMNS` (someone else's file).

The file is rewritten whole through a temporary file and ``os.replace``
(:func:`hfv_gym.util.atomic.atomic_write`) under a ``filelock`` lock beside it, as the results
store does: two concurrent adds are serialised, and a reader never sees half a file.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import pandas as pd

from hfv_gym.util.atomic import atomic_write

DEFAULT_BOARD = Path("results/leaderboard.csv")
SCENARIOS = ("pitch-hybrid", "heldout")
#: (channel, metric) rows a run contributes.
METRICS = (
    ("theta", "iae"),
    ("theta", "overshoot"),
    ("theta", "settling_time_2pct"),
    ("elevator", "control_effort"),
    ("constraint", "alpha_excess_time"),
    ("constraint", "q_excess_time"),
    ("constraint", "peak_load_factor"),
    ("episode", "loss_of_control"),
)
COLUMNS = [
    "policy", "origin", "suite", "scenario", "channel", "metric", "statistic", "value", "low",
    "high", "n_seeds", "seeds", "commit", "source_fingerprint", "config_hash", "hfv_gym_version",
    "finished_utc", "command", "results",
]  # fmt: skip
#: The columns that make a row the same result as another.
KEY = ["policy", "origin", "suite", "config_hash", "source_fingerprint", "scenario", "channel",
       "metric"]  # fmt: skip


def origin(policy: str, meta: dict) -> str:
    """Where a policy came from: a plugin's factory, distribution, version and source
    fingerprint, or ``hfv-gym`` for a built-in controller or shipped agent."""
    plugin = meta.get("plugins", {}).get(policy)
    if not plugin:
        return "hfv-gym"
    dist = f"{plugin['distribution']}=={plugin['version']} " if plugin.get("distribution") else ""
    return f"{dist}{plugin['factory']} #{plugin['fingerprint']}"


def run_rows(folder: Path, scenarios=SCENARIOS) -> pd.DataFrame:
    """The leaderboard rows of one results folder (ValueError naming what is missing)."""
    from benchmarks.report import load_metrics, summary_table

    folder = Path(folder)
    path = folder / "metadata.json"
    if not path.is_file():
        raise ValueError(f"{folder} has no metadata.json: not a results folder of hfv-bench run")
    meta = json.loads(path.read_text())
    missing = [k for k in ("commit", "suite", "config_hash", "source_fingerprint") if k not in meta]
    if missing:
        raise ValueError(f"{path} lacks {missing}: its provenance is incomplete")
    summary = summary_table(load_metrics(folder))
    chosen = [s for s in scenarios if s in set(summary.scenario)]
    if not chosen:
        raise ValueError(f"{folder} has none of the scenarios {list(scenarios)}")
    rows = []
    for _, r in summary[summary.scenario.isin(chosen)].iterrows():
        if (r["channel"], r["metric"]) not in METRICS:
            continue
        rate = r["metric"] == "loss_of_control"
        seeds = meta.get("scenarios", {}).get(r["scenario"], {}).get("seeds", [])
        rows.append({
            "policy": r["policy"], "origin": origin(r["policy"], meta), "suite": meta["suite"],
            "scenario": r["scenario"], "channel": r["channel"], "metric": r["metric"],
            "statistic": "mean" if rate else "median",
            "value": r["mean"] if rate else r["median"],
            "low": math.nan if rate else r["median_lo"],
            "high": math.nan if rate else r["median_hi"],
            "n_seeds": int(r["n"]),
            "seeds": f"{seeds[0]}..{seeds[-1]}" if seeds else "",
            "commit": meta["commit"], "source_fingerprint": meta["source_fingerprint"],
            "config_hash": meta["config_hash"][:16],
            "hfv_gym_version": meta.get("versions", {}).get("hfv-gym", ""),
            "finished_utc": meta.get("finished_utc", ""), "command": meta.get("command", ""),
            "results": str(folder),
        })  # fmt: skip
    return pd.DataFrame(rows, columns=COLUMNS)


def read_board(board: Path) -> pd.DataFrame:
    if not board.exists():
        return pd.DataFrame(columns=COLUMNS)
    df = pd.read_csv(board, dtype={"commit": str, "source_fingerprint": str, "config_hash": str})
    if list(df.columns) != COLUMNS:
        raise ValueError(
            f"{board} is not a leaderboard of this version: its columns are {list(df.columns)}, "
            f"expected {COLUMNS}"
        )
    return df


def add(folder: Path, board: Path = DEFAULT_BOARD, allow_dirty: bool = False,
        scenarios=SCENARIOS) -> int:  # fmt: skip
    """Append ``folder``'s rows to ``board``; the number of rows added (module docstring)."""
    from filelock import FileLock

    new = run_rows(folder, scenarios)
    commit = str(new["commit"].iloc[0]) if len(new) else ""
    if (commit.endswith("-dirty") or commit in ("", "unknown")) and not allow_dirty:
        raise ValueError(
            f"{folder} was run at commit {commit!r}: uncommitted code, which no commit "
            "reproduces. Commit and rerun, or pass --allow-dirty to add it marked as such"
        )
    board = Path(board)
    board.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(board) + ".lock", timeout=60):
        old = read_board(board)
        keys = set(map(tuple, old[KEY].astype(str).to_numpy()))
        dupes = [row for row in new[KEY].astype(str).to_numpy() if tuple(row) in keys]
        if dupes:
            first = dict(zip(KEY, dupes[0]))
            raise ValueError(
                f"{board} already holds {len(dupes)} of these {len(new)} rows (the same policy, "
                f"suite and code), e.g. {first}; nothing added"
            )
        out = pd.concat([old, new], ignore_index=True) if len(old) else new
        buffer = io.StringIO()
        out.to_csv(buffer, index=False)
        atomic_write(board, buffer.getvalue().encode())
    return len(new)


def standings(board: Path = DEFAULT_BOARD, scenario: str = "pitch-hybrid",
              channel: str = "theta", metric: str = "iae") -> str:  # fmt: skip
    """The board's rows of one scenario and metric, best first, Markdown."""
    df = read_board(Path(board))
    df = df[(df.scenario == scenario) & (df.channel == channel) & (df.metric == metric)]
    if df.empty:
        return f"(no {channel} {metric} rows on {scenario} in {board})"
    lines = [f"**{scenario}**, {channel} {metric} (median over seeds [95 % CI])", "",
             "| policy | value | interval | suite | seeds | commit | origin |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for _, r in df.sort_values("value").iterrows():
        lines.append(
            f"| {r['policy']} | {r['value']:.3g} | [{r['low']:.3g}, {r['high']:.3g}] | "
            f"{r['suite']} | {r['n_seeds']} | {str(r['commit'])[:12]} | {r['origin']} |"
        )
    return "\n".join(lines)
