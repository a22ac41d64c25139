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
    those with shipped tuned gains as ``<name>@tuned`` (``baselines.tuned_names()``).
    ``ndi-nonlinear`` has no tuned twin: it runs on the winged cone only and hfv-tune tunes on
    the ``table2`` plant's training scenarios (``baselines.tuning.UNTUNED``)."""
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


def nonlinear_only() -> tuple[str, ...]:
    """Policies designed on the winged cone's nonlinear fits (``baselines.NONLINEAR_ONLY``):
    they have no model of another vehicle to run on."""
    return tuple(getattr(importlib.import_module("baselines"), "NONLINEAR_ONLY", ()))


def winged_cone_condition(scenario, plant: str = "linear") -> bool:
    """Whether a cell flies the winged cone's trim: the nonlinear plant, or its linearization
    (the ``wc-m15`` preset, :data:`benchmarks.suite.WINGED_CONE_PRESET`)."""
    from benchmarks.suite import WINGED_CONE_PRESET

    return plant == "winged-cone" or scenario.preset == WINGED_CONE_PRESET


def runs_on(name: str, scenario, plant: str = "linear") -> bool:
    """Whether policy ``name`` runs on ``scenario`` on ``plant``.

    - An agent trained on HFV-v0 (no deflection sensor) does not run on a task with a servo or
      a measurement delay (``Scenario.min_observation_version``).
    - The winged cone observes HFV-v1's layout only, so an HFV-v0 agent does not run on it; nor
      on its linearization (the ``wc-m15`` cells), so that every policy of the winged-cone
      group has both sides of the comparison. An HFV-v1 agent runs on both (the observation is
      the same entry for entry; it was trained on the ``table2`` vehicle, so it flies another
      vehicle there, as every controller built for ``table2`` would).
    - A policy of ``baselines.NONLINEAR_ONLY`` runs on the winged-cone cells only (either
      plant), not on the ``table2`` ones.
    """
    on_wc = winged_cone_condition(scenario, plant)
    if name in nonlinear_only():
        return on_wc
    needed = max(scenario.min_observation_version, 1 if on_wc else 0)
    return observation_version(name) >= needed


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
