"""Checks of the learned comparators' arguments: each returns the value, or raises a ValueError
naming the argument."""

from __future__ import annotations

import math

import numpy as np


def check_int(name: str, value, low: int) -> int:
    """``value`` if it is an integer ``>= low`` (not a bool), else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_seed(value) -> int | None:
    """A policy's ``seed``: None or an integer >= 0 (else a ValueError naming ``seed``)."""
    return None if value is None else check_int("seed", value, 0)


def check_bool(name: str, value) -> bool:
    """``value`` if it is True or False, else a ValueError naming ``name``."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_real(name: str, value, low: float, high: float, low_open: bool = False) -> float:
    """``value`` as a float if it is a finite real number (not a bool) in ``[low, high]``
    (``(low, high]`` when ``low_open``), else a ValueError naming ``name``."""
    real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    ok = real and math.isfinite(value) and (value > low if low_open else value >= low)
    if not (ok and value <= high):
        side = "(" if low_open else "["
        raise ValueError(f"{name} must be a number in {side}{low}, {high}], got {value!r}")
    return float(value)
