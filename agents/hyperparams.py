"""Hyperparameters in rl-zoo3's YAML format, keyed by environment id: read and turned into kwargs.

A file ``agents/zoo/<algo>.yml`` holds ``{ENV_ID: {...}}`` exactly as rl-zoo3's
``hyperparams/<algo>.yml`` does, so the same file drives ``hfv-train`` and
``python -m rl_zoo3.train --conf-file``. The keys that are not algorithm arguments (``n_envs``,
``n_timesteps``, ``policy``, ``normalize``, ``noise_type``, ``noise_std``) are split off here;
strings that rl-zoo3 evaluates (``policy_kwargs``, ``normalize``, ``lin_<x>`` schedules) are
evaluated the same way, with only ``dict`` and ``torch.nn`` in scope.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hfv_gym import ENV_ID

ZOO_DIR = Path(__file__).parent / "zoo"
#: Keys of a zoo entry that configure the run, not the algorithm's constructor.
RUN_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "noise_type", "noise_std")


@dataclass(frozen=True)
class Hyperparams:
    """One zoo entry, split into what the run needs and what the algorithm's constructor takes."""

    n_envs: int
    n_timesteps: int
    policy: str
    normalize: dict[str, Any] | None  # VecNormalize kwargs, None for no normalization
    algo_kwargs: dict[str, Any]
    source: str  # path of the YAML file
    raw: dict[str, Any]  # the entry as written, for metadata


def default_file(algo: str, residual: bool = False) -> Path:
    """``agents/zoo/<algo>.yml``, or ``<algo>_residual.yml`` for a residual agent if it exists."""
    if residual and (ZOO_DIR / f"{algo}_residual.yml").exists():
        return ZOO_DIR / f"{algo}_residual.yml"
    return ZOO_DIR / f"{algo}.yml"


def load_hyperparams(path: str | Path, env_id: str = ENV_ID) -> Hyperparams:
    """Read the entry for ``env_id`` from a zoo YAML file; ValueError naming what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"hyperparameter file {str(path)!r} does not exist")
    with open(path) as f:
        content = yaml.safe_load(f)
    if not isinstance(content, dict) or env_id not in content:
        keys = sorted(content) if isinstance(content, dict) else []
        raise ValueError(f"{str(path)!r} has no entry for {env_id!r}; its keys: {keys}")
    raw = dict(content[env_id])
    kwargs = {k: v for k, v in raw.items() if k not in RUN_KEYS}
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = _eval_policy_kwargs(kwargs["policy_kwargs"])
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str):
            kwargs[key] = _schedule(key, kwargs[key])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if "noise_type" in raw:
        kwargs["action_noise"] = _noise_spec(raw["noise_type"], raw.get("noise_std", 0.1))
    return Hyperparams(
        n_envs=int(raw.get("n_envs", 1)),
        n_timesteps=int(float(raw.get("n_timesteps", 1e6))),
        policy=str(raw.get("policy", "MlpPolicy")),
        normalize=_normalize_kwargs(raw.get("normalize", False)),
        algo_kwargs=kwargs,
        source=str(path),
        raw=raw,
    )


def make_action_noise(spec: tuple[str, float] | None, n_actions: int = 1):
    """The action-noise object of ``("normal", std)``; rl-zoo3's ``noise_type``/``noise_std``."""
    if spec is None:
        return None
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    kind, std = spec
    cls = NormalActionNoise if kind == "normal" else OrnsteinUhlenbeckActionNoise
    return cls(mean=np.zeros(n_actions), sigma=std * np.ones(n_actions))


def _noise_spec(kind: str, std: float) -> tuple[str, float]:
    if kind not in ("normal", "ornstein-uhlenbeck"):
        raise ValueError(f"noise_type must be 'normal' or 'ornstein-uhlenbeck', got {kind!r}")
    return (kind, float(std))


def _normalize_kwargs(value) -> dict[str, Any] | None:
    if isinstance(value, str):
        value = ast.literal_eval(value)
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if value is False or value is None:
        return None
    if isinstance(value, dict):
        return dict(value)
    raise ValueError(f"normalize must be a bool or a dict of VecNormalize arguments, got {value!r}")


def _eval_policy_kwargs(text: str) -> dict[str, Any]:
    import torch.nn as nn

    value = eval(text, {"__builtins__": {}}, {"dict": dict, "nn": nn})  # rl-zoo3 does the same
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must evaluate to a dict, got {text!r}")
    return value


def _schedule(key: str, text: str):
    """rl-zoo3's ``lin_<x>``: linear decay from ``x`` to 0 over training."""
    if not text.startswith("lin_"):
        raise ValueError(f"{key} {text!r}: only numbers and 'lin_<x>' schedules are understood")
    start = float(text[4:])

    def linear(progress_remaining: float) -> float:
        return progress_remaining * start

    return linear
