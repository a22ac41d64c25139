"""The one place that talks to Ray: connecting, and running a function over items as Ray tasks.

``hfv-train sweep --ray ADDRESS`` and ``hfv-bench run --ray ADDRESS`` both go through here.
``ADDRESS`` is

- ``local``: start a Ray instance in this process with a small fixed number of CPUs
  (:data:`LOCAL_NUM_CPUS`), no dashboard;
- ``auto``, ``HOST:PORT`` (the head's GCS address printed by ``ray start --head``, port 6379 by
  default) or ``ray://HOST:10001`` (Ray Client): connect to a running cluster.

Ray is an optional dependency (the ``distributed`` extra) and is imported only when used. Task
output is not forwarded to the driver (``log_to_driver=False``): jobs write their own log files.
Retries are Ray's: a task whose worker process dies (killed, out of memory, node lost) or that
raises is run again, up to ``max_attempts`` runs in all; the caller's function must therefore be
safe to re-run (the sweep's jobs resume from their checkpoints, the benchmark's units are pure).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator

from hfv_gym.util.executors import Executor, failure

#: CPUs of a Ray instance started by ``--ray local`` (the machine is shared: keep it small).
LOCAL_NUM_CPUS = min(2, os.cpu_count() or 1)
#: Default runs of a task before it counts as failed, the first one included.
MAX_ATTEMPTS = 3
_HOST_PORT = re.compile(r"^[A-Za-z0-9_.\-\[\]:]+:\d+$")


def check_address(address: str) -> str:
    """``address`` if it is one :func:`connect` understands, else ValueError naming it."""
    if not isinstance(address, str) or not (
        address in ("local", "auto") or address.startswith("ray://") or _HOST_PORT.match(address)
    ):
        raise ValueError(
            f"invalid Ray address {address!r}: use 'local' (start one here), 'auto', "
            "'HOST:PORT' (the head's address, e.g. 10.0.0.1:6379) or 'ray://HOST:10001'"
        )
    return address


def import_ray():
    """The ``ray`` module, or ValueError saying how to install it."""
    try:
        import ray
    except ImportError as err:
        raise ValueError(
            "Ray is not installed: pip install -e '.[distributed]' (ray[default]) on every node"
        ) from err
    return ray


def connect(address: str, num_cpus: int | None = None):
    """Connect this process to Ray at ``address`` (see the module docstring); returns ``ray``.

    Idempotent: when Ray is already initialised in this process (by an earlier call, or by a test
    fixture) the existing session is used as it is. ``num_cpus`` applies to ``local`` only
    (default :data:`LOCAL_NUM_CPUS`).
    """
    check_address(address)
    ray = import_ray()
    if ray.is_initialized():
        return ray
    common = dict(log_to_driver=False, include_dashboard=False, configure_logging=False)
    if address == "local":
        n = LOCAL_NUM_CPUS if num_cpus is None else int(num_cpus)
        if n < 1:
            raise ValueError(f"num_cpus must be >= 1, got {num_cpus}")
        # address="local": a new instance even if `ray start` runs a cluster on this machine
        ray.init(address="local", num_cpus=n, **common)
    else:
        if num_cpus is not None:
            raise ValueError("num_cpus applies to a local instance only (--ray local)")
        common.pop("include_dashboard")  # the cluster's head decides about its dashboard
        try:
            ray.init(address=address, **common)
        except ConnectionError as err:
            raise ValueError(
                f"cannot connect to a Ray cluster at {address!r} ({err}); is `ray start --head` "
                "running there? A cluster with token authentication (the default of `ray start` "
                "in Ray 2.60) also needs RAY_AUTH_MODE=token and its token here "
                "(docs/distributed.md)"
            ) from err
    return ray


def shutdown() -> None:
    """Disconnect (and stop a ``local`` instance); a no-op when Ray is not initialised."""
    try:
        import ray
    except ImportError:
        return
    if ray.is_initialized():
        ray.shutdown()


class RayExecutor(Executor):
    """Runs ``fn`` on every item as a Ray task at ``address``; yields results as tasks complete.

    Each task asks for ``num_cpus`` CPUs, so a cluster runs as many at once as it has CPUs. A
    task is run up to ``max_attempts`` times when its worker dies or it raises (Ray's
    ``max_retries`` with ``retry_exceptions``); a task that still fails raises its error from
    ``imap_items`` after the remaining tasks are cancelled, or with ``return_errors`` comes out
    as a :class:`hfv_gym.util.executors.TaskFailedError`. ``fn`` and the items travel by pickle:
    ``fn`` must be importable on every node (the repo is installed there), or picklable by value.
    With ``cwd``, each task first changes to that directory where it exists on the node, so
    relative paths mean what they mean on the driver. Ray is started or joined only when there
    is an item to run.
    """

    def __init__(
        self,
        address: str = "local",
        max_attempts: int = MAX_ATTEMPTS,
        num_cpus: float = 1,
        cwd: str | None = None,
    ) -> None:
        check_address(address)
        if isinstance(max_attempts, bool) or not isinstance(max_attempts, int) or max_attempts < 1:
            raise ValueError(f"max_attempts must be an integer >= 1, got {max_attempts!r}")
        if not num_cpus > 0:
            raise ValueError(f"num_cpus per task must be > 0, got {num_cpus}")
        self.address = address
        self.max_attempts = max_attempts
        self.num_cpus = num_cpus
        self.cwd = cwd

    def imap_items(
        self, fn: Callable, items: list, return_errors: bool = False
    ) -> Iterator[tuple[object, object]]:
        if not items:
            return
        ray = connect(self.address)
        if self.cwd is not None:
            fn = in_directory(fn, self.cwd)
        task = ray.remote(fn).options(
            num_cpus=self.num_cpus, max_retries=self.max_attempts - 1, retry_exceptions=True
        )
        pending = {task.remote(item): item for item in items}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    item = pending.pop(ref)
                    try:
                        value = ray.get(ref)
                    except ray.exceptions.RayError as err:
                        if not return_errors:
                            raise
                        value = failure(item, err)
                    yield item, value
        finally:
            for ref in pending:  # an error or an abandoned iterator: stop the rest
                ray.cancel(ref, force=True)


def in_directory(fn: Callable, cwd: str) -> Callable:
    """``fn``, run from directory ``cwd`` when it exists (on another node it may not)."""
    cwd = os.path.abspath(cwd)

    def run_in_directory(item):
        if os.path.isdir(cwd) and os.getcwd() != cwd:
            os.chdir(cwd)
        return fn(item)

    return run_in_directory
