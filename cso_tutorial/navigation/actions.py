"""The navigation envs' action: two normalised numbers, checked, then de-normalised to a command.

A policy acts in ``[-1, 1]^2`` (as SB3 expects); :func:`denormalise_action` turns that into the
Pioneer 3-AT's linear and angular speed, held for ``DT`` seconds per step, and
:func:`normalise_command` goes back (the scripted controllers think in m/s and rad/s).
:func:`check_action` refuses what is not two finite numbers before an env changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..world.robots import PIONEER_3AT

#: Seconds per step: at v_max = 1 m/s the robot moves at most 0.1 m per step.
DT = 0.1


def check_action(action: Any) -> np.ndarray:
    """Validate a normalised action: two finite numbers.

    Values outside ``[-1, 1]`` are allowed (:func:`denormalise_action` clips them); NaN or
    infinite values, another shape, strings, ``None`` or other non-numbers are not.

    Args:
        action: Anything numpy reads as a ``(2,)`` array of numbers (an ndarray, a list, a tensor).

    Returns:
        The action as a ``(2,)`` float64 array (a copy; float32 values are converted exactly).

    Raises:
        ValueError: ``action`` is not two finite numbers.
    """
    try:
        arr = np.asarray(action)
    except Exception as err:  # e.g. a ragged sequence
        raise ValueError(
            f"action must be 2 finite numbers (a0, a1), got {action!r}: {err}"
        ) from None
    if arr.dtype.kind not in "iuf" or arr.shape != (2,):
        raise ValueError(
            f"action must be 2 finite numbers (a0, a1), got {action!r} "
            f"(dtype {arr.dtype}, shape {arr.shape})"
        )
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"action must be 2 finite numbers (a0, a1), got {action!r}")
    return arr


def denormalise_action(action: Any) -> tuple[float, float]:
    """Map a normalised action in ``[-1, 1]^2`` to ``(v, w)``: v in [0, 1] m/s, w in [-1, 1] rad/s.

    ``v = (a0 + 1) / 2 * v_max`` and ``w = a1 * w_max`` (Pioneer 3-AT limits); out-of-range values
    are clipped first.

    Raises:
        ValueError: ``action`` is not two finite numbers (:func:`check_action`).
    """
    a = check_action(action)
    a0 = min(max(float(a[0]), -1.0), 1.0)
    a1 = min(max(float(a[1]), -1.0), 1.0)
    return 0.5 * (a0 + 1.0) * PIONEER_3AT.v_max, a1 * PIONEER_3AT.w_max


def normalise_command(v: float, w: float) -> np.ndarray:
    """Inverse of :func:`denormalise_action`: ``(v, w)`` in SI units to a float32 action."""
    a = np.array([2.0 * v / PIONEER_3AT.v_max - 1.0, w / PIONEER_3AT.w_max], dtype=np.float32)
    return np.clip(a, -1.0, 1.0)
