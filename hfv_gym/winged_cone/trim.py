"""Trim of the winged cone: the throttle, angle of attack and elevator of steady flight.

At a flight condition ``(V, h, gamma)`` with ``q = 0`` the trim solves ``V_dot = gamma_dot =
q_dot = 0`` (eqs 20, 21, 24) for ``(alpha, beta, delta_e)`` with ``scipy.optimize.root``; a trim
exists when the solver converges with the throttle and the elevator in range.

Named conditions (:data:`CONDITIONS`):

- ``wc-m15``: V = 15060 ft/s, h = 110000 ft, gamma = 0, the Mach 15 cruise of Wang and Stengel
  (published trim about alpha 0.0315 rad, beta 0.183, delta_e -0.0066 rad).
- ``table2``: the morphing paper's Table 2, Mach 7 and rho = 1.312 kg/m^3. That density is above
  A7's sea-level 0.00238 slug/ft^3 (1.2266 kg/m^3): the exponential atmosphere puts it at
  h = -1618 ft, below sea level, where q_bar is 22 times the cruise's (:func:`table2_condition`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from hfv_gym.winged_cone.aero import altitude_of_density, density, speed_of_sound
from hfv_gym.winged_cone.dynamics import vehicle_rates
from hfv_gym.winged_cone.units import AREA, SLUG_PER_FT3

#: What "in range" means for a trim: the throttle (fuel equivalence ratio) within [0, 2], where
#: A10 has data, and the absolute elevator deflection within the +-10 deg position limit of
#: every named actuator of :mod:`hfv_gym.actuator`.
THROTTLE_RANGE = (0.0, 2.0)
ELEVATOR_RANGE = math.radians(10.0)  # rad
#: The largest |rate| (ft/s^2, rad/s, rad/s^2) a converged trim may leave.
TOLERANCE = 1e-10


@dataclass(frozen=True)
class FlightCondition:
    """A steady flight condition (imperial, as published)."""

    name: str
    V: float  # airspeed, ft/s
    h: float  # altitude, ft
    gamma: float = 0.0  # flight-path angle, rad


@dataclass(frozen=True)
class Trim:
    """A trimmed flight: the condition and the controls that hold it, ``q = 0``."""

    condition: FlightCondition
    alpha: float  # angle of attack, rad
    beta: float  # throttle setting
    delta_e: float  # elevator deflection, rad
    elevator_lift: bool  # the optional elevator lift term was on
    residual: float  # max |V_dot|, |gamma_dot|, |q_dot| left by the solver

    @property
    def V(self) -> float:
        return self.condition.V

    @property
    def h(self) -> float:
        return self.condition.h

    @property
    def gamma(self) -> float:
        return self.condition.gamma

    @property
    def theta(self) -> float:
        """Pitch angle ``gamma + alpha``, rad."""
        return self.condition.gamma + self.alpha

    @property
    def mach(self) -> float:
        return self.V / speed_of_sound(self.h)

    @property
    def density(self) -> float:
        """slug/ft^3."""
        return density(self.h)

    @property
    def dynamic_pressure(self) -> float:
        """lbf/ft^2."""
        return 0.5 * self.density * self.V**2

    @property
    def thrust(self) -> float:
        """lbf."""
        from hfv_gym.winged_cone.aero import thrust_coefficient

        return self.dynamic_pressure * AREA * thrust_coefficient(self.beta, self.mach)


def table2_condition() -> FlightCondition:
    """The paper's Table 2 (Mach 7, rho = 1.312 kg/m^3) in the winged cone's atmosphere: the
    altitude where A7 gives that density, and seven times A5's speed of sound there."""
    h = altitude_of_density(1.312 / SLUG_PER_FT3)
    return FlightCondition("table2", V=7.0 * speed_of_sound(h), h=h)


CONDITIONS: dict[str, FlightCondition] = {
    "wc-m15": FlightCondition("wc-m15", V=15060.0, h=110000.0),
    "table2": table2_condition(),
}

#: The published Mach 15 trim estimate (alpha, beta, delta_e), the solver's first guess.
PUBLISHED_M15 = (0.0315, 0.183, -0.0066)


def trim(condition: str | FlightCondition = "wc-m15", elevator_lift: bool = False,
         guess: tuple[float, float, float] = PUBLISHED_M15) -> Trim:  # fmt: skip
    """Solve the trim at ``condition`` (a name of :data:`CONDITIONS` or a FlightCondition).

    Raises ``ValueError`` naming the condition when the solver does not converge or the throttle
    or the elevator leaves its range (:data:`THROTTLE_RANGE`, :data:`ELEVATOR_RANGE`).
    """
    if isinstance(condition, str):
        if condition not in CONDITIONS:
            raise ValueError(f"unknown flight condition {condition!r}; valid: {sorted(CONDITIONS)}")
        condition = CONDITIONS[condition]
    if not isinstance(condition, FlightCondition):
        raise ValueError(f"condition must be a name or a FlightCondition, got {condition!r}")
    lift = 1.0 if elevator_lift else 0.0
    V, h, gamma = condition.V, condition.h, condition.gamma

    def rates(z):
        alpha, beta, delta_e = z
        V_dot, gamma_dot, _, _, q_dot = vehicle_rates(V, gamma, h, alpha, 0.0, beta, delta_e, 1.0,
                                                      1.0, lift, 0.0, 0.0, 0.0)  # fmt: skip
        return np.array([V_dot, gamma_dot, q_dot])

    solution = root(rates, np.array(guess, dtype=float), method="hybr", options={"xtol": 1e-14})
    alpha, beta, delta_e = (float(v) for v in solution.x)
    residual = float(np.max(np.abs(rates(solution.x))))
    where = f"flight condition {condition.name!r} (V = {V:.6g} ft/s, h = {h:.6g} ft)"
    if residual > TOLERANCE:  # the residual decides: "xtol too small" at 1e-17 is a trim
        raise ValueError(f"no trim found at {where}: {solution.message} (residual {residual:.3g})")
    if not THROTTLE_RANGE[0] <= beta <= THROTTLE_RANGE[1]:
        raise ValueError(f"no trim in range at {where}: throttle {beta:.4g} outside "
                         f"{THROTTLE_RANGE}")  # fmt: skip
    if abs(delta_e) > ELEVATOR_RANGE:
        raise ValueError(f"no trim in range at {where}: elevator {delta_e:.4g} rad beyond "
                         f"+-{ELEVATOR_RANGE:.4g}")  # fmt: skip
    return Trim(condition, alpha, beta, delta_e, bool(elevator_lift), residual)
