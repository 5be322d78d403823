"""The import graph follows docs/architecture.md: no cycles, and no import from a higher layer.

The graph is read from the source with ``ast`` (every ``import`` statement, at module level or
inside a function, except those under ``if __name__ == "__main__":``, which run only when the
file is executed as a script). A new package must be given a layer in :data:`LAYERS` and in
docs/architecture.md.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("marine_cas_env", "baselines", "training")

LAYERS: dict[str, int] = {
    "marine_cas_env.atomic_io": 0,
    "marine_cas_env.core": 0,
    "marine_cas_env.tracking": 1,
    "marine_cas_env.guidance": 1,
    "marine_cas_env.rendering": 1,
    "marine_cas_env.cas": 2,
    "marine_cas_env.encounters": 3,
    "marine_cas_env.metrics": 3,
    "marine_cas_env.scenarios": 3,
    "marine_cas_env.env": 4,
    "marine_cas_env.marine_cas_v0": 4,
    "marine_cas_env.vector": 4,
    "marine_cas_env": 4,
    "baselines": 5,
    "training": 6,
    "marine_cas_env.figures": 6,
    "marine_cas_env.cli": 7,
}
"""Layer of each package or top-level module (docs/architecture.md): imports go down or sideways."""

KNOWN_CYCLES: tuple[frozenset[str], ...] = ()
"""Import cycles tolerated for now (none): each would be listed with the reason and its way out."""


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            mods[name] = path
    return mods


def _imported(module: str, path: Path, node: ast.Import | ast.ImportFrom, known: dict[str, Path]) -> list[str]:
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        base = node.module or ""
        if node.level:
            package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
            package = package[: len(package) - (node.level - 1)]
            base = ".".join([*package, base] if base else package)
        names = [base, *(f"{base}.{alias.name}" for alias in node.names)]
    return [n for n in names if n in known]


@functools.cache
def _graph() -> dict[str, frozenset[str]]:
    known = _modules()
    graph: dict[str, set[str]] = {m: set() for m in known}
    for module, path in known.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for top in tree.body:
            if isinstance(top, ast.If) and "__main__" in ast.unparse(top.test):
                continue
            for node in ast.walk(top):
                if isinstance(node, ast.Import | ast.ImportFrom):
                    for target in _imported(module, path, node, known):
                        if target != module and not module.startswith(target + "."):
                            graph[module].add(target)
    return {m: frozenset(t) for m, t in graph.items()}


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (parent packages of itself excluded)."""
    return {m: set(t) for m, t in _graph().items()}


def strongly_connected(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """Tarjan's algorithm: the components with more than one module (the import cycles)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layer_of(module: str) -> tuple[str, int]:
    """The most specific entry of :data:`LAYERS` that ``module`` belongs to."""
    best = max((k for k in LAYERS if module == k or module.startswith(k + ".")), key=len, default=None)
    if best is None:
        raise KeyError(module)
    return best, LAYERS[best]


def test_tarjan_finds_a_planted_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert strongly_connected(graph) == [frozenset({"a", "b", "c"})]
    assert strongly_connected({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    cycles = [c for c in strongly_connected(import_graph()) if c not in KNOWN_CYCLES]
    assert not cycles, "import cycles (move the shared code down a layer): " + "; ".join(
        " <-> ".join(sorted(c)) for c in cycles
    )


def test_known_cycles_still_exist():
    """A known cycle that is gone must leave the list, so the list cannot hide a new one."""
    present = set(strongly_connected(import_graph()))
    stale = [sorted(c) for c in KNOWN_CYCLES if c not in present]
    assert not stale, f"remove these from KNOWN_CYCLES (and docs/architecture.md): {stale}"


def test_every_module_has_a_layer():
    missing = []
    for module in import_graph():
        try:
            layer_of(module)
        except KeyError:
            missing.append(module)
    assert not missing, f"give these a layer in LAYERS and docs/architecture.md: {missing}"


def test_no_upward_imports():
    upward = []
    for module, targets in import_graph().items():
        own, level = layer_of(module)
        for target in targets:
            other, other_level = layer_of(target)
            if other_level > level:
                upward.append(f"{module} (layer {level}) imports {target} (layer {other_level})")
    assert not upward, "imports from a higher layer:\n" + "\n".join(sorted(upward))


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_are_scanned(package):
    assert any(m == package or m.startswith(package + ".") for m in import_graph())
