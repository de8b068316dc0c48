"""What the exercise tests share: the reference solutions in ``solutions/`` and a stub."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_solution(stem: str):
    """The module ``solutions/<stem>.py`` (its name starts with digits: load it by path)."""
    spec = importlib.util.spec_from_file_location(
        f"solution_{stem}", ROOT / "solutions" / f"{stem}.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def stub(*args):
    """An exercise not attempted yet."""
    raise NotImplementedError
