"""What ``hfv-tune`` may change in each classical controller, and the tuned gains it shipped.

A controller's *as-designed* gains are its gains class's ``for_design(design)``
(:mod:`baselines.gains`). Its *tuned* gains are those with a few named knobs changed by
``hfv-tune`` (:mod:`benchmarks.tune`) on the training distribution. The knobs and their ranges
are defined here, once: the tuner searches them and :func:`tuned_gains` rebuilds the gains from a
shipped file with the same definition.

A knob is a gains field (or one entry of a tuple field, as the LQR's integral weight ``Q[3]``).
Its range is a factor ``1/spread .. spread`` around the as-designed value on a log scale, or an
absolute interval for ratios such as a setpoint weight or a damping. Tuned gains are kept per
*kind* of design model, ``"ideal"`` (the instant elevator, no delay) or ``"actuated"`` (a servo or
a delay), as ``for_design`` keeps two default sets; a design model takes the kind's file.

Shipped files live in ``baselines/tuned/<controller>_<kind>.json``; ``<controller>@tuned`` is the
policy name that uses them (:func:`baselines.make_controller`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

from baselines.gains import INDIGains, LQRGains, PIDGains, RepairGains, _actuated
from hfv_gym import DesignModel

TUNED_DIR = Path(__file__).resolve().parent / "tuned"
#: The suffix of a tuned controller's policy name.
TUNED_SUFFIX = "@tuned"
KINDS = ("ideal", "actuated")


@dataclass(frozen=True)
class Knob:
    """One tunable gain: ``field`` of the gains, or entry ``index`` of that tuple field.

    ``spread`` > 1: the range is ``as_designed / spread .. as_designed * spread``, searched on a
    log scale. Otherwise ``bounds`` is the absolute interval, searched on a linear scale.
    """

    name: str
    field: str
    index: int | None = None
    spread: float | None = 10.0
    bounds: tuple[float, float] | None = None

    def value(self, gains) -> float:
        v = getattr(gains, self.field)
        return float(v[self.index] if self.index is not None else v)

    def interval(self, as_designed: float) -> tuple[float, float, bool]:
        """``(low, high, log)`` of the search around the as-designed value."""
        if self.bounds is not None:
            return float(self.bounds[0]), float(self.bounds[1]), False
        return as_designed / self.spread, as_designed * self.spread, True


def _ratio(name: str, field: str, low: float, high: float) -> Knob:
    return Knob(name, field, spread=None, bounds=(low, high))


_SETPOINT = _ratio("setpoint_weight", "setpoint_weight", 0.0, 1.0)
_CASCADE = (Knob("kp_theta", "kp_theta"), Knob("ki_theta", "ki_theta"), _SETPOINT,
            Knob("kp_q", "kp_q"))  # fmt: skip
_LQR = (Knob("R", "R", spread=100.0), Knob("integral_weight", "Q", index=3, spread=30.0),
        _SETPOINT)  # fmt: skip
_PID = (*_CASCADE, Knob("ki_q", "ki_q"))
_INDI = (*_CASCADE, Knob("filter_frequency", "filter_frequency", spread=3.0),
         _ratio("d3_feedforward", "d3_feedforward", 0.0, 1.5))  # fmt: skip
_REPAIR = (Knob("omega", "omega", spread=3.0), _ratio("zeta", "zeta", 0.5, 1.5))
# The repair's reference model exists on the actuated design only (baselines.repaired).
_REPAIR_ACTUATED = (*_REPAIR, Knob("reference_omega", "reference_omega", spread=3.0),
                    _ratio("reference_zeta", "reference_zeta", 0.5, 1.5))  # fmt: skip

#: controller -> (its gains class, knobs on the instant elevator, knobs with a servo or a delay).
SPACES: dict[str, tuple[type, tuple[Knob, ...], tuple[Knob, ...]]] = {
    "lqr-integral": (LQRGains, _LQR, _LQR),
    "pid-cascade": (PIDGains, _PID, _PID),
    "indi": (INDIGains, _INDI, _INDI),
    "repaired-hybrid-ndi": (RepairGains, _REPAIR, _REPAIR_ACTUATED),
}


def tunable() -> list[str]:
    """Names of the controllers ``hfv-tune`` can tune (the paper's literal four stay literal)."""
    return list(SPACES)


def design_kind(design: DesignModel) -> str:
    """``"actuated"`` where the design model has a servo or a measurement delay, else
    ``"ideal"``."""
    return "actuated" if _actuated(design) else "ideal"


def _space(controller: str):
    if controller not in SPACES:
        raise ValueError(f"controller {controller!r} has no tuning space; tunable: {tunable()}")
    return SPACES[controller]


def knobs(controller: str, design: DesignModel) -> tuple[Knob, ...]:
    _, ideal, actuated = _space(controller)
    return actuated if design_kind(design) == "actuated" else ideal


def as_designed(controller: str, design: DesignModel):
    """The controller's gains as designed on ``design`` (its gains class's ``for_design``)."""
    return _space(controller)[0].for_design(design)


def search_space(controller: str, design: DesignModel) -> dict[str, tuple[float, float, bool]]:
    """knob name -> ``(low, high, log)`` around the as-designed gains on ``design``."""
    base = as_designed(controller, design)
    return {k.name: k.interval(k.value(base)) for k in knobs(controller, design)}


def with_knobs(controller: str, design: DesignModel, values: dict[str, float]):
    """The as-designed gains with the knobs set to ``values`` (every knob, nothing else:
    ValueError naming a missing or unknown one). The repair's harmonic gain follows its
    ``omega`` by its rule ``omega / S``."""
    ks = knobs(controller, design)
    names = [k.name for k in ks]
    unknown = sorted(set(values) - set(names))
    missing = [n for n in names if n not in values]
    if unknown or missing:
        raise ValueError(f"{controller}: knobs must be exactly {names}; "
                         f"unknown {unknown}, missing {missing}")  # fmt: skip
    changes: dict[str, object] = {}
    base = as_designed(controller, design)
    for k in ks:
        v = float(values[k.name])
        if not math.isfinite(v):
            raise ValueError(f"{controller}: knob {k.name} must be finite, got {values[k.name]!r}")
        if k.index is None:
            changes[k.field] = v
        else:
            entries = list(changes.get(k.field, getattr(base, k.field)))
            entries[k.index] = v
            changes[k.field] = tuple(entries)
    if controller == "repaired-hybrid-ndi":
        changes["omega_hvs"] = changes["omega"] / design.params.S
    return dataclasses.replace(base, **changes)


def tuned_path(controller: str, kind: str) -> Path:
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return TUNED_DIR / f"{controller}_{kind}.json"


def read_tuned(path: Path) -> dict:
    """A shipped tuning record; ValueError naming the file if it is damaged or incomplete."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"tuned gains file {path} cannot be read: {err}") from err
    need = ("controller", "kind", "knobs", "provenance")
    if not isinstance(record, dict) or any(k not in record for k in need):
        raise ValueError(f"tuned gains file {path} is damaged: it must hold {list(need)}")
    if not isinstance(record["knobs"], dict):
        raise ValueError(f"tuned gains file {path} is damaged: 'knobs' must be a mapping")
    return record


def tuned_gains(controller: str, design: DesignModel):
    """The shipped tuned gains of ``controller`` for ``design``'s kind; ValueError naming the file
    if there is none, or it is damaged or belongs to another controller or kind."""
    kind = design_kind(design)
    path = tuned_path(controller, kind)
    if not path.exists():
        raise ValueError(f"{controller}{TUNED_SUFFIX}: no tuned gains for the {kind} design "
                         f"({path} does not exist; hfv-tune makes it)")  # fmt: skip
    record = read_tuned(path)
    if record["controller"] != controller or record["kind"] != kind:
        raise ValueError(f"tuned gains file {path} holds {record['controller']!r} "
                         f"({record['kind']}), not {controller!r} ({kind})")  # fmt: skip
    try:
        return with_knobs(controller, design, record["knobs"])
    except (TypeError, ValueError) as err:
        raise ValueError(f"tuned gains file {path}: {err}") from err


def tuned_names() -> list[str]:
    """Policy names ``<controller>@tuned`` of the controllers with a shipped tuned file."""
    return [c + TUNED_SUFFIX for c in SPACES
            if any(tuned_path(c, k).exists() for k in KINDS)]  # fmt: skip
