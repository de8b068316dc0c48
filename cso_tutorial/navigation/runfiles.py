"""A study run folder's JSON files (``spec.json``, ``eval.json``, ``bc.json``), read with their
fields checked.

:func:`~cso_tutorial.navigation.study.train_run` writes these files; the study's reports, its
protocol table, ``nav-ship-model`` and ``study --report-only`` read them back. A hand-edited,
truncated or foreign file must fail with one line that names the file and the field (nested
fields dotted, ``eval.json: field 'selection.chosen'``), never with a KeyError or a TypeError
deep inside a report. :class:`RunFile` is that checked view of one JSON object: each getter
returns the field's value or raises ValueError saying what it must be.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

#: The checkpoints of a run that ``eval.json``'s ``selection.chosen`` may name.
CHECKPOINTS = ("model.zip", "best_model.zip")
#: The rates of an evaluation summary (:func:`~cso_tutorial.navigation.evaluate.summarise`).
RATES = ("success_rate", "collision_rate", "timeout_rate", "out_of_range_rate")
#: Marks a field without a default: reading it when it is absent raises.
REQUIRED: Any = object()


class RunFile:
    """The checked fields of one JSON object read from ``path`` (or of a section of it).

    Args:
        data: The object.
        path: The file it came from (named by every error).
        prefix: The dotted name of the section, ``""`` for the whole file.
    """

    def __init__(self, data: dict[str, Any], path: str | Path, prefix: str = "") -> None:
        self.data, self.path, self.prefix = data, Path(path), prefix

    @classmethod
    def read(cls, path: str | Path) -> RunFile:
        """The JSON object in ``path``.

        Raises:
            FileNotFoundError: No such file.
            ValueError: Not valid JSON, or not a JSON object.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ValueError(f"{path}: not valid JSON ({err})") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path}: must hold a JSON object, got {type(data).__name__}")
        return cls(data, path)

    def name(self, key: str) -> str:
        """The dotted name of field ``key`` (``selection.chosen``)."""
        return f"{self.prefix}{key}"

    def error(self, key: str, must: str) -> ValueError:
        """The error of field ``key``, which ``must`` be something it is not."""
        return ValueError(f"{self.path}: field {self.name(key)!r} {must}")

    def _absent(self, key: str, default: Any) -> bool:
        """True when field ``key`` is absent and has a ``default``; an error when it is absent
        without one."""
        if key in self.data:
            return False
        if default is REQUIRED:
            raise self.error(key, "is missing")
        return True

    def value(self, key: str, default: Any = REQUIRED) -> Any:
        """The raw value of field ``key`` (``default`` when absent)."""
        return default if self._absent(key, default) else self.data[key]

    def integer(self, key: str, minimum: int = 0, default: Any = REQUIRED) -> int:
        """Field ``key``, an integer >= ``minimum`` (a bool is not one)."""
        if self._absent(key, default):
            return default
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise self.error(key, f"must be an integer >= {minimum}, got {v!r}")
        return v

    def number(
        self,
        key: str,
        minimum: float = -math.inf,
        maximum: float = math.inf,
        default: Any = REQUIRED,
        nan: bool = False,
    ) -> float:
        """Field ``key``, a finite number in ``[minimum, maximum]`` (or NaN, when ``nan``), as
        the file holds it (an int stays an int)."""
        if self._absent(key, default):
            return default
        v = self.data[key]
        ok = not isinstance(v, bool) and isinstance(v, int | float)
        if ok and math.isnan(v):
            ok = nan
        elif ok:
            ok = math.isfinite(v) and minimum <= v <= maximum
        if not ok:
            span = f"in [{minimum:g}, {maximum:g}]" + (" (or NaN)" if nan else "")
            raise self.error(key, f"must be a finite number {span}, got {v!r}")
        return v

    def choice(self, key: str, allowed: Iterable, default: Any = REQUIRED) -> Any:
        """Field ``key``, one of ``allowed``."""
        if self._absent(key, default):
            return default
        allowed, v = tuple(allowed), self.data[key]
        if isinstance(v, list | dict) or v not in allowed:
            raise self.error(key, f"must be one of {', '.join(map(repr, allowed))}, got {v!r}")
        return v

    def section(self, key: str, default: Any = REQUIRED) -> RunFile:
        """Field ``key``, a JSON object, as a :class:`RunFile` of its own (``default``, a dict,
        when absent)."""
        v = self.value(key, default)
        if not isinstance(v, dict):
            raise self.error(key, f"must be a JSON object, got {v!r}")
        return RunFile(v, self.path, f"{self.name(key)}.")

    def summary(self, key: str, fields: Iterable[str] = RATES, default: Any = REQUIRED) -> dict:
        """Field ``key``, an evaluation summary, with its ``episodes`` (an integer >= 1) and
        ``fields`` checked: rates in [0, 1], ``path_ratio`` a number >= 0 or NaN (no success).
        Returns the section's dict (``default`` when absent)."""
        if self._absent(key, default):
            return default
        part = self.section(key)
        part.integer("episodes", minimum=1)
        for name in fields:
            if name == "path_ratio":
                part.number(name, minimum=0.0, nan=True)
            else:
                part.number(name, 0.0, 1.0)
        return part.data
