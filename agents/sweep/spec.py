"""A sweep as data: which algos, seeds and hyperparameters, from YAML or the command line."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from agents.config import ALGOS, TrainConfig

SWEEP_FIELDS = ("algo", "seed", "timesteps", "scenario", "run_name")
SPEC_KEYS = ("algos", "seeds", "timesteps", "scenario", "config", "overrides", "grid")


def parse_seeds(text) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,3,7-8"``; an int or a list of ints is taken as is."""
    if isinstance(text, bool):
        raise ValueError(f"invalid seeds {text!r}")
    if isinstance(text, int):
        parts: list = [text]
    elif isinstance(text, (list, tuple)):
        parts = list(text)
    elif isinstance(text, str):
        parts = [p.strip() for p in text.split(",") if p.strip()]
    else:
        raise ValueError(f"invalid seeds {text!r}: use e.g. 0-4, 0,2,5 or a list of integers")
    seeds: list[int] = []
    for part in parts:
        if isinstance(part, int) and not isinstance(part, bool):
            seeds.append(part)
            continue
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", str(part))
        if not m:
            raise ValueError(f"invalid seeds {text!r}: {part!r} is not N or N-M")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise ValueError(f"invalid seeds {text!r}: range {part!r} is empty")
        seeds += range(lo, hi + 1)
    if not seeds or any(s < 0 for s in seeds):
        raise ValueError(f"invalid seeds {text!r}: need one or more integers >= 0")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"invalid seeds {text!r}: a seed appears twice")
    return tuple(seeds)


def parse_algos(text) -> tuple[str, ...]:
    algos = [a.strip() for a in text.split(",")] if isinstance(text, str) else list(text or [])
    algos = [a for a in algos if a]
    bad = [a for a in algos if a not in ALGOS]
    if bad or not algos:
        raise ValueError(f"invalid algos {text!r}; valid algos: {list(ALGOS)}")
    if len(set(algos)) != len(algos):
        raise ValueError(f"invalid algos {text!r}: an algo appears twice")
    return tuple(algos)


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep trains: every algo x seed x grid point, each a TrainConfig."""

    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    timesteps: int | None = None  # None: n_timesteps of each algo's hyperparameter file
    scenario: str = "train"
    config: dict = dataclasses.field(default_factory=dict)  # other TrainConfig fields
    overrides: dict = dataclasses.field(default_factory=dict)  # zoo key -> value, or algo -> {...}
    grid: dict = dataclasses.field(default_factory=dict)  # zoo key -> [values], or algo -> {...}

    def __post_init__(self) -> None:
        object.__setattr__(self, "algos", parse_algos(self.algos))
        object.__setattr__(self, "seeds", parse_seeds(self.seeds))
        if self.timesteps is not None:
            object.__setattr__(self, "timesteps", _as_int(self.timesteps, "timesteps"))
        fields = {f.name for f in dataclasses.fields(TrainConfig)} - set(SWEEP_FIELDS)
        bad = sorted(set(self.config) - fields)
        if bad:
            raise ValueError(
                f"unknown or sweep-owned config field(s) {bad}; valid: {sorted(fields)}"
            )
        # YAML 1.1 reads 3e-4 as a string (the zoo files write !!float 3e-4): make it a number.
        object.__setattr__(self, "overrides", _numbers(self.overrides))
        object.__setattr__(self, "grid", _numbers(self.grid))
        object.__setattr__(self, "config", _numbers(self.config))
        for algo in self.algos:  # the per-algo parts must be well formed
            per_algo(self.overrides, algo, "overrides")
            for key, values in per_algo(self.grid, algo, "grid").items():
                if not isinstance(values, list) or not values:
                    raise ValueError(
                        f"grid {key!r} must be a non-empty list of values, got {values!r}"
                    )

    @classmethod
    def from_yaml(cls, path: str | Path, **changes) -> SweepSpec:
        """The sweep of a YAML file (see the module docstring); ``changes`` replace its keys."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"sweep file {str(path)!r} does not exist")
        content = yaml.safe_load(path.read_text()) or {}
        if not isinstance(content, dict):
            raise ValueError(f"sweep file {str(path)!r} must hold a mapping, got {content!r}")
        bad = sorted(set(content) - set(SPEC_KEYS))
        if bad:
            raise ValueError(f"sweep file {str(path)!r}: unknown key(s) {bad}; valid: {SPEC_KEYS}")
        content.update({k: v for k, v in changes.items() if v is not None})
        for key in ("algos", "seeds"):
            if key not in content:
                raise ValueError(f"sweep file {str(path)!r} does not say {key!r}")
        return cls(**content)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _numbers(value):
    """``value`` with every string that spells a number (``"3e-4"``) turned into that float."""
    if isinstance(value, dict):
        return {k: _numbers(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_numbers(v) for v in value]
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        number = float(value)
        return int(number) if re.fullmatch(r"[+-]?\d+", value.strip()) else number
    return value


def _as_int(value, what: str) -> int:
    """``300000``, ``3e5``, ``"3e5"`` -> 300000; ValueError for anything not a whole number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if isinstance(value, bool) or not number.is_integer():
        raise ValueError(f"{what} must be a whole number, got {value!r}")
    return int(number)


def per_algo(table: dict, algo: str, what: str) -> dict:
    """The entries of ``table`` for ``algo``: its plain keys plus those nested under ``algo``."""
    if not isinstance(table, dict):
        raise ValueError(f"{what} must be a mapping, got {table!r}")
    out = {k: v for k, v in table.items() if k not in ALGOS}
    nested = table.get(algo, {})
    if not isinstance(nested, dict):
        raise ValueError(f"{what}[{algo!r}] must be a mapping, got {nested!r}")
    return {**out, **nested}
