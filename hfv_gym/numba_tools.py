"""How the package compiles its batch loops with numba: one variant per name, serial and
parallel, and numba's thread count set only when it differs."""

from __future__ import annotations

import types

import numba as nb


def compiled(func, name: str, cache: bool = True, **options):
    """``func`` compiled under its own ``name`` (numba caches by name: one entry per variant)."""
    f = types.FunctionType(func.__code__, func.__globals__, name)
    f.__qualname__ = name
    f.__doc__ = func.__doc__
    return nb.njit(cache=cache, **options)(f)


def uncached(func, name: str, **options):
    """:func:`compiled` without the on-disk cache (for code that has no source file)."""
    return compiled(func, name, cache=False, **options)


def uncached_batched(func, name: str, per_thread: int) -> Batched:
    """:class:`Batched` without the on-disk cache."""
    return Batched(func, name, per_thread, cache=False)


class Batched:
    """A batch loop compiled twice, serial and parallel; calling it picks the parallel one for
    ``threads > 1`` when each thread gets at least ``per_thread`` items (the loop's iterations
    depend on their own items alone: both give the same results)."""

    def __init__(self, func, name: str, per_thread: int, cache: bool = True):
        self.serial = compiled(func, f"{name}_serial", cache)
        self.parallel = compiled(func, f"{name}_parallel", cache, parallel=True)
        self.per_thread = per_thread

    def __call__(self, n: int, threads: int, *args) -> None:
        if threads > 1 and n >= self.per_thread * threads:
            use_threads(threads)
            self.parallel(*args)
        else:
            self.serial(*args)


def use_threads(threads: int) -> None:
    """Set numba's thread count (per calling thread, shared with any other numba code) to
    ``threads``, capped at ``NUMBA_NUM_THREADS``; read first, since reading costs a quarter of
    setting."""
    threads = min(threads, nb.config.NUMBA_NUM_THREADS)
    if nb.get_num_threads() != threads:
        nb.set_num_threads(threads)
