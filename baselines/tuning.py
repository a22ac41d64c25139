"""What ``hfv-tune`` may change in each classical controller, and the tuned gains it shipped.

A controller's *as-designed* gains are its gains class's ``for_design(design)``
(:mod:`baselines.gains`). Its *tuned* gains are those with a few named knobs changed by
``hfv-tune`` (:mod:`benchmarks.tune`) on the training distribution. The knobs and their ranges
are defined here, once: the tuner searches them and :func:`tuned_gains` rebuilds the gains from a
shipped file with the same definition.

A knob is a gains field (or one entry of a tuple field, as the LQR's integral weight ``Q[3]``;
a knob on a tuple field without an entry sets every entry, as the observer's ``phi``). Where a
controller's gains hold several gains objects (the paper's four take
:class:`baselines.gains.PaperGains`: the NDI's, the adaptive laws' and the observer's), the knob
names the ``part`` that holds its field. A gain that follows another by a rule of
:mod:`baselines.gains` (a harmonic gain ``w_hvs = w / S``) is not a knob: :func:`with_knobs`
applies the rule. A knob's range is a factor ``1/spread .. spread`` around the as-designed value
on a log scale, or an absolute interval for ratios such as a setpoint weight or a damping. Tuned
gains are kept per *kind* of design model, ``"ideal"`` (the instant elevator, no delay) or
``"actuated"`` (a servo or a delay), as ``for_design`` keeps two default sets; a design model
takes the kind's file.

Shipped files live in ``baselines/tuned/<controller>_<kind>.json``; ``<controller>@tuned`` is the
policy name that uses them (:func:`baselines.make_controller`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

from baselines.gains import INDIGains, LQRGains, PaperGains, PIDGains, RepairGains, _actuated
from hfv_gym import DesignModel

TUNED_DIR = Path(__file__).resolve().parent / "tuned"
#: The suffix of a tuned controller's policy name.
TUNED_SUFFIX = "@tuned"
KINDS = ("ideal", "actuated")


@dataclass(frozen=True)
class Knob:
    """One tunable gain: ``field`` of the gains, or entry ``index`` of that tuple field (a tuple
    field without ``index``: every entry, which must be equal as designed). ``part``: the gains
    object of a composite gains (:class:`baselines.gains.PaperGains`) that holds ``field``.

    ``spread`` > 1: the range is ``as_designed / spread .. as_designed * spread``, searched on a
    log scale. Otherwise ``bounds`` is the absolute interval, searched on a linear scale.
    """

    name: str
    field: str
    index: int | None = None
    spread: float | None = 10.0
    bounds: tuple[float, float] | None = None
    part: str | None = None

    def holder(self, gains):
        """The gains object that holds ``field``: ``gains`` itself, or its ``part``."""
        return gains if self.part is None else getattr(gains, self.part)

    def value(self, gains) -> float:
        v = getattr(self.holder(gains), self.field)
        if self.index is not None:
            return float(v[self.index])
        if isinstance(v, tuple):
            if len(set(v)) != 1:
                raise ValueError(f"knob {self.name}: {self.field} has unequal entries {v!r}; "
                                 f"a knob without an index sets every entry")  # fmt: skip
            return float(v[0])
        return float(v)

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

# The paper's four (baselines.ndi) keep their structure: no theta integral, no new loop; only
# the gains of the parts each has. K's three entries (w_hvs follows by the harmonic rule; the
# theta entry cannot reach the elevator, B+'s third entry being 0, so it is as inert tuned as
# designed); the observer's phi, one value for the three channels as designed (k_hvs follows),
# within 1.7 of the design's phi dt = 1, below the Euler bound (phi + k_hvs dS_max) dt < 2 of
# baselines.observer at every point of the range; the adaptive rates R1 (the three entries
# together) and R2, R1_hvs and R2_hvs keeping their printed ratios to them (eq 48). The eq-49
# check of baselines.adaptive (a common Lyapunov P for the reference model) holds over the
# whole box of w (tests/test_tune_literal.py builds its corners).
_W = tuple(Knob(f"w_{c}", "w", index=i, part="ndi") for i, c in enumerate(("alpha", "q", "theta")))
_PHI = (Knob("phi", "phi", spread=1.7, part="observer"),)
_RATES = (Knob("R1", "R1", part="adaptation"), Knob("R2", "R2", part="adaptation"))

#: controller -> (its gains class, knobs on the instant elevator, knobs with a servo or a delay).
SPACES: dict[str, tuple[type, tuple[Knob, ...], tuple[Knob, ...]]] = {
    "lqr-integral": (LQRGains, _LQR, _LQR),
    "pid-cascade": (PIDGains, _PID, _PID),
    "indi": (INDIGains, _INDI, _INDI),
    "repaired-hybrid-ndi": (RepairGains, _REPAIR, _REPAIR_ACTUATED),
    "ndi-nominal": (PaperGains, _W, _W),
    "ndi-adaptive": (PaperGains, _W + _RATES, _W + _RATES),
    "ndi-smo": (PaperGains, _W + _PHI, _W + _PHI),
    "ndi-hybrid": (PaperGains, _W + _PHI + _RATES, _W + _PHI + _RATES),
}

#: Classical controllers with no tuning space, and why (no ``<name>@tuned`` twin).
UNTUNED: dict[str, str] = {
    "ndi-nonlinear": (
        "it runs on the winged cone only (baselines.NONLINEAR_ONLY), while hfv-tune tunes on the "
        "table2 plant's training scenarios train and train-actuated, the agents', where it cannot "
        "be built; the repair's tuned gains do not carry over (another vehicle, whose elevator "
        "has under 1 % of table2's authority)"
    ),
}


def tunable() -> list[str]:
    """Names of the controllers ``hfv-tune`` can tune: the textbook ones, INDI, the repair and
    the paper's literal four (their gains only, their structure kept).

    Not ``ndi-nonlinear`` (:data:`UNTUNED`): it needs a winged-cone design model and hfv-tune's
    training scenarios (``train``, ``train-actuated``) are the ``table2`` plant's, on which it
    cannot be built; tuning it on the winged cone would be another vehicle's objective, not the
    one the agents trained on ``train`` meet. So it has no ``@tuned`` twin.
    """
    return list(SPACES)


def design_kind(design: DesignModel) -> str:
    """``"actuated"`` where the design model has a servo or a measurement delay, else
    ``"ideal"``."""
    return "actuated" if _actuated(design) else "ideal"


def _space(controller: str):
    if controller in UNTUNED:
        raise ValueError(f"controller {controller!r} has no tuning space: {UNTUNED[controller]}")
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
    ValueError naming a missing or unknown one), the gains that follow a knob by a rule set by it
    (:func:`_follow`)."""
    ks = knobs(controller, design)
    names = [k.name for k in ks]
    unknown = sorted(set(values) - set(names))
    missing = [n for n in names if n not in values]
    if unknown or missing:
        raise ValueError(f"{controller}: knobs must be exactly {names}; "
                         f"unknown {unknown}, missing {missing}")  # fmt: skip
    base = as_designed(controller, design)
    changes: dict[str | None, dict[str, object]] = {}  # part (None: the gains) -> its changes
    for k in ks:
        v = float(values[k.name])
        if not math.isfinite(v):
            raise ValueError(f"{controller}: knob {k.name} must be finite, got {values[k.name]!r}")
        fields = changes.setdefault(k.part, {})
        current = getattr(k.holder(base), k.field)
        if k.index is not None:
            entries = list(fields.get(k.field, current))
            entries[k.index] = v
            fields[k.field] = tuple(entries)
        elif isinstance(current, tuple):
            fields[k.field] = (v,) * len(current)
        else:
            fields[k.field] = v
    top = changes.pop(None, {})
    for part, fields in changes.items():
        top[part] = dataclasses.replace(getattr(base, part), **fields)
    return _follow(dataclasses.replace(base, **top), base, design)


