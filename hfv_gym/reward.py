"""The reward: bounded, non-negative tracking terms minus small control penalties.

Per step, with tracking errors ``e_i`` (rad or rad/s) on the ``n`` tracked channels, normalised
action ``a`` and previous action ``a_prev``::

    r = (1/n) sum_i [ 0.5 exp(-|e_i| / E_SHARP) + 0.5 max(0, 1 - |e_i| / E_WIDE) ]
        - W_ACTION a^2 - W_SLEW (a - a_prev)^2

so ``r <= 1``, and ``r >= -(W_ACTION + 4 W_SLEW)``. The tracking part is never negative, so ending
an episode early (loss of control) only forfeits reward: crashing is never attractive, and no
termination penalty is needed. The sharp term rewards precision, the wide one gives a gradient
far from the reference (``docs/model.md`` section 6).
"""

from __future__ import annotations

import numpy as np

E_SHARP = 0.01  # rad: error scale of the sharp term (0.57 deg)
E_WIDE = 0.1  # rad: error at which the wide term reaches 0 (5.7 deg)
W_ACTION = 0.01  # weight of the squared normalised action
W_SLEW = 0.05  # weight of the squared action change (penalises chattering)


def tracking_reward(abs_error: np.ndarray, tracked: np.ndarray) -> np.ndarray:
    """Mean over tracked channels of the bounded tracking terms; ``abs_error`` is ``(..., 3)``."""
    terms = 0.5 * np.exp(-abs_error / E_SHARP) + 0.5 * np.maximum(0.0, 1.0 - abs_error / E_WIDE)
    return (terms * tracked).sum(axis=-1) / tracked.sum(axis=-1)


def step_reward(abs_error, tracked, action, prev_action):
    """The full per-step reward of the module docstring."""
    return (
        tracking_reward(abs_error, tracked)
        - W_ACTION * action**2
        - W_SLEW * (action - prev_action) ** 2
    )
