"""Map images for :mod:`cso_tutorial.world.mapio`: read a PGM or PNG within the size limits, and
classify its pixels as map_server does.

A PGM/PPM header or a PNG's IHDR chunk gives the image's size before anything is decoded; images
with more than 8 bits per sample are brought to [0, 255] by their own full scale (a PGM's
``maxval``, 65535 for a 16-bit PNG); colour images are averaged over their channels and a
transparent pixel is unknown (see :mod:`~cso_tutorial.world.mapio`'s docstring).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..limits import read_bytes, too_large
from .floorplan import FREE, OCCUPIED, UNKNOWN
from .map_checks import MapLimits, check_file, shown

#: map_server's defaults, used for bare images.
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
#: Longest PGM/PPM header read (comments included), bytes.
_MAX_PNM_HEADER = 1 << 16
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNM_WHITESPACE = b" \t\n\v\f\r"
_IMAGE_HINT = "16 bytes a pixel of cso_tutorial.world.mapio.MAX_IMAGE_PIXELS, plus 1 MiB"
#: What PIL raises for a file it cannot read.
_UNREADABLE = (UnidentifiedImageError, OSError, SyntaxError, ValueError)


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
        raise ValueError(f"{path}: broken {magic.decode()} header {shown(tokens)}") from None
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


def _check_size(path: Path, width: int, height: int, limits: MapLimits) -> None:
    """Refuse an image of more than ``limits.max_image_pixels`` pixels."""
    if width * height > limits.max_image_pixels:
        raise ValueError(
            f"{path}: image is {width} x {height} = {width * height} pixels, above the limit of "
            f"{limits.max_image_pixels} pixels (cso_tutorial.world.mapio.MAX_IMAGE_PIXELS); crop "
            "the map or raise the limit"
        )


def _read_deep_pgm(
    path: Path, limits: MapLimits, magic: bytes, width: int, height: int, maxval: int, offset: int
):
    """Grey values of a PGM with maxval > 255 (two bytes a sample), scaled to [0, 255]."""
    n = width * height
    data = read_bytes(path, limits.max_image_bytes, "the image", _IMAGE_HINT)[offset:]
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


def _check_image_file(path: Path, limits: MapLimits) -> None:
    """Refuse a missing image, a folder, or a file larger than ``limits.max_image_bytes``."""
    check_file(path, "map image")
    size, limit = path.stat().st_size, limits.max_image_bytes
    if size > limit:
        raise ValueError(too_large(str(path), "the image file", size, limit, _IMAGE_HINT))


def read_image_within(path: Path, limits: MapLimits) -> tuple[np.ndarray, np.ndarray | None]:
    """Grey values (H, W) float in [0, 255] and an alpha mask (True = opaque) or None, of an
    image within ``limits`` (:func:`cso_tutorial.world.mapio.read_image` with the module's
    limits; its docstring says what is refused)."""
    _check_image_file(path, limits)
    pnm = _pnm_header(path)
    size = pnm[1:3] if pnm is not None else _png_size(path)
    if size is not None:
        _check_size(path, *size, limits)
    if pnm is not None and pnm[0] in (b"P2", b"P5") and pnm[3] > 255:
        return _read_deep_pgm(path, limits, *pnm), None
    return _read_with_pil(path, limits)


def _read_with_pil(path: Path, limits: MapLimits) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`read_image_within` of an image that PIL decodes (all but the deep PGMs)."""
    try:
        with warnings.catch_warnings():
            # PIL warns from 89 million pixels; max_image_pixels (smaller) is checked below.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(path)  # reads the header only
    except Image.DecompressionBombError as err:
        raise ValueError(
            f"{path}: image too large ({err}); the limit is {limits.max_image_pixels} pixels"
        ) from None
    except _UNREADABLE as err:
        raise ValueError(f"{path}: cannot read image ({err})") from err
    with img:
        _check_size(path, *img.size, limits)
        deep = img.mode.startswith("I;16") or (img.mode == "I" and img.format == "PNG")
        if img.mode in ("I", "F") and not deep:
            raise ValueError(
                f"{path}: unsupported pixel format {img.mode!r} ({img.format}); allowed: "
                "8-bit or 16-bit grey, RGB(A), palette or 1-bit images"
            )
        try:
            img.load()
            return _grey_and_alpha(img, deep)
        except _UNREADABLE as err:
            raise ValueError(f"{path}: cannot read image ({err})") from err


def _grey_and_alpha(img: Image.Image, deep: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """The loaded ``img``'s grey values in [0, 255] (``deep``: 16-bit samples) and its alpha
    mask, None when it has no transparency."""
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
