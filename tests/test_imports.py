"""The package's import graph: every module imports on its own, and no import circle exists.

The graph counts every import of a hybridopt module, at module level or inside a function
(an import inside a function must not be a way around a circle); only imports under
``if TYPE_CHECKING:`` (types for annotations) are left out.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import hybridopt

PACKAGE = Path(hybridopt.__file__).parent
PROBLEMS = PACKAGE.parent / "problems"


def _modules() -> dict[str, Path]:
    mods = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = path
    for path in sorted(PROBLEMS.glob("*.py")):
        name = "hybridopt.problems" + ("" if path.stem == "__init__" else f".{path.stem}")
        mods[name] = path
    return mods


def _is_type_checking(node: ast.If) -> bool:
    return isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


def _imports(path: Path, module: str, known: set[str]) -> set[str]:
    """Return the hybridopt modules ``module`` imports (absolute or relative)."""
    tree = ast.parse(path.read_text())
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join(pkg + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    out = set()
    for name in found:
        # importing a.b.c runs a, a.b and a.b.c: each is an edge
        parts = name.split(".")
        for k in range(1, len(parts) + 1):
            cand = ".".join(parts[:k])
            if cand in known and cand != module:
                out.add(cand)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {m: _imports(p, m, known) for m, p in mods.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """Return one import circle as a list of modules, or None (packages excluded as nodes:
    a package's __init__ importing its own submodules is how a package exports, not a circle)."""
    packages = {m for m in graph if (PACKAGE.parent / m.replace(".", "/") / "__init__.py").exists()
                or m == "hybridopt.problems"}
    edges = {m: {d for d in ds if d not in packages} for m, ds in graph.items() if m not in packages}
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(edges.get(m, ())):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state:
                found = dfs(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(edges):
        if m not in state:
            found = dfs(m)
            if found:
                return found
    return None


@pytest.mark.unit
def test_the_graph_sees_imports():
    g = _graph()
    assert "hybridopt.solve.pipeline" in g["hybridopt.solve.problem"]
    assert "hybridopt.study.overrides" in g["hybridopt.cli"]  # a function-level import counts


@pytest.mark.unit
def test_no_import_circle():
    cycle = _cycle(_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


@pytest.mark.unit
def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}}) == ["a.x", "a.y", "a.z", "a.x"]


# a subprocess per module: too slow for the unit tier's budget, though it runs no Ipopt
@pytest.mark.solve
def test_every_module_imports_alone_in_a_fresh_interpreter():
    mods = [m for m in _modules() if m != "hybridopt.__main__"]
    procs = {m: subprocess.Popen([sys.executable, "-c", f"import {m}"], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for m in mods}
    failed = {}
    for m, p in procs.items():
        _, err = p.communicate(timeout=120)
        if p.returncode != 0:
            failed[m] = err.strip().splitlines()[-1] if err.strip() else f"exit {p.returncode}"
    assert not failed, failed
