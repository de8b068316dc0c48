"""No module uses another module's private names (``_name``): what one module shares with
another is public, documented API. Read with ``ast`` over the library, the tests and the
benchmarks: ``from <our module> import _name`` and ``<our module>._name``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = sorted(
    p for folder in ("cso_tutorial", "tests", "benchmarks") for p in (REPO / folder).rglob("*.py")
)


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _ours(module: str | None, level: int) -> bool:
    return level > 0 or (module or "").split(".")[0] == "cso_tutorial"


def private_uses(source: str, filename: str = "<probe>") -> list[str]:
    """``line: what`` for each use of a private name of one of our modules in ``source``."""
    tree = ast.parse(source, filename=filename)
    modules: set[str] = set()  # local names bound to our modules (or their members)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and _ours(node.module, node.level):
            for alias in node.names:
                if _private(alias.name):
                    source_module = "." * node.level + (node.module or "")
                    found.append(f"{node.lineno}: from {source_module} import {alias.name}")
                modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "cso_tutorial":
                    modules.add(alias.asname or alias.name.split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in modules:
                found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(REPO)))
def test_no_module_uses_a_private_name_of_another(path: Path):
    assert private_uses(path.read_text(), str(path)) == []


def test_the_checker_sees_private_uses():
    source = (
        "import argparse\nimport cso_tutorial.cso.train as train_module\n"
        "from cso_tutorial.cso import ppo\nfrom .checkpoint import _torch_load, load_agent\n"
        "from cso_tutorial.world.lidar import RayCaster\n"
        "x = argparse._SubParsersAction\ny = train_module._make_env\nz = ppo._value_loss\n"
        "w = RayCaster._cast_boxes\nself._own = 1\n"
    )
    assert private_uses(source) == [
        "4: from .checkpoint import _torch_load",
        "7: train_module._make_env",
        "8: ppo._value_loss",
        "9: RayCaster._cast_boxes",
    ]
