"""Policies by name: classical controllers, shipped agents, plugins (:mod:`benchmarks.plugins`).

A name is, in this order: a ``baselines`` controller, a plugin registered under the entry-point
group ``hfv_gym.policies``, a ``module:factory`` spec, a shipped agent or a saved agent's folder.
"""

from __future__ import annotations

import importlib
import os

from benchmarks import plugins
from hfv_gym import DesignModel

REFERENCE_POLICY = "repaired-hybrid-ndi"


def classical_names() -> list[str]:
    """Names of the classical controllers (``baselines.CONTROLLERS``), in registry order, then
    those with shipped tuned gains as ``<name>@tuned`` (``baselines.tuned_names()``)."""
    baselines = importlib.import_module("baselines")
    registry = getattr(baselines, "CONTROLLERS", None)
    if registry is None:
        return []
    return list(registry) + list(getattr(baselines, "tuned_names", list)())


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


def plugin_table() -> tuple[dict[str, plugins.Plugin], list[str]]:
    """The registered plugins whose names are free, and the refusals (built-in names win)."""
    return plugins.registered(reserved=classical_names() + agent_names())


def plugin_names() -> list[str]:
    return list(plugin_table()[0])


def valid_names() -> list[str]:
    return classical_names() + plugin_names() + agent_names()


def check_names(names) -> list[str]:
    """Return ``names`` as a list or raise ValueError naming the unknown ones and the valid ones."""
    names = list(names)
    valid = set(valid_names())
    bad = [n for n in names if n not in valid and not os.path.exists(n) and not plugins.is_spec(n)]
    if bad:
        refused = plugin_table()[1]
        note = f"; refused plugins: {refused}" if refused else ""
        raise ValueError(
            f"unknown policy {', '.join(map(repr, bad))}; valid policies: {valid_names()} "
            f"or module:factory{note}"
        )
    return names


def plugin_of(name: str) -> plugins.Plugin | None:
    """The plugin a policy name stands for (registered or a spec), None for a built-in."""
    if name in classical_names():
        return None
    registered = plugin_table()[0]
    if name in registered:
        return registered[name]
    if plugins.is_spec(name) and not os.path.exists(name):
        return plugins.from_spec(name)
    return None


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
    return observation_version(name) >= scenario.min_observation_version


def make_policy(name: str, design_model: DesignModel):
    """The policy called ``name`` (controller name, plugin, agent name, or a saved agent's path)."""
    if name in classical_names():
        return importlib.import_module("baselines").make_controller(name, design_model)
    plugin = plugin_of(name)
    if plugin is not None:
        return plugins.build(plugin, design_model)
    agents = _agents_module()
    if agents is not None and hasattr(agents, "load_agent"):
        if name in agent_names() or os.path.exists(name):
            return agents.load_agent(name)
    raise ValueError(f"unknown policy {name!r}; valid policies: {valid_names()}")
