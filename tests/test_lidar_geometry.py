"""The navigation lidar against analytic geometry.

The short-range navigation paper's robot is a Pioneer 3-AT with a 180-degree, 61-beam lidar of
range 10 m: beams every 3 degrees from -90 to +90 degrees. A beam at angle theta from the normal
of a straight wall at distance d reads d / cos(theta) when that is within 10 m, and a beam that
sees nothing within 10 m reads exactly 10.0 and is no hit. Every expected value below is written
from that specification (never read from the module's constants); the caster documents itself
as exact to 1e-6 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from cso_tutorial.world import FREE, OCCUPIED, PIONEER_3AT, PIONEER_LIDAR, FloorPlan, World
from cso_tutorial.world.lidar import Lidar, RayCaster

RANGE_M = 10.0  # the paper's lidar range
BEAMS = np.deg2rad(np.arange(-90, 91, 3))  # 61 beams, 3 degrees apart
TOL = 1e-6  # the caster's documented accuracy, metres


def expected_on_wall(d: float) -> tuple[np.ndarray, np.ndarray]:
    """Ranges and hit flags of the 61 beams facing an infinite straight wall d metres ahead."""
    cos = np.cos(BEAMS)
    along = np.where(cos > 1e-9, d / np.maximum(cos, 1e-9), np.inf)
    hit = along <= RANGE_M
    return np.where(hit, along, RANGE_M), hit


def scan_wall_ahead(d: float):
    """Scan from (0, 0) facing +x, a 20 cm thick wall from x = d, 100 m long."""
    caster = RayCaster(np.array([[d, -50.0, d + 0.2, 50.0]]))
    return Lidar(PIONEER_LIDAR).scan(caster, (0.0, 0.0, 0.0))


def test_the_navigation_lidar_has_61_beams_over_180_degrees():
    """Beam k points at -90 + 3 k degrees in the robot frame."""
    np.testing.assert_allclose(Lidar(PIONEER_LIDAR).angles, BEAMS, atol=1e-12)


def test_beams_on_a_wall_3_m_ahead_read_d_over_cos_theta():
    """d = 3: beams up to 72 degrees hit (3 / cos 72 = 9.708 m); from 75 degrees on
    (3 / cos 75 = 11.59 m) nothing is within range and they read 10.0."""
    scan = scan_wall_ahead(3.0)
    ranges, hit = expected_on_wall(3.0)
    assert int(hit.sum()) == 49  # -72 .. 72 degrees
    np.testing.assert_allclose(scan.ranges, ranges, atol=TOL, rtol=0)
    np.testing.assert_array_equal(scan.hit, hit)


def test_beams_that_see_nothing_within_10_m_read_exactly_10():
    """An empty world: every beam reads exactly 10.0 and none is a hit."""
    scan = Lidar(PIONEER_LIDAR).scan(RayCaster(np.zeros((0, 4))), (1.0, 2.0, 0.3))
    assert scan.ranges.tolist() == [10.0] * 61
    assert not scan.hit.any()


def test_a_wall_at_9_5_m_is_a_hit():
    """d = 9.5: the straight-ahead beam reads 9.5 m; beams up to 18 degrees hit
    (9.5 / cos 18 = 9.989 m), from 21 degrees (10.18 m) they do not: 13 hits."""
    scan = scan_wall_ahead(9.5)
    assert scan.ranges[30] == pytest.approx(9.5, abs=TOL)
    assert scan.hit[30]
    ranges, hit = expected_on_wall(9.5)
    assert int(hit.sum()) == 13
    np.testing.assert_allclose(scan.ranges, ranges, atol=TOL, rtol=0)
    np.testing.assert_array_equal(scan.hit, hit)


def test_a_wall_at_10_5_m_is_out_of_range():
    """d = 10.5: beyond the 10 m range for every beam: all read 10.0, no hit."""
    scan = scan_wall_ahead(10.5)
    assert scan.ranges.tolist() == [10.0] * 61
    assert not scan.hit.any()


def test_rotated_robot_facing_a_wall_reads_d_over_cos_theta():
    """Heading +90 degrees from (1, 2), a wall along y = 6: d = 4 from the lidar; beams up to 66
    degrees hit (4 / cos 66 = 9.834 m), from 69 degrees (11.16 m) they read 10.0."""
    caster = RayCaster(np.array([[-50.0, 6.0, 50.0, 6.2]]))
    scan = Lidar(PIONEER_LIDAR).scan(caster, (1.0, 2.0, np.pi / 2))
    ranges, hit = expected_on_wall(4.0)
    assert int(hit.sum()) == 45  # -66 .. 66 degrees
    np.testing.assert_allclose(scan.ranges, ranges, atol=TOL, rtol=0)
    np.testing.assert_array_equal(scan.hit, hit)


def test_pioneer_world_scan_sees_a_floor_plan_wall_at_its_analytic_distances():
    """The navigation envs' World (Pioneer 3-AT, lidar 0.16 m ahead of the centre) in a 10 x 24 m
    plan of 0.1 m cells with a wall from x = 6.0 m: the robot at (2.34, 12) facing +x has its
    lidar at (2.5, 12), d = 3.5 m. Beams up to 69 degrees hit (3.5 / cos 69 = 9.766 m); the
    map's top and bottom edges are 12 m away, so the wider beams read 10.0."""
    grid = np.full((240, 100), FREE, np.int8)  # rows are y, columns x
    grid[:, 60:65] = OCCUPIED  # x in [6.0, 6.5)
    plan = FloorPlan(grid, 0.1, start=(2.34, 12.0, 0.0), name="wall")
    world = World(plan, PIONEER_3AT, PIONEER_LIDAR)
    scan = world.scan()
    assert scan.origin == pytest.approx((2.5, 12.0), abs=1e-9)
    ranges, hit = expected_on_wall(3.5)
    assert int(hit.sum()) == 47  # -69 .. 69 degrees
    np.testing.assert_allclose(scan.ranges, ranges, atol=TOL, rtol=0)
    np.testing.assert_array_equal(scan.hit, hit)


def test_the_navigation_env_observes_this_lidar_scaled_by_its_10_m_range():
    """ShortRangeNavEnv's observation is 2 goal entries and the 61 ranges over 10 m: the lidar
    entries' upper bound is 10 m / 10 m = 1, and the env's scan has the 61 beams above."""
    import cso_tutorial.navigation as nav

    env = nav.ShortRangeNavEnv()
    env.reset(seed=0)
    assert env.observation_space.shape == (63,)
    np.testing.assert_allclose(env.observation_space.high[2:], 1.0, atol=1e-6)
    np.testing.assert_allclose(env.world.scan().angles, BEAMS, atol=1e-12)
