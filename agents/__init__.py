"""Learned controllers: stable-baselines3 agents trained on HFV-v1, shipped and loadable by name.

>>> import agents
>>> isinstance(agents.list_agents(), list)
True

``hfv-train --algo ppo --seed 0`` trains (see :mod:`agents.train`); ``agents.load_agent(name)``
returns a policy with stable-baselines3's ``predict`` that the benchmark runs like any controller.
torch is imported only when an agent is loaded or trained.
"""

from agents.config import ALGOS, TrainConfig
from agents.registry import TRAINED_DIR, list_agents, load_agent

__all__ = ["ALGOS", "TRAINED_DIR", "TrainConfig", "list_agents", "load_agent"]
