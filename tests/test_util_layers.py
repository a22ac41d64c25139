"""The packages' layers: one direction of imports, no cycle, utilities at the bottom."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("hfv_gym", "baselines", "agents", "benchmarks")
#: What each package may import of the others: the layers, bottom to top.
ALLOWED = {
    "hfv_gym": set(),
    "baselines": {"hfv_gym"},
    "agents": {"hfv_gym", "baselines"},
    "benchmarks": {"hfv_gym", "baselines", "agents"},
}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def imported(path: Path, name: str, known: dict) -> set[str]:
    """The project modules that the module at ``path`` imports anywhere (in functions too)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            for alias in node.names:  # "from agents import provenance" names a module
                module = f"{base}.{alias.name}"
                targets.append(module if module in known else base)
    found = set()
    for target in targets:
        while target and target not in known:  # "agents.sweep.cli.main" -> "agents.sweep.cli"
            target = target.rpartition(".")[0]
        if target and target != name:
            found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imported(path, name, known) for name, path in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every import cycle that a depth-first walk of ``graph`` meets."""
    state, stack, found = {}, [], []

    def visit(u):
        state[u] = "open"
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == "open":
                found.append(stack[stack.index(v) :] + [v])
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = "done"

    for u in sorted(graph):
        if u not in state:
            visit(u)
    return found


def test_no_module_imports_itself_through_others():
    assert cycles(import_graph()) == []


def test_the_cycle_check_can_fail():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_each_package_imports_only_the_layers_below_it():
    wrong = [
        f"{u} imports {v}"
        for u, targets in import_graph().items()
        for v in targets
        if v.split(".")[0] != u.split(".")[0] and v.split(".")[0] not in ALLOWED[u.split(".")[0]]
    ]
    assert wrong == []


def test_the_utilities_import_only_the_standard_library_and_each_other():
    graph = import_graph()
    util = {name for name in graph if name.startswith("hfv_gym.util")}
    assert {"hfv_gym.util.executors", "hfv_gym.util.ray_tasks", "hfv_gym.util.atomic"} <= util
    assert all(graph[name] <= util for name in util), {n: graph[n] - util for n in util}


@pytest.mark.parametrize(
    "module",
    ["hfv_gym", "hfv_gym.util.executors", "hfv_gym.util.process_pool",
     "hfv_gym.util.fresh_processes", "hfv_gym.util.ray_tasks", "agents", "benchmarks.runner",
     "agents.sweep.cli"],
)  # fmt: skip
def test_importing_a_layer_loads_no_heavy_optional_library(module):
    code = (
        f"import sys, {module}; "
        "print(sorted(m for m in ('ray', 'torch', 'filelock', 'rerun') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"
