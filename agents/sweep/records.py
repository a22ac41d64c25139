"""The files a sweep leaves in each run directory, and how it reads them back."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

#: Written, atomically, after ``train`` returned: the job is finished (its summary and key).
DONE_MARKER = "sweep_done.json"
#: One JSON line per attempt: host, pid, the checkpoint it resumed from.
ATTEMPTS_LOG = "sweep_attempts.jsonl"
#: The job's own output (stdout and stderr of ``train``), appended by every attempt.
JOB_LOG = "sweep.log"


def read_json(path: Path) -> dict | None:
    """The JSON object in ``path``; None when it is missing, unreadable or not an object."""
    try:
        value = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def read_lines(path: Path) -> list[str]:
    """The non-blank lines of ``path``; none when it is missing."""
    try:
        return [line for line in Path(path).read_text().splitlines() if line.strip()]
    except OSError:
        return []


def jsonable(value):
    """``value`` as it reads back from JSON (tuples become lists, other objects strings)."""
    return json.loads(json.dumps(value, default=str))


def now_utc() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")
