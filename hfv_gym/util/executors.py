"""Run one function over many items: in this process, in local processes or as Ray tasks.

Every executor has the same two methods, so a caller picks one and the rest of its code does not
change:

- ``imap_items(fn, items, return_errors=False)`` yields ``(item, fn(item))`` as items complete.
  An item that failed on every attempt raises its error there or, with ``return_errors``, comes
  out as ``(item, TaskFailedError)`` while the other items go on;
- ``imap(fn, items)`` yields the values only and raises the first failure.

The executors: :class:`SerialExecutor` here; :class:`hfv_gym.util.process_pool.ProcessPool`
(reused worker processes, for many short pure items); :class:`hfv_gym.util.fresh_processes.
FreshProcesses` (one new process per attempt, with retries, for long jobs that resume);
:class:`hfv_gym.util.ray_tasks.RayExecutor` (Ray tasks, with Ray's retries). The local ones end
their workers when the process that started them ends, even by SIGKILL
(:mod:`hfv_gym.util.lifetime`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator


class TaskFailedError(RuntimeError):
    """An item that failed on every attempt; the message says how (its error, or its death)."""


class Executor:
    """The common ``imap`` of every executor, on top of its ``imap_items``."""

    def imap_items(
        self, fn: Callable, items: list, return_errors: bool = False
    ) -> Iterator[tuple[object, object]]:
        raise NotImplementedError

    def imap(self, fn: Callable, items: list) -> Iterator:
        for _item, value in self.imap_items(fn, items):
            yield value


class SerialExecutor(Executor):
    """Runs items one after another in this process, in order; one attempt each."""

    def imap_items(
        self, fn: Callable, items: list, return_errors: bool = False
    ) -> Iterator[tuple[object, object]]:
        for item in items:
            try:
                value = fn(item)
            except Exception as err:
                if not return_errors:
                    raise
                value = failure(item, err)
            yield item, value


def failure(item, err: BaseException) -> TaskFailedError:
    """``err`` of ``item`` as a :class:`TaskFailedError` naming the item (its ``name`` if any)."""
    wrapped = TaskFailedError(f"{label(item)}: {type(err).__name__}: {err}")
    wrapped.__cause__ = err
    return wrapped


def label(item) -> str:
    """How messages name an item: its ``name`` attribute, else its ``repr``."""
    name = getattr(item, "name", None)
    return name if isinstance(name, str) else repr(item)
