"""What the self-checking exercises share: run the reader's attempt, word the verdict.

A checker calls :func:`attempt` with the reader's function; a stub that still raises
``NotImplementedError`` is "not attempted yet" (:func:`not_attempted`), not a failure. A correct
function gets :func:`passed`; a wrong one an ``AssertionError`` naming the first failing case.
Per case, :func:`run_case` (returns whether the function was attempted) or :func:`call_case`
(raises :class:`NotAttempted` for a stub) turn any other error of the reader's code into a
failed case, and :func:`as_number` reads a result that must be a number.
:func:`verdict` is how ``python -m cso_tutorial grade`` reads one exercise in the kernel that ran a
student's notebook: passed, failed (the checker's reason) or not attempted.
Like :mod:`cso_tutorial.settings`, this module imports nothing else of the package, so the
exercise modules of every layer use it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from typing import Any

#: The three outcomes of an exercise for the grader (:func:`verdict`).
PASSED, FAILED, NOT_ATTEMPTED = "passed", "failed", "not attempted"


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


def verdict(check: Callable, namespace: Mapping[str, Any], function: str) -> dict[str, str]:
    """Run checker ``check`` on the function named ``function`` in ``namespace`` (a notebook's
    globals): ``{"status": PASSED | FAILED | NOT_ATTEMPTED, "output": the reason}``.

    A stub is not attempted; the checker's ``AssertionError`` (which names the failing case, or the
    error the student's function raised there) is a failure, and so is a missing name, a name that
    is not a function, or an answer the checker could not read at all. The checker's own verdict
    is the output of a pass.
    """
    name = getattr(check, "__name__", "the checker")
    if function not in namespace:
        return {"status": FAILED, "output": f"the notebook defines no function {function}()"}
    fn = namespace[function]
    if not callable(fn):
        kind = type(fn).__name__
        return {"status": FAILED, "output": f"{function} is not a function (its type: {kind})"}
    try:
        result = check(fn)
    except AssertionError as err:
        return {"status": FAILED, "output": str(err) or f"{name}: failed"}
    except Exception as err:  # an answer the checker could not even read
        reason = f"{name} could not check {function}: {type(err).__name__}: {err}"
        return {"status": FAILED, "output": reason}
    if result == not_attempted(name):
        return {"status": NOT_ATTEMPTED, "output": str(result)}
    return {"status": PASSED, "output": str(result)}


def verdict_line(marker: str, check: Callable, namespace: Mapping[str, Any], function: str) -> str:
    """``marker`` and :func:`verdict` as JSON on one line: what a grading cell prints."""
    return f"{marker} {json.dumps(verdict(check, namespace, function))}"
