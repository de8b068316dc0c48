"""Checks of one map value each, for :mod:`cso_tutorial.world.mapio`: a file that must exist, a
YAML field, a number, a coordinate, a resolution, a list of triples, the map's extent.

Each check returns the value it accepts or raises :class:`ValueError` in one line naming the file,
the field and the allowed values (a long or deeply nested value is shown shortened, by
:func:`shown`). The bounds come in a :class:`MapLimits`, the values of
:mod:`~cso_tutorial.world.mapio`'s constants when a load starts (assigning those constants is how
a larger map is loaded).
"""

from __future__ import annotations

import math
import numbers
import reprlib
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..limits import MiB

#: How values are shown in messages: shortened, so that one stays one readable line.
_SHOWN = reprlib.Repr()
_SHOWN.maxlevel, _SHOWN.maxstring, _SHOWN.maxother = 2, 60, 60
_SHOWN.maxlist = _SHOWN.maxtuple = _SHOWN.maxdict = 5


@dataclass(frozen=True)
class MapLimits:
    """The bounds a map is checked against (see :mod:`cso_tutorial.world.mapio`'s docstring).

    Attributes:
        max_image_pixels: Largest image, pixels (``MAX_IMAGE_PIXELS``).
        max_yaml_bytes: Largest map YAML, bytes (``MAX_YAML_BYTES``).
        max_yaml_depth: Deepest nesting of YAML nodes (``MAX_YAML_DEPTH``).
        min_resolution: Smallest ``resolution``, metres per cell (``MIN_RESOLUTION``).
        max_resolution: Largest ``resolution``, metres per cell (``MAX_RESOLUTION``).
        max_coordinate: Largest absolute coordinate, metres (``MAX_COORDINATE``).
        max_circles: Most entries of ``circles`` (``MAX_CIRCLES``).
    """

    max_image_pixels: int
    max_yaml_bytes: int
    max_yaml_depth: int
    min_resolution: float
    max_resolution: float
    max_coordinate: float
    max_circles: int

    @property
    def max_image_bytes(self) -> int:
        """Largest image file read, bytes: 16 a pixel of ``max_image_pixels``, plus 1 MiB."""
        return 16 * self.max_image_pixels + MiB


def shown(value) -> str:
    """``repr(value)``, shortened (long strings and lists, deep nesting) for a message."""
    return _SHOWN.repr(value)


def check_file(path: Path, what: str) -> None:
    """Refuse ``path`` unless it names an existing regular file (``what`` names it in messages).

    Raises:
        FileNotFoundError: nothing is there (``"<what> not found: <path>"``).
        ValueError: a folder or another kind of file, or a name the system refuses (too long,
            a NUL byte, a loop of links).
    """
    try:
        mode = path.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):
        raise FileNotFoundError(f"{what} not found: {path}") from None
    except (OSError, ValueError) as err:
        reason = getattr(err, "strerror", None) or str(err)
        raise ValueError(f"{what} {shown(str(path))} cannot be opened: {reason}") from None
    if stat.S_ISDIR(mode):
        raise ValueError(f"{what} {path} is a directory, not a file")
    if not stat.S_ISREG(mode):
        raise ValueError(f"{what} {path} is not a regular file")


def required_field(meta: dict, key: str, path: Path):
    """``meta[key]``, refused when the YAML mapping ``meta`` of the file ``path`` lacks it."""
    if key not in meta:
        raise ValueError(f"{path}: missing required field '{key}'")
    return meta[key]


def as_float(value, path: Path, label: str, what: str = "a finite number") -> float:
    """``value`` as a float; booleans, non-numbers and non-finite values are refused.

    ``label`` names the value in the message (``field 'resolution'``, ``resolution=``). A numeric
    string (``"0.05"``) is read as its number, as map_server's YAML parser does.
    """
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{path}: {label} must be {what}, got the boolean {value!r}")
    if not isinstance(value, numbers.Real | str):
        raise ValueError(f"{path}: {label} must be {what}, got {shown(value)}")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{path}: {label} must be {what}, got {shown(value)}") from None
    if not math.isfinite(number):
        raise ValueError(
            f"{path}: {label} must be {what} (not NaN or infinite), got {shown(value)}"
        )
    return number


def bounded_number(meta: dict, key: str, path: Path, lo: float, hi: float) -> float:
    """The required field ``key`` of ``meta``, a finite number in ``[lo, hi]``."""
    value = as_float(required_field(meta, key, path), path, f"field '{key}'")
    if not (lo <= value <= hi):
        raise ValueError(f"{path}: field '{key}' must be in [{lo}, {hi}], got {value}")
    return value


def coordinate(value: float, path: Path, label: str, limits: MapLimits) -> float:
    """``value`` (metres), refused beyond +-``limits.max_coordinate``."""
    bound = limits.max_coordinate
    if abs(value) > bound:
        raise ValueError(
            f"{path}: {label} must be in [-{bound:g}, {bound:g}] metres, got {value:g}"
        )
    return value


def resolution_value(value, path: Path, label: str, limits: MapLimits) -> float:
    """A resolution in [``limits.min_resolution``, ``limits.max_resolution``] metres per cell
    (``label`` names the field or the argument)."""
    res = as_float(value, path, label, "a finite number > 0 (metres per cell)")
    if res == 0:
        raise ValueError(f"{path}: {label} must be > 0 metres per cell, got {res}")
    lo, hi = limits.min_resolution, limits.max_resolution
    if not lo <= res <= hi:
        raise ValueError(
            f"{path}: {label} must be in [{lo:g}, {hi:g}] metres per cell, got {res:g}"
        )
    return res


def triples(value, path: Path, key: str, what: str, limits: MapLimits) -> np.ndarray:
    """A YAML list of ``[a, b, c]`` number triples as a ``(K, 3)`` float array, at most
    ``limits.max_circles`` of them."""
    if not isinstance(value, list | tuple):
        raise ValueError(f"{path}: field '{key}' must be a list of {what}, got {shown(value)}")
    if len(value) > limits.max_circles:
        raise ValueError(
            f"{path}: field '{key}' has {len(value)} entries, above the limit of "
            f"{limits.max_circles} (cso_tutorial.world.mapio.MAX_CIRCLES)"
        )
    rows = []
    for k, item in enumerate(value):
        if not (isinstance(item, list | tuple) and len(item) == 3):
            raise ValueError(
                f"{path}: field '{key}' entry {k} must be {what}, 3 numbers, got {shown(item)}"
            )
        rows.append([as_float(v, path, f"field '{key}' entry {k}", what) for v in item])
    return np.array(rows, dtype=float).reshape(-1, 3)


def check_extent(
    path: Path, image: Path, shape, res: float, ox: float, oy: float, limits: MapLimits
) -> None:
    """The map's far corner (origin ``(ox, oy)`` plus the image's ``shape`` at ``res`` metres a
    cell) within ``limits.max_coordinate``."""
    h, w = shape
    corner = (ox + w * res, oy + h * res)
    bound = limits.max_coordinate
    if max(abs(c) for c in corner) > bound:
        raise ValueError(
            f"{path}: the map reaches ({corner[0]:g}, {corner[1]:g}) m (image {image.name}, "
            f"{w} x {h} cells at resolution {res:g} m from origin ({ox:g}, {oy:g})); every "
            f"coordinate must lie in [-{bound:g}, {bound:g}] metres"
        )
