"""No two modules of the package import each other, directly or through others.

Every module's imports are read with ``ast`` (absolute and relative ones, at file level or inside
functions) into a graph of modules; a cycle is a strongly connected component of more than one
module. An import names the module it reads (``from .hospital import X``: ``hospital``; ``from
..world import sim``: ``world.sim`` when that is a module, else the package ``world``), not the
packages above it that Python also runs first: those import their own submodules to re-export
names, so counting them would make every package a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "cso_tutorial"
PACKAGE = ROOT.name


def module_name(path: Path) -> str:
    """Dotted name of a module file (a package's ``__init__.py`` is the package)."""
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def imported_modules(source: str, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``source`` (the module ``module``, a package's
    ``__init__`` when ``is_package``) imports: ``import a.b`` reads ``a.b``; ``from a import b``
    reads ``a.b`` when that is a module, else ``a`` (a name defined in ``a``)."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                head = ".".join(base + ([node.module] if node.module else []))
            else:
                head = node.module or ""
            for alias in node.names:
                name = f"{head}.{alias.name}"
                found.add(name if name in known else head)
    return found & known


def import_graph(sources: dict[str, tuple[str, bool]]) -> dict[str, set[str]]:
    """Module -> the modules of ``sources`` it imports (``sources``: module -> (source text,
    whether it is a package's ``__init__``)); self-imports are dropped."""
    known = set(sources)
    return {
        module: imported_modules(source, module, is_package, known) - {module}
        for module, (source, is_package) in sources.items()
    }


def strongly_connected(graph: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components of ``graph`` (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = set()
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.add(member)
                        if member == node:
                            break
                    components.append(component)
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph[child]))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return components


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The components of more than one module, each sorted."""
    return sorted(sorted(c) for c in strongly_connected(graph) if len(c) > 1)


def test_no_import_cycle_between_modules_of_the_package():
    sources = {m: (p.read_text(), p.name == "__init__.py") for m, p in MODULES.items()}
    assert cycles(import_graph(sources)) == []


def test_the_checker_sees_cycles_through_any_kind_of_import():
    """Relative, absolute, ``from . import`` and function-level imports all close a cycle."""
    sources = {
        "pkg": ("from .a import x\n", True),
        "pkg.a": ("def f():\n    from .b import y\n", False),
        "pkg.b": ("import pkg.c\n", False),
        "pkg.c": ("from . import a\n", False),
        "pkg.d": ("from .a import x\nfrom .e import z\n", False),
        "pkg.e": ("from ..pkg import d\n", False),
        "pkg.sub": ("from .. import a\n", True),
    }
    graph = import_graph(sources)
    assert graph["pkg.sub"] == {"pkg.a"} and graph["pkg.e"] == {"pkg.d"}
    assert cycles(graph) == [["pkg.a", "pkg.b", "pkg.c"], ["pkg.d", "pkg.e"]]
    assert cycles({"x": {"y"}, "y": set()}) == []
