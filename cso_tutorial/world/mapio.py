"""Read and write maps in the ROS ``map_server`` format (a YAML file beside a PGM or PNG image).

The YAML fields follow map_server: ``image``, ``resolution`` (m/cell), ``origin`` ``[x, y, yaw]``
(the lower-left pixel's pose; ``[x, y]`` is read as yaw 0), ``negate`` (0/1),
``occupied_thresh`` and ``free_thresh`` (in [0, 1]) and ``mode`` (``trinary``, ``scale`` or
``raw``). A pixel's occupancy probability is
``p = (255 - v) / 255`` (``v / 255`` when negated, ``v / 100`` in raw mode, where 255 is unknown);
``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, anything between unknown (scale
mode's intermediate values are unknown too: the ground truth is three-valued). Colour images are
averaged over their channels; a transparent pixel is unknown. Images with more than 8 bits per
sample are brought to ``v`` in [0, 255] by their own full scale: a PGM's ``maxval`` from its
header (``v = 255 * value / maxval``), 65535 for a 16-bit PNG.

Two optional keys are this package's own and ignored by ROS: ``start: [x, y, theta]`` and
``circles: [[x, y, r], ...]`` (metres, radians), both in the world frame of the loaded plan.

**Origin yaw.** A :class:`FloorPlan` is an axis-aligned grid, so a non-zero yaw in ``origin`` is
*ignored*, with a :class:`UserWarning`: the image is kept as it is, its lower-left corner at
``(x, y)``, and the plan's world frame is the map's own frame (rotated by ``-yaw`` from the frame
the YAML refers to). This is what ROS's consumers of a static map do (map_server documents that
many parts of the system ignore the yaw; AMCL and costmap_2d use only ``x, y``), it keeps every
cell exact (rotating by a general angle would resample the walls), and ``start`` and ``circles``
are read in that same frame. :func:`save_map` writes yaw 0.

**Limits.** Every bound is checked before the map is used, and each is a module constant (assign
a larger value to load a larger map):

* an image holds at most :data:`MAX_IMAGE_PIXELS` (50 million) pixels, read from its header
  before anything is decoded (PIL's own decompression-bomb limit, about 179 million pixels,
  still applies to formats other than PGM and PNG), and its file at most 16 bytes a pixel of
  that limit plus 1 MiB (:func:`max_image_bytes`);
* the YAML file holds at most :data:`MAX_YAML_BYTES` (1 MiB; a map_server YAML is about 200
  bytes) and nests at most :data:`MAX_YAML_DEPTH` (16) nodes deep (a map needs 4: the mapping,
  ``circles``, a circle, a number), refused while it is parsed, before the parser's recursion
  could run out of stack;
* ``resolution`` (and the ``resolution`` argument) lies in [:data:`MIN_RESOLUTION`,
  :data:`MAX_RESOLUTION`] = [0.001, 100] metres per cell (ROS maps use about 0.01 to 0.1);
* every coordinate, in metres, lies within +-:data:`MAX_COORDINATE` (1000 km): ``origin``'s
  ``x, y``, the map's far corner (``origin`` plus the image's size times the resolution),
  ``start``'s ``x, y`` and each circle's ``x, y`` and radius; angles (``origin``'s yaw,
  ``start``'s theta) are any finite number;
* ``circles`` holds at most :data:`MAX_CIRCLES` (10,000) entries.

Everything is checked before use: a wrong field raises :class:`ValueError` in one line naming the
file, the field and the allowed values (a long or deeply nested value is shown shortened); the
YAML is read with PyYAML's safe loader (no code runs).

The work is shared by :mod:`.map_checks` (one value each), :mod:`.map_yaml` (the YAML file),
:mod:`.map_fields` (its fields), :mod:`.map_images` (the image and its pixels' classes) and
:mod:`.map_save` (writing); this module holds the limits and :func:`load_map`'s steps.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..limits import MiB
from .floorplan import FloorPlan
from .map_checks import MapLimits, check_extent, resolution_value
from .map_checks import check_file as check_file  # re-exported
from .map_fields import MODES as MODES  # re-exported
from .map_fields import MapFields, read_fields
from .map_images import DEFAULT_FREE_THRESH as DEFAULT_FREE_THRESH  # re-exported
from .map_images import DEFAULT_OCCUPIED_THRESH as DEFAULT_OCCUPIED_THRESH  # re-exported
from .map_images import image_to_grid, read_image_within
from .map_save import save_map as save_map  # re-exported
from .map_yaml import read_yaml

IMAGE_SUFFIXES = (".pgm", ".png")
#: Largest image accepted, in pixels (one grid cell each): 50 million, e.g. 7000 x 7000 pixels,
#: 350 m square at 5 cm. Checked against the image header before decoding.
MAX_IMAGE_PIXELS = 50_000_000
#: Largest map YAML read, bytes (a map_server YAML is about 200 bytes; 1 MiB holds ~40,000 circles).
MAX_YAML_BYTES = 1 * MiB
#: Deepest nesting of YAML nodes, the top mapping counting 1 (a circle's number is at depth 4).
MAX_YAML_DEPTH = 16
#: Range of ``resolution``, metres per cell: 1 mm to 100 m.
MIN_RESOLUTION, MAX_RESOLUTION = 0.001, 100.0
#: Largest absolute coordinate (origin, far corner, start, circles), metres: 1000 km.
MAX_COORDINATE = 1e6
#: Most entries of ``circles``.
MAX_CIRCLES = 10_000


def current_limits() -> MapLimits:
    """The module's limits as they are now (assigning a constant changes the next load)."""
    return MapLimits(
        max_image_pixels=MAX_IMAGE_PIXELS,
        max_yaml_bytes=MAX_YAML_BYTES,
        max_yaml_depth=MAX_YAML_DEPTH,
        min_resolution=MIN_RESOLUTION,
        max_resolution=MAX_RESOLUTION,
        max_coordinate=MAX_COORDINATE,
        max_circles=MAX_CIRCLES,
    )


