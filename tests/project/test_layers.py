"""The package's layers: the import graph of smc_gym/ has no cycle (issue 18 item 4).

The graph is read statically (ast over every smc_gym/**/*.py, relative imports resolved): an edge
``a -> b`` for every ``import b`` / ``from b import x`` (``from p import m`` is an edge to the module
``p.m`` when m is one) in module ``a``, ``if TYPE_CHECKING:`` blocks left out (they never run).

Which imports count: all of them. An import at module level and one inside a function are the same
dependency; the function-level one only runs later, and it is how a cycle is usually hidden (both
cycles this test was written against, control/controller <-> control/family and policies <-> rl/,
ran through function-level imports; the module-level graph alone had none). The module-level graph is
checked on its own too, so that a failure says which kind it is.

Left out: edges into the root package ``smc_gym`` itself. Python imports the root before any of its
submodules, so every module depends on it anyway; the root is the facade (``smc_gym.make_policy``,
``smc_gym.TrainingWrapper``), which may reach down only from inside functions
(:func:`test_root_package_imports_no_submodule_at_module_level`).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from conftest import ROOT

PACKAGE = ROOT / "smc_gym"

#: known cycles, each with the reason why it is allowed (none today); the test fails when one is gone, so
#: an entry is removed with its fix.
KNOWN: set[frozenset[str]] = set()


def _modules() -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package __init__)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


def _type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(node: ast.AST, level: str):
    """(import node, "module" or "function") under ``node``, ``if TYPE_CHECKING:`` bodies left out."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _type_checking(child):
            for sub in child.orelse:
                yield from _imports(ast.Module(body=[sub], type_ignores=[]), level)
        elif isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child, level
        else:
            inner = isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            yield from _imports(child, "function" if inner else level)


def import_edges() -> list[tuple[str, str, str, int]]:
    """(importer, imported, "module" or "function", line) for every import of one smc_gym module by another."""
    mods = _modules()
    edges = []
    for name, (path, is_pkg) in mods.items():
        here = name.split(".") if is_pkg else name.split(".")[:-1]  # the package relative imports start from
        for node, level in _imports(ast.parse(path.read_text(encoding="utf-8"), str(path)), "module"):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = here[: len(here) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod for a in node.names]
            edges.extend((name, t, level, node.lineno) for t in targets if t in mods and t != name)
    return edges


def cycles(edges) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    graph: dict[str, set[str]] = {}
    for a, b, *_ in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out = []

    def strongconnect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    return out


def _report(comps, edges) -> str:
    lines = []
    for comp in comps:
        lines.append("cycle: " + ", ".join(sorted(comp)))
        lines += [f"  {a} -> {b} (line {n}, {lv} level)" for a, b, lv, n in sorted(set(edges)) if a in comp and b in comp]
    return "\n".join(lines)


@pytest.fixture(scope="module")
def edges():
    return [e for e in import_edges() if e[1] != "smc_gym"]


def test_the_graph_is_read():
    """The reader sees imports of every kind (absolute, relative, package-relative, in a function)."""
    found = {(a, b, lv) for a, b, lv, _ in import_edges()}
    assert ("smc_gym.control.controller", "smc_gym.config_io", "module") in found  # absolute, from ... import
    assert ("smc_gym.control.controller", "smc_gym.control.surfaces", "module") in found  # from .surfaces
    assert ("smc_gym.policies", "smc_gym.policies.agents", "function") in found  # from .agents import, in a function
    assert ("smc_gym.leaderboard.plan", "smc_gym.policies.agents", "function") in found  # from ..policies import agents
    assert ("smc_gym.envs", "smc_gym", "function") in found  # from .. import ENV_ID (an edge to the root)
    assert cycles([("a", "b", "", 0), ("b", "c", "", 0), ("c", "a", "", 0), ("c", "d", "", 0)]) == [{"a", "b", "c"}]


def test_no_import_cycle_at_module_level(edges):
    module_level = [e for e in edges if e[2] == "module"]
    comps = [c for c in cycles(module_level) if frozenset(c) not in KNOWN]
    assert not comps, _report(comps, module_level)


def test_no_import_cycle(edges):
    """Module-level and function-level imports together: a function-level import is a dependency too."""
    comps = cycles(edges)
    unknown = [c for c in comps if frozenset(c) not in KNOWN]
    assert not unknown, _report(unknown, edges)
    gone = KNOWN - {frozenset(c) for c in comps}
    assert not gone, f"known cycles no longer there (remove them from KNOWN): {[sorted(c) for c in gone]}"


def test_root_package_imports_no_submodule_at_module_level():
    """The root is imported before every submodule: a module-level import of one would run it first."""
    assert [e for e in import_edges() if e[0] == "smc_gym" and e[2] == "module"] == []


def _reaches(edges, start: str) -> set[str]:
    """Every module ``start`` imports, directly or through others (module- and function-level imports)."""
    graph: dict[str, set[str]] = {}
    for a, b, *_ in edges:
        graph.setdefault(a, set()).add(b)
    seen, todo = set(), [start]
    while todo:
        for b in graph.get(todo.pop(), ()):
            if b not in seen:
                seen.add(b)
                todo.append(b)
    return seen


def test_the_policies_package_is_a_bottom_layer(edges):
    """smc_gym.policies (the predict contract, the registry, the deployed agents) imports nothing of rl/
    (training and search), not even from inside a function; the deployed agents import no controller
    module at module level (a residual agent's base comes from the registry)."""
    mods = [m for m in _modules() if m == "smc_gym.policies" or m.startswith("smc_gym.policies.")]
    assert {"smc_gym.policies.base", "smc_gym.policies.agents", "smc_gym.policies.actor"} <= set(mods)
    for mod in mods:
        up = sorted(m for m in _reaches(edges, mod) if m == "smc_gym.rl" or m.startswith("smc_gym.rl."))
        assert not up, f"{mod} imports {up} (training code; the deployed agents need only numpy and safetensors)"
    module_level = [e for e in edges if e[2] == "module"]
    for mod in mods:
        down = sorted(m for m in _reaches(module_level, mod) if m.startswith("smc_gym.control"))
        assert not down, f"{mod} imports {down} at module level (the families build on the policies, not under them)"


_NO_TORCH = r"""
import sys
import gymnasium as gym
import numpy as np
import smc_gym.policies
from smc_gym.policies import make_policy, policy_names
env = gym.make("TwoLinkTracking-v0", scenario="light-arm")
obs, _ = env.reset(seed=0)
for name in ("sac", "ppo", "td3", "residual-sac"):
    action, state = make_policy(name, env).predict(obs, None, deterministic=True)
    assert action.shape == (2,) and np.all(np.isfinite(action)), (name, action)
names = policy_names()
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("torch", "stable_baselines3"))
training = sorted(m for m in sys.modules if m == "smc_gym.rl" or m.startswith("smc_gym.rl."))
print(repr((heavy[:5], training)))
"""


def test_deploying_an_agent_imports_neither_torch_nor_sb3():
    """In a fresh interpreter: importing smc_gym.policies and deploying every shipped agent through
    make_policy (and listing the policies) leaves torch, stable_baselines3 and smc_gym.rl unimported."""
    import ast as _ast
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _NO_TORCH], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONWARNINGS": "error::UserWarning"})
    heavy, training = _ast.literal_eval(out.stdout.strip().splitlines()[-1])
    assert heavy == [] and training == [], f"imported: {heavy} {training}"
