"""The elevator actuator: a second-order servo with rate and position limits.

A real elevator does not move instantly. Its servo is modelled, as flight-control studies
usually do, as a second-order system of natural frequency ``omega_n`` and damping ``zeta`` whose
rate is limited. The rate limit sits on the servo's inner (rate) loop::

    delta_ddot = 2 zeta omega_n (sat_R(g (delta_c - delta)) - delta_dot),   g = omega_n / (2 zeta)

Unsaturated this is ``delta_ddot = omega_n^2 (delta_c - delta) - 2 zeta omega_n delta_dot``,
the linear second-order servo; saturated, ``delta_dot`` relaxes towards ``+-R`` with time
constant ``1 / (2 zeta omega_n)`` and never exceeds it, since it is a first-order lag of a signal
bounded by ``R``. The command is clipped to the position limit ``L`` and the deflection stops
there (an inelastic stop: its rate is set to zero when it would leave ``[-L, L]``).

Between its limits the model is linear in each of its two modes (unsaturated: input
``delta_c``; saturated: input ``+-R``), so :mod:`hfv_gym.step` advances the plant and the
actuator together by the exact exponential of the mode's linear system (``docs/model.md``,
section "The actuator and the sensors").

``Actuator(natural_frequency=None)`` is the ideal elevator of the paper: the deflection is the
clipped command, held over the step, moving at most ``rate_limit`` times ``dt`` per step if a
rate limit is set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hfv_gym.checks import positive_number

DEG = math.pi / 180.0


@dataclass(frozen=True)
class Actuator:
    """The elevator servo (limits in degrees, as flight-control data sheets give them)."""

    natural_frequency: float | None  # omega_n, rad/s; None: ideal (instant)
    damping: float = 0.7  # zeta
    rate_limit_deg: float | None = None  # deg/s; None: no rate limit
    position_limit_deg: float = 10.0  # deg

    def __post_init__(self) -> None:
        if self.natural_frequency is not None:
            positive_number("Actuator.natural_frequency", self.natural_frequency)
        positive_number("Actuator.damping", self.damping)
        if self.rate_limit_deg is not None:
            positive_number("Actuator.rate_limit_deg", self.rate_limit_deg)
        positive_number("Actuator.position_limit_deg", self.position_limit_deg)
        if self.natural_frequency is not None and self.rate_limit_deg is None:
            raise ValueError(
                "a second-order Actuator needs a rate_limit_deg (real servos have one); "
                f"got natural_frequency={self.natural_frequency} with rate_limit_deg=None"
            )

    @property
    def ideal(self) -> bool:
        """True for the instant elevator (no servo dynamics)."""
        return self.natural_frequency is None

    @property
    def rate_limit(self) -> float | None:
        """rad/s, or None."""
        return None if self.rate_limit_deg is None else self.rate_limit_deg * DEG

    @property
    def position_limit(self) -> float:
        """rad."""
        return self.position_limit_deg * DEG

    @property
    def rate_gain(self) -> float:
        """``g = omega_n / (2 zeta)``: the rate command per radian of deflection error."""
        return self.natural_frequency / (2.0 * self.damping)

    def linear_model(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the unsaturated servo, state ``[delta, delta_dot]``, input ``delta_c``."""
        if self.ideal:
            raise ValueError("the ideal actuator has no dynamics (natural_frequency=None)")
        w, z = self.natural_frequency, self.damping
        return np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]]), np.array([[0.0], [w * w]])


#: The named actuators. "ideal" is the paper's instant elevator; "fast" and "realistic" are
#: servos of the class hypersonic-vehicle studies assume (bandwidth 30-60 rad/s, 60-120 deg/s).
ACTUATORS: dict[str, Actuator] = {
    "ideal": Actuator(natural_frequency=None),
    "fast": Actuator(natural_frequency=60.0, damping=0.7, rate_limit_deg=120.0),
    "realistic": Actuator(natural_frequency=30.0, damping=0.7, rate_limit_deg=60.0),
}

#: The longest measurement delay an environment keeps a history for, in steps.
MAX_SENSOR_DELAY = 8


def get_actuator(actuator: str | Actuator) -> Actuator:
    """An :class:`Actuator` by preset name (or one passed through)."""
    if isinstance(actuator, Actuator):
        return actuator
    if not isinstance(actuator, str) or actuator not in ACTUATORS:
        raise ValueError(
            f"unknown actuator {actuator!r}; valid: {sorted(ACTUATORS)} or a hfv_gym.Actuator"
        )
    return ACTUATORS[actuator]


def validate_delay(name: str, value) -> int:
    """A measurement delay in whole steps: an integer in ``[0, MAX_SENSOR_DELAY]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(
            f"{name} must be an integer in [0, {MAX_SENSOR_DELAY}], got "
            f"{type(value).__name__} {value!r}"
        )
    if not 0 <= int(value) <= MAX_SENSOR_DELAY:
        raise ValueError(f"{name} must be an integer in [0, {MAX_SENSOR_DELAY}], got {value!r}")
    return int(value)
