"""The stable-baselines3 class behind each algorithm name of :data:`agents.config.ALGOS`."""

from __future__ import annotations

from agents.config import ALGOS


def algo_class(algo: str):
    """The class that trains and loads ``algo``; ValueError naming an unknown one.

    Imported on demand: loading this module does not load torch.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid algos: {list(ALGOS)}")
    if algo == "ppo_lstm":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]
