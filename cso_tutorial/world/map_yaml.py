"""The map YAML file for :mod:`cso_tutorial.world.mapio`: its bytes within a size limit, UTF-8
text, parsed by PyYAML's safe loader (no code runs) within a nesting limit, into a mapping.

Every refusal is one :class:`ValueError` line naming the file.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from ..limits import read_bytes
from .map_checks import MapLimits


class _TooDeep(yaml.YAMLError):
    """Raised by :class:`_MapLoader` at a node nested deeper than its ``max_depth``."""

    def __init__(self, mark) -> None:
        super().__init__(f"line {mark.line + 1}, column {mark.column + 1}")


class _MapLoader(yaml.SafeLoader):
    """PyYAML's safe loader (plain data only, no code runs) that refuses a node nested deeper
    than ``max_depth`` as it composes it: the composer recurses once a level, so a deep enough
    file would otherwise end in a RecursionError."""

    def __init__(self, stream, max_depth: int) -> None:
        super().__init__(stream)
        self._depth = 0
        self._max_depth = max_depth

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > self._max_depth:
                raise _TooDeep(self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _parse(text: str, max_depth: int):
    """The first document of ``text``, as ``yaml.load(text, Loader=...)`` reads it, with a
    :class:`_MapLoader` of ``max_depth``."""
    loader = _MapLoader(text, max_depth)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def _yaml_error(err: yaml.YAMLError) -> str:
    """A YAML error in one line: the problem and where (PyYAML's own text spans lines)."""
    problem, mark = getattr(err, "problem", None), getattr(err, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"
    return " ".join(str(err).split())


def read_yaml(path: Path, limits: MapLimits) -> dict:
    """The mapping of a map YAML, read within ``limits.max_yaml_bytes`` and
    ``limits.max_yaml_depth``.

    Raises:
        ValueError: naming the file: too large, not UTF-8, not valid YAML, nested too deeply,
            or not a mapping.
    """
    raw = read_bytes(
        path,
        limits.max_yaml_bytes,
        "the map YAML",
        "cso_tutorial.world.mapio.MAX_YAML_BYTES sets it",
    )
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ValueError(f"{path}: the map YAML must be UTF-8 text; this one is UTF-16")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: the map YAML must be UTF-8 text ({err})") from None
    try:
        meta = _parse(text, limits.max_yaml_depth)  # a SafeLoader: plain data, no code runs
    except _TooDeep as err:
        raise ValueError(
            f"{path}: the map YAML nests deeper than {limits.max_yaml_depth} levels ({err}); "
            "map_server fields are numbers, strings and short lists"
        ) from None
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML ({_yaml_error(err)})") from None
    if not isinstance(meta, dict):
        kind = type(meta).__name__
        raise ValueError(f"{path}: expected a mapping of map_server fields, got {kind}")
    return meta
