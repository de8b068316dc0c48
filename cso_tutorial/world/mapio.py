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
"""

from __future__ import annotations

import contextlib
import math
import numbers
import os
import re
import reprlib
import secrets
import stat
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from ..limits import MiB, read_bytes, too_large
from .floorplan import FREE, OCCUPIED, UNKNOWN, FloorPlan

MODES = ("trinary", "scale", "raw")
#: map_server's defaults, used for bare images.
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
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
#: Longest PGM/PPM header read (comments included), bytes.
_MAX_PNM_HEADER = 1 << 16
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNM_WHITESPACE = b" \t\n\v\f\r"
_IMAGE_HINT = "16 bytes a pixel of cso_tutorial.world.mapio.MAX_IMAGE_PIXELS, plus 1 MiB"
#: How values are shown in messages: shortened, so that one stays one readable line.
_SHOWN = reprlib.Repr()
_SHOWN.maxlevel, _SHOWN.maxstring, _SHOWN.maxother = 2, 60, 60
_SHOWN.maxlist = _SHOWN.maxtuple = _SHOWN.maxdict = 5


def _shown(value) -> str:
    """``repr(value)``, shortened (long strings and lists, deep nesting) for a message."""
    return _SHOWN.repr(value)


def max_image_bytes() -> int:
    """Largest image file read, bytes: 16 a pixel of :data:`MAX_IMAGE_PIXELS`, plus 1 MiB."""
    return 16 * MAX_IMAGE_PIXELS + MiB


# ----------------------------------------------------------------------------- field checks
def _field(meta: dict, key: str, path: Path):
    if key not in meta:
        raise ValueError(f"{path}: missing required field '{key}'")
    return meta[key]


def _as_float(value, path: Path, label: str, what: str = "a finite number") -> float:
    """``value`` as a float; booleans, non-numbers and non-finite values are refused.

    ``label`` names the value in the message (``field 'resolution'``, ``resolution=``). A numeric
    string (``"0.05"``) is read as its number, as map_server's YAML parser does.
    """
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{path}: {label} must be {what}, got the boolean {value!r}")
    if not isinstance(value, numbers.Real | str):
        raise ValueError(f"{path}: {label} must be {what}, got {_shown(value)}")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{path}: {label} must be {what}, got {_shown(value)}") from None
    if not math.isfinite(number):
        raise ValueError(
            f"{path}: {label} must be {what} (not NaN or infinite), got {_shown(value)}"
        )
    return number


def _number(meta: dict, key: str, path: Path, lo: float, hi: float) -> float:
    value = _as_float(_field(meta, key, path), path, f"field '{key}'")
    if not (lo <= value <= hi):
        raise ValueError(f"{path}: field '{key}' must be in [{lo}, {hi}], got {value}")
    return value


def _coordinate(value: float, path: Path, label: str) -> float:
    """``value`` (metres), refused beyond +-:data:`MAX_COORDINATE`."""
    if abs(value) > MAX_COORDINATE:
        raise ValueError(
            f"{path}: {label} must be in [-{MAX_COORDINATE:g}, {MAX_COORDINATE:g}] metres, "
            f"got {value:g}"
        )
    return value


def _resolution(value, path: Path, label: str) -> float:
    """A resolution in [:data:`MIN_RESOLUTION`, :data:`MAX_RESOLUTION`] metres per cell
    (``label`` names the field or the argument)."""
    res = _as_float(value, path, label, "a finite number > 0 (metres per cell)")
    if res == 0:
        raise ValueError(f"{path}: {label} must be > 0 metres per cell, got {res}")
    if not MIN_RESOLUTION <= res <= MAX_RESOLUTION:
        raise ValueError(
            f"{path}: {label} must be in [{MIN_RESOLUTION:g}, {MAX_RESOLUTION:g}] metres per "
            f"cell, got {res:g}"
        )
    return res


def _triples(value, path: Path, key: str, what: str) -> np.ndarray:
    """A YAML list of ``[a, b, c]`` number triples as a ``(K, 3)`` float array."""
    if not isinstance(value, list | tuple):
        raise ValueError(f"{path}: field '{key}' must be a list of {what}, got {_shown(value)}")
    if len(value) > MAX_CIRCLES:
        raise ValueError(
            f"{path}: field '{key}' has {len(value)} entries, above the limit of {MAX_CIRCLES} "
            "(cso_tutorial.world.mapio.MAX_CIRCLES)"
        )
    rows = []
    for k, item in enumerate(value):
        if not (isinstance(item, list | tuple) and len(item) == 3):
            raise ValueError(
                f"{path}: field '{key}' entry {k} must be {what}, 3 numbers, got {_shown(item)}"
            )
        rows.append([_as_float(v, path, f"field '{key}' entry {k}", what) for v in item])
    return np.array(rows, dtype=float).reshape(-1, 3)


def _origin(meta: dict, path: Path) -> tuple[float, float, float]:
    origin = _field(meta, "origin", path)
    if not (isinstance(origin, list | tuple) and len(origin) in (2, 3)):
        raise ValueError(
            f"{path}: field 'origin' must be [x, y, yaw] (metres, radians), got {_shown(origin)}"
        )
    what = "[x, y, yaw] of finite numbers (metres, radians)"
    values = [_as_float(v, path, "field 'origin'", what) for v in origin]
    if len(values) == 2:
        values.append(0.0)
    x, y, yaw = values
    return _coordinate(x, path, "field 'origin' x"), _coordinate(y, path, "field 'origin' y"), yaw


def _start(meta: dict, path: Path) -> tuple[float, float, float] | None:
    start = meta.get("start")
    if start is None:
        return None
    if not (isinstance(start, list | tuple) and len(start) == 3):
        raise ValueError(
            f"{path}: field 'start' must be [x, y, theta] (metres, radians), got {_shown(start)}"
        )
    what = "[x, y, theta] of finite numbers (metres, radians)"
    x, y, th = (_as_float(v, path, "field 'start'", what) for v in start)
    return _coordinate(x, path, "field 'start' x"), _coordinate(y, path, "field 'start' y"), th


# ------------------------------------------------------------------------------------ images
def _pnm_header(path: Path) -> tuple[bytes, int, int, int, int] | None:
    """``(magic, width, height, maxval, data_offset)`` of a PBM/PGM/PPM file, None for others.

    PBM files (``P1``/``P4``) have no maxval; 1 is returned. Raises ValueError on a broken header.
    """
    with open(path, "rb") as fh:
        head = fh.read(_MAX_PNM_HEADER)
    if len(head) < 2 or head[:1] != b"P" or head[1:2] not in b"123456":
        return None
    magic = head[:2]
    wanted = 3 if magic in (b"P1", b"P4") else 4
    tokens: list[bytes] = [magic]
    pos = 2
    while len(tokens) < wanted:
        while pos < len(head) and (head[pos : pos + 1] in _PNM_WHITESPACE or head[pos] == 35):
            if head[pos] == 35:  # '#': a comment up to the end of the line
                while pos < len(head) and head[pos : pos + 1] not in b"\r\n":
                    pos += 1
            else:
                pos += 1
        end = pos
        while end < len(head) and head[end : end + 1] not in _PNM_WHITESPACE + b"#":
            end += 1
        if end == pos or end >= len(head):
            raise ValueError(
                f"{path}: broken {magic.decode()} header (missing width, height or maxval "
                f"in the first {_MAX_PNM_HEADER} bytes)"
            )
        tokens.append(head[pos:end])
        pos = end
    try:
        width, height = int(tokens[1]), int(tokens[2])
        maxval = int(tokens[3]) if wanted == 4 else 1
    except ValueError:
        raise ValueError(f"{path}: broken {magic.decode()} header {_shown(tokens)}") from None
    if width < 1 or height < 1:
        raise ValueError(f"{path}: image must be at least 1 x 1 pixels, got {width} x {height}")
    if not 0 < maxval < 65536:
        raise ValueError(f"{path}: PGM/PPM maxval must be in [1, 65535], got {maxval}")
    return magic, width, height, maxval, pos + 1


def _png_size(path: Path) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG's IHDR chunk, None if the file is not a PNG."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        return None
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _check_size(path: Path, width: int, height: int) -> None:
    if width * height > MAX_IMAGE_PIXELS:
        raise ValueError(
            f"{path}: image is {width} x {height} = {width * height} pixels, above the limit of "
            f"{MAX_IMAGE_PIXELS} pixels (cso_tutorial.world.mapio.MAX_IMAGE_PIXELS); crop the "
            "map or raise the limit"
        )


def _read_deep_pgm(path: Path, magic: bytes, width: int, height: int, maxval: int, offset: int):
    """Grey values of a PGM with maxval > 255 (two bytes a sample), scaled to [0, 255]."""
    n = width * height
    data = read_bytes(path, max_image_bytes(), "the image", _IMAGE_HINT)[offset:]
    if magic == b"P5":
        if len(data) < 2 * n:
            raise ValueError(
                f"{path}: truncated 16-bit PGM: {width} x {height} pixels need {2 * n} bytes, "
                f"the file has {len(data)}"
            )
        values = np.frombuffer(data, dtype=">u2", count=n)
    else:  # P2: decimal numbers, comments allowed
        text = re.sub(rb"#[^\r\n]*", b" ", data).split()
        if len(text) < n:
            raise ValueError(
                f"{path}: truncated PGM: {width} x {height} pixels, the file has {len(text)}"
            )
        try:
            values = np.array([int(t) for t in text[:n]], dtype=np.int64)
        except ValueError:
            raise ValueError(f"{path}: PGM pixel values must be integers") from None
    if values.min() < 0 or values.max() > maxval:
        raise ValueError(
            f"{path}: PGM pixel values must be in [0, {maxval}] (its maxval), "
            f"got {values.min()}..{values.max()}"
        )
    return values.reshape(height, width).astype(float) * (255.0 / maxval)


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
        raise ValueError(f"{what} {_shown(str(path))} cannot be opened: {reason}") from None
    if stat.S_ISDIR(mode):
        raise ValueError(f"{what} {path} is a directory, not a file")
    if not stat.S_ISREG(mode):
        raise ValueError(f"{what} {path} is not a regular file")


def _check_image_file(path: Path) -> None:
    """Refuse a missing image, a folder, or a file larger than :func:`max_image_bytes`."""
    check_file(path, "map image")
    size, limit = path.stat().st_size, max_image_bytes()
    if size > limit:
        raise ValueError(too_large(str(path), "the image file", size, limit, _IMAGE_HINT))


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
    path = Path(path)
    _check_image_file(path)
    pnm = _pnm_header(path)
    size = pnm[1:3] if pnm is not None else _png_size(path)
    if size is not None:
        _check_size(path, *size)
    if pnm is not None and pnm[0] in (b"P2", b"P5") and pnm[3] > 255:
        return _read_deep_pgm(path, *pnm), None
    unreadable = (UnidentifiedImageError, OSError, SyntaxError, ValueError)
    try:
        with warnings.catch_warnings():
            # PIL warns from 89 million pixels; MAX_IMAGE_PIXELS (smaller) is checked below.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(path)  # reads the header only
    except Image.DecompressionBombError as err:
        raise ValueError(
            f"{path}: image too large ({err}); the limit is {MAX_IMAGE_PIXELS} pixels"
        ) from None
    except unreadable as err:
        raise ValueError(f"{path}: cannot read image ({err})") from err
    with img:
        _check_size(path, *img.size)
        deep = img.mode.startswith("I;16") or (img.mode == "I" and img.format == "PNG")
        if img.mode in ("I", "F") and not deep:
            raise ValueError(
                f"{path}: unsupported pixel format {img.mode!r} ({img.format}); allowed: "
                "8-bit or 16-bit grey, RGB(A), palette or 1-bit images"
            )
        try:
            img.load()
            alpha = None
            if img.mode in ("RGBA", "LA") or (img.mode == "P" and "transparency" in img.info):
                rgba = np.asarray(img.convert("RGBA"))
                alpha = rgba[..., 3] > 0
                grey = rgba[..., :3].astype(float).mean(axis=2)
            elif deep:  # 16-bit samples: full scale 65535
                grey = np.asarray(img, dtype=float) * (255.0 / 65535.0)
            elif img.mode == "L":
                grey = np.asarray(img, dtype=float)
            else:
                grey = np.asarray(img.convert("RGB"), dtype=float).mean(axis=2)
        except unreadable as err:
            raise ValueError(f"{path}: cannot read image ({err})") from err
    return grey, alpha


def image_to_grid(
    grey: np.ndarray,
    alpha: np.ndarray | None = None,
    *,
    negate: bool = False,
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
    free_thresh: float = DEFAULT_FREE_THRESH,
    mode: str = "trinary",
) -> np.ndarray:
    """Classify image pixels as map_server does; returns the grid with row 0 at the bottom."""
    if mode == "raw":
        p = grey / 100.0
        unknown = grey > 100
    else:
        p = grey / 255.0 if negate else (255.0 - grey) / 255.0
        unknown = np.zeros(grey.shape, dtype=bool)
    grid = np.full(grey.shape, UNKNOWN, dtype=np.int8)
    grid[p > occupied_thresh] = OCCUPIED
    grid[p < free_thresh] = FREE
    grid[unknown] = UNKNOWN
    if alpha is not None:
        grid[~alpha] = UNKNOWN
    return np.flipud(grid)


# ----------------------------------------------------------------------------------- loading
class _TooDeep(yaml.YAMLError):
    """Raised by :class:`_MapLoader` at a node nested deeper than :data:`MAX_YAML_DEPTH`."""

    def __init__(self, mark) -> None:
        super().__init__(f"line {mark.line + 1}, column {mark.column + 1}")


class _MapLoader(yaml.SafeLoader):
    """PyYAML's safe loader (plain data only, no code runs) that refuses a node nested deeper
    than :data:`MAX_YAML_DEPTH` as it composes it: the composer recurses once a level, so a
    deep enough file would otherwise end in a RecursionError."""

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _TooDeep(self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _yaml_error(err: yaml.YAMLError) -> str:
    """A YAML error in one line: the problem and where (PyYAML's own text spans lines)."""
    problem, mark = getattr(err, "problem", None), getattr(err, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"
    return " ".join(str(err).split())


def _read_yaml(path: Path) -> dict:
    """The mapping of a map YAML, read within :data:`MAX_YAML_BYTES` and :data:`MAX_YAML_DEPTH`.

    Raises:
        ValueError: naming the file: too large, not UTF-8, not valid YAML, nested too deeply,
            or not a mapping.
    """
    raw = read_bytes(
        path, MAX_YAML_BYTES, "the map YAML", "cso_tutorial.world.mapio.MAX_YAML_BYTES sets it"
    )
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ValueError(f"{path}: the map YAML must be UTF-8 text; this one is UTF-16")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: the map YAML must be UTF-8 text ({err})") from None
    try:
        meta = yaml.load(text, Loader=_MapLoader)  # a SafeLoader: plain data, no code runs
    except _TooDeep as err:
        raise ValueError(
            f"{path}: the map YAML nests deeper than {MAX_YAML_DEPTH} levels ({err}); "
            "map_server fields are numbers, strings and short lists"
        ) from None
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML ({_yaml_error(err)})") from None
    if not isinstance(meta, dict):
        kind = type(meta).__name__
        raise ValueError(f"{path}: expected a mapping of map_server fields, got {kind}")
    return meta


def _read_map_image(path: Path, image: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`read_image` of the YAML ``path``'s image; its errors also name the YAML."""
    try:
        return read_image(image)
    except FileNotFoundError as err:
        raise FileNotFoundError(f"{path}: field 'image': {err}") from None
    except ValueError as err:
        raise ValueError(f"{path}: field 'image': {err}") from None


def _check_circles(path: Path, circles: np.ndarray) -> None:
    """Each circle's radius > 0 and its centre and radius within :data:`MAX_COORDINATE`."""
    bad = np.flatnonzero(circles[:, 2] <= 0)
    if len(bad):
        k = int(bad[0])
        raise ValueError(
            f"{path}: field 'circles' entry {k} needs a radius > 0 metres, got {circles[k, 2]}"
        )
    far = np.flatnonzero(np.abs(circles).max(axis=1, initial=0.0) > MAX_COORDINATE)
    if len(far):
        k = int(far[0])
        raise ValueError(
            f"{path}: field 'circles' entry {k} must have x, y and radius in "
            f"[-{MAX_COORDINATE:g}, {MAX_COORDINATE:g}] metres, got {circles[k].tolist()}"
        )


def _check_extent(path: Path, image: Path, shape, res: float, ox: float, oy: float) -> None:
    """The map's far corner (origin plus the image's size) within :data:`MAX_COORDINATE`."""
    h, w = shape
    corner = (ox + w * res, oy + h * res)
    if max(abs(c) for c in corner) > MAX_COORDINATE:
        raise ValueError(
            f"{path}: the map reaches ({corner[0]:g}, {corner[1]:g}) m (image {image.name}, "
            f"{w} x {h} cells at resolution {res:g} m from origin ({ox:g}, {oy:g})); every "
            f"coordinate must lie in [-{MAX_COORDINATE:g}, {MAX_COORDINATE:g}] metres"
        )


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
    check_file(path, "map file")
    suffix = path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES + (".yaml", ".yml"):
        raise ValueError(f"{path}: unknown map format {suffix!r}; allowed: .yaml, .yml, .pgm, .png")
    if suffix in IMAGE_SUFFIXES and resolution is None:
        raise ValueError(
            f"{path}: a bare image has no resolution; pass resolution=<metres per cell> "
            "(a finite number > 0), e.g. load_map(path, resolution=0.05)"
        )
    res = None if resolution is None else _resolution(resolution, path, "resolution=")
    if suffix in IMAGE_SUFFIXES:
        grey, alpha = read_image(path)
        _check_extent(path, path, grey.shape, res, 0.0, 0.0)
        try:
            return FloorPlan(image_to_grid(grey, alpha), res, name=path.stem)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from err

    meta = _read_yaml(path)

    image_name = _field(meta, "image", path)
    if not (isinstance(image_name, str) and image_name.strip() and "\0" not in image_name):
        raise ValueError(
            f"{path}: field 'image' must be the image's file name (a non-empty string without "
            f"NUL characters), got {_shown(image_name)}"
        )
    image = Path(image_name)
    image = image if image.is_absolute() else path.parent / image
    if res is None:
        res = _resolution(_field(meta, "resolution", path), path, "field 'resolution'")
    ox, oy, yaw = _origin(meta, path)
    occ = _number(meta, "occupied_thresh", path, 0.0, 1.0)
    free = _number(meta, "free_thresh", path, 0.0, 1.0)
    if free >= occ:
        raise ValueError(
            f"{path}: field 'free_thresh' ({free}) must be below 'occupied_thresh' ({occ})"
        )
    negate = meta.get("negate", 0)
    if isinstance(negate, str) or negate not in (0, 1, True, False):
        raise ValueError(f"{path}: field 'negate' must be 0 or 1, got {_shown(negate)}")
    mode = meta.get("mode", "trinary")
    if not (isinstance(mode, str) and mode in MODES):
        raise ValueError(f"{path}: field 'mode' must be one of {MODES}, got {_shown(mode)}")
    start = _start(meta, path)
    circles_field = meta.get("circles")
    circles = (
        np.zeros((0, 3))
        if circles_field is None
        else _triples(circles_field, path, "circles", "[x, y, radius] in metres")
    )
    _check_circles(path, circles)

    grey, alpha = _read_map_image(path, image)
    _check_extent(path, image, grey.shape, res, ox, oy)
    grid = image_to_grid(
        grey,
        alpha if mode != "raw" else None,
        negate=bool(negate),
        occupied_thresh=occ,
        free_thresh=free,
        mode=mode,
    )
    if yaw != 0.0:
        warnings.warn(
            f"{path}: field 'origin' has yaw {yaw:g} rad; a FloorPlan is axis-aligned, so the "
            f"yaw is ignored: the image is kept unrotated with its lower-left corner at "
            f"({ox:g}, {oy:g}) m, and 'start' and 'circles' are read in that frame",
            UserWarning,
            stacklevel=2,
        )
    try:
        plan = FloorPlan(grid, res, (ox, oy), start, circles, name=path.stem)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from err
    problem = None if start is None else plan.obstacle_at(start[0], start[1])
    if problem is not None:
        where = "field 'circles'" if problem.startswith("inside circle") else f"image {image.name}"
        raise ValueError(
            f"{path}: field 'start' ({start[0]:g}, {start[1]:g}) m is {problem} of {where}; "
            "a start must lie on a free cell, outside every circle"
        )
    return plan


# ------------------------------------------------------------------------------------ saving
def _write_temp(target: Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Write a complete temporary sibling of ``target`` (same permissions as a new file)."""
    tmp = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return tmp


def save_map(plan: FloorPlan, path: str | Path, with_start: bool = True) -> Path:
    """Write ``plan`` as ``<stem>.yaml`` + ``<stem>.pgm`` (map_saver's 254/0/205 grey levels).

    Returns the YAML path. ``load_map`` of it gives back the same grid, resolution, origin, start
    and circles. ``with_start=False`` leaves the ``start`` key out, as in a map from ROS.

    Both files are written atomically: each is completed as a temporary sibling, then moved over
    its name (the image first, the YAML last), so a failure leaves every file either whole and
    new or as it was, and no temporary file behind.
    """
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        path = path.with_suffix(".yaml")
    path.parent.mkdir(parents=True, exist_ok=True)
    image = path.with_suffix(".pgm")
    grey = np.full(plan.grid.shape, 205, dtype=np.uint8)
    grey[plan.grid == FREE] = 254
    grey[plan.grid == OCCUPIED] = 0
    meta = {
        "image": image.name,
        "resolution": float(plan.resolution),
        "origin": [float(plan.origin[0]), float(plan.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": DEFAULT_OCCUPIED_THRESH,
        "free_thresh": DEFAULT_FREE_THRESH,
        "mode": "trinary",
    }
    if with_start:
        meta["start"] = [float(s) for s in plan.start]
    if len(plan.circles):
        meta["circles"] = plan.circles.tolist()
    text = yaml.safe_dump(meta, sort_keys=False).encode("utf-8")
    picture = Image.fromarray(np.flipud(grey))
    temps: list[Path] = []
    try:
        temps.append(_write_temp(image, lambda fh: picture.save(fh, format="PPM")))
        temps.append(_write_temp(path, lambda fh: fh.write(text)))
        os.replace(temps[0], image)
        os.replace(temps[1], path)
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
    return path
