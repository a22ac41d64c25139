"""The vectorized environments of training and evaluation, wrapped the same way.

Raw native batch (:class:`hfv_gym.sb3.HFVSB3VecEnv`) -> optional :class:`ResidualVecEnv` ->
``VecMonitor`` -> optional ``VecNormalize``. The evaluation copy resets every time to the same
seeds (:class:`FixedSeeds`), so successive evaluations during training see the same episodes.
"""

from __future__ import annotations

from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor, VecNormalize

from agents.residual import ResidualVecEnv, make_controller
from hfv_gym.plants import DEFAULT_PLANT
from hfv_gym.sb3 import HFVSB3VecEnv


class FixedSeeds(VecEnvWrapper):
    """Each ``reset`` seeds sub-environment ``i`` with ``seed + i``: the same episodes each time."""

    def __init__(self, venv: VecEnv, seed: int):
        super().__init__(venv)
        self.base_seed = int(seed)

    def reset(self):
        self.venv.seed(self.base_seed)
        return self.venv.reset()

    def step_wait(self):
        return self.venv.step_wait()


def make_env(
    n_envs: int,
    scenario: str,
    *,
    plant: str = DEFAULT_PLANT,
    residual: str | None = None,
    residual_scale: float = 0.2,
    normalize: dict | None = None,
    seed: int | None = None,
    eval_seeds: int | None = None,
    info_keys: tuple[str, ...] = (),
) -> VecEnv:
    """The wrapped VecEnv of ``plant`` (:mod:`hfv_gym.plants`); ``eval_seeds`` makes an
    evaluation copy (fixed seeds, frozen stats)."""
    venv: VecEnv = HFVSB3VecEnv(num_envs=n_envs, scenario=scenario, info_keys=info_keys,
                                plant=plant)  # fmt: skip
    if residual is not None:
        venv = ResidualVecEnv(venv, make_controller(residual, venv.design_model()), residual_scale)
    if eval_seeds is not None:
        venv = FixedSeeds(venv, eval_seeds)
    elif seed is not None:
        venv.seed(seed)
    venv = VecMonitor(venv)
    if normalize is not None:
        kwargs = dict(normalize)
        if eval_seeds is not None:
            kwargs.update(training=False, norm_reward=False)
        venv = VecNormalize(venv, **kwargs)
    return venv
