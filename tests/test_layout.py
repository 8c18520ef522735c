"""The folder layout is the import rule: each layer imports only the layers below it.

Every module of `opnav/` is read with `ast` (never imported). An import counts wherever it
stands, inside functions and under ``if TYPE_CHECKING:`` too (a type checker follows those),
so a cycle that only annotations close is a cycle. Module names given as strings (the
registry's list of built-ins, the table of kinds) are not imports.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "opnav"

#: the base of `core/`, below the framework: what geometry may import; it imports nothing else of opnav.
BASE = ("opnav.core.types", "opnav.core.errors", "opnav.core.compiled")

#: layer -> the opnav packages its modules may import (besides their own layer).
ALLOWED: dict[str, tuple[str, ...]] = {
    "opnav.geometry": BASE,
    "opnav.core": ("opnav.geometry",),
    "opnav.maps": ("opnav.core", "opnav.geometry"),
    "opnav.plugin": ("opnav.core",),
    "opnav.plugins": ("opnav.core", "opnav.plugin", "opnav.maps", "opnav.geometry"),
    "opnav.gym": ("opnav.core", "opnav.maps"),
    "opnav.testing": ("opnav.core", "opnav.plugin"),
    "opnav.experiments": ("opnav.core", "opnav.plugin", "opnav.plugins", "opnav.maps", "opnav.geometry", "opnav.gym"),
}

#: what no plugin, map or geometry module may import.
FACE = ("opnav.cli", "opnav.commands", "opnav.experiments")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _import_nodes(tree: ast.AST):
    """Every Import / ImportFrom node."""
    return (node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom)))


@cache
def imports_of(name: str) -> frozenset[str]:
    """The opnav modules `name` imports (a `from pkg import mod` names the module)."""
    path = modules()[name]
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    for node in _import_nodes(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_package else name.split(".")[:-1]
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules() else base for alias in node.names]
        found.update(_known(t) for t in targets if t.split(".")[0] == "opnav")
    found.discard(name)
    return frozenset(found)


def _known(target: str) -> str:
    """The longest prefix of `target` that is an opnav module."""
    parts = target.split(".")
    while parts and ".".join(parts) not in modules():
        parts.pop()
    return ".".join(parts)


def within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def layer_of(name: str) -> str | None:
    return next((layer for layer in ALLOWED if within(name, layer)), None)


def test_the_layout_reads_every_module() -> None:
    assert {"opnav.core.runner", "opnav.plugins.arena", "opnav.maps.scenario", "opnav.geometry.raycast"} <= set(
        modules()
    )
    assert "opnav.core.interfaces" in imports_of("opnav.core.runner")


@pytest.mark.parametrize("name", sorted(n for n in modules() if layer_of(n)))
def test_a_layer_imports_only_the_layers_below_it(name: str) -> None:
    layer = layer_of(name)
    allowed = (layer, *ALLOWED[layer])
    wrong = sorted(m for m in imports_of(name) if m != "opnav" and not any(within(m, a) for a in allowed))
    assert not wrong, f"{name} ({layer}) may import only {', '.join(allowed)}; it imports {', '.join(wrong)}"


@pytest.mark.parametrize("name", BASE)
def test_the_base_of_core_imports_only_itself(name: str) -> None:
    wrong = sorted(m for m in imports_of(name) if m not in BASE)
    assert not wrong, f"{name} is of the base geometry stands on; it imports {', '.join(wrong)}"


@pytest.mark.parametrize(
    "name", sorted(n for n in modules() if layer_of(n) in ("opnav.plugins", "opnav.maps", "opnav.geometry"))
)
def test_no_component_map_or_geometry_module_imports_the_face(name: str) -> None:
    wrong = sorted(m for m in imports_of(name) if any(within(m, f) for f in FACE))
    assert not wrong, f"{name} imports {', '.join(wrong)}"


def test_no_import_cycle() -> None:
    """Tarjan's strongly connected components over the import graph: every one is a single module."""
    graph = {name: sorted(imports_of(name)) for name in modules()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_checker_sees_a_cycle_and_a_forbidden_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The rules above can fail: a fake package with a cycle and a core module importing a plugin."""
    fake = tmp_path / "opnav"
    for rel, text in {
        "__init__.py": "",
        "core/__init__.py": "",
        "core/runner.py": "def f():\n    from opnav.plugins import arena\n",
        "plugins/__init__.py": "",
        "plugins/arena.py": "from opnav.core import runner\n",
        "maps/__init__.py": "",
        "maps/a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from opnav.plugins import arena\n",
        "maps/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from opnav.maps import c\n",
        "maps/c.py": "from opnav.maps import b\n",
    }.items():
        (fake / rel).parent.mkdir(parents=True, exist_ok=True)
        (fake / rel).write_text(text)
    monkeypatch.setattr(__import__(__name__, fromlist=["x"]), "PACKAGE", fake)
    modules.cache_clear()
    imports_of.cache_clear()
    try:
        assert imports_of("opnav.core.runner") == {"opnav.plugins.arena"}
        assert imports_of("opnav.maps.a") == {"opnav.plugins.arena"}  # TYPE_CHECKING counts
        with pytest.raises(AssertionError, match="may import only"):
            test_a_layer_imports_only_the_layers_below_it("opnav.core.runner")
        with pytest.raises(AssertionError, match=r"opnav.core.runner <-> opnav.plugins.arena"):
            test_no_import_cycle()
        with pytest.raises(AssertionError, match=r"opnav.maps.b <-> opnav.maps.c"):  # closed by annotations only
            test_no_import_cycle()
    finally:
        modules.cache_clear()
        imports_of.cache_clear()
