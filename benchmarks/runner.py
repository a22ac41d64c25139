"""Units of work, the pure unit runner, pluggable executors and the resumable results store.

A :class:`Unit` is one policy on one or more (scenario, seed chunk) cells. :func:`run_unit` is a
pure function of it: it builds the policy on each cell's design model, runs the cells through
:func:`benchmarks.rollout.rollout_batch` and returns the tidy metric rows (and, for traced cells,
the first seed's time series). Nothing else is shared, so any executor can run units anywhere:
the executors of :mod:`hfv_gym.util.executors` (in this process, local worker processes, Ray
tasks: :func:`make_executor`).

:class:`ResultStore` persists each unit's result as ``units/<unit id>.npz``, written atomically
(a temporary file, then ``os.replace``), and records its sha256 in ``manifest.json`` (also
replaced atomically). On a rerun a unit whose file is present and matches its checksum is
skipped; a missing, unlisted, unreadable or mismatching file is reported and recomputed, never
used. A manifest that is not ``{"units": {...}}`` is refused with a ValueError naming it
(:func:`read_manifest`). A unit's definition includes a fingerprint of the source code and the
shipped agents (:func:`source_fingerprint`), so after an edit nothing is resumed from results of
other code.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks.metrics import trajectory_rows
from benchmarks.plugins import fingerprint
from benchmarks.policies import make_policy, plugin_of, runs_on, winged_cone_condition
from benchmarks.rollout import plant_design_model, rollout_batch
from benchmarks.suite import Suite
from hfv_gym.core import DesignModel
from hfv_gym.scenarios import Scenario
from hfv_gym.util.atomic import atomic_write
from hfv_gym.util.checksums import sha256_file
from hfv_gym.util.executors import Executor, SerialExecutor
from hfv_gym.util.process_pool import ProcessPool
from hfv_gym.util.ray_tasks import RayExecutor

TRACE_DIAGNOSTICS = ("disturbance_estimate",)
#: The results folder's lock file (see :meth:`ResultStore.lock`).
LOCK_FILE = ".lock"


@dataclass(frozen=True)
class Cell:
    """One (scenario, seed chunk) of a unit."""

    scenario: Scenario
    seeds: tuple[int, ...]
    trace: bool = False  # keep the first seed's time series (only the chunk that holds it)
    plant: str = "linear"  # benchmarks.suite.PLANTS


@dataclass(frozen=True)
class Unit:
    """One policy on one or more (scenario, seed chunk) cells: the atom of work, picklable.

    The cells of a unit run in lockstep (:func:`benchmarks.rollout.rollout_batch`): one
    ``predict`` call per step for all of them, which is what makes the quick suite quick. A
    unit of one cell is the plain (scenario, policy, seed chunk).
    """

    policy: str
    cells: tuple[Cell, ...]
    code: str = ""  # fingerprint of the source and shipped agents (source_fingerprint())

    @property
    def spec_hash(self) -> str:
        return hashlib.sha256(repr(self).encode()).hexdigest()

    @property
    def id(self) -> str:
        first = self.cells[0]
        name = first.scenario.name.replace("/", "__").replace("=", "-")
        more = f"+{len(self.cells) - 1}" if len(self.cells) > 1 else ""
        policy = os.path.basename(self.policy).replace("/", "_")
        return f"{policy}.{name}{more}.s{first.seeds[0]}-{first.seeds[-1]}.{self.spec_hash[:10]}"


@dataclass
class UnitResult:
    unit: Unit
    rows: list[tuple]  # (scenario, policy, seed, channel, metric, value)
    traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # scenario -> series
    seconds: float = 0.0  # wall time of the unit
    predict_seconds: float = 0.0  # of which in policy.predict
    steps: int = 0  # environment steps (all seeds)


PACKAGES = ("hfv_gym", "baselines", "agents", "benchmarks")


#: Data files a policy is built from, beside the sources: the shipped agents and tuned gains.
SHIPPED_DATA = {"agents": "trained", "baselines": "tuned"}


@functools.lru_cache(maxsize=1)
def source_fingerprint() -> str:
    """:func:`tree_fingerprint` of this checkout (computed once per process)."""
    return tree_fingerprint(Path(__file__).resolve().parent.parent)


def tree_fingerprint(root: Path) -> str:
    """sha256 over the Python sources of the four packages, the shipped agents' files and the
    shipped tuned gains.

    It is part of every unit's definition, so a results folder never mixes units computed by
    different code or gains: after an edit, a rerun recomputes instead of resuming.
    """
    h = hashlib.sha256()
    root = Path(root)
    for package in PACKAGES:
        folder = root / package
        files = sorted(folder.rglob("*.py"))
        if package in SHIPPED_DATA:
            data = folder / SHIPPED_DATA[package]
            files += sorted(p for p in data.rglob("*") if p.is_file() and p.suffix != ".py")
        for path in files:
            if "__pycache__" in path.parts:
                continue
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def policy_code(policy: str) -> str:
    """A unit's code fingerprint: the project's sources, and a plugin's own source for a plugin
    (:func:`benchmarks.plugins.fingerprint`), which lives outside the four packages."""
    plugin = plugin_of(policy)
    return source_fingerprint() + ("" if plugin is None else f"+{fingerprint(plugin)}")


def make_units(suite: Suite, policies: Iterable[str], skip: dict | None = None) -> list[Unit]:
    """The suite's work for ``policies`` in a fixed order: per policy and seed chunk, the
    scenarios in groups of ``suite.scenarios_per_unit``. Scenarios that duplicate another
    (``same_as``) are not run again, nor those of ``skip[policy]`` (a collection of keys:
    :func:`winged_cone_not_buildable`'s)."""
    every = [r for r in suite.scenarios if r.same_as is None]
    skip = skip or {}
    units = []
    for policy in policies:
        code = policy_code(policy)
        records = [r for r in every if runs_on(policy, r.scenario, r.plant)
                   and r.key not in skip.get(policy, ())]  # fmt: skip
        for g in range(0, len(records), suite.scenarios_per_unit):
            group = records[g : g + suite.scenarios_per_unit]
            n_chunks = max(math.ceil(len(r.seeds) / suite.chunk_size) for r in group)
            for j in range(n_chunks):
                cells = tuple(
                    Cell(
                        r.scenario,
                        tuple(r.seeds[j * suite.chunk_size : (j + 1) * suite.chunk_size]),
                        r.trace and j == 0,
                        r.plant,
                    )
                    for r in group
                    if j * suite.chunk_size < len(r.seeds)
                )
                units.append(Unit(policy, cells, code))
    return units


def winged_cone_not_buildable(suite: Suite, policies: Iterable[str]) -> dict[str, dict]:
    """The policies that cannot be designed on the winged-cone group's design model (the
    ``wc-m15`` linearization), with the scenarios they then do not run and the designer's
    reason: ``{policy: {"scenarios": [keys], "reason": text}}``. On that other vehicle a design
    method's failure is a finding of the benchmark, reported, not an error of the run (on every
    other cell ``hfv-bench run`` still refuses a policy it cannot build, before any work)."""
    out: dict[str, dict] = {}
    for policy in policies:
        by_design: dict[DesignModel, list[str]] = {}
        for r in suite.scenarios:
            if winged_cone_condition(r.scenario, r.plant) and runs_on(policy, r.scenario, r.plant):
                by_design.setdefault(plant_design_model(r.plant, r.scenario), []).append(r.key)
        for design, keys in by_design.items():
            try:
                make_policy(policy, design)
            except Exception as err:  # noqa: BLE001 - the designer's own refusal, reported
                entry = out.setdefault(policy, {"scenarios": [], "reason": ""})
                entry["scenarios"] += keys
                entry["reason"] = f"{type(err).__name__}: {err}"
    return out


def run_unit(unit: Unit) -> UnitResult:
    """Run ``unit`` and return its metric rows: a pure function of the unit."""
    tic = time.perf_counter()
    trajectories = [None] * len(unit.cells)
    for design, members in cells_by_design_model(unit.cells).items():
        policy = make_policy(unit.policy, design)
        if "torch" in sys.modules:  # a learned policy: one thread, the CPU is shared
            sys.modules["torch"].set_num_threads(1)
        jobs = [(unit.cells[j].scenario, unit.cells[j].seeds, unit.cells[j].plant)
                for j in members]  # fmt: skip
        for j, trajectory in zip(members, rollout_batch(policy, jobs, policy_name=unit.policy)):
            trajectories[j] = trajectory
    rows, traces, steps, predict = [], {}, 0, 0.0
    for cell, trajectory in zip(unit.cells, trajectories):
        rows += trajectory_rows(trajectory)
        if cell.trace:
            traces[cell.scenario.name] = _trace(trajectory)
        steps += int(trajectory.alive[1:].sum())
        predict += trajectory.predict_seconds
    return UnitResult(unit, rows, traces, time.perf_counter() - tic, predict, steps)


def cells_by_design_model(cells: Iterable[Cell]) -> dict[DesignModel, list[int]]:
    """The positions of ``cells`` grouped by the design model of each cell's scenario (its
    preset and tracked channels) on its plant, in order: a controller is built on the model of
    the plant it runs (on the winged cone, its linearization at trim), so the cells of one group
    share one policy and one lockstep batch: a winged-cone cell and its linear twin on
    ``wc-m15`` share one."""
    groups: dict[DesignModel, list[int]] = {}
    for j, cell in enumerate(cells):
        groups.setdefault(plant_design_model(cell.plant, cell.scenario), []).append(j)
    return groups


def evaluate(policy, scenario, seeds, policy_name: str | None = None):
    """Tidy metrics (a pandas DataFrame) of any policy object on ``scenario`` for ``seeds``.

    For a policy that has no name to look up, e.g. a stable-baselines3 model in memory::

        df = evaluate(PPO.load("model.zip"), "pitch-hybrid", range(8), policy_name="my-ppo")
    """
    import pandas as pd

    trajectory = rollout_batch(policy, [(scenario, seeds)], policy_name=policy_name)[0]
    columns = ["scenario", "policy", "seed", "channel", "metric", "value"]
    return pd.DataFrame(trajectory_rows(trajectory), columns=columns)


def _trace(traj) -> dict[str, np.ndarray]:
    n = int(traj.alive[:, 0].sum())
    out = {
        "t": traj.t[:n],
        "state": traj.state[:n, 0],
        "reference": traj.reference[:n, 0],
        "elevator": traj.elevator[:n, 0],
        "dS": traj.dS[:n, 0],
        "disturbance": traj.disturbance[:n, 0],
        "seed": np.array(int(traj.seeds[0])),
    }
    for name in TRACE_DIAGNOSTICS:
        if name in traj.diagnostics:
            out[f"diag_{name}"] = np.asarray(traj.diagnostics[name][:n, 0], dtype=float)
    return out


# -- executors -------------------------------------------------------------------------------


def make_executor(workers: int, ray: str | None = None) -> Executor:
    """Where units run: Ray tasks at ``ray`` if given, else ``workers`` local processes.

    On Ray each unit asks for one CPU and runs from the driver's working directory where that
    exists on the node. Results travel back (a :class:`UnitResult` is small) and only the driver
    writes the results folder, so it need not be on shared storage; :func:`run_unit` is pure, so
    a retried unit gives the same rows and the tables equal a serial run's. A shipped agent
    given by name is loaded from the worker's own install; one given by path must exist at that
    path on every node.
    """
    if ray is not None:
        return RayExecutor(ray, num_cpus=1, cwd=os.getcwd())
    if workers == 1:
        return SerialExecutor()
    return ProcessPool(workers)


# -- the results store -----------------------------------------------------------------------


def read_manifest(path: Path) -> dict[str, dict]:
    """The unit entries of the manifest at ``path``: ``{"units": {unit id: entry}}``.

    ValueError naming the file and what is wrong with it otherwise. A manifest is only ever
    replaced whole (atomically), so a damaged one is not an interrupted write but someone
    else's file or a broken disk: refused, not overwritten, and its unit files are kept.
    """
    fix = "delete it to recompute every unit, or choose another --out"
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ValueError(f"results manifest {path} is not readable JSON ({err}); {fix}") from None
    units = data.get("units") if isinstance(data, dict) else None
    if not isinstance(units, dict):
        raise ValueError(
            f'results manifest {path} must hold {{"units": {{unit id: entry}}}}, got '
            f"{_short(data)}; {fix}"
        )
    for unit_id, entry in units.items():
        if not isinstance(entry, dict):
            raise ValueError(
                f"results manifest {path}: the entry of unit {unit_id!r} must be a mapping, "
                f"got {_short(entry)}; {fix}"
            )
    return units


def _short(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class ResultStore:
    """Unit results under ``root/units`` with their checksums in ``root/manifest.json``."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        self.units_dir = self.root / "units"
        self.manifest_path = self.root / "manifest.json"
        self.manifest: dict[str, dict] = {}
        if self.manifest_path.exists():
            self.manifest = read_manifest(self.manifest_path)

    @contextlib.contextmanager
    def lock(self):
        """Hold ``root/.lock`` while writing: two runs into one folder would race on the
        manifest. The lock is the operating system's (``flock``, through ``filelock``): it is
        released when its holder ends, however it ends, so a lock file left behind blocks
        nobody. ValueError at once when another process holds it."""
        from filelock import FileLock, Timeout

        self.root.mkdir(parents=True, exist_ok=True)
        lock = FileLock(self.root / LOCK_FILE, timeout=0)
        try:
            lock.acquire()
        except Timeout:
            raise ValueError(
                f"another hfv-bench run is writing to {self.root} (it holds "
                f"{self.root / LOCK_FILE}); wait for it or choose another --out"
            ) from None
        try:
            yield
        finally:
            lock.release()

    def path(self, unit: Unit) -> Path:
        return self.units_dir / f"{unit.id}.npz"

    def check(self, unit: Unit) -> str:
        """``"ok"``, ``"missing"`` or ``"damaged: <reason>"`` for ``unit``'s stored result."""
        path = self.path(unit)
        entry = self.manifest.get(unit.id)
        if not path.exists():
            return "missing"
        if entry is None:
            return "damaged: not in the manifest (interrupted while writing?)"
        if entry.get("spec_hash") != unit.spec_hash:
            return "damaged: written for a different unit definition"
        digest = sha256_file(path)
        if digest != entry.get("sha256"):
            recorded = str(entry.get("sha256", ""))[:12]
            return f"damaged: checksum {digest[:12]} does not match the manifest's {recorded}"
        try:
            self.load(unit)
        except Exception as err:  # noqa: BLE001 - any failure to read means "do not use"
            return f"damaged: unreadable ({type(err).__name__}: {err})"
        return "ok"

    def save(self, result: UnitResult) -> None:
        unit = result.unit
        rows = result.rows
        arrays = {
            "scenario": np.array([r[0] for r in rows], dtype=str),
            "policy": np.array([r[1] for r in rows], dtype=str),
            "seed": np.array([r[2] for r in rows], dtype=np.int64),
            "channel": np.array([r[3] for r in rows], dtype=str),
            "metric": np.array([r[4] for r in rows], dtype=str),
            "value": np.array([r[5] for r in rows], dtype=float),
            "timing": np.array([result.seconds, result.predict_seconds, result.steps], dtype=float),
        }
        names = sorted(result.traces)
        arrays["trace_index"] = np.array(names, dtype=str)
        for j, scenario in enumerate(names):
            arrays.update({f"trace{j}__{k}": v for k, v in result.traces[scenario].items()})
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        data = buffer.getvalue()
        atomic_write(self.path(unit), data)
        self.manifest[unit.id] = {
            "sha256": hashlib.sha256(data).hexdigest(),
            "spec_hash": unit.spec_hash,
            "policy": unit.policy,
            "cells": [[c.scenario.name, c.seeds[0], c.seeds[-1], len(c.seeds)] for c in unit.cells],
            "seconds": result.seconds,
        }
        atomic_write(
            self.manifest_path,
            json.dumps({"units": self.manifest}, indent=1, sort_keys=True).encode(),
        )

    def load(self, unit: Unit) -> UnitResult:
        with np.load(self.path(unit), allow_pickle=False) as z:
            cols = [z[k] for k in ("scenario", "policy", "seed", "channel", "metric", "value")]
            rows = [
                (str(a), str(b), int(c), str(d), str(e), float(f))
                for a, b, c, d, e, f in zip(*cols)
            ]
            traces = {}
            for j, scenario in enumerate(z["trace_index"]):
                prefix = f"trace{j}__"
                traces[str(scenario)] = {
                    k[len(prefix) :]: z[k] for k in z.files if k.startswith(prefix)
                }
            seconds, predict, steps = z["timing"]
        if len(rows) == 0:
            raise ValueError("no metric rows")
        return UnitResult(unit, rows, traces, float(seconds), float(predict), int(steps))


def run_units(
    units: list[Unit], store: ResultStore, executor=None, progress: bool = True, log=print
) -> list[UnitResult]:
    """Run what is not already stored (checksum-verified), store it, return all results in order."""
    executor = executor or SerialExecutor()
    with store.lock():
        return _run_units(units, store, executor, progress, log)


def _run_units(units, store, executor, progress, log) -> list[UnitResult]:
    todo = []
    for unit in units:
        status = store.check(unit)
        if status == "ok":
            continue
        if status != "missing":
            log(f"{store.path(unit).name}: {status}; recomputing")
        todo.append(unit)
    done = len(units) - len(todo)
    if done:
        log(f"resuming: {done} of {len(units)} units already done and verified")
    bar = _progress(len(todo), progress)
    for result in executor.imap(run_unit, todo):
        store.save(result)
        bar.update(1)
        bar.set_postfix_str(result.unit.policy, refresh=False)
    bar.close()
    return [store.load(unit) for unit in units]


def _progress(total: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(
        total=total,
        desc="units",
        unit="unit",
        disable=not enabled or total == 0,
        file=sys.stderr,
        dynamic_ncols=True,
    )
