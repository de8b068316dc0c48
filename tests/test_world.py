"""Floor plans, map I/O, the lidar and the pymunk simulation."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from PIL import Image

from cso_tutorial.settings import data_dir
from cso_tutorial.world import (
    FREE,
    LIMO,
    OCCUPIED,
    PIONEER_3AT,
    PIONEER_LIDAR,
    UNKNOWN,
    YDLIDAR_X2L,
    FloorPlan,
    Lidar,
    RayCaster,
    World,
    generate_floorplan,
    load_map,
    save_map,
    size_category,
    with_noise,
)
from cso_tutorial.world.floorplan import merge_cells_to_boxes

RES = 0.05


def room(width_m: float, height_m: float, wall_cells: int = 2) -> FloorPlan:
    """A rectangular room: free interior, walls ``wall_cells`` thick, origin (0, 0)."""
    h, w = round(height_m / RES), round(width_m / RES)
    grid = np.full((h, w), OCCUPIED, np.int8)
    grid[wall_cells:-wall_cells, wall_cells:-wall_cells] = FREE
    return FloorPlan(grid, RES, name="room")


# --------------------------------------------------------------------------------- floor plans
def test_size_category_bounds():
    assert size_category(0.0) == "small"
    assert size_category(29.99) == "small"
    assert size_category(30.0) == "middle"
    assert size_category(100.0) == "large"
    assert size_category(260.0) == "super-large"
    with pytest.raises(ValueError):
        size_category(-1.0)


def test_areas_and_reachability():
    grid = np.full((20, 40), OCCUPIED, np.int8)
    grid[2:18, 2:18] = FREE  # 16 x 16 cells reachable
    grid[2:18, 22:38] = FREE  # an unconnected second room
    plan = FloorPlan(grid, 0.1, start=(1.0, 1.0, 0.0))
    assert plan.free_area_m2 == pytest.approx(2 * 16 * 16 * 0.01)
    assert plan.traversable_area_m2 == pytest.approx(16 * 16 * 0.01)
    assert plan.size_category == "small"


def test_boxes_cover_exactly_the_solid_cells():
    rng = np.random.default_rng(3)
    solid = rng.random((30, 40)) < 0.4
    boxes = merge_cells_to_boxes(solid)
    cover = np.zeros_like(solid, dtype=int)
    for i0, j0, i1, j1 in boxes:
        cover[i0:i1, j0:j1] += 1
    assert (cover == solid).all()  # disjoint and complete


def test_floorplan_rejects_bad_input():
    with pytest.raises(ValueError, match="resolution"):
        FloorPlan(np.zeros((5, 5), np.int8), 0.0)
    with pytest.raises(ValueError, match="no free cell"):
        FloorPlan(np.ones((5, 5), np.int8), 0.05)
    with pytest.raises(ValueError, match="values"):
        FloorPlan(np.full((5, 5), 7, np.int8), 0.05)


@pytest.mark.parametrize("category", ["small", "middle", "large", "super-large"])
def test_generated_plans_are_in_range_connected_and_seeded(category):
    from scipy import ndimage

    plan = generate_floorplan(category, 5)
    assert plan.size_category == category
    _, n = ndimage.label(plan.free)
    assert n == 1  # all free space connected
    assert plan.traversable_area_m2 == pytest.approx(plan.free_area_m2)
    again = generate_floorplan(category, 5)
    assert np.array_equal(plan.grid, again.grid) and plan.start == again.start
    other = generate_floorplan(category, 6)
    assert plan.grid.shape != other.grid.shape or not np.array_equal(plan.grid, other.grid)


def test_generate_rejects_unknown_category():
    with pytest.raises(ValueError, match="category must be one of"):
        generate_floorplan("huge", 0)


# ------------------------------------------------------------------------------------ map I/O
def test_yaml_pgm_round_trip(tmp_path):
    plan = generate_floorplan("small", 2)
    grid = plan.grid.copy()
    grid[:3, :3] = UNKNOWN
    # The start moves with the origin: a start off the map is refused on load.
    start = (plan.start[0] - 1.5, plan.start[1] + 2.25, plan.start[2])
    plan = FloorPlan(grid, plan.resolution, (-1.5, 2.25), start, [[-0.5, 3.25, 0.2]], "rt")
    path = save_map(plan, tmp_path / "rt.yaml")
    back = load_map(path)
    assert np.array_equal(back.grid, plan.grid)
    assert back.resolution == plan.resolution
    assert back.origin == plan.origin
    assert back.start == pytest.approx(plan.start)
    assert np.allclose(back.circles, plan.circles)


def write_yaml(tmp_path, grey: np.ndarray, **fields) -> object:
    Image.fromarray(grey.astype(np.uint8)).save(tmp_path / "m.pgm")
    meta = {
        "image": "m.pgm",
        "resolution": 0.05,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    meta.update(fields)
    meta = {k: v for k, v in meta.items() if v is not None}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(meta))
    return path


def test_map_server_semantics_and_flip(tmp_path):
    grey = np.full((4, 6), 254)
    grey[0, :] = 0  # top image row = occupied = highest y
    grey[1, 0] = 205  # unknown
    plan = load_map(write_yaml(tmp_path, grey))
    assert (plan.grid[-1] == OCCUPIED).all()
    assert plan.grid[-2, 0] == UNKNOWN
    assert plan.grid[0, 0] == FREE
    negated = load_map(write_yaml(tmp_path, 255 - grey, negate=1))
    assert np.array_equal(negated.grid, plan.grid)
    raw = np.full((4, 6), 0)
    raw[0, :] = 100
    raw[1, 0] = 255
    assert np.array_equal(load_map(write_yaml(tmp_path, raw, mode="raw")).grid, plan.grid)


def test_bare_image_needs_resolution(tmp_path):
    Image.fromarray(np.full((10, 10), 254, np.uint8)).save(tmp_path / "bare.png")
    with pytest.raises(ValueError, match="resolution"):
        load_map(tmp_path / "bare.png")
    plan = load_map(tmp_path / "bare.png", resolution=0.1)
    assert plan.free_area_m2 == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"resolution": None}, "missing required field 'resolution'"),
        ({"origin": None}, "missing required field 'origin'"),
        ({"image": None}, "missing required field 'image'"),
        ({"occupied_thresh": 1.5}, "'occupied_thresh' must be in \\[0.0, 1.0\\]"),
        ({"free_thresh": -0.1}, "'free_thresh' must be in \\[0.0, 1.0\\]"),
        ({"free_thresh": 0.7}, "must be below 'occupied_thresh'"),
        ({"resolution": 0.0}, "'resolution' must be > 0"),
        ({"resolution": -1}, "'resolution' must be in"),
        ({"mode": "fancy"}, "'mode' must be one of"),
    ],
)
def test_bad_yaml_fields_are_named(tmp_path, fields, match):
    path = write_yaml(tmp_path, np.full((8, 8), 254), **fields)
    with pytest.raises(ValueError, match=match) as err:
        load_map(path)
    assert "m.yaml" in str(err.value)


def test_missing_and_corrupt_images(tmp_path):
    path = write_yaml(tmp_path, np.full((8, 8), 254), image="nothere.pgm")
    with pytest.raises(FileNotFoundError, match="nothere.pgm"):
        load_map(path)
    (tmp_path / "bad.pgm").write_bytes(b"P5\n garbage that is not an image")
    path = write_yaml(tmp_path, np.full((8, 8), 254), image="bad.pgm")
    with pytest.raises(ValueError, match="bad.pgm"):
        load_map(path)
    with pytest.raises(FileNotFoundError, match="no_such.yaml"):
        load_map(tmp_path / "no_such.yaml")


def test_map_without_free_cell_is_named(tmp_path):
    path = write_yaml(tmp_path, np.zeros((8, 8)))
    with pytest.raises(ValueError, match="m.yaml.*no free cell"):
        load_map(path)


def test_shipped_maps_load_in_their_category():
    for category in ("small", "middle", "large", "super-large"):
        plan = load_map(data_dir() / "maps" / f"{category}-1.yaml")
        assert plan.size_category == category
        assert np.array_equal(plan.grid, generate_floorplan(category, 1).grid)


def test_slam_like_map_loads_and_simulates():
    """The shipped SLAM-like map: unknown outside, arbitrary origin, fuzzy walls; it simulates."""
    plan = load_map(data_dir() / "maps" / "slam-like-office.yaml")
    assert plan.origin[0] < 0 and plan.origin[1] < 0
    assert (plan.grid == UNKNOWN).mean() > 0.1  # the outside and furniture interiors
    assert plan.grid[0, 0] == UNKNOWN
    world = World(plan, LIMO, YDLIDAR_X2L, dt=0.25)
    rng = np.random.default_rng(0)
    for _ in range(1000):
        result = world.step(LIMO.v_max, rng.uniform(-1, 1))
        assert not footprint_overlap(plan, result.pose, LIMO, shrink=0.01)
    x, y, _ = world.pose
    rays = world.caster.cast(x, y, np.linspace(-np.pi, np.pi, 720), 1e3)
    assert np.isfinite(rays).all()  # closed: unknown space is solid, no ray leaves the map


# -------------------------------------------------------------------------------------- lidar
def test_lidar_exact_in_rectangular_room():
    plan = room(6.0, 4.0)  # interior x in [0.1, 5.9], y in [0.1, 3.9]
    lidar = Lidar(YDLIDAR_X2L)
    caster = RayCaster(plan.boxes)
    x, y, th = 2.3, 1.7, 0.4
    scan = lidar.scan(caster, (x, y, th))
    a = th + scan.angles
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (5.9 - x) / c, (0.1 - x) / c)
        ty = np.where(s > 0, (3.9 - y) / s, (0.1 - y) / s)
    expected = np.minimum(np.abs(tx), np.abs(ty))
    assert np.abs(scan.ranges - expected).max() < 1e-6
    assert scan.hit.all()


def test_lidar_exact_in_polygonal_room():
    """An L-shaped (rectilinear polygon) room: distances by exact polygon-edge intersection."""
    grid = np.full((80, 80), OCCUPIED, np.int8)
    grid[2:78, 2:38] = FREE  # vertical bar, x in [0.1, 1.9], y in [0.1, 3.9]
    grid[2:30, 2:78] = FREE  # horizontal bar, x in [0.1, 3.9], y in [0.1, 1.5]
    plan = FloorPlan(grid, RES)
    poly = np.array([[0.1, 0.1], [3.9, 0.1], [3.9, 1.5], [1.9, 1.5], [1.9, 3.9], [0.1, 3.9]])
    x, y = 1.0, 1.0
    lidar = Lidar(YDLIDAR_X2L)
    scan = lidar.scan(RayCaster(plan.boxes), (x, y, 0.0))
    d = np.stack([np.cos(scan.angles), np.sin(scan.angles)], axis=1)
    best = np.full(len(d), np.inf)
    for k in range(len(poly)):
        p, q = poly[k], poly[(k + 1) % len(poly)]
        e = q - p
        denom = d[:, 0] * e[1] - d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((p[0] - x) * e[1] - (p[1] - y) * e[0]) / denom
            u = ((p[0] - x) * d[:, 1] - (p[1] - y) * d[:, 0]) / denom
        ok = (np.abs(denom) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        best = np.where(ok, np.minimum(best, t), best)
    assert np.abs(scan.ranges - best).max() < 1e-6


def test_lidar_min_max_range_offset_and_circles():
    plan = room(30.0, 3.0)
    lidar = Lidar(PIONEER_LIDAR, offset=0.16)
    caster = RayCaster(plan.boxes, [[1.5, 1.5, 0.25]])
    scan = lidar.scan(caster, (1.0, 1.5, 0.0))
    mid = len(scan.angles) // 2
    assert scan.angles[mid] == pytest.approx(0.0)
    # Straight ahead from the lidar at x = 1.16: circle surface at x = 1.25.
    assert scan.ranges[mid] == pytest.approx(1.25 - 1.16, abs=1e-9)
    far = lidar.scan(RayCaster(plan.boxes), (1.0, 1.5, 0.0))
    assert not far.hit[mid] and far.ranges[mid] == PIONEER_LIDAR.range_max  # 28 m > 10 m
    close = lidar.scan(RayCaster(plan.boxes), (29.75, 1.5, 0.0))  # wall 0.04 m ahead of lidar
    assert close.hit[mid] and close.ranges[mid] == PIONEER_LIDAR.range_min
    assert len(scan.angles) == 61 and np.allclose(np.diff(np.degrees(scan.angles)), 3.0)


def test_lidar_noise_is_seeded_and_sized():
    plan = room(6.0, 4.0)
    lidar = Lidar(with_noise(YDLIDAR_X2L))
    caster = RayCaster(plan.boxes)
    clean = Lidar(YDLIDAR_X2L).scan(caster, (3.0, 2.0, 0.0)).ranges
    a = lidar.scan(caster, (3.0, 2.0, 0.0), np.random.default_rng(1)).ranges
    b = lidar.scan(caster, (3.0, 2.0, 0.0), np.random.default_rng(1)).ranges
    assert np.array_equal(a, b)
    err = (a - clean) / (0.035 * clean)
    assert 0.8 < err.std() < 1.2  # all beams beyond 1 m: 3.5 % noise


# --------------------------------------------------------------------------------- simulation
def footprint_overlap(plan: FloorPlan, pose, robot, shrink: float) -> bool:
    """Does the footprint, shrunk by ``shrink`` metres, cover any solid cell? (1 cm samples)."""
    hl, hw = robot.length / 2 - shrink, robot.width / 2 - shrink
    u, v = np.meshgrid(np.linspace(-hl, hl, 40), np.linspace(-hw, hw, 30))
    x, y, th = pose
    px = x + u * np.cos(th) - v * np.sin(th)
    py = y + u * np.sin(th) + v * np.cos(th)
    i, j = plan.world_to_cell(px.ravel(), py.ravel())
    inside = plan.in_bounds_cell(i, j)
    if not inside.all():
        return True
    return bool(plan.solid[i, j].any())


@pytest.mark.parametrize(("robot", "lidar"), [(PIONEER_3AT, PIONEER_LIDAR), (LIMO, YDLIDAR_X2L)])
def test_never_through_walls_at_top_speed(robot, lidar):
    plan = generate_floorplan("middle", 3)
    world = World(plan, robot, None, dt=0.1)
    rng = np.random.default_rng(0)
    collisions = 0
    for _ in range(20_000 if robot is PIONEER_3AT else 10_000):
        # Top speed most of the time, random turns: it meets walls constantly.
        result = world.step(robot.v_max if rng.random() < 0.9 else 0.0, rng.uniform(-1, 1))
        collisions += result.collided
        assert not footprint_overlap(plan, result.pose, robot, shrink=0.01)
    assert collisions > 100  # the robot really did press against walls


def test_same_plan_same_trajectory():
    plan = generate_floorplan("small", 4)

    def run():
        world = World(plan, LIMO, YDLIDAR_X2L)
        rng = np.random.default_rng(7)
        poses = [world.step(rng.uniform(0, 1), rng.uniform(-1, 1)).pose for _ in range(300)]
        return np.array(poses), world.scan().ranges

    (p1, s1), (p2, s2) = run(), run()
    assert np.array_equal(p1, p2) and np.array_equal(s1, s2)


def test_reset_in_collision_is_a_clear_error():
    plan = room(4.0, 4.0)
    world = World(plan, PIONEER_3AT, PIONEER_LIDAR)
    with pytest.raises(ValueError, match="overlaps a wall"):
        world.reset((0.2, 2.0, 0.0))
    pose = world.reset((2.0, 2.0, 0.5))
    assert pose == pytest.approx((2.0, 2.0, 0.5))


def test_step_follows_diff_drive_kinematics_in_free_space():
    world = World(room(10.0, 10.0), LIMO, None, dt=0.1)
    world.reset((5.0, 5.0, 0.0))
    for _ in range(10):
        result = world.step(0.5, 0.0)
    assert result.pose == pytest.approx((5.5, 5.0, 0.0), abs=1e-9)
    assert not result.collided
    assert result.distance == pytest.approx(0.05, abs=1e-9)
    for _ in range(10):
        world.step(0.0, 1.0)  # one second at 1 rad/s, in place: no drift from the old command
    assert world.pose == pytest.approx((5.5, 5.0, 1.0), abs=1e-9)
    # Commands beyond the limits are clipped to them.
    assert world.clip_command(3.0, -9.0) == (LIMO.v_max, -LIMO.w_max)
    assert world.clip_command(-1.0, 0.0) == (0.0, 0.0)


def test_sparse_and_dense_ray_casting_agree_exactly():
    """The angular culling for big maps returns what the dense slab test returns."""
    from cso_tutorial.world import lidar as lidar_module

    plan = load_map(data_dir() / "maps" / "slam-like-office.yaml")
    caster = RayCaster(plan.boxes, [[plan.start[0] + 1.0, plan.start[1], 0.2]])
    rng = np.random.default_rng(0)
    ii, jj = np.nonzero(plan.reachable)
    limit = lidar_module.DENSE_LIMIT
    try:
        for spec in (YDLIDAR_X2L, PIONEER_LIDAR):
            for _ in range(50):
                k = rng.integers(len(ii))
                x, y = (float(v) for v in plan.cell_to_world(ii[k], jj[k]))
                directions = rng.uniform(-np.pi, np.pi) + spec.angles()
                lidar_module.DENSE_LIMIT = 10**12
                dense = caster.cast(x, y, directions, spec.range_max)
                lidar_module.DENSE_LIMIT = 0
                sparse = caster.cast(x, y, directions, spec.range_max)
                assert np.array_equal(dense, sparse)
    finally:
        lidar_module.DENSE_LIMIT = limit


def test_scan_needs_a_lidar():
    world = World(room(4.0, 4.0), LIMO, None)
    with pytest.raises(ValueError, match="no lidar"):
        world.scan()
