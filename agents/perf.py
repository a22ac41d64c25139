"""PPO training throughput on our vectorized environment against Pendulum-v1 (``hfv-bench perf``).

Both sides run the same PPO settings, the same number of environments (8, and 32) and threads,
in the same process, alternately: ours is :class:`hfv_gym.sb3.HFVSB3VecEnv` (the native batch);
the anchor is ``Pendulum-v1`` in stable-baselines3's ``DummyVecEnv``, the common way to batch a
Gymnasium environment. Each measurement is a short ``learn()`` after a warm-up ``learn()``
(which pays the first-call costs); the best of ``repeats`` rounds is kept for each side.
"""

from __future__ import annotations

import time

import numpy as np

from hfv_gym.perf_record import perf_record

N_ENVS = 8
#: The PPO settings of both sides: one rollout of 1024 steps per environment, 4 epochs.
PPO_SETTINGS = dict(
    n_steps=1024, batch_size=1024, n_epochs=4, policy_kwargs=dict(net_arch=[64, 64])
)


def _ppo_steps_per_second(make_venv, steps: int, warmup: int) -> float:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = make_venv()
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", verbose=0, **PPO_SETTINGS)
    model.learn(warmup)
    tic = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return (model.num_timesteps - warmup) / (time.perf_counter() - tic)


def ppo_throughput_figures(
    quick: bool = False, repeats: int | None = None, n_envs: tuple[int, ...] = (N_ENVS, 32)
) -> list[dict]:
    """PPO training steps per second, ours over Pendulum-v1 in DummyVecEnv, per number of envs.

    The first record is the headline figure at 8 environments; the one at 32 shows where the
    native batch's fixed cost per step is spread over more environments.
    """
    from stable_baselines3.common.env_util import make_vec_env

    from hfv_gym.sb3 import HFVSB3VecEnv

    steps = 8192 if quick else 8192 * 4
    repeats = repeats or (1 if quick else 3)
    records = []
    for n in n_envs:
        ours_make = lambda n=n: HFVSB3VecEnv(num_envs=n, scenario="train", info_keys=())  # noqa: E731
        anchor_make = lambda n=n: make_vec_env("Pendulum-v1", n_envs=n)  # noqa: E731
        ours, anchor = [], []
        for _ in range(repeats):
            ours.append(_ppo_steps_per_second(ours_make, steps, warmup=n * 1024))
            anchor.append(_ppo_steps_per_second(anchor_make, steps, warmup=n * 1024))
        records.append(
            perf_record(
                f"PPO training, {n} envs (HFVSB3VecEnv, train scenario)",
                "steps/s",
                np.max(ours),
                f"PPO on Pendulum-v1, {n} envs in DummyVecEnv",
                np.max(anchor),
                ">= 1.0",
            )
        )
    return records


if __name__ == "__main__":
    for r in ppo_throughput_figures(quick=True):
        print(r)
