"""The benchmark's units on a Ray cluster: ``hfv-bench run --ray ADDRESS``.

:class:`RayExecutor` has the ``imap(fn, items)`` of the executors in :mod:`benchmarks.runner`,
so :func:`benchmarks.runner.run_units` farms the (scenario, policy, seed chunk) units out to Ray
tasks and stores what comes back exactly as a local run does: results travel back to the driver
(a :class:`benchmarks.runner.UnitResult` is small), and only the driver writes the results
folder, so the folder need not be on shared storage. :func:`run_unit` is pure, so a retried unit
gives the same rows, and the tables equal those of a serial run
(``tests/test_distributed_ray.py`` checks it).

A shipped agent given by *name* is loaded from ``agents/trained`` of the worker's own install;
an agent given by *path* must exist at that path on every node (a relative path is taken from
the driver's working directory, where that directory exists on the node).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

from agents.ray_support import MAX_RETRIES, RayTasks, check_address


class RayExecutor:
    """Runs items as Ray tasks (one CPU each) at ``address``; yields results as they complete."""

    def __init__(self, address: str = "local", max_retries: int = MAX_RETRIES) -> None:
        self.tasks = RayTasks(address, max_retries=max_retries, num_cpus=1, cwd=os.getcwd())

    @property
    def address(self) -> str:
        return self.tasks.address

    def imap(self, fn: Callable, items: list) -> Iterator:
        return self.tasks.imap(fn, items)


def make_executor(workers: int, ray: str | None = None):
    """:class:`RayExecutor` at ``ray`` if given, else the local executor of ``workers``."""
    if ray is None:
        from benchmarks.runner import make_executor as local

        return local(workers)
    return RayExecutor(check_address(ray))