def _follow(gains, base, design: DesignModel):
    """The gains that follow a knob, set by their rules (:mod:`baselines.gains`): the harmonic
    gains ``omega_hvs = omega / S`` (the repair), ``w_hvs = w / S`` and ``k_hvs = phi / S``
    (the paper's NDI and observer); the adaptive rates at full morph keep their printed ratios
    ``R1_hvs / R1`` and ``R2_hvs / R2`` (eq 48). As designed each rule gives the designed
    value."""
    S = design.params.S
    if isinstance(gains, RepairGains):
        return dataclasses.replace(gains, omega_hvs=gains.omega / S)
    if isinstance(gains, PaperGains):
        ndi, obs, ada, ada0 = gains.ndi, gains.observer, gains.adaptation, base.adaptation
        return dataclasses.replace(
            gains,
            ndi=dataclasses.replace(ndi, w_hvs=tuple(w / S for w in ndi.w)),
            observer=dataclasses.replace(obs, k_hvs=tuple(p / S for p in obs.phi)),
            adaptation=dataclasses.replace(
                ada,
                R1_hvs=tuple(
                    r * h / r0 for r, h, r0 in zip(ada.R1, ada0.R1_hvs, ada0.R1, strict=True)
                ),  # fmt: skip
                R2_hvs=ada.R2 * ada0.R2_hvs / ada0.R2,
            ),
        )
    return gains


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
