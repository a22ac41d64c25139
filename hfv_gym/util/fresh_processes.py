"""Long jobs in fresh local processes, one process per attempt, retried when an attempt fails
(``hfv-train sweep --workers N``)."""

from __future__ import annotations

import multiprocessing
import os
import sys
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import wait

from hfv_gym.util.executors import Executor, TaskFailedError, label
from hfv_gym.util.lifetime import end_with

#: Attempts per item, the first one included.
MAX_ATTEMPTS = 3


class FreshProcesses(Executor):
    """Runs items in up to ``workers`` fresh local processes, one process per attempt.

    A fresh interpreter (``spawn``) per attempt: no threads, torch state or memory carried from
    one job to the next. An attempt whose process dies (killed, ``os._exit``, out of memory) or
    raises is started again, up to ``max_attempts`` in all; ``log`` is told of each retry. An
    item that failed every attempt is a :class:`TaskFailedError` with the last traceback or exit
    code. The processes end when this process ends (:func:`hfv_gym.util.lifetime.end_with`).
    """

    def __init__(self, workers: int = 1, max_attempts: int = MAX_ATTEMPTS, log=print) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if isinstance(max_attempts, bool) or not isinstance(max_attempts, int) or max_attempts < 1:
            raise ValueError(f"max_attempts must be an integer >= 1, got {max_attempts!r}")
        self.workers, self.max_attempts, self.log = workers, max_attempts, log

    def imap_items(
        self, fn: Callable, items: list, return_errors: bool = False
    ) -> Iterator[tuple[object, object]]:
        context = multiprocessing.get_context("spawn")
        queue = deque((i, 1) for i in range(len(items)))  # (item index, attempt number)
        running: dict[int, _Attempt] = {}  # by process sentinel
        try:
            while queue or running:
                while queue and len(running) < self.workers:
                    i, n = queue.popleft()
                    receive, send = context.Pipe(duplex=False)
                    process = context.Process(
                        target=_child, args=(os.getpid(), fn, items[i], send), daemon=True
                    )
                    process.start()
                    send.close()
                    running[process.sentinel] = _Attempt(process, i, n, receive)
                # Read results as they come (a large one would block its sender), reap exits.
                waiting = [a.connection for a in running.values() if a.message is None]
                for ready in wait(waiting + list(running)):
                    for a in running.values():
                        if a.message is None and a.connection.poll():
                            a.receive()
                    if ready not in running:
                        continue
                    a = running.pop(ready)
                    a.process.join()
                    if a.message is None and a.connection.poll():
                        a.receive()
                    a.connection.close()
                    if a.message is not None and a.message[0] == "ok":
                        yield items[a.index], a.message[1]
                        continue
                    why = (
                        f"raised:\n{a.message[1]}"
                        if a.message is not None and a.message[0] == "error"
                        else f"its process died (exit code {a.process.exitcode})"
                    )
                    name = label(items[a.index])
                    if a.number < self.max_attempts:
                        self.log(
                            f"{name}: attempt {a.number} of {self.max_attempts} {why}; retrying"
                        )
                        queue.append((a.index, a.number + 1))
                        continue
                    failed = TaskFailedError(f"{name}: {self.max_attempts} attempts; last {why}")
                    if not return_errors:
                        raise failed
                    yield items[a.index], failed
        finally:
            for a in running.values():
                a.process.kill()
                a.process.join()


@dataclass
class _Attempt:
    """One attempt of an item in its own process, and what the process sent back."""

    process: multiprocessing.process.BaseProcess
    index: int
    number: int
    connection: multiprocessing.connection.Connection
    message: tuple | None = None  # ("ok", value), ("error", traceback) or ("died", None)

    def receive(self) -> None:
        try:
            self.message = self.connection.recv()
        except EOFError:  # the process ended without sending anything
            self.message = ("died", None)


def _child(owner_pid: int, fn: Callable, item, connection) -> None:
    end_with(owner_pid)
    try:
        value = fn(item)
    except BaseException:  # noqa: BLE001 - reported to the parent, which decides about retries
        connection.send(("error", traceback.format_exc()))
        connection.close()
        sys.exit(1)
    connection.send(("ok", value))
    connection.close()
