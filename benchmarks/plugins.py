"""Policies from outside this project: registered entry points and ``module:factory`` specs.

A package registers a policy under the entry-point group ``hfv_gym.policies``::

    [project.entry-points."hfv_gym.policies"]
    my-controller = "my_package.policy:make"

The entry is a factory ``design_model -> policy``: it gets the scenario's nominal
:class:`hfv_gym.DesignModel` (what a classical controller may know) and returns an object with
stable-baselines3's ``predict(observation, state, episode_start, deterministic)``. Once the package
is installed, ``hfv-bench run --policies my-controller`` and ``hfv-view --policies
my-controller`` find it by name. Code that is not installed runs as ``--policies
module:factory`` (``module`` importable, e.g. from ``PYTHONPATH``).

A registered name that is already a built-in policy's (a ``baselines`` controller or a shipped
agent), or that two installed distributions both register, is refused: the built-in keeps its
name, and the refusal names the plugin and its distribution. A factory that raises, or returns
something without ``predict``, is refused with a ValueError naming the plugin.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import re
import warnings
from collections.abc import Iterable
from dataclasses import dataclass

GROUP = "hfv_gym.policies"
_SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


@dataclass(frozen=True)
class Plugin:
    """Where a plugin policy comes from."""

    name: str  # the policy's name in tables (the entry point's name, or the spec itself)
    value: str  # "module:factory"
    distribution: str | None = None  # the installed distribution; None for a bare spec
    version: str | None = None  # its version

    def describe(self) -> str:
        where = f" of distribution {self.distribution} {self.version}" if self.distribution else ""
        return f"plugin {self.name!r} ({self.value!r}{where})"


def is_spec(name: str) -> bool:
    """Is ``name`` a ``module:factory`` spec (rather than a policy name)?"""
    return bool(_SPEC.match(name))


def registered(reserved: Iterable[str] = ()) -> tuple[dict[str, Plugin], list[str]]:
    """The plugins of the installed distributions by name, and the refusals (one sentence each):
    names in ``reserved`` (the built-in policies') and names registered more than once."""
    found: dict[str, list[Plugin]] = {}
    for ep in importlib.metadata.entry_points(group=GROUP):
        dist = getattr(ep, "dist", None)
        plugin = Plugin(ep.name, ep.value, dist.name if dist else None,
                        dist.version if dist else None)  # fmt: skip
        if plugin not in found.get(ep.name, []):  # one distribution seen twice on sys.path
            found.setdefault(ep.name, []).append(plugin)
    reserved = set(reserved)
    accepted, refused = {}, []
    for name, plugins in sorted(found.items()):
        if name in reserved:
            refused += [f"{p.describe()} refused: {name!r} is a built-in policy" for p in plugins]
        elif len(plugins) > 1:
            who = "; ".join(p.describe() for p in plugins)
            refused.append(f"plugin name {name!r} refused: registered more than once ({who})")
        else:
            accepted[name] = plugins[0]
    for note in refused:
        warnings.warn(note, stacklevel=2)
    return accepted, refused


def from_spec(spec: str) -> Plugin:
    """A ``module:factory`` spec as a plugin (ValueError for a malformed one)."""
    if not is_spec(spec):
        raise ValueError(f"policy spec {spec!r} is not of the form module:factory")
    return Plugin(spec, spec)


def load_factory(plugin: Plugin):
    """The plugin's factory, imported; ValueError naming the plugin if that fails."""
    module_name, _, attr = plugin.value.partition(":")
    try:
        obj = importlib.import_module(module_name)
    except Exception as err:  # noqa: BLE001 - any import failure is the plugin's
        hint = " (is its folder on PYTHONPATH?)" if isinstance(err, ModuleNotFoundError) else ""
        raise ValueError(
            f"{plugin.describe()}: cannot import {module_name!r}{hint}: {type(err).__name__}: {err}"
        ) from err
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{plugin.describe()}: {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"{plugin.describe()}: {attr!r} is not callable: {obj!r}")
    return obj


def build(plugin: Plugin, design_model):
    """The plugin's policy for ``design_model``; ValueError naming the plugin if its factory
    raises or returns something without a callable ``predict``."""
    factory = load_factory(plugin)
    try:
        policy = factory(design_model)
    except Exception as err:  # noqa: BLE001 - whatever the factory raises, say whose it is
        raise ValueError(
            f"{plugin.describe()}: its factory raised {type(err).__name__}: {err}"
        ) from err
    if not callable(getattr(policy, "predict", None)):
        raise ValueError(
            f"{plugin.describe()}: its factory returned {type(policy).__name__} {policy!r:.80}, "
            "which has no predict(observation, state, episode_start, deterministic)"
        )
    return policy


def fingerprint(plugin: Plugin) -> str:
    """sha256 of the plugin module's source (and its distribution's version): part of a unit's
    definition, so editing a plugin recomputes its results instead of resuming stale ones."""
    h = hashlib.sha256(f"{plugin.value} {plugin.distribution} {plugin.version}".encode())
    try:
        spec = importlib.util.find_spec(plugin.value.partition(":")[0])
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin and spec.has_location:
        with open(spec.origin, "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]
