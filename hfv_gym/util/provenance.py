"""Which code made an artifact: the commit, with "-dirty" when a tracked file has changes.

Untracked files (a virtual environment, results, runs) do not make the code dirty: they are not
code the commit could have recorded.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def commit(repo: Path = REPO) -> str:
    """``git rev-parse HEAD`` of ``repo`` (this project's checkout by default), plus ``-dirty`` if
    a tracked file differs from it; "unknown" without git or outside a repository."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=repo,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")
