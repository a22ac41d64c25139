"""Worker processes that end when the process that started them ends, even by SIGKILL.

A killed run cannot clean up after itself, and its workers would go on (each holds hundreds of
MB and a core) waiting for work that never comes. :func:`end_with` makes a worker end when its
owner does, two ways:

- Linux's parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``): the kernel kills the worker
  when the thread that started it exits. It covers direct children only, and it is the one way
  that also stops a worker busy in compiled code that holds the GIL;
- a watchdog thread that waits on the owner's pid file descriptor (or polls the pid where there
  is none) and ends the worker when the owner is gone, whoever its parent is (elsewhere than
  Linux, or for a grandchild), once the worker's Python code gets the GIL back.

multiprocessing's resource tracker ends by itself once the workers are gone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import select
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
#: Seconds between two checks of the owner where it cannot be waited on.
POLL_SECONDS = 0.5


def end_with(owner_pid: int) -> None:
    """End this process (``os._exit``) as soon as process ``owner_pid`` has ended.

    Meant as a worker's first call, e.g. a pool's ``initializer``. When the owner is this
    process's parent, the kernel's parent-death signal does it; in every case a daemon thread
    watches the owner. Ends the process at once if the owner has already ended.
    """
    if not isinstance(owner_pid, int) or isinstance(owner_pid, bool) or owner_pid < 1:
        raise ValueError(f"owner_pid must be a positive process id, got {owner_pid!r}")
    if os.getppid() == owner_pid:
        _ask_for_parent_death_signal()
    try:
        owner = os.pidfd_open(owner_pid)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):  # not Linux >= 5.3, or forbidden here
        owner = None
    if os.getppid() == owner_pid or _alive(owner_pid):  # still there after arming the watch
        threading.Thread(target=_watch, args=(owner_pid, owner), daemon=True).start()
    else:
        os._exit(1)


def _ask_for_parent_death_signal() -> None:
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")


def _watch(owner_pid: int, owner_fd: int | None) -> None:
    if owner_fd is not None:
        select.select([owner_fd], [], [])  # readable once the owner has ended (zombie or not)
    else:
        while _alive(owner_pid):
            time.sleep(POLL_SECONDS)
    os._exit(1)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True
