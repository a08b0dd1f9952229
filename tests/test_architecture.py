"""The import structure ARCHITECTURE.md describes: no import cycle inside ``riemann/``, and
no room importing one it must not.

The imports are read from the source with :mod:`ast` (nothing is imported), so a test
fails on the line that breaks a rule, before that import would ever run.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "riemann"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _module_level(tree: ast.Module) -> Iterator[ast.Import | ast.ImportFrom]:
    """The imports that run when the module is imported: at its top level, in its ``try``
    and ``if`` blocks, except ``if TYPE_CHECKING:`` and ``if __name__ == "__main__":``."""
    stack = list(reversed(tree.body))
    while stack:
        node = stack.pop()
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        elif isinstance(node, ast.If):
            test = ast.unparse(node.test)
            if test != "TYPE_CHECKING" and not test.startswith("__name__"):
                stack += [*node.body, *node.orelse]
        elif isinstance(node, ast.Try):
            stack += [*node.body, *node.orelse, *node.finalbody]
            stack += [n for handler in node.handlers for n in handler.body]


def _everywhere(tree: ast.Module) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import of the module, those inside functions too."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node


def imported(name: str, module_level: bool = True) -> set[str]:
    """The modules of ``riemann`` that module ``name`` imports (``from a import b`` names
    ``a.b`` where ``b`` is a module, else ``a``)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    found = set()
    for node in (_module_level if module_level else _everywhere)(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
            continue
        base = node.module or ""
        if node.level:
            parts = package.split(".")
            base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
        for alias in node.names:
            full = f"{base}.{alias.name}"
            found.add(full if full in MODULES else base)
    return {m for m in found if m in MODULES and m != name}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as the path ``[a, b, ..., a]``, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_find_cycle_names_the_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(graph) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_inside_riemann():
    """Module-level imports only: a late import inside a function is how a module may
    reach a room that imports it; a cycle at module level fails depending on which module
    is imported first."""
    graph = {name: imported(name) for name in MODULES}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


# The command-line fronts: they parse arguments and call the rooms' code; nothing else
# imports them (riemann.cli imports them by name, on demand, through importlib).
FRONTS = {
    f"riemann.{name}"
    for name in (
        "__main__",
        "cli",
        "demos",
        "evaluate",
        "fit",
        "follow",
        "ingest",
        "predict",
        "reproduce",
        "serve",
    )
}
SHARED = {f"riemann.{name}" for name in ("files", "geometry", "metrics", "native", "tables")}
# Each room and the rooms it may import (at any depth, inside functions too), as
# ARCHITECTURE.md draws them: data flows one way, the simulator and the policy never import
# each other (riemann.evaluation joins them), and no room imports a front.
ALLOWED = {
    "shared": set(),
    "assets": {"shared"},
    "nn": {"shared"},
    "data": {"shared", "assets", "sim"},  # the DataModule simulates missing demos (late)
    "sim": {"shared", "assets", "data"},
    "policy": {"shared", "data", "nn"},
    "evaluation": {"shared", "data", "sim", "policy"},
    "training": {"shared", "data", "sim", "nn", "policy", "evaluation"},
    "experiments": {"shared", "data", "sim", "policy", "evaluation", "training"},
    "bench": {"shared", "assets", "data", "sim", "nn", "policy", "evaluation", "experiments"},
}


def room(name: str) -> str:
    if name in FRONTS:
        return "fronts"
    if name in SHARED:
        return "shared"
    return name.split(".")[1] if "." in name else "riemann"


def test_every_module_belongs_to_a_room():
    rooms = {room(name) for name in MODULES} - {"fronts", "riemann"}
    assert rooms == set(ALLOWED), "a new room or top-level module: give it a row in ALLOWED"


def test_no_room_imports_one_to_its_right():
    wrong = [
        f"{name} imports {other}"
        for name in sorted(MODULES)
        if room(name) in ALLOWED
        for other in sorted(imported(name, module_level=False))
        if room(other) != room(name) and room(other) not in ALLOWED[room(name)]
    ]
    assert not wrong, "\n".join(wrong)
