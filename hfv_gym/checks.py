"""The number rules every argument of the package is checked by: refused with its name and value."""

from __future__ import annotations

import math

import numpy as np


def real_number(name: str, value) -> float:
    """``value`` as a finite float (Python or numpy reals; not bool or str); ValueError naming
    ``name`` and the value otherwise."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def positive_number(name: str, value) -> float:
    """:func:`real_number` that must be > 0."""
    value = real_number(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def positive_int(name: str, value) -> int:
    """``value`` as an int >= 1 (Python or numpy integers; not bool); ValueError naming ``name``
    and the value otherwise."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)
