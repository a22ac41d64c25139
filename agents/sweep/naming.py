"""Run names of a sweep's jobs: TrainConfig's own, plus the swept values of a grid point.

``ppo-learning_rate=0.0001_train_s0``: the runs of one algorithm and grid point share the stem
before ``_s<seed>``, which is how the benchmark's seed statistics group them.
"""

from __future__ import annotations

import re

from agents.config import TrainConfig


def grid_point_name(config: TrainConfig, point: dict, swept: list[str]) -> str:
    """The run name of ``config`` at grid ``point``, tagged with the ``swept`` keys' values."""
    tag = "-".join(f"{key}={_format(point[key])}" for key in swept)
    what = config.algo if config.residual is None else f"{config.algo}-residual-{config.residual}"
    return _file_safe(f"{what}-{tag}_{config.scenario}_s{config.seed}")


def _format(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _file_safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", name)
