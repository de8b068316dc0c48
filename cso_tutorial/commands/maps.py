"""``show-map`` (a map, a robot and one scan to a PNG) and ``make-maps`` (the shipped maps).

Also the map options every map-reading command shares (:func:`add_map_arguments`,
:func:`plan_from_args`): ``--map`` (a ROS ``map_server`` YAML or a bare image), ``--resolution``
(metres per cell, needed by a bare image) and ``--start X Y YAW`` (metres, radians).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..files import atomic_savefig, check_output_dir
from ..settings import data_dir
from ..world.floorplan import FloorPlan
from ..world.generate import generate_floorplan
from ..world.mapio import check_file, load_map, save_map
from ..world.robots import LIMO, PIONEER_3AT, PIONEER_LIDAR, YDLIDAR_X2L, RobotSpec

#: The map ``show-map`` and ``explore`` use when none is given.
DEFAULT_MAP = "maps/middle-1.yaml"
#: The shipped generated maps: (category, seed), written by ``make-maps``.
SHIPPED_MAPS = [("small", 1), ("middle", 1), ("large", 1), ("super-large", 1)]


def default_map_path() -> Path:
    """The shipped map commands use without ``--map``."""
    return data_dir() / DEFAULT_MAP


def add_map_arguments(p: argparse.ArgumentParser, where=None) -> None:
    """Add ``--map``, ``--resolution`` and ``--start`` to a sub-parser.

    Args:
        p: The sub-parser.
        where: A mutually exclusive group to put ``--map`` in (``explore``: ``--map`` or
            ``--category``); ``p`` itself when None.
    """
    (where or p).add_argument("--map", help=f"ROS map YAML or image (default: data/{DEFAULT_MAP})")
    p.add_argument(
        "--resolution",
        type=float,
        help="metres per cell: required for a bare image, overrides a YAML's",
    )
    p.add_argument(
        "--start",
        type=float,
        nargs=3,
        metavar=("X", "Y", "YAW"),
        help="start pose in the map frame (metres, metres, radians; default: the map's)",
    )


def plan_from_args(args: argparse.Namespace, robot: RobotSpec) -> FloorPlan:
    """The floor plan of ``--map``/``--resolution``/``--start`` (or a generated one), checked.

    Raises:
        FileNotFoundError: ``--map`` names no file.
        ValueError: ``--map`` names a folder or a bad map file (see
            :func:`~cso_tutorial.world.mapio.load_map`); a bad resolution or start pose (not
            finite, off the free space, or the ``robot``'s footprint overlapping a wall there).
    """
    if getattr(args, "category", None):
        if args.resolution is not None:
            raise ValueError("--resolution applies to --map, not to a generated --category plan")
        plan = generate_floorplan(args.category, args.seed)
    else:
        path = Path(args.map) if args.map else default_map_path()
        check_file(path, "--map: map file")
        if path.suffix.lower() not in (".yaml", ".yml") and args.resolution is None:
            raise ValueError(
                f"--map {path}: a bare image has no resolution; pass --resolution "
                f"(metres per cell, e.g. --resolution 0.05) or a map_server YAML"
            )
        if args.resolution is not None and not (
            math.isfinite(args.resolution) and args.resolution > 0
        ):
            raise ValueError(
                f"--resolution must be a finite number > 0 (m/cell), got {args.resolution}"
            )
        plan = load_map(path, resolution=args.resolution)
    if args.start is not None:
        plan = plan_with_start(plan, tuple(args.start), robot)
    return plan


def plan_with_start(plan: FloorPlan, start: tuple[float, float, float], robot: RobotSpec):
    """``plan`` with ``start``, after checking the robot fits there (ValueError naming --start)."""
    from ..world.sim import World

    if not all(math.isfinite(v) for v in start):
        raise ValueError(f"--start: X Y YAW must be finite numbers, got {list(start)}")
    x, y, _ = start
    blocked = plan.obstacle_at(x, y)
    if blocked is not None:
        raise ValueError(
            f"--start: ({x:g}, {y:g}) m of {plan.name} is {blocked}, not on a free cell"
        )
    moved = plan.with_start(start)
    try:
        World(moved, robot)
    except ValueError as err:
        raise ValueError(f"--start: {err}") from None
    return moved


def show_map(args: argparse.Namespace) -> int:
    from matplotlib.figure import Figure

    from ..viz.plots import draw_floorplan, draw_robot, draw_scan
    from ..world.sim import World

    robot, lidar = (PIONEER_3AT, PIONEER_LIDAR) if args.robot == "pioneer" else (LIMO, YDLIDAR_X2L)
    plan = plan_from_args(args, robot)
    out = check_output_dir(args.out)
    world = World(plan, robot, lidar)
    scan = world.scan()
    ax = Figure(figsize=(6, 6 * plan.height_m / max(plan.width_m, 1e-9) + 0.5)).subplots()
    draw_floorplan(plan, ax=ax, title=f"{plan.name}: {robot.name} with {lidar.name}")
    draw_scan(ax, scan)
    draw_robot(ax, world.pose, robot)
    png = atomic_savefig(ax.figure, out / f"{plan.name}.png", dpi=120, bbox_inches="tight")
    h, w = plan.shape
    print(f"map:              {args.map or default_map_path()}")
    print(
        f"size:             {plan.width_m:.2f} x {plan.height_m:.2f} m ({w} x {h} cells at "
        f"{plan.resolution} m)"
    )
    print(f"free area:        {plan.free_area_m2:.1f} m^2")
    print(f"traversable area: {plan.traversable_area_m2:.1f} m^2")
    print(f"category:         {plan.size_category}")
    print(
        f"scan:             {int(scan.hit.sum())}/{len(scan.ranges)} beams hit, "
        f"min {scan.ranges.min():.2f} m"
    )
    print(f"wrote:            {png}")
    return 0


def make_maps(args: argparse.Namespace) -> int:
    from ..datasets import slam_like_map

    out = check_output_dir(args.out)
    for category, seed in SHIPPED_MAPS:
        plan = generate_floorplan(category, seed)
        path = save_map(plan, out / f"{plan.name}.yaml")
        print(f"{path}: {plan.traversable_area_m2:.1f} m^2 traversable ({plan.size_category})")
    slam, _ = slam_like_map()
    path = save_map(slam, out / f"{slam.name}.yaml", with_start=False)
    print(f"{path}: SLAM-like map, {slam.traversable_area_m2:.1f} m^2 traversable")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show-map", help="draw a map, a robot and one lidar scan to a PNG")
    add_map_arguments(p)
    p.add_argument("--robot", choices=("pioneer", "limo"), default="limo")
    p.add_argument("--out", default="out", help="folder for the PNG (default: out)")
    p.set_defaults(func=show_map)

    p = sub.add_parser("make-maps", help="regenerate the shipped floor plans in data/maps")
    p.add_argument("--out", default=str(data_dir() / "maps"))
    p.set_defaults(func=make_maps)
