"""The package's imports follow the pipeline and form no cycle.

Every import of ``lct_opt`` is read from the source with :mod:`ast`, the ones inside
functions included (a lazy import is still a dependency). Reference for the order: the
README's Layout section ("Imports follow the pipeline (io, parallel, model, ...)").
"""

from __future__ import annotations

import ast
from pathlib import Path

import lct_opt

LAYERS = (
    "io",
    "parallel",
    "model",
    "controllers",
    "synth",
    "loop",
    "analysis",
    "tuning",
    "studies",
    "report",
    "cli",
)
"""Subpackages from the bottom up: each may import its own layer and the ones below."""

ROOT = Path(lct_opt.__file__).parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """The lct_opt modules ``path`` imports (``from a.b import c`` counts a.b.c when that is
    a module, else a.b)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names if a.name.startswith("lct_opt")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if not node.module.startswith("lct_opt"):
                continue
            for a in node.names:
                full = f"{node.module}.{a.name}"
                names.add(full if full in MODULES else node.module)
    return {n for n in names if n in MODULES}


MODULES = {_module_name(p): p for p in ROOT.rglob("*.py")}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def test_no_subpackage_imports_a_layer_above_it():
    upward = []
    for mod, path in MODULES.items():
        me = _layer(mod)
        if me is None:
            continue
        for dep in _imports(path):
            them = _layer(dep)
            if them is not None and LAYERS.index(them) > LAYERS.index(me):
                upward.append(f"{mod} -> {dep}")
    assert upward == []


def test_modules_form_no_import_cycle():
    graph = {m: _imports(p) - {m} for m, p in MODULES.items()}
    # a package's __init__ re-exporting its modules is not a dependency of those modules on it
    for m in graph:
        graph[m] = {d for d in graph[m] if not m.startswith(d + ".")}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d) :] + [d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert cycles == []
    assert len(MODULES) > 150  # the whole package was read
