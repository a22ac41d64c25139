"""The NASA winged-cone hypersonic vehicle, nonlinear: its plant, trim, linearization and the
environment ``hfv_gym/HFVWingedCone-v0`` (``docs/winged-cone.md``)."""

from hfv_gym.winged_cone.linearization import linear_preset, pitch_jacobian
from hfv_gym.winged_cone.trim import CONDITIONS, FlightCondition, Trim, trim

__all__ = ["CONDITIONS", "FlightCondition", "Trim", "linear_preset", "pitch_jacobian", "trim"]
