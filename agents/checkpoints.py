"""Checkpoints of a training run, each one folder written as a unit.

``checkpoints/steps_<n>/`` holds everything a resumed run needs to go on as if it had never
stopped: the model, its VecNormalize statistics, the replay buffer (SAC, TD3), the run's clock and
the model selection so far (the ``best/`` folder). It is assembled under a temporary name, its
``complete.json`` (the sha256 of every other file) is written last, and the folder is renamed
into place: a kill leaves a whole checkpoint or a temporary folder that nothing reads.

A checkpoint is intact when ``complete.json`` is there and every file matches its checksum. A
resume takes the newest intact checkpoint and names each newer one it skips.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from agents.manifest import sha256
from hfv_gym.util.atomic import atomic_write

PREFIX = "steps_"
PARTIAL_PREFIX = ".partial-"
MARKER = "complete.json"
MODEL = "model.zip"
NORMALIZER = "vecnormalize.pkl"
REPLAY_BUFFER = "replay_buffer.pkl"
CLOCK = "clock.json"
SELECTION = "best"


def checkpoint_every(configured: int, total: int, rollout: int) -> int:
    """Steps between checkpoints: ``min(configured, total / 10)`` in whole rollouts (at least one).

    A short run thus still leaves about ten checkpoints, and each one falls where the algorithm
    has just updated on a full rollout, so no collected step is lost by a resume.
    """
    if configured < 1 or total < 1 or rollout < 1:
        raise ValueError(
            f"checkpoint cadence needs positive steps, got configured={configured}, "
            f"total={total}, rollout={rollout}"
        )
    return max(1, round(min(configured, total / 10) / rollout)) * rollout


def rollout_steps(model) -> int:
    """Environment steps the algorithm collects between two updates (all environments)."""
    if hasattr(model, "n_steps"):  # on-policy: PPO, RecurrentPPO
        return int(model.n_steps) * model.n_envs
    frequency = model.train_freq
    if frequency.unit.value == "step":
        return int(frequency.frequency) * model.n_envs
    return model.n_envs  # updates every few episodes: no fixed count of steps


def save_checkpoint(folder: Path, model, clock_state: dict, selection: Path | None) -> Path:
    """Write the checkpoint of ``model`` at its ``num_timesteps`` into ``folder``; its path.

    ``selection`` is the run's ``best/`` folder (copied if it exists).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    steps = int(model.num_timesteps)
    tmp = Path(tempfile.mkdtemp(dir=folder, prefix=f"{PARTIAL_PREFIX}{steps}-"))
    try:
        model.save(tmp / MODEL)
        normalizer = model.get_vec_normalize_env()
        if normalizer is not None:
            normalizer.save(str(tmp / NORMALIZER))
        if getattr(model, "replay_buffer", None) is not None:
            model.save_replay_buffer(tmp / REPLAY_BUFFER)
        (tmp / CLOCK).write_text(json.dumps(clock_state))
        if selection is not None and Path(selection).is_dir():
            shutil.copytree(selection, tmp / SELECTION)
        files = {str(p.relative_to(tmp)): sha256(p) for p in sorted(tmp.rglob("*")) if p.is_file()}
        atomic_write(tmp / MARKER, json.dumps({"steps": steps, "files": files}).encode())
        final = folder / f"{PREFIX}{steps:012d}"
        if final.exists():  # a rerun that had nothing left to learn saves the same steps again
            stale = Path(tempfile.mkdtemp(dir=folder, prefix=f"{PARTIAL_PREFIX}old-"))
            os.replace(final, stale / final.name)
        os.replace(tmp, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def problem(path: Path) -> str | None:
    """Why the checkpoint folder ``path`` is not intact, or None if it is."""
    marker = Path(path) / MARKER
    if not marker.is_file():
        return f"no {MARKER} (written last): the checkpoint was not finished"
    try:
        content = json.loads(marker.read_text())
        files = dict(content["files"])
    except (ValueError, KeyError, TypeError) as e:
        return f"{marker} is unreadable ({e})"
    for name, digest in files.items():
        if not (Path(path) / name).is_file():
            return f"{name} is missing"
        if sha256(Path(path) / name) != digest:
            return f"{name} differs from its checksum in {MARKER} (damaged)"
    return None


def _folders(folder: Path) -> list[tuple[int, Path]]:
    """(steps, path) of the checkpoint folders in ``folder``, intact or not, ascending."""
    found = []
    for path in Path(folder).glob(f"{PREFIX}*"):
        m = re.fullmatch(rf"{PREFIX}(\d+)", path.name)
        if m and path.is_dir():
            found.append((int(m.group(1)), path))
    return sorted(found)


def checkpoint_steps(folder) -> list[int]:
    """Timesteps of the intact checkpoints in ``folder``, ascending."""
    return [steps for steps, path in _folders(folder) if problem(path) is None]


def newest_intact(folder: Path, warn: Callable[[str], None]) -> Path | None:
    """The newest intact checkpoint of ``folder`` (None if there is none); ``warn`` is told of
    each newer checkpoint that is skipped, and of checkpoint files of an older layout."""
    legacy = sorted(Path(folder).glob("rl_model_*_steps.zip"))
    if legacy:
        warn(
            f"warning: {len(legacy)} checkpoint(s) of an older layout in {folder} "
            f"(e.g. {legacy[-1].name}) cannot be resumed from and are ignored"
        )
    for _, path in reversed(_folders(folder)):
        reason = problem(path)
        if reason is None:
            return path
        warn(f"warning: skipping checkpoint {path}: {reason}")
    return None


def prune(folder: Path, keep: int) -> None:
    """Keep the newest ``keep`` intact checkpoints; remove every other checkpoint folder."""
    folders = _folders(folder)
    kept = [path for _, path in folders if problem(path) is None][-keep:]
    for _, path in folders:
        if path not in kept:
            shutil.rmtree(path)
    for path in Path(folder).glob(f"{PARTIAL_PREFIX}*"):
        shutil.rmtree(path, ignore_errors=True)


def load_checkpoint(path: Path, algo_class, env, normalize: bool):
    """The model of checkpoint ``path`` on ``env`` (wrapped in its VecNormalize when
    ``normalize``), with its replay buffer; returns ``(model, env, clock_state)``."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = Path(path)
    if normalize:
        env = VecNormalize.load(str(path / NORMALIZER), env)
        env.training = True
    model = algo_class.load(path / MODEL, env=env, device="cpu")
    if (path / REPLAY_BUFFER).is_file():
        model.load_replay_buffer(path / REPLAY_BUFFER)
    return model, env, json.loads((path / CLOCK).read_text())


def restore_selection(path: Path, selection: Path) -> None:
    """Make the run's ``best/`` folder the one saved in checkpoint ``path`` (or empty)."""
    selection = Path(selection)
    if selection.exists():
        shutil.rmtree(selection)
    if (Path(path) / SELECTION).is_dir():
        shutil.copytree(Path(path) / SELECTION, selection)
