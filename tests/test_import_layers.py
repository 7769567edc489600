"""Imports run one way: ``handroid_data`` <- ``envs`` <- ``recorders``, ``policies``
(``docs/architecture.md`` §2).

Every ``.py`` file of the four packages is parsed with :mod:`ast`; every ``import`` and
``from ... import`` of those packages is collected at any nesting level (a lazy import inside a
function still runs, so it still counts), relative imports are resolved against the importing
module's package. Two rules are checked on that graph of modules:

- a module never imports a module of a higher layer (``handroid_data`` = 0, ``envs`` = 1,
  ``recorders`` and ``policies`` = 2), and the two top layers never import each other (but
  for the pairs of :data:`KNOWN_CROSS_IMPORTS`, named one by one with the reason);
- no module reaches itself through its imports (no cycle, found as the strongly connected
  components of the graph, Tarjan's algorithm).

A parent package that Python initialises as a side effect of importing one of its modules is
not an edge (``import a.b`` runs ``a/__init__.py`` first): otherwise every package whose
``__init__`` re-exports its modules (``policies.gait``) would read as a cycle. An explicit
``from a import name`` is an edge to ``a``. Strings handed to ``importlib`` (the subcommand
table of ``handroid_data/cli.py``) are not imports and are not seen.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LAYERS: dict[str, int] = {"handroid_data": 0, "envs": 1, "recorders": 2, "policies": 2}
"""Top-level package -> layer; a module may import only its own layer's package or lower ones."""
KNOWN_CROSS_IMPORTS: frozenset[tuple[str, str]] = frozenset(
    {
        # The grasp evaluation's "scripted" row runs the scripted teleop operator of the demos
        # (recorders) through the same harness as the policies: a peer import between the two
        # top layers, on purpose. Only such edges may be listed, never one into a lower layer;
        # an entry that disappears from the code fails a test, so the list only shrinks.
        ("policies.grasp_eval", "recorders.grasp_demos"),  # run_trials: the scripted-operator baseline
    }
)
"""(importing module, imported module) pairs between ``recorders`` and ``policies`` let through."""


@dataclass(frozen=True)
class ImportEdge:
    """One import statement of a project module, resolved to the module it loads.

    Attributes:
        source: dotted name of the importing module (``recorders.teleop``).
        target: dotted name of the imported module, or of the package when the imported name
            is not a module of its own (``from envs.scenes import load_model`` -> ``envs.scenes``).
        path: the importing file, relative to the repository root.
        line: line of the import statement in ``path`` (1-based).
    """

    source: str
    target: str
    path: str
    line: int

    def __str__(self) -> str:
        return f"{self.path}:{self.line} ({self.source}) imports {self.target}"


