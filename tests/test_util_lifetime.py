"""Workers end with the process that started them, even when it is killed with SIGKILL."""

import os
import signal
import subprocess
import sys
import time

import pytest

psutil = pytest.importorskip("psutil")

#: Seconds the descendants of a killed run have to end.
GRACE = 10

#: A sweep-like driver: two long items on fresh processes (the sweep's local executor).
FRESH_PROCESSES = """
import time
from hfv_gym.util.fresh_processes import FreshProcesses
print("started", flush=True)
list(FreshProcesses(2).imap(time.sleep, [120, 120]))
"""


def watching(pid: int) -> bool:
    """Whether process ``pid`` has armed its watch (:func:`hfv_gym.util.lifetime.end_with` holds
    a pid file descriptor of its owner)."""
    try:
        links = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")]
    except OSError:
        return False
    return "anon_inode:[pidfd]" in links


def workers_once_started(process, n_workers, timeout=120):
    """The descendants of ``process`` once ``n_workers`` of them have started (are watching)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, "the run ended before it could be killed"
        found = psutil.Process(process.pid).children(recursive=True)
        if sum(watching(p.pid) for p in found) >= n_workers:
            return found
        time.sleep(0.2)
    raise AssertionError(f"fewer than {n_workers} workers started after {timeout} s")


def still_running(processes):
    """Those of ``processes`` that have not ended (a zombie has ended, only not been reaped)."""
    alive = []
    for p in processes:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p)
        except psutil.Error:  # gone in between
            pass
    return alive


def describe(p):
    try:
        return f"{p.pid} {' '.join(p.cmdline())[:80]}"
    except psutil.Error:
        return f"{p.pid} (ended meanwhile)"


def kill_and_watch(process, descendants):
    """SIGKILL ``process``; the descendants still running after :data:`GRACE` seconds."""
    process.send_signal(signal.SIGKILL)
    process.wait()
    deadline = time.monotonic() + GRACE
    while still_running(descendants) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [describe(p) for p in still_running(descendants)]
    for p in still_running(descendants):  # do not leave them to the next test
        p.kill()
    return left


@pytest.mark.slow
def test_a_killed_benchmark_run_leaves_no_worker_or_resource_tracker(tmp_path):
    argv = [sys.executable, "-m", "benchmarks.cli", "run", "--quick", "--workers", "2",
            "--policies", "pid-cascade,repaired-hybrid-ndi", "--out", str(tmp_path / "out"),
            "--no-progress"]  # fmt: skip
    run = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        descendants = workers_once_started(run, n_workers=2)  # and the resource tracker
        assert kill_and_watch(run, descendants) == []
    finally:
        run.kill()


@pytest.mark.slow
def test_a_killed_sweep_driver_leaves_no_job_process():
    run = subprocess.Popen([sys.executable, "-c", FRESH_PROCESSES], stdout=subprocess.PIPE)
    try:
        assert run.stdout.readline() == b"started\n"
        descendants = workers_once_started(run, n_workers=2)
        assert kill_and_watch(run, descendants) == []
    finally:
        run.kill()


def test_a_worker_whose_owner_is_gone_ends_at_once():
    gone = subprocess.Popen(["true"])
    gone.wait()
    code = f"from hfv_gym.util.lifetime import end_with; end_with({gone.pid}); print('lived')"
    worker = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert worker.returncode == 1 and "lived" not in worker.stdout
    with pytest.raises(ValueError, match="owner_pid must be a positive process id, got 0"):
        from hfv_gym.util.lifetime import end_with

        end_with(0)
    assert os.getpid()  # this process is untouched
