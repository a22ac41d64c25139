"""Which implementation runs the hot paths: the compiled kernels (numba) or plain numpy.

``HFV_GYM_BACKEND`` chooses for the process: ``numba`` (fail if numba is missing), ``numpy``
(never compile) or unset / ``auto`` (numba when installed, through the ``fast`` extra). The
vector environment also takes ``backend=`` per instance. Both implementations compute the same
arithmetic; the numpy one is the reference and the fallback, so ``import hfv_gym`` needs only
numpy, scipy and gymnasium.
"""

from __future__ import annotations

import functools
import os
from types import ModuleType

BACKENDS = ("auto", "numba", "numpy")
ENV_VAR = "HFV_GYM_BACKEND"


def resolve(backend: str | None = None) -> str:
    """``"numba"`` or ``"numpy"`` for a requested backend (``None``: the process default)."""
    if backend is None:
        backend = os.environ.get(ENV_VAR, "auto") or "auto"
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {list(BACKENDS)}")
    if backend == "auto":
        return "numba" if _numba_installed() else "numpy"
    if backend == "numba" and not _numba_installed():
        raise ImportError("backend 'numba' needs numba: pip install 'hfv-gym[fast]'")
    return backend


def kernels(backend: str | None = None) -> ModuleType | None:
    """The compiled kernels (:mod:`hfv_gym.compiled`) if ``backend`` resolves to numba."""
    return _load() if resolve(backend) == "numba" else None


@functools.cache
def _numba_installed() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


@functools.cache
def _load() -> ModuleType:
    from hfv_gym import compiled

    return compiled
