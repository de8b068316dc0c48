"""The 2D world: floor plans (generated or loaded), robots and lidars, the pymunk simulation and
a kinematic stand-in without physics."""

from .floorplan import FREE, OCCUPIED, SIZE_CATEGORIES, UNKNOWN, FloorPlan, size_category
from .generate import CATEGORIES, generate_floorplan
from .kinematic import KinematicWorld
from .lidar import Lidar, LidarScan, RayCaster
from .mapio import load_map, save_map
from .robots import (
    LIMO,
    PIONEER_3AT,
    PIONEER_LIDAR,
    ROBOTS,
    YDLIDAR_X2L,
    LidarSpec,
    RobotSpec,
    with_noise,
)
from .sim import StepResult, World, wrap_angle

__all__ = [
    "CATEGORIES",
    "FREE",
    "LIMO",
    "OCCUPIED",
    "PIONEER_3AT",
    "PIONEER_LIDAR",
    "ROBOTS",
    "SIZE_CATEGORIES",
    "UNKNOWN",
    "YDLIDAR_X2L",
    "FloorPlan",
    "KinematicWorld",
    "Lidar",
    "LidarScan",
    "LidarSpec",
    "RayCaster",
    "RobotSpec",
    "StepResult",
    "World",
    "generate_floorplan",
    "load_map",
    "save_map",
    "size_category",
    "with_noise",
    "wrap_angle",
]
