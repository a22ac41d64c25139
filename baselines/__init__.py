"""Classical controllers of ``hfv_gym/HFV-v1`` as stable-baselines3-style policies.

Every controller implements ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)`` (:mod:`baselines.policy`) and is built from the
environment's nominal design model and its own gains (:mod:`baselines.gains`)::

    import gymnasium as gym, hfv_gym, baselines
    env = gym.make("hfv_gym/HFV-v1", scenario="pitch-hybrid")
    controller = baselines.make_controller("repaired-hybrid-ndi", env.unwrapped.design_model())
    obs, info = env.reset(seed=0)
    action, state = controller.predict(obs)

The paper's controllers (eqs 29-77, :mod:`baselines.ndi`): ``ndi-nominal``, ``ndi-adaptive``,
``ndi-smo``, ``ndi-hybrid``; none of them controls theta (``docs/model.md`` 4.1). A repair that
does, labelled so everywhere: ``repaired-hybrid-ndi`` (:mod:`baselines.repaired`). Textbook
baselines: ``lqr-integral`` (:mod:`baselines.lqr`) and ``pid-cascade`` (:mod:`baselines.pid`).
Flight control's own answer to actuator dynamics and model error: ``indi``, incremental NDI
(Sieberling, Chu and Mulder, JGCD 33(6), 2010; Smeur, Chu and de Croon, JGCD 39(3), 2016;
:mod:`baselines.indi`). The paper's idea on the plant it was meant for: ``ndi-nonlinear``
inverts the winged cone's nominal nonlinear pitch moment (:mod:`baselines.ndi_nonlinear`); it
needs a design model of the winged cone (:data:`NONLINEAR_ONLY`).

Where the design model has a servo or a measurement delay (the actuated tasks) the textbook
controllers, the repair and ``indi`` are designed for them (each module says how); the paper's
four stay literal. Without either, every controller is the one designed for the instant
elevator, unchanged.
"""

from __future__ import annotations

from baselines.indi import IncrementalNDI
from baselines.lqr import LQRIntegral
from baselines.ndi import AdaptiveNDI, HybridNDI, NominalNDI, SlidingModeNDI
from baselines.ndi_nonlinear import NonlinearNDI
from baselines.pid import CascadedPID
from baselines.policy import Controller
from baselines.repaired import RepairedHybridNDI
from baselines.tuning import TUNED_SUFFIX, tuned_gains, tuned_names
from hfv_gym import DesignModel

#: Registry: name -> controller class. Each class's ``label`` is its name, with "(repair)" for
#: the repaired controller.
CONTROLLERS: dict[str, type[Controller]] = {
    "ndi-nominal": NominalNDI,
    "ndi-adaptive": AdaptiveNDI,
    "ndi-smo": SlidingModeNDI,
    "ndi-hybrid": HybridNDI,
    "repaired-hybrid-ndi": RepairedHybridNDI,
    "lqr-integral": LQRIntegral,
    "pid-cascade": CascadedPID,
    "indi": IncrementalNDI,
    "ndi-nonlinear": NonlinearNDI,
}

#: Names of the controllers that need a winged-cone flight condition in their design model
#: (``hfv_gym/HFVWingedCone-v0``, or HFV-v1 with ``preset="wc-m15"``); on any other design model
#: ``make_controller`` raises ValueError naming its preset, so a benchmark skips them there.
NONLINEAR_ONLY: tuple[str, ...] = ("ndi-nonlinear",)


def make_controller(name: str, design_model: DesignModel, **gains) -> Controller:
    """Build the controller registered as ``name`` from a nominal design model.

    ``gains`` are passed to the class's constructor (e.g. ``gains=RepairGains(omega=30)``; the
    paper's four take ``gains=PaperGains(...)`` or their parts ``ndi=``, ``adaptation=``,
    ``observer=``);
    without them each class takes its gains' ``for_design(design_model)``, derived from the
    model's ``dt`` and area (:mod:`baselines.gains`).
    ``"<name>@tuned"`` builds it with the gains ``hfv-tune`` shipped for the design model's kind
    (:mod:`baselines.tuning`); its ``label`` is that name.
    Raises ``ValueError`` listing the valid names for an unknown name.
    """
    key = name.removesuffix(" (repair)")
    tuned = key.endswith(TUNED_SUFFIX)
    key = key.removesuffix(TUNED_SUFFIX)
    if key not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid names: {sorted(CONTROLLERS)} "
                         f"and {tuned_names()}")  # fmt: skip
    if not tuned:
        return CONTROLLERS[key](design_model, **gains)
    if gains:
        raise ValueError(f"{name}: the tuned gains come from its file; got gains {sorted(gains)}")
    controller = CONTROLLERS[key](design_model, gains=tuned_gains(key, design_model))
    controller.label = key + TUNED_SUFFIX
    return controller


__all__ = [
    "CONTROLLERS", "NONLINEAR_ONLY", "AdaptiveNDI", "CascadedPID", "Controller", "HybridNDI",
    "IncrementalNDI", "LQRIntegral", "NominalNDI", "NonlinearNDI", "RepairedHybridNDI",
    "SlidingModeNDI", "make_controller", "tuned_names",
]  # fmt: skip
