"""The package's layers go one way: read every module's imports with ``ast`` and check them.

Low to high: world (and the leaf helpers ``settings``, ``files``, ``checking``, ``limits``,
``parallel``); mapping and viz; planning and datasets; exploration and navigation; cso;
evaluation; the command layer (``commands``), then ``cli``. A module may import its own package
and packages of lower layers only (so no two packages import each other); world imports nothing
of ours but ``checking`` (the exercises' verdict helpers) and ``limits`` (the size limits of
files read from outside), which import nothing of ours at all. Imports inside functions count
too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "cso_tutorial"
LAYERS = [
    {"world", "settings", "files", "checking", "limits", "parallel", "__init__"},
    {"mapping", "viz"},
    {"planning", "datasets"},
    {"exploration", "navigation"},
    {"cso"},
    {"evaluation"},
    {"commands"},
    {"cli"},
    {"__main__"},
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
#: The leaf helpers that world may import; they import nothing of ours.
WORLD_HELPERS = {"checking", "limits"}


def unit_of(path: Path) -> str:
    """The top-level unit a module belongs to: its package, or the module of a top-level file."""
    rel = path.relative_to(ROOT)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def imported_units(path: Path) -> set[str]:
    """The units of ``cso_tutorial`` a module imports (absolute or relative, anywhere in it)."""
    rel = path.relative_to(ROOT.parent).with_suffix("")
    return units_in_source(path.read_text(), list(rel.parts[:-1]), str(path))


def units_in_source(source: str, package: list[str], filename: str = "<probe>") -> set[str]:
    """The units imported by ``source``, a module of the package ``package`` (a dotted list)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                head = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from . import x, y: each name may be a module
                    targets = [f"{head}.{alias.name}" for alias in node.names]
                else:
                    targets = [head]
            else:
                targets = [node.module or ""]
        else:
            continue
        for target in targets:
            parts = target.split(".")
            if parts[0] != "cso_tutorial":
                continue
            found.add(parts[1] if len(parts) > 1 else "__init__")
    return found


MODULES = sorted(ROOT.rglob("*.py"))


def test_every_unit_has_a_layer():
    assert {unit_of(p) for p in MODULES} <= set(RANK)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_go_down_only(path: Path):
    unit = unit_of(path)
    for target in imported_units(path) - {unit}:
        assert target in RANK, f"{path}: imports unknown unit {target!r}"
        if unit == "world":
            assert target in WORLD_HELPERS, (
                f"{path}: world imports nothing of ours but the leaf helpers "
                f"{', '.join(sorted(WORLD_HELPERS))}, found {target!r}"
            )
            continue
        assert RANK[target] < RANK[unit], (
            f"{path}: {unit} (layer {RANK[unit]}) imports {target} (layer {RANK[target]})"
        )


@pytest.mark.parametrize("helper", sorted(WORLD_HELPERS | {"files", "parallel"}))
def test_the_leaf_helpers_import_nothing_of_ours(helper: str):
    assert imported_units(ROOT / f"{helper}.py") == set()


def test_the_checker_sees_violations():
    """Absolute, relative, function-level and ``from . import`` imports are all seen."""
    source = (
        "import numpy\nfrom ..cso import masks\nimport cso_tutorial.navigation.envs\n"
        "from . import env\nfrom .policies import make_policy\n"
        "def f():\n    from ..evaluation import runner\n"
        "    from ..world.sim import World\n"
    )
    units = units_in_source(source, ["cso_tutorial", "exploration"])
    assert units == {"cso", "navigation", "exploration", "world", "evaluation"}
    assert units_in_source("from .. import settings", ["cso_tutorial", "cso"]) == {"settings"}