def module_files() -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of the layered packages.

    A package's ``__init__.py`` is named by the package itself (``policies.gait``).
    """
    modules: dict[str, Path] = {}
    for package in LAYERS:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _resolve_relative(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute name of ``from {'.' * level}{name} import ...`` written in ``module``."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    base = package[: len(package) - (level - 1)] if level > 1 else package
    return ".".join(base + ([name] if name else []))


def _is_layered(name: str) -> bool:
    return name.split(".")[0] in LAYERS


def import_edges(modules: dict[str, Path]) -> list[ImportEdge]:
    """Every import of a layered package by a layered module, at any nesting level.

    ``from a.b import c`` is an edge to ``a.b.c`` when that is a module, else to ``a.b``.
    """
    edges: list[ImportEdge] = []
    for module, path in modules.items():
        rel = path.relative_to(REPO).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=rel)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = _resolve_relative(module, path.name == "__init__.py", node.level, node.module)
                targets = [
                    f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                    for alias in node.names
                ]
            else:
                continue
            for target in dict.fromkeys(targets):
                if _is_layered(target):
                    edges.append(ImportEdge(module, target, rel, node.lineno))
    return edges


def layer_violations(
    edges: list[ImportEdge], allowed: frozenset[tuple[str, str]] = frozenset()
) -> list[ImportEdge]:
    """The edges that point to a higher layer, or across between ``recorders`` and ``policies``
    unless ``(source, target)`` is in ``allowed`` (which never excuses an upward edge)."""
    bad = []
    for edge in edges:
        src, dst = edge.source.split(".")[0], edge.target.split(".")[0]
        upward = LAYERS[dst] > LAYERS[src]
        across = src != dst and LAYERS[dst] == LAYERS[src] and (edge.source, edge.target) not in allowed
        if upward or across:
            bad.append(edge)
    return bad


def import_cycles(edges: list[ImportEdge]) -> list[list[str]]:
    """The module cycles: strongly connected components of more than one module, or a module
    that imports itself (Tarjan's algorithm, iterative so deep graphs do not hit the stack limit).
    """
    graph: dict[str, list[str]] = {}
    for edge in edges:
        graph.setdefault(edge.source, []).append(edge.target)
        graph.setdefault(edge.target, [])
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work: list[tuple[str, int]] = [(root, 0)]
        while work:
            node, child = work.pop()
            if child == 0:
                index[node] = low[node] = len(index)
                stack.append(node)
                on_stack.add(node)
            successors = graph[node]
            if child < len(successors):
                work.append((node, child + 1))
                nxt = successors[child]
                if nxt not in index:
                    work.append((nxt, 0))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 or node in graph[node]:
                    components.append(sorted(component))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
    return components


def _describe_cycle(component: list[str], edges: list[ImportEdge]) -> str:
    members = set(component)
    inner = [str(e) for e in edges if e.source in members and e.target in members]
    return "cycle " + " <-> ".join(component) + ":\n    " + "\n    ".join(inner)


def test_the_graph_sees_every_package_and_lazy_imports() -> None:
    """The walk covers all four packages and finds imports nested in functions."""
    modules = module_files()
    assert {name.split(".")[0] for name in modules} == set(LAYERS)
    edges = import_edges(modules)
    nested = {(e.source, e.target) for e in edges if e.source == "handroid_data.cli"}
    assert ("handroid_data.cli", "handroid_data.errors") in nested  # imported inside main()


def test_relative_imports_resolve_against_the_package() -> None:
    assert _resolve_relative("policies.gait.planner", False, 1, "support") == "policies.gait.support"
    assert _resolve_relative("policies.gait", True, 1, "planner") == "policies.gait.planner"
    assert _resolve_relative("policies.gait.planner", False, 2, None) == "policies"


def test_cycles_are_found_in_a_small_graph() -> None:
    def edge(a: str, b: str) -> ImportEdge:
        return ImportEdge(a, b, "x.py", 1)

    edges = [edge("a", "b"), edge("b", "c"), edge("c", "a"), edge("c", "d"), edge("e", "e")]
    assert sorted(import_cycles(edges)) == [["a", "b", "c"], ["e"]]


def test_layer_rule_on_small_edges() -> None:
    def edge(a: str, b: str) -> ImportEdge:
        return ImportEdge(a, b, "x.py", 1)

    up, across, down = (
        edge("envs.x", "recorders.y"),
        edge("policies.p", "recorders.r"),
        edge("envs.x", "handroid_data.d"),
    )
    assert layer_violations([up, across, down]) == [up, across]
    allowed = frozenset({("policies.p", "recorders.r"), ("envs.x", "recorders.y")})
    assert layer_violations([up, across, down], allowed) == [up]


def test_no_module_imports_a_higher_layer() -> None:
    """``handroid_data`` <- ``envs`` <- ``recorders``, ``policies``; the top two stay apart."""
    bad = layer_violations(import_edges(module_files()), KNOWN_CROSS_IMPORTS)
    assert not bad, "imports against the layering (docs/architecture.md §2):\n  " + "\n  ".join(map(str, bad))


def test_known_cross_imports_still_exist() -> None:
    """Each let-through pair is still imported somewhere; a fixed one must leave the list."""
    present = {(e.source, e.target) for e in import_edges(module_files())}
    gone = sorted(KNOWN_CROSS_IMPORTS - present)
    assert not gone, f"KNOWN_CROSS_IMPORTS: no longer imported, remove: {gone}"


def test_no_import_cycles() -> None:
    edges = import_edges(module_files())
    cycles = import_cycles(edges)
    assert not cycles, "import cycles:\n  " + "\n  ".join(_describe_cycle(c, edges) for c in cycles)
