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

    Workers come from a fork server, not from forking this process: a process that has loaded
    torch deadlocks its forked children in torch's thread pool, and a forked child would also
    inherit the caller's signal handlers. The fork server imports the ``preload`` modules once,
    so the workers start with them loaded. Each worker ends when this process ends
    (:func:`hfv_gym.util.lifetime.end_with`); on an error or an abandoned iterator the workers
    are killed at once rather than left to finish items nobody will read.
    """

    def __init__(self, workers: int, preload: tuple[str, ...] = ()) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self.preload = tuple(preload)

    def imap_items(
        self, fn: Callable, items: list, return_errors: bool = False
    ) -> Iterator[tuple[object, object]]:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(self.preload))
        pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=context,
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
