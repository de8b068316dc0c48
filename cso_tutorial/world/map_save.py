"""Write a :class:`~cso_tutorial.world.floorplan.FloorPlan` as a ROS map_server map: a YAML file
beside a PGM image with map_saver's grey levels (254 free, 0 occupied, 205 unknown).

Both files are written atomically (a complete temporary sibling, then moved over the name), so a
failure leaves every file either whole and new or as it was; loading the result with
:func:`~cso_tutorial.world.mapio.load_map` gives back the same plan.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np
import yaml
from PIL import Image

from .floorplan import FREE, OCCUPIED, FloorPlan
from .map_images import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH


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
