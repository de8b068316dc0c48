"""What the self-checking exercises share: run the reader's attempt, word the verdict.

A checker calls :func:`attempt` with the reader's function; a stub that still raises
``NotImplementedError`` is "not attempted yet" (:func:`not_attempted`), not a failure. A correct
function gets :func:`passed`; a wrong one an ``AssertionError`` naming the first failing case.
Per case, :func:`run_case` (returns whether the function was attempted) or :func:`call_case`
(raises :class:`NotAttempted` for a stub) turn any other error of the reader's code into a
failed case, and :func:`as_number` reads a result that must be a number.
Like :mod:`cso_tutorial.settings`, this module imports nothing else of the package, so the
exercise modules of every layer use it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def attempt(fn: Callable, *args: Any) -> tuple[bool, Any]:
    """``(True, fn(*args))``, or ``(False, None)`` when ``fn`` is still a stub."""
    try:
        return True, fn(*args)
    except NotImplementedError:
        return False, None


def not_attempted(name: str) -> str:
    """The verdict for a stub."""
    return f"{name}: not attempted yet (the function raises NotImplementedError)"


def passed(name: str, n: int) -> str:
    """The verdict for a function correct on all ``n`` cases."""
    return f"{name}: correct on all {n} cases"


class NotAttempted(Exception):
    """The reader's function still raises ``NotImplementedError`` (:func:`call_case`)."""


def run_case(name: str, fn: Callable, case: str, *args: Any) -> tuple[bool, Any]:
    """:func:`attempt`, with any other error of the reader's code a failed case of checker
    ``name``."""
    try:
        return attempt(fn, *args)
    except Exception as err:  # the reader's function crashed on this case
        raise AssertionError(f"{name}: {case}: your function raised {err!r}") from err


def call_case(fn: Callable, case: str, *args: Any) -> Any:
    """``fn(*args)``; a stub raises :class:`NotAttempted`, any other exception fails the case."""
    try:
        ok, got = attempt(fn, *args)
    except Exception as err:
        raise AssertionError(f"{case}: your function raised {type(err).__name__}: {err}") from err
    if not ok:
        raise NotAttempted
    return got


def as_number(name: str, case: str, value: Any) -> float:
    """The reader's result as a float, or a failed case of checker ``name`` saying what came
    back instead."""
    try:
        return float(value)
    except (TypeError, ValueError) as err:
        raise AssertionError(f"{name}: {case}: expected a number, got {value!r}") from err
