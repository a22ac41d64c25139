"""A :class:`~hfv_gym.scenarios.Scenario` from a mapping or a YAML/JSON file.

The keys are the fields of :class:`Scenario`, in its units, converted by their declared types,
so a field added to the record is a key of the file with nothing to add here::

    name: steep-pitch            # required
    description: pitch-hybrid with a 2 s morph and more noise
    base: pitch-hybrid           # optional: a built-in scenario whose fields are the defaults
    duration: 10.0               # s
    morph_time: [1.5, 2.5]       # a range is [low, high] or one number; null: no morph
    sensor_noise: 1.0e-3
    random_commands: {n_steps: [1, 2], value_deg: [-3, 3]}
    constraints: {alpha_deg: 4.0, q_deg_s: 15.0}   # limits of the constraint metrics

Without ``base``, the fields ``Scenario`` requires (``name``, ``description``, ``tracked``) must be
given. An unknown key, a value of the wrong type or a value the scenario refuses raises a
ValueError naming the key and the value. YAML needs PyYAML (the ``bench`` extra).
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hfv_gym.constraints import Constraints
from hfv_gym.core import make_config, validate_draws
from hfv_gym.scenarios import SCENARIOS, RandomCommands, Range, Scenario

#: The key naming a built-in scenario to start from.
BASE_KEY = "base"


def load_scenario(path: str | Path) -> Scenario:
    """The scenario of the YAML (``.yaml``, ``.yml``) or JSON (anything else) file at ``path``;
    ValueError naming the file and what is wrong with it."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ValueError(f"scenario file {path}: cannot be read ({err.strerror})") from None
    try:
        data = _parse(text, path.suffix.lower() in (".yaml", ".yml"))
        return scenario_from_dict(data)
    except ValueError as err:
        raise ValueError(f"scenario file {path}: {err}") from None


def _parse(text: str, yaml_syntax: bool):
    if not yaml_syntax:
        try:
            return json.loads(text)
        except json.JSONDecodeError as err:
            raise ValueError(f"not valid JSON ({err})") from None
    try:
        import yaml
    except ImportError:
        raise ValueError("reading YAML needs PyYAML (pip install 'hfv-gym[bench]')") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f"not valid YAML ({err})") from None


def scenario_from_dict(data: Mapping) -> Scenario:
    """A :class:`Scenario` from ``data`` (keys as in the module docstring); ValueError naming
    an unknown key, a missing required one, or a value of the wrong type."""
    if not isinstance(data, Mapping):
        raise ValueError(f"a scenario must be a mapping of its fields, got {_short(data)}")
    data = dict(data)
    base = data.pop(BASE_KEY, None)
    if base is not None and (not isinstance(base, str) or base not in SCENARIOS):
        raise ValueError(
            f"{BASE_KEY!r} must name a built-in scenario, got {base!r}; valid: {sorted(SCENARIOS)}"
        )
    if "name" not in data:
        raise ValueError("missing field 'name': a scenario from a file names itself")
    fields = _record_fields(Scenario, data)
    if base is None:
        scenario = _build(Scenario, fields)
    else:
        try:
            scenario = dataclasses.replace(SCENARIOS[base], **fields)
        except ValueError as err:
            raise ValueError(f"scenario {data['name']!r}: {err}") from None
    if not scenario.name.strip():
        raise ValueError(f"field 'name' must not be blank, got {scenario.name!r}")
    # Tables and lookups know a scenario by its name: a built-in one's means that scenario.
    if scenario.name in SCENARIOS and scenario != SCENARIOS[scenario.name]:
        raise ValueError(
            f"name {scenario.name!r} is that of a built-in scenario, which this one differs "
            "from: give it a name of its own"
        )
    check_extremes(scenario)
    return scenario


def check_extremes(scenario: Scenario) -> None:
    """Draw the episodes at both ends of every range and refuse them as the environment would
    (:func:`hfv_gym.core.validate_draws`): a bad range fails here, not in the middle of a run."""
    U = np.array([np.zeros(scenario.n_uniforms), np.full(scenario.n_uniforms, 1.0 - 1e-12)])
    try:
        config = make_config(scenario)
        validate_draws(config, scenario.sample_batch(U, config.params))
    except ValueError as err:
        raise ValueError(f"scenario {scenario.name!r}, at the ends of its ranges: {err}") from None


def _record_fields(record: type, data: dict, where: str = "") -> dict:
    """The converted fields of ``record`` present in ``data``; ValueError on unknown keys."""
    hints = typing.get_type_hints(record)
    known = [f.name for f in dataclasses.fields(record)]
    unknown = [k for k in data if k not in known]
    if unknown:
        valid = known + ([BASE_KEY] if record is Scenario else [])
        raise ValueError(f"unknown field {f'{where}{unknown[0]}'!r}; valid fields: {valid}")
    return {k: _convert(f"{where}{k}", v, hints[k]) for k, v in data.items()}


def _build(record: type, fields: dict):
    required = [
        f.name
        for f in dataclasses.fields(record)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    missing = [name for name in required if name not in fields]
    if missing:
        hint = (
            f" (or {BASE_KEY!r}: a built-in scenario to start from)" if record is Scenario else ""
        )
        raise ValueError(f"missing field(s) {missing}{hint}")
    try:
        return record(**fields)
    except ValueError as err:
        name = fields.get("name")
        raise ValueError(f"scenario {name!r}: {err}" if name else str(err)) from None


def _convert(key: str, value, kind):
    """``value`` as the declared type ``kind`` of field ``key``."""
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        options = [k for k in typing.get_args(kind) if k is not type(None)]
        if value is None:
            return None
        (kind,) = options
    if kind is Range:
        return _range(key, value)
    if kind in (RandomCommands, Constraints):
        if not isinstance(value, Mapping):
            raise _wrong(key, value, f"a mapping of the {kind.__name__} fields")
        return _build(kind, _record_fields(kind, dict(value), f"{key}."))
    if kind is str:
        if not isinstance(value, str):
            raise _wrong(key, value, "a string")
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise _wrong(key, value, "true or false")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _wrong(key, value, "an integer")
        return value
    if kind is float:
        return _number(key, value)
    if kind is dict:
        if not isinstance(value, Mapping):
            raise _wrong(key, value, "a mapping")
        return dict(value)
    if typing.get_origin(kind) is tuple:
        return _tuple(key, value, typing.get_args(kind))
    raise TypeError(f"no conversion for field {key!r} of type {kind!r}")


def _tuple(key: str, value, items: tuple) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise _wrong(key, value, "a list")
    if len(items) == 2 and items[1] is Ellipsis:
        return tuple(_convert(f"{key}[{j}]", v, items[0]) for j, v in enumerate(value))
    if len(value) != len(items):
        raise _wrong(key, value, f"a list of {len(items)} entries")
    return tuple(_convert(f"{key}[{j}]", v, k) for j, (v, k) in enumerate(zip(value, items)))


def _number(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _wrong(key, value, "a number")
    if not math.isfinite(value):
        raise _wrong(key, value, "a finite number")
    return float(value)


def _range(key: str, value) -> Range:
    """A number (a constant) or ``[low, high]``."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise _wrong(key, value, "a number or [low, high]")
        low, high = (_number(f"{key}[{j}]", v) for j, v in enumerate(value))
        if not low <= high:
            raise _wrong(key, value, "[low, high] with low <= high")
        return Range(low, high)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _wrong(key, value, "a number or [low, high]")
    return Range.fixed(_number(key, value))


def _wrong(key: str, value, expected: str) -> ValueError:
    return ValueError(f"field {key!r} must be {expected}, got {_short(value)}")


def _short(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
