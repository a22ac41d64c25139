"""Policy lookup: a classical controller by name, or a saved agent by name or path.

``make_policy(name, design_model)`` returns an object with stable-baselines3's ``predict``:

- a name from ``baselines.CONTROLLERS`` builds that controller on the design model;
- a name from ``agents.list_agents()`` or a path to a saved agent loads it with
  ``agents.load_agent``, which checks that the agent was made for this observation space and
  raises ``ValueError`` saying so otherwise (the message is passed on unchanged).

``agents`` is imported lazily: without it (or with none shipped) there are simply no agents.
A stable-baselines3 model object needs no lookup: pass it to :func:`benchmarks.rollout.rollout`.
"""

from __future__ import annotations

import importlib
import os

from hfv_gym import DesignModel

REFERENCE_POLICY = "repaired-hybrid-ndi"


def classical_names() -> list[str]:
    """Names of the classical controllers (``baselines.CONTROLLERS``), in registry order."""
    baselines = importlib.import_module("baselines")
    registry = getattr(baselines, "CONTROLLERS", None)
    if registry is None:
        return []
    return list(registry)


def _agents_module():
    try:
        return importlib.import_module("agents")
    except ImportError:
        return None


def agent_names() -> list[str]:
    """Names of the shipped agents (``agents.list_agents()``); empty if there are none."""
    agents = _agents_module()
    lister = getattr(agents, "list_agents", None)
    if lister is None:
        return []
    return [str(a) for a in lister()]


def valid_names() -> list[str]:
    return classical_names() + agent_names()


def check_names(names) -> list[str]:
    """Return ``names`` as a list or raise ValueError naming the unknown ones and the valid ones."""
    names = list(names)
    valid = set(valid_names())
    bad = [n for n in names if n not in valid and not os.path.exists(n)]
    if bad:
        raise ValueError(
            f"unknown policy {', '.join(map(repr, bad))}; valid policies: {valid_names()}"
        )
    return names


def observation_version(name: str) -> int:
    """The environment version policy ``name`` observes: a classical controller reads HFV-v1's
    observation (it decodes by name), an agent the version it was trained on."""
    if name in classical_names():
        return 1
    agents = _agents_module()
    if agents is not None and (name in agent_names() or os.path.exists(name)):
        from agents.registry import agent_observation_version

        return agent_observation_version(name)
    return 1


def runs_on(name: str, scenario) -> bool:
    """Whether policy ``name`` can run on ``scenario``: an agent trained on HFV-v0 (no
    deflection sensor) does not run on a task with a servo or a measurement delay."""
    return observation_version(name) >= 1 or not (scenario.actuated or scenario.max_delay > 0)


def make_policy(name: str, design_model: DesignModel):
    """The policy called ``name`` (controller name, agent name, or a saved agent's path)."""
    if name in classical_names():
        return importlib.import_module("baselines").make_controller(name, design_model)
    agents = _agents_module()
    if agents is not None and hasattr(agents, "load_agent"):
        if name in agent_names() or os.path.exists(name):
            return agents.load_agent(name)
    raise ValueError(f"unknown policy {name!r}; valid policies: {valid_names()}")
