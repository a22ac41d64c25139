"""Many short items on a pool of reused local worker processes (``hfv-bench run --workers N``)."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed

from hfv_gym.util.executors import Executor, failure
from hfv_gym.util.lifetime import end_with


class ProcessPool(Executor):
    """Runs items on ``workers`` local processes; yields results as they complete; one attempt.

    Workers are fresh interpreters (``spawn``), children of this process. Not forked from it: a
    process that has loaded torch deadlocks its forked children in torch's thread pool, and a
    forked child would inherit the caller's signal handlers. Not from a fork server either: its
    workers are the fork server's children, and a worker busy in compiled code (numba holds the
    GIL) can only be stopped by the kernel's parent-death signal, which needs this process as
    the parent. So each worker ends when this process ends, however it ends
    (:func:`hfv_gym.util.lifetime.end_with`); call ``imap`` from a thread that lives as long as
    the run (the signal follows the thread that started the worker). On an error or an
    abandoned iterator the workers are killed at once rather than left to finish items nobody
    will read.
    """

    def __init__(self, workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers

    def imap_items(
        self, fn: Callable, items: list, return_errors: bool = False
    ) -> Iterator[tuple[object, object]]:
        pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=end_with,
            initargs=(os.getpid(),),
        )
        futures = {pool.submit(fn, item): item for item in items}
        try:
            for future in as_completed(futures):
                item = futures[future]
                try:
                    value = future.result()
                except Exception as err:
                    if not return_errors:
                        raise
                    value = failure(item, err)
                yield item, value
        except BaseException:
            processes = list((pool._processes or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.kill()  # a worker blocked in native code would ignore SIGTERM
            raise
        pool.shutdown(wait=True)
