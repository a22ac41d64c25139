"""Two arithmetic backends for the same controller code: Python floats and numpy columns.

Every controller writes its law per channel (``x[0] * a + x[1] * b``), so the same code runs on
Python floats for one observation, where a numpy call's overhead (about 1 us) would dominate a
step, and on ``(n,)`` numpy columns for a batch, where each operation is vectorised over the
environments. Only the few non-arithmetic operations differ, and they live here.
"""

from __future__ import annotations

import math

import numpy as np


class Scalar:
    """Backend for one environment: Python floats."""

    tanh = staticmethod(math.tanh)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)

    @staticmethod
    def sign(v: float) -> float:
        return (v > 0.0) - (v < 0.0)

    @staticmethod
    def clip(v: float, lo: float, hi: float) -> float:
        return lo if v < lo else (hi if v > hi else v)

    @staticmethod
    def where(condition: bool, a: float, b: float) -> float:
        return a if condition else b


class Vector:
    """Backend for a batch: ``(n,)`` numpy columns (parameters may be floats)."""

    tanh = staticmethod(np.tanh)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sign = staticmethod(np.sign)
    where = staticmethod(np.where)

    @staticmethod
    def clip(v, lo, hi):
        return np.minimum(np.maximum(v, lo), hi)


def mat_vec(M: tuple, v) -> tuple:
    """``M v`` for ``M`` a row-major 9-tuple of entries and ``v`` a 3-sequence."""
    v0, v1, v2 = v
    return (
        M[0] * v0 + M[1] * v1 + M[2] * v2,
        M[3] * v0 + M[4] * v1 + M[5] * v2,
        M[6] * v0 + M[7] * v1 + M[8] * v2,
    )
