"""The executors' one interface: results as items complete, failures raised or returned."""

import pytest

from hfv_gym.util.executors import SerialExecutor, TaskFailedError
from hfv_gym.util.fresh_processes import FreshProcesses
from hfv_gym.util.process_pool import ProcessPool


def square_unless_three(x):
    if x == 3:
        raise ValueError(f"three is refused ({x})")
    return x * x


@pytest.mark.parametrize(
    "executor",
    [SerialExecutor(), pytest.param(ProcessPool(2), marks=pytest.mark.slow)],
    ids=["serial", "pool"],
)
def test_failures_are_raised_as_they_are_or_returned_naming_the_item(executor):
    assert sorted(executor.imap(square_unless_three, [1, 2, 4])) == [1, 4, 16]
    with pytest.raises(ValueError, match=r"three is refused \(3\)"):
        list(executor.imap(square_unless_three, [1, 3, 4]))
    got = dict(executor.imap_items(square_unless_three, [1, 3, 4], return_errors=True))
    assert got[1] == 1 and got[4] == 16
    assert isinstance(got[3], TaskFailedError)
    assert str(got[3]) == "3: ValueError: three is refused (3)"
    assert list(executor.imap(square_unless_three, [])) == []


@pytest.mark.slow
def test_fresh_processes_return_a_persisting_failure_after_every_attempt():
    logs = []
    executor = FreshProcesses(workers=2, max_attempts=2, log=logs.append)
    got = dict(executor.imap_items(square_unless_three, [2, 3], return_errors=True))
    assert got[2] == 4 and isinstance(got[3], TaskFailedError)
    assert "3: 2 attempts; last raised" in str(got[3]) and "three is refused" in str(got[3])
    assert len(logs) == 1 and "3: attempt 1 of 2 raised" in logs[0]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_sizes_are_refused_by_value(bad):
    with pytest.raises(ValueError, match=f"workers must be an integer >= 1, got {bad!r}"):
        ProcessPool(bad)
    with pytest.raises(ValueError, match=f"max_attempts must be an integer >= 1, got {bad!r}"):
        FreshProcesses(max_attempts=bad)
