"""A run directory sent back from a node that does not share the driver's runs folder."""

from __future__ import annotations

import io
import os
import tarfile
import tempfile
from pathlib import Path

from hfv_gym.util.atomic import replace_folder


def pack(run_dir: Path) -> bytes:
    """The run directory as a gzipped tar, without its checkpoints (they stay on the node)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for path in sorted(run_dir.rglob("*")):
            rel = path.relative_to(run_dir)
            if path.is_file() and rel.parts[0] != "checkpoints":
                tar.add(path, arcname=str(rel))
    return buffer.getvalue()


def unpack(archive: bytes, run_dir: Path) -> None:
    """Replace ``run_dir`` (on the driver) by the archive's content, atomically per directory."""
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=run_dir.parent, prefix=f".{run_dir.name}."))
    with tarfile.open(fileobj=io.BytesIO(archive), mode="r:gz") as tar:
        try:
            tar.extractall(tmp, filter="data")  # no absolute paths, links out, devices
        except TypeError:  # a Python before the tarfile filters (3.10.11 and older)
            tar.extractall(tmp)
    replace_folder(tmp, run_dir)


def write_probe(runs_dir: Path) -> Path:
    """A new file in the driver's ``runs_dir``: a job that does not see it runs on a node without
    shared storage, and sends its run back (:func:`pack`)."""
    runs_dir.mkdir(parents=True, exist_ok=True)
    probe = runs_dir / f".sweep-probe-{os.getpid()}-{os.urandom(4).hex()}"
    probe.write_text("a worker that sees this file shares the driver's runs folder\n")
    return probe
