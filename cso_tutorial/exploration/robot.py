"""The robot in its world: the regime's sensor on the robot, and a local step that drives and maps.

:func:`make_world` builds the pymunk :class:`~cso_tutorial.world.sim.World` of a plan with the
regime's range sensor at its mount (``ExplorationConfig.range_sensor`` and ``sensor_offset_m``);
:func:`sensor_of` copies that sensor for a stand-in world (the decision model's
:class:`~cso_tutorial.world.kinematic.KinematicWorld`). :func:`map_scan` integrates one scan into
the occupancy grid, and :func:`drive_and_map` is one local step: hold a command for ``dt``,
scan, integrate, and count it in the episode state. Any world with ``pose``, ``step(v, w)`` and
``scan(rng)`` serves.
"""

from __future__ import annotations

import numpy as np

from ..mapping.occupancy import OccupancyGrid
from ..world.floorplan import FloorPlan
from ..world.lidar import Lidar
from ..world.robots import with_noise
from ..world.sim import StepResult, World
from .config import ExplorationConfig
from .state import EpisodeState


def make_world(config: ExplorationConfig, plan: FloorPlan) -> World:
    """The pymunk world of ``plan`` with the regime's range sensor at its mount (the X2L
    datasheet noise added with ``config.lidar_noise``)."""
    spec = with_noise(config.range_sensor) if config.lidar_noise else config.range_sensor
    if config.sensor == "lidar":
        return World(plan, config.robot, spec, config.dt)
    world = World(plan, config.robot, None, config.dt)
    world.lidar = Lidar(spec, config.sensor_offset_m)
    return world


def sensor_of(world, config: ExplorationConfig) -> Lidar:
    """``world``'s range sensor (spec and mount) as a fresh :class:`Lidar`; a world without
    one: the regime's sensor of ``config``."""
    lidar = getattr(world, "lidar", None)
    if lidar is not None:
        return Lidar(lidar.spec, lidar.offset)
    spec = getattr(config, "range_sensor", config.lidar)
    return Lidar(spec, getattr(config, "sensor_offset_m", config.robot.lidar_offset))


def map_scan(
    world, grid: OccupancyGrid, pose: tuple[float, float, float], rng: np.random.Generator | None
) -> None:
    """Integrate one scan of ``world``'s sensor (noise drawn from ``rng`` if given) taken at
    ``pose`` into ``grid``."""
    grid.integrate(world.scan(rng), pose)


def drive_and_map(
    world, state: EpisodeState, v: float, w: float, rng: np.random.Generator | None
) -> StepResult:
    """One local step: hold ``(v, w)`` for ``dt`` seconds in ``world``, integrate one scan
    into ``state.grid``, and add the step to ``state``'s counters, path length and
    trajectory."""
    result = world.step(v, w)
    map_scan(world, state.grid, result.pose, rng)
    state.steps += 1
    state.path_m += result.distance
    state.trajectory.append((result.pose[0], result.pose[1]))
    return result
