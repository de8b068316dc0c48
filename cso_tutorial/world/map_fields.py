"""The map_server fields of a map YAML, checked one by one into a :class:`MapFields`.

The fields are those of :mod:`cso_tutorial.world.mapio`'s docstring: ``image``, ``resolution``,
``origin``, ``occupied_thresh``, ``free_thresh``, ``negate``, ``mode`` and this package's own
``start`` and ``circles``. They are checked in that order; the first wrong one raises a
:class:`ValueError` in one line naming the file, the field and the allowed values.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .map_checks import (
    MapLimits,
    as_float,
    bounded_number,
    coordinate,
    required_field,
    resolution_value,
    shown,
    triples,
)

MODES = ("trinary", "scale", "raw")


@dataclass(frozen=True)
class MapFields:
    """The checked fields of a map YAML.

    Attributes:
        image: The image's path (relative names are read beside the YAML).
        resolution: Metres per cell (the ``resolution=`` argument when one was given).
        origin: ``(x, y)`` of the image's lower-left corner, metres.
        yaw: ``origin``'s yaw, radians (0 when ``origin`` has two numbers).
        occupied_thresh: Occupancy probability above which a pixel is occupied.
        free_thresh: Occupancy probability below which a pixel is free.
        negate: Whether the image is negated.
        mode: One of :data:`MODES`.
        start: ``(x, y, theta)``, metres and radians, or None without ``start``.
        circles: ``(K, 3)`` ``[x, y, radius]`` in metres.
    """

    image: Path
    resolution: float
    origin: tuple[float, float]
    yaw: float
    occupied_thresh: float
    free_thresh: float
    negate: bool
    mode: str
    start: tuple[float, float, float] | None
    circles: np.ndarray


def read_fields(path: Path, meta: dict, res: float | None, limits: MapLimits) -> MapFields:
    """The fields of the YAML mapping ``meta`` of the file ``path``, checked in the order of the
    module docstring; ``res`` (already checked) replaces the file's ``resolution`` unless None."""
    image = _image(meta, path)
    if res is None:
        res = resolution_value(
            required_field(meta, "resolution", path), path, "field 'resolution'", limits
        )
    ox, oy, yaw = _origin(meta, path, limits)
    occ = bounded_number(meta, "occupied_thresh", path, 0.0, 1.0)
    free = bounded_number(meta, "free_thresh", path, 0.0, 1.0)
    if free >= occ:
        raise ValueError(
            f"{path}: field 'free_thresh' ({free}) must be below 'occupied_thresh' ({occ})"
        )
    negate = meta.get("negate", 0)
    if isinstance(negate, str) or negate not in (0, 1, True, False):
        raise ValueError(f"{path}: field 'negate' must be 0 or 1, got {shown(negate)}")
    mode = meta.get("mode", "trinary")
    if not (isinstance(mode, str) and mode in MODES):
        raise ValueError(f"{path}: field 'mode' must be one of {MODES}, got {shown(mode)}")
    start = _start(meta, path, limits)
    circles = _circles(meta, path, limits)
    return MapFields(image, res, (ox, oy), yaw, occ, free, bool(negate), mode, start, circles)


def _image(meta: dict, path: Path) -> Path:
    """The ``image`` field: a file name, read beside the YAML ``path`` unless absolute."""
    image_name = required_field(meta, "image", path)
    if not (isinstance(image_name, str) and image_name.strip() and "\0" not in image_name):
        raise ValueError(
            f"{path}: field 'image' must be the image's file name (a non-empty string without "
            f"NUL characters), got {shown(image_name)}"
        )
    image = Path(image_name)
    return image if image.is_absolute() else path.parent / image


def _origin(meta: dict, path: Path, limits: MapLimits) -> tuple[float, float, float]:
    """The ``origin`` field as ``(x, y, yaw)`` (``[x, y]`` has yaw 0)."""
    origin = required_field(meta, "origin", path)
    if not (isinstance(origin, list | tuple) and len(origin) in (2, 3)):
        raise ValueError(
            f"{path}: field 'origin' must be [x, y, yaw] (metres, radians), got {shown(origin)}"
        )
    what = "[x, y, yaw] of finite numbers (metres, radians)"
    values = [as_float(v, path, "field 'origin'", what) for v in origin]
    if len(values) == 2:
        values.append(0.0)
    x, y, yaw = values
    x = coordinate(x, path, "field 'origin' x", limits)
    return x, coordinate(y, path, "field 'origin' y", limits), yaw


def _start(meta: dict, path: Path, limits: MapLimits) -> tuple[float, float, float] | None:
    """The optional ``start`` field as ``(x, y, theta)``, None when absent."""
    start = meta.get("start")
    if start is None:
        return None
    if not (isinstance(start, list | tuple) and len(start) == 3):
        raise ValueError(
            f"{path}: field 'start' must be [x, y, theta] (metres, radians), got {shown(start)}"
        )
    what = "[x, y, theta] of finite numbers (metres, radians)"
    x, y, th = (as_float(v, path, "field 'start'", what) for v in start)
    x = coordinate(x, path, "field 'start' x", limits)
    return x, coordinate(y, path, "field 'start' y", limits), th


def _circles(meta: dict, path: Path, limits: MapLimits) -> np.ndarray:
    """The optional ``circles`` field as a ``(K, 3)`` array: each radius > 0 and each centre
    and radius within ``limits.max_coordinate``."""
    field = meta.get("circles")
    circles = (
        np.zeros((0, 3))
        if field is None
        else triples(field, path, "circles", "[x, y, radius] in metres", limits)
    )
    bad = np.flatnonzero(circles[:, 2] <= 0)
    if len(bad):
        k = int(bad[0])
        raise ValueError(
            f"{path}: field 'circles' entry {k} needs a radius > 0 metres, got {circles[k, 2]}"
        )
    bound = limits.max_coordinate
    far = np.flatnonzero(np.abs(circles).max(axis=1, initial=0.0) > bound)
    if len(far):
        k = int(far[0])
        raise ValueError(
            f"{path}: field 'circles' entry {k} must have x, y and radius in "
            f"[-{bound:g}, {bound:g}] metres, got {circles[k].tolist()}"
        )
    return circles
