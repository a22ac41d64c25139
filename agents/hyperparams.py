"""Hyperparameters in rl-zoo3's YAML format, keyed by environment id: read and turned into kwargs.

A file ``agents/zoo/<algo>.yml`` holds ``{ENV_ID: {...}}`` exactly as rl-zoo3's
``hyperparams/<algo>.yml`` does, so the same file drives ``hfv-train`` and
``python -m rl_zoo3.train --conf-file``. rl-zoo3 itself turns an entry into arguments
(``ExperimentManager._preprocess_hyperparams``: schedules such as ``lin_<x>``, ``train_freq``,
``normalize``, ``policy_kwargs`` strings) and builds the action noise, so both read a file the
same way. What this module adds: errors that name the file, and the split into what the run
needs (``n_envs``, ``n_timesteps``, ``policy``, ``normalize``, the noise) and what the algorithm's
constructor takes. rl-zoo3 features ``hfv-train`` does not use (wrappers, callbacks, frame
stacking) are refused rather than ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import yaml

from hfv_gym import ENV_ID

ZOO_DIR = Path(__file__).parent / "zoo"
#: Keys of a zoo entry that configure the run, not the algorithm's constructor.
RUN_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "noise_type", "noise_std")
#: Keys rl-zoo3 reads as schedules: a number, or "lin_<x>" (linear from x to 0 over training).
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf", "delta_std")
#: rl-zoo3 keys that hfv-train does not apply (its environments are built by agents.envs).
UNSUPPORTED_KEYS = (
    "env_wrapper", "vec_env_wrapper", "callback", "frame_stack", "env_kwargs", "monitor_kwargs"
)  # fmt: skip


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
    unused = sorted(set(raw) & set(UNSUPPORTED_KEYS))
    if unused:
        raise ValueError(f"{str(path)!r}: hfv-train does not support the rl-zoo3 key(s) {unused}")
    if "n_timesteps" not in raw:
        raise ValueError(f"{str(path)!r}: the entry for {env_id!r} does not say n_timesteps")
    for key in SCHEDULE_KEYS:  # rl-zoo3 would read any "<word>_<x>" as linear
        if isinstance(raw.get(key), str) and not raw[key].startswith("lin_"):
            raise ValueError(
                f"{str(path)!r}: {key} {raw[key]!r}: only numbers and 'lin_<x>' schedules exist"
            )
    noise = None
    if "noise_type" in raw:
        noise = _noise_spec(raw["noise_type"], raw.get("noise_std", 0.1))
    manager = _zoo_manager(env_id)
    entry = {k: v for k, v in raw.items() if k not in ("noise_type", "noise_std")}
    try:
        kwargs, *_wrappers_and_callbacks = manager._preprocess_hyperparams(entry)
    except ValueError as err:
        raise ValueError(f"{str(path)!r}: {err}") from err
    policy = kwargs.pop("policy", "MlpPolicy")
    if noise is not None:
        kwargs["action_noise"] = noise
    return Hyperparams(
        n_envs=int(manager.n_envs),
        n_timesteps=int(manager.n_timesteps),
        policy=policy,
        normalize=dict(manager.normalize_kwargs) if manager.normalize else None,
        algo_kwargs=kwargs,
        source=str(path),
        raw=raw,
    )


def make_action_noise(spec: tuple[str, float] | None, n_actions: int = 1):
    """rl-zoo3's action-noise object of ``(noise_type, noise_std)`` for ``n_actions`` actions."""
    if spec is None:
        return None
    from gymnasium import spaces

    kind, std = spec
    actions = SimpleNamespace(action_space=spaces.Box(-1.0, 1.0, shape=(n_actions,)))
    manager = _zoo_manager(ENV_ID)
    noise = {"noise_type": kind, "noise_std": std}
    return manager._preprocess_action_noise(noise, {}, actions)["action_noise"]


def _zoo_manager(env_id: str):
    """An rl-zoo3 experiment that only preprocesses hyperparameters (it trains nothing)."""
    import argparse

    from rl_zoo3.exp_manager import ExperimentManager

    return ExperimentManager(argparse.Namespace(), "ppo", env_id, log_folder="", verbose=0)


def _noise_spec(kind: str, std: float) -> tuple[str, float]:
    if kind not in ("normal", "ornstein-uhlenbeck"):
        raise ValueError(f"noise_type must be 'normal' or 'ornstein-uhlenbeck', got {kind!r}")
    return (kind, float(std))
