"""The small file utilities: provenance of the code, atomic writes."""

import subprocess

import pytest

from hfv_gym.util.atomic import atomic_write
from hfv_gym.util.provenance import commit


def git(repo, *args):
    return subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
        cwd=repo,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()


def test_only_changes_to_tracked_files_make_the_code_dirty(tmp_path):
    assert commit(tmp_path) == "unknown"  # not a repository
    git(tmp_path, "init", "-q")
    (tmp_path / "code.py").write_text("x = 1\n")
    git(tmp_path, "add", "code.py")
    git(tmp_path, "commit", "-qm", "code")
    head = git(tmp_path, "rev-parse", "HEAD")
    assert commit(tmp_path) == head
    (tmp_path / ".venv").mkdir()  # the set-up's local files, results, runs: not code
    (tmp_path / ".venv" / "pyvenv.cfg").write_text("home = /usr\n")
    (tmp_path / "results.csv").write_text("a,b\n")
    assert commit(tmp_path) == head
    (tmp_path / "code.py").write_text("x = 2\n")
    assert commit(tmp_path) == f"{head}-dirty"


def test_an_atomic_write_leaves_the_old_file_or_the_new_one(tmp_path):
    path = tmp_path / "deep" / "file.json"
    atomic_write(path, b"old")
    assert path.read_bytes() == b"old"
    with pytest.raises(TypeError):
        atomic_write(path, "not bytes")
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in path.parent.iterdir()) == ["file.json"]  # no temporary left
    atomic_write(path, b"new")
    assert path.read_bytes() == b"new"