def max_image_bytes() -> int:
    """Largest image file read, bytes: 16 a pixel of :data:`MAX_IMAGE_PIXELS`, plus 1 MiB."""
    return 16 * MAX_IMAGE_PIXELS + MiB


def read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Grey values (H, W) float in [0, 255] and an alpha mask (True = opaque) or None.

    A 16-bit image is scaled by its own full scale (a PGM's header ``maxval``, 65535 for a PNG),
    never by the largest value it happens to hold.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: ``path`` is a folder, or the image is unreadable, larger than
            :data:`MAX_IMAGE_PIXELS` (or its file than :func:`max_image_bytes`) or in an
            unsupported pixel format.
    """
    return read_image_within(Path(path), current_limits())


def load_map(path: str | Path, resolution: float | None = None) -> FloorPlan:
    """Load a ROS map_server YAML (with its image) or a bare PGM/PNG image.

    Args:
        path: A ``.yaml``/``.yml`` file, or a ``.pgm``/``.png`` image.
        resolution: Metres per cell, in [:data:`MIN_RESOLUTION`, :data:`MAX_RESOLUTION`];
            required for a bare image (origin ``(0, 0)``, default start), and for a YAML it
            overrides the file's value when given.

    Returns:
        The plan, named after the file's stem. A YAML without ``start`` gets the default start
        (see :class:`FloorPlan`); a non-zero origin yaw is ignored with a warning (see the module
        docstring).

    Raises:
        FileNotFoundError: the YAML or its image does not exist.
        ValueError: in one line, naming the file and the field: a field missing, of the wrong
            type or out of range (``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
            ``free_thresh``, ``mode``, ``image``, ``start``, ``circles``), a map beyond a limit
            of the module docstring, a YAML that is not UTF-8 or not valid YAML, a folder given
            as a file, an image that is unreadable or too large, no free cell, or a ``start``
            off the free space or inside a circle.
    """
    path = Path(path)
    limits = current_limits()
    res = _checked_request(path, resolution, limits)
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return _load_bare_image(path, res, limits)
    fields = read_fields(path, read_yaml(path, limits), res, limits)
    grid = _read_grid(path, fields, limits)
    if fields.yaw != 0.0:
        _warn_yaw(path, fields)
    return _build_plan(path, fields, grid)


def _checked_request(path: Path, resolution: float | None, limits: MapLimits) -> float | None:
    """The first step of :func:`load_map`: ``path`` is a file of a known format, a bare image
    comes with a ``resolution``; returns that resolution, checked (None when not given)."""
    check_file(path, "map file")
    suffix = path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES + (".yaml", ".yml"):
        raise ValueError(f"{path}: unknown map format {suffix!r}; allowed: .yaml, .yml, .pgm, .png")
    if suffix in IMAGE_SUFFIXES and resolution is None:
        raise ValueError(
            f"{path}: a bare image has no resolution; pass resolution=<metres per cell> "
            "(a finite number > 0), e.g. load_map(path, resolution=0.05)"
        )
    return None if resolution is None else resolution_value(resolution, path, "resolution=", limits)


def _load_bare_image(path: Path, res: float, limits: MapLimits) -> FloorPlan:
    """The plan of a bare image at ``res`` metres per cell: origin ``(0, 0)``, default start."""
    grey, alpha = read_image_within(path, limits)
    check_extent(path, path, grey.shape, res, 0.0, 0.0, limits)
    try:
        return FloorPlan(image_to_grid(grey, alpha), res, name=path.stem)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from err


def _read_grid(path: Path, fields: MapFields, limits: MapLimits) -> np.ndarray:
    """The YAML ``path``'s image, read (its errors also name the YAML), checked to lie within
    ``limits.max_coordinate`` and classified by the fields' thresholds and mode."""
    try:
        grey, alpha = read_image_within(fields.image, limits)
    except FileNotFoundError as err:
        raise FileNotFoundError(f"{path}: field 'image': {err}") from None
    except ValueError as err:
        raise ValueError(f"{path}: field 'image': {err}") from None
    ox, oy = fields.origin
    check_extent(path, fields.image, grey.shape, fields.resolution, ox, oy, limits)
    return image_to_grid(
        grey,
        alpha if fields.mode != "raw" else None,
        negate=fields.negate,
        occupied_thresh=fields.occupied_thresh,
        free_thresh=fields.free_thresh,
        mode=fields.mode,
    )


def _warn_yaw(path: Path, fields: MapFields) -> None:
    """Warn (at :func:`load_map`'s caller) that the origin's yaw is ignored."""
    ox, oy = fields.origin
    warnings.warn(
        f"{path}: field 'origin' has yaw {fields.yaw:g} rad; a FloorPlan is axis-aligned, so the "
        f"yaw is ignored: the image is kept unrotated with its lower-left corner at "
        f"({ox:g}, {oy:g}) m, and 'start' and 'circles' are read in that frame",
        UserWarning,
        stacklevel=3,
    )


def _build_plan(path: Path, fields: MapFields, grid: np.ndarray) -> FloorPlan:
    """The plan of the YAML ``path``: its errors name the file, and ``start`` must lie on a free
    cell, outside every circle."""
    start = fields.start
    try:
        plan = FloorPlan(
            grid, fields.resolution, fields.origin, start, fields.circles, name=path.stem
        )
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from err
    problem = None if start is None else plan.obstacle_at(start[0], start[1])
    if problem is not None:
        name = fields.image.name
        where = "field 'circles'" if problem.startswith("inside circle") else f"image {name}"
        raise ValueError(
            f"{path}: field 'start' ({start[0]:g}, {start[1]:g}) m is {problem} of {where}; "
            "a start must lie on a free cell, outside every circle"
        )
    return plan
