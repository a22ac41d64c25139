"""The winged-cone vehicle's published constants, in the imperial units of its sources, and the
factors that turn them into the SI units of the rest of the package.

Inside :mod:`hfv_gym.winged_cone` everything is imperial, as published (ft, slug, lbf, s, rad):
the fits of Wang and Stengel (2000, A5-A13) are in those units, and converting them would invite
the mixed-unit mistakes seen in public copies. Only the boundary speaks SI: the ``wc-m15``
preset of :mod:`hfv_gym.params`, ``info["dS"]`` and ``info["inertia"]``, the episode draws.

Sources: Marrison and Stengel, JGCD 21(1), 1998, Nomenclature (the vehicle and the Earth);
Wang and Stengel, JGCD 23(4), 2000 (eqs 20-29, A5-A13).
"""

from __future__ import annotations

# -- Earth (Marrison and Stengel, Nomenclature) ---------------------------------------------------
MU = 1.39e16  # gravitational constant of the Earth, ft^3/s^2
R_EARTH = 20_903_500.0  # radius of the Earth, ft
G0 = 32.1741  # standard gravity, ft/s^2 (used only to convert weights)

# -- the vehicle (Marrison and Stengel, Nomenclature) ---------------------------------------------
MASS = 9375.0  # slug
IYY = 7.0e6  # pitch moment of inertia, slug ft^2
AREA = 3603.0  # reference area S, ft^2
CHORD = 80.0  # mean aerodynamic chord c_bar, ft

#: The paper's (the variable-structure paper, Table 2) area change bound relative to its area,
#: 3.21 m^2 / 27.03 m^2, applied to the winged cone's area: dS_max = 0.11876 S = 427.9 ft^2.
DS_MAX_FRACTION = 3.21 / 27.03
DS_MAX = DS_MAX_FRACTION * AREA  # ft^2

# -- exact conversion factors to SI ---------------------------------------------------------------
FT = 0.3048  # m per ft
LBF = 4.4482216152605  # N per lbf
SLUG = LBF / FT  # kg per slug (1 lbf = 1 slug ft/s^2): 14.593903
FT2 = FT * FT  # m^2 per ft^2
SLUG_FT2 = SLUG * FT2  # kg m^2 per slug ft^2
SLUG_PER_FT3 = SLUG / FT**3  # kg/m^3 per slug/ft^3
