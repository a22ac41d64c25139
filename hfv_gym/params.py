"""Vehicle parameters of the longitudinal HFV model (paper Table 2, Remark 1, eqs 7-14).

Every quantity is a field of a frozen dataclass, with its unit in the comment. Presets are named
records; a variant is made with :func:`make_params` (or ``dataclasses.replace``), never by mutation.

The aerodynamic coefficients are an ASSUMPTION: the paper's Table 1 is missing. They are the NASA
winged-cone curve fits (as used by Wang and Stengel, 2000) at Mach 15 and alpha = 3.25 deg, with a
small hypothetical ``Cm_alphadot`` so that every term of eq 3 is live (``docs/model.md``,
section 2.3).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

#: Speed of sound used for the paper's "7 Ma" (m/s).
SPEED_OF_SOUND = 340.294


@dataclass(frozen=True)
class VehicleParams:
    """Physical and aerodynamic parameters of the rigid vehicle at one trim point.

    Static derivatives are per degree (eqs 7-10 multiply them by 57.3); rate derivatives are per
    ``q b / V`` as eqs 11-12 imply.
    """

    m: float = 9101.44  # vehicle mass, kg (Table 2)
    Iy0: float = 65073.8  # nominal pitch moment of inertia, kg m^2 (Table 2)
    S: float = 27.03  # reference wing area, m^2 (Table 2)
    dS_max: float = 3.21  # bound on the variable-structure area change, m^2 (eq 17)
    b: float = 9.144  # "span", used as the reference length of eqs 9-12, m (Table 2)
    P0: float = 15.1  # thrust-like term of eq 7, kg (eq 13)
    alpha0_deg: float = 3.25  # trim angle of attack, deg (Remark 1)
    g: float = 9.806  # gravitational acceleration, m/s^2 (eq 14)
    V: float = 7 * SPEED_OF_SOUND  # trim speed, m/s (Table 2: Mach 7)
    rho: float = 1.312  # air density, kg/m^3 (Table 2)
    l_xs: float = 0.0  # distance from the centre of gravity to the overload sensor, m (eq 78)
    # ASSUMED aerodynamic coefficients (Table 1 is missing from the paper).
    Cz_alpha: float = 0.010826  # lift-curve slope, 1/deg
    Cz_delta_e: float = 5.253e-4  # lift due to elevator, 1/deg
    Cm_alpha: float = 6.02e-5  # pitching moment slope, 1/deg (positive: statically unstable)
    Cm_delta_e: float = -5.096e-4  # elevator effectiveness, 1/deg
    Cm_alphadot: float = -0.02  # alpha-dot damping, per (alphadot b / V) (hypothetical)
    Cm_q: float = -0.1168  # pitch damping, per (q b / V)

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(
                    f"VehicleParams.{field.name} must be a real number, got "
                    f"{type(value).__name__} {value!r}"
                )
        for name in ("m", "Iy0", "S", "dS_max", "b", "V", "rho", "g"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"VehicleParams.{name} must be finite and > 0, got {value!r}")
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not math.isfinite(value):
                raise ValueError(f"VehicleParams.{field.name} must be finite, got {value!r}")
        if self.dS_max >= self.S:
            raise ValueError(f"dS_max ({self.dS_max}) must be smaller than S ({self.S})")


#: The paper contradicts itself on the flight condition; both readings are presets.
PRESETS: dict[str, VehicleParams] = {
    # Table 2, used by the paper's simulation section: Mach 7, rho = 1.312 kg/m^3.
    "table2": VehicleParams(),
    # Remark 1 and eq 14: V* = 5104.41 m/s, rho = rho0 g with rho0 = 0.1249 kgf s^2/m^4.
    "remark1": VehicleParams(V=5104.41, rho=0.1249 * 9.806),
    # The NASA winged cone (Wang and Stengel, 2000) linearised at its Mach 15 trim (V = 15060
    # ft/s, h = 110000 ft, gamma = 0), in SI: the coefficients of eqs 7-12 of the fits A8-A13
    # at the solved trim (alpha* = 0.031225 rad, beta* = 0.17619, delta_e* = -0.0069465 rad),
    # dS_max the paper's 3.21 / 27.03 of the area. Computed by
    # hfv_gym.winged_cone.linear_preset(trim("wc-m15")), which a test holds it to; the values
    # and their derivation are in docs/winged-cone.md.
    "wc-m15": VehicleParams(
        m=136817.84003630964, Iy0=9490725.638319802, S=334.72965312, dS_max=39.75146823955605,
        b=24.384, P0=200656.2093258528, alpha0_deg=1.7891885999664867, g=9.806665680000002,
        V=4590.2880000000005, rho=0.012536812976643358, l_xs=0.0,
        Cz_alpha=0.010826103717764195, Cz_delta_e=0.0, Cm_alpha=9.133671415015256e-05,
        Cm_delta_e=0.0005095986038394416, Cm_alphadot=0.0, Cm_q=-0.11303184640638113,
    ),  # fmt: skip
}

#: Presets that are the linearization of a winged-cone flight condition (a name of
#: ``hfv_gym.winged_cone.CONDITIONS``): a design model on one of them names its trim, on HFV-v1
#: as on ``hfv_gym/HFVWingedCone-v0``, so both plants' designs are one design.
PRESET_CONDITIONS = {"wc-m15": "wc-m15"}


def make_params(preset: str = "table2", **overrides: float) -> VehicleParams:
    """Return the named preset with any field overridden.

    >>> make_params("table2", Iy0=70000.0).Iy0
    70000.0
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown parameter preset {preset!r}; valid presets: {sorted(PRESETS)}")
    valid = {f.name for f in dataclasses.fields(VehicleParams)}
    unknown = sorted(set(overrides) - valid)
    if unknown:
        raise ValueError(f"unknown VehicleParams field(s) {unknown}; valid fields: {sorted(valid)}")
    return dataclasses.replace(PRESETS[preset], **overrides)
