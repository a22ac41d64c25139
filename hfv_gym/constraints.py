"""The flight-envelope limits a scenario names, against which the constraint metrics are scored.

The limits are deviations from trim, like the state (:mod:`hfv_gym.plant`). They are not the
loss-of-control bounds of the environment (``EnvConfig.alpha_limit``, 30 deg), which end an
episode: a constraint may be crossed and the episode goes on, and the metrics say for how long
(:mod:`hfv_gym.metrics`).

The defaults are assumptions for this vehicle, not values of the paper (it states none):

- ``alpha_deg = 5``: an air-breathing hypersonic vehicle keeps its angle of attack within a few
  degrees of trim, because the scramjet inlet unstarts and the heating grows beyond that; 5 deg
  is the half-width of the alpha corridor commonly used for the winged-cone model whose
  coefficients this plant borrows (``hfv_gym/params.py``).
- ``q_deg_s = 20``: at Mach 7 a pitch rate of 20 deg/s sustained against a steady alpha is a
  normal load of ``V q / g`` ~ 75 g (eq 78), so anything near it can only be a short transient;
  20 deg/s is also the order of the pitch-rate command limit of a rate-command autopilot. The
  load itself is reported as the peak load factor, whatever the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Constraints:
    """Limits on ``|alpha|`` and ``|q|`` (deviations from trim) named by a scenario."""

    alpha_deg: float = 5.0  # |alpha| limit, deg
    q_deg_s: float = 20.0  # |q| limit, deg/s

    def __post_init__(self) -> None:
        for name in ("alpha_deg", "q_deg_s"):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not ok or not math.isfinite(value) or value <= 0:
                raise ValueError(f"Constraints.{name} must be a finite number > 0, got {value!r}")

    @property
    def alpha(self) -> float:
        """The alpha limit, rad."""
        return math.radians(self.alpha_deg)

    @property
    def q(self) -> float:
        """The q limit, rad/s."""
        return math.radians(self.q_deg_s)
