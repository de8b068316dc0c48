"""The depth regime: the LIMO's depth camera as a 2D fan, its mapping rules, the regime's config,
the local policy's turning rules, the look-around and the start poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cso_tutorial.exploration import (
    REGIMES,
    STEP_BUDGET,
    STEP_BUDGETS,
    ExplorationConfig,
    ExplorationEnv,
    make_config,
    make_policy,
    run_episode,
    start_pose,
)
from cso_tutorial.exploration.env import step_budget
from cso_tutorial.mapping.occupancy import OccupancyGrid
from cso_tutorial.planning.fmm import traversable_map
from cso_tutorial.planning.local_policy import (
    LocalPolicy,
    LocalPolicyConfig,
    Safety,
    Status,
    arc_poses,
)
from cso_tutorial.world import FloorPlan, generate_floorplan
from cso_tutorial.world.floorplan import FREE, OCCUPIED
from cso_tutorial.world.lidar import Lidar, LidarScan, RayCaster
from cso_tutorial.world.robots import (
    DEPTH_BEAMS,
    LIMO,
    ORBBEC_DABAI,
    YDLIDAR_X2L,
    LidarSpec,
    depth_camera,
)

#: A 3 m x 3 m room (inner faces at x, y = 0 and 3), walls 0.1 m thick.
ROOM = np.array(
    [
        [-0.1, -0.1, 0.0, 3.1],
        [3.0, -0.1, 3.1, 3.1],
        [-0.1, -0.1, 3.1, 0.0],
        [-0.1, 3.0, 3.1, 3.1],
    ]
)


# ----------------------------------------------------------------------------- the sensor
def test_dabai_spec_is_the_datasheet_fan():
    assert ORBBEC_DABAI.fov == pytest.approx(math.radians(67.9))
    assert (ORBBEC_DABAI.range_min, ORBBEC_DABAI.range_max) == (0.3, 3.0)
    assert ORBBEC_DABAI.n_beams == DEPTH_BEAMS == 120
    assert ORBBEC_DABAI.invalid_below_min and not YDLIDAR_X2L.invalid_below_min
    angles = ORBBEC_DABAI.angles()
    assert angles[0] == pytest.approx(-ORBBEC_DABAI.fov / 2)
    assert angles[-1] == pytest.approx(ORBBEC_DABAI.fov / 2)
    assert LIMO.camera_offset == 0.1 and LIMO.lidar_offset == 0.0
    assert depth_camera(60).n_beams == 60 and depth_camera(60).fov == ORBBEC_DABAI.fov


@pytest.mark.parametrize("bad", [0, 641, 2.5, True, "120"])
def test_depth_camera_beams_are_checked(bad):
    with pytest.raises(ValueError, match="n_beams"):
        depth_camera(bad)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(n_beams=0), "n_beams"),
        (dict(fov=0.0), "fov"),
        (dict(fov=7.0), "fov"),
        (dict(range_min=3.0), "range_min"),
    ],
)
def test_lidar_spec_rejects_bad_fields(kwargs, field):
    base = dict(name="x", fov=1.0, n_beams=10, range_min=0.1, range_max=3.0)
    with pytest.raises(ValueError, match=field):
        LidarSpec(**{**base, **kwargs})


@pytest.mark.parametrize("heading", [0.0, 0.5 * math.pi])
def test_depth_fan_matches_analytic_distances_in_a_room(heading):
    caster = RayCaster(ROOM)
    cam = Lidar(ORBBEC_DABAI, LIMO.camera_offset)
    # Facing the far wall 1.9 m ahead of the camera: range 1.9 / cos(beam angle), all < 3 m.
    pose = (1.0, 1.5, 0.0) if heading == 0.0 else (1.5, 1.0, heading)
    scan = cam.scan(caster, pose)
    assert scan.origin == pytest.approx((1.1, 1.5) if heading == 0.0 else (1.5, 1.1))
    np.testing.assert_allclose(scan.ranges, 1.9 / np.cos(ORBBEC_DABAI.angles()), atol=1e-9)
    assert scan.hit.all() and scan.valid is not None and scan.valid.all()


def test_depth_fan_sees_nothing_outside_its_field_of_view():
    cam = Lidar(ORBBEC_DABAI, LIMO.camera_offset)
    pose = (1.0, 1.5, 0.0)  # camera at (1.1, 1.5), looking along +x
    empty = cam.scan(RayCaster(ROOM), pose)
    half = ORBBEC_DABAI.fov / 2

    def post(angle, dist=0.8, r=0.05):  # a small box at a bearing from the camera
        x, y = 1.1 + dist * math.cos(angle), 1.5 + dist * math.sin(angle)
        return [x - r, y - r, x + r, y + r]

    outside = [post(math.pi), post(half + 0.15), post(-half - 0.15), post(0.5 * math.pi)]
    scan = cam.scan(RayCaster(np.vstack([ROOM, outside])), pose)
    np.testing.assert_array_equal(scan.ranges, empty.ranges)
    inside = cam.scan(RayCaster(np.vstack([ROOM, [post(0.5 * half)]])), pose)
    near = np.abs(ORBBEC_DABAI.angles() - 0.5 * half) < 0.03
    assert (inside.ranges[near] < 0.8).all() and (inside.ranges[~near] <= empty.ranges[~near]).all()


def test_too_close_returns_are_invalid_and_far_ones_read_range_max():
    cam = Lidar(ORBBEC_DABAI, LIMO.camera_offset)
    # A wall 0.2 m ahead of the camera: every beam returns closer than 0.3 m.
    wall = np.array([[1.3, 0.0, 1.4, 3.0]])
    scan = cam.scan(RayCaster(wall), (1.0, 1.5, 0.0))
    assert not scan.valid.any()
    np.testing.assert_array_equal(scan.ranges, 0.3)  # reported as range_min, flagged invalid
    # Nothing within 3 m: every beam reads range_max, no hit, valid.
    far = cam.scan(RayCaster(np.zeros((0, 4))), (1.0, 1.5, 0.0))
    np.testing.assert_array_equal(far.ranges, 3.0)
    assert not far.hit.any() and far.valid.all()
    # The lidar keeps its rule: a too-close return reads range_min, is a hit, no valid flags.
    lidar = Lidar(YDLIDAR_X2L).scan(RayCaster(np.array([[1.05, 1.45, 1.1, 1.55]])), (1, 1.5, 0))
    assert lidar.valid is None and lidar.ranges.min() == YDLIDAR_X2L.range_min


# ------------------------------------------------------------------------ the grid rules
def _grid() -> OccupancyGrid:
    return OccupancyGrid((20, 80), 0.05, (0.0, 0.0))


def _beam(rng_m, hit, valid, origin=(0.525, 0.525)) -> LidarScan:
    return LidarScan(
        np.array([0.0]), np.array([rng_m]), np.array([hit]), origin, 0.0, np.array([valid])
    )


def test_an_out_of_range_beam_marks_free_up_to_range_max_and_nothing_occupied():
    grid = _grid()
    grid.integrate(_beam(3.0, False, True))  # along row 10 from x = 0.525 to 3.525 m
    assert grid.free[10, 10:71].all() and not grid.known[10, 71:].any()
    assert not grid.occupied.any()
    assert np.count_nonzero(grid.known) == 61


def test_a_too_close_beam_marks_nothing():
    grid = _grid()
    grid.integrate(_beam(0.3, True, False))
    # Only the sensor's own cell (the robot stands there) is known.
    assert np.count_nonzero(grid.known) == 1 and grid.free[10, 10]
    assert not grid.occupied.any()


def test_invalid_beams_are_left_out_of_a_mixed_scan():
    angles = np.array([-0.5, 0.0, 0.5])
    ranges = np.array([1.0, 0.3, 3.0])
    hit = np.array([True, True, False])
    valid = np.array([True, False, True])
    mixed, only_valid = _grid(), _grid()
    mixed.integrate(LidarScan(angles, ranges, hit, (1.0, 0.5), 0.3, valid))
    only_valid.integrate(LidarScan(angles[valid], ranges[valid], hit[valid], (1.0, 0.5), 0.3))
    np.testing.assert_array_equal(mixed.log_odds, only_valid.log_odds)
    assert mixed.occupied.sum() == 1  # the valid hit only


# --------------------------------------------------------------------------- the regimes
def test_config_names_the_regime_and_picks_the_sensor():
    assert set(REGIMES) == {"lidar", "depth"} and ExplorationConfig().sensor == "depth"
    lidar, depth = make_config(sensor="lidar"), make_config(sensor="depth")
    assert lidar.range_sensor is YDLIDAR_X2L and lidar.sensor_offset_m == 0.0
    assert depth.range_sensor is ORBBEC_DABAI and depth.sensor_offset_m == 0.1
    assert lidar.local.robust_turns and not lidar.looks_around
    assert depth.local.robust_turns and depth.looks_around
    off = make_config(
        sensor="depth", look_around=False, local=LocalPolicyConfig(robust_turns=False)
    )
    assert not off.looks_around and not off.local.robust_turns
    with pytest.raises(ValueError, match="ExplorationConfig.sensor must be one of lidar, depth"):
        make_config(sensor="sonar")


def test_step_budgets_by_regime():
    plan = generate_floorplan("small", 1)
    assert STEP_BUDGET is STEP_BUDGETS["lidar"]
    for sensor in REGIMES:
        assert step_budget(make_config(sensor=sensor), plan) == STEP_BUDGETS[sensor]["small"]
        assert all(STEP_BUDGETS[sensor][c] >= STEP_BUDGET[c] for c in STEP_BUDGET)
    assert step_budget(make_config(sensor="depth", max_steps=7), plan) == 7


def test_the_env_maps_with_the_camera_fan():
    plan = _open_room(start=(2.0, 2.0, 0.0))
    env = ExplorationEnv(plan=plan, config=make_config(sensor="depth", map_channels=False))
    env.reset(seed=0)
    assert env.world.lidar.spec is ORBBEC_DABAI and env.world.lidar.offset == 0.1
    ii, jj = np.nonzero(env.grid.known)
    x, y = plan.cell_to_world(ii, jj)
    dx, dy = x - 2.1, y - 2.0
    dist, bearing = np.hypot(dx, dy), np.abs(np.arctan2(dy, dx))
    # Every known cell centre lies within 3 m of the camera and within half a cell diagonal of
    # the fan's wedge (a beam may clip a cell whose centre is just outside it).
    assert (dist <= 3.0 + 0.04).all()
    outside = np.maximum(bearing - ORBBEC_DABAI.fov / 2, 0.0)
    assert (dist * np.sin(np.minimum(outside, 0.5 * np.pi)) <= 0.036).all()
    assert np.count_nonzero(env.grid.known) > 1500  # the fan, about 5 m^2


def _open_room(start, size=(100, 100), walls=()) -> FloorPlan:
    grid = np.full(size, FREE, np.int8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = OCCUPIED
    for i0, i1, j0, j1 in walls:
        grid[i0:i1, j0:j1] = OCCUPIED
    return FloorPlan(grid, 0.05, start=start, name="room")


def test_a_start_facing_a_close_wall_spins_until_a_frontier_shows():
    # The camera (0.1 m ahead of the centre at x = 2.0) is 0.15 m from a wall at x = 2.25.
    plan = _open_room(start=(2.0, 2.5, 0.0), walls=[(1, 99, 45, 47)])
    cfg = make_config(sensor="depth", map_channels=False)
    env = ExplorationEnv(plan=plan, config=cfg)
    obs, info = env.reset(seed=0)
    curve = info["local_curve"]
    assert curve["step"][0] == 0 and curve["step"][-1] == info["steps"] >= 1
    assert obs["action_mask"].any()
    # The lidar regime would have ended here; the look-around is off there.
    lidar = ExplorationEnv(plan=plan, config=make_config(sensor="lidar", map_channels=False))
    _, linfo = lidar.reset(seed=0)
    assert "local_curve" not in linfo
    r = run_episode(env, make_policy("greedy-info"), seed=0)
    assert r.step[0] == 0 and np.all(np.diff(r.step) == 1) and r.final_coverage > 0.5


def test_greedy_info_covers_a_small_scene_in_the_depth_regime():
    plan = generate_floorplan("small", 200)
    env = ExplorationEnv(plan=plan, config=make_config(sensor="depth", map_channels=False))
    r = run_episode(env, make_policy("greedy-info"), seed=0)
    assert r.final_coverage >= 0.95 and r.steps <= STEP_BUDGETS["depth"]["small"]
    assert r.sensor == "depth" and r.summary()["sensor"] == "depth"


def test_the_lidar_regime_is_unchanged():
    """Seeded lidar episodes of the test split, recorded before the depth regime existed."""
    cases = [
        ("greedy-dist", "small", 300, None, [1, 0], 7, 0.9814905494075017),
        ("greedy-info", "middle", 300, 400, [5, 2, 2, 0, 0, 1, 3, 1, 0, 0], 94, 0.9803558774899614),
    ]
    for policy, category, seed, max_steps, actions, steps, coverage in cases:
        cfg = make_config(sensor="lidar", max_steps=max_steps, map_channels=False)
        env = ExplorationEnv(plan=generate_floorplan(category, seed), config=cfg)
        pol = make_policy(policy, seed=0)
        obs, info = env.reset(seed=0)
        taken, done = [], False
        while not done:
            a, _ = pol.act(obs, info)
            taken.append(a)
            obs, _, term, trunc, info = env.step(a)
            done = term or trunc
        assert taken == actions and info["steps"] == steps and info["coverage"] == coverage


# ----------------------------------------------------------------------- the local policy
def _policy(robust: bool) -> LocalPolicy:
    return LocalPolicy(LIMO, 0.25, 0.05, (0.0, 0.0), LocalPolicyConfig(robust_turns=robust))


def _wall_above(y_row: int = 25) -> np.ndarray:
    occ = np.zeros((60, 60), bool)
    occ[y_row, 10:40] = True  # a wall whose face is at y = 1.25 m
    return occ


def test_look_command_turns_towards_the_point_the_shorter_way():
    lp, occ = _policy(False), np.zeros((60, 60), bool)
    left = lp.look_command((1.5, 1.5, 0.0), (1.5, 2.5), occ)
    right = lp.look_command((1.5, 1.5, 0.0), (1.5, 0.5), occ)
    assert left.status == right.status == Status.MOVING
    assert left.v == right.v == 0.0 and left.w == LIMO.w_max and right.w == -LIMO.w_max


def test_look_command_is_stuck_when_no_turn_is_safe():
    occ = np.zeros((60, 60), bool)
    occ[[27, 33], :] = True  # faces 0.125 m either side: narrower than the turning circle
    cmd = _policy(True).look_command((1.5, 1.525, 0.0), (1.5, 2.5), occ)
    assert cmd.status == Status.STUCK and (cmd.v, cmd.w) == (0.0, 0.0)


def test_robust_turns_keep_turning_the_way_they_started():
    occ = np.zeros((60, 60), bool)
    for robust, want in ((False, -1.0), (True, 1.0)):
        lp = _policy(robust)
        assert lp.look_command((1.5, 1.5, 0.0), (1.5, 2.5), occ).w > 0  # starts to the left
        # The next point is 2 rad to the right: the plain rule turns back, the robust one goes on.
        point = (1.5 + math.cos(-2.0), 1.5 + math.sin(-2.0))
        assert math.copysign(1.0, lp.look_command((1.5, 1.5, 0.0), point, occ).w) == want


def test_robust_turns_check_a_turn_in_place_with_the_bare_footprint():
    # The wall's face is 0.21 m from the centre: beyond the footprint's corners (0.195 m) but
    # within them plus the 0.02 m margin. Turning left from 0.4 rad sweeps the inflated corner
    # through the wall, the bare one clear of it.
    pose, occ = (1.025, 1.04, 0.4), _wall_above()
    point = (1.025 + math.cos(1.97), 1.04 + math.sin(1.97))
    assert _policy(True).look_command(pose, point, occ).w > 0
    assert _policy(False).look_command(pose, point, occ).w < 0  # only the other way is safe


def test_robust_turns_skip_a_hair_turn_when_the_arcs_are_blocked():
    plain, robust = _policy(False), _policy(True)
    assert (0.0, pytest.approx(0.04)) in plain._candidates(1.0, 1.0, 1.4, 1.0, 0.01)
    assert all(v > 0 for v, _ in robust._candidates(1.0, 1.0, 1.4, 1.0, 0.01))
    big = robust._candidates(1.0, 1.0, 1.4, 1.0, 0.3)
    assert big[-1][0] == 0.0  # larger errors keep the turn


# ------------------------------------------------------------------------- start poses
def test_start_poses_depend_on_the_scene_and_the_episode_only():
    plan = generate_floorplan("middle", 200)
    assert start_pose(plan, 0) == tuple(plan.start)
    a, b = start_pose(plan, 1), start_pose(plan, 2)
    assert a == start_pose(plan, 1, make_config(sensor="depth")) and a != b
    other = generate_floorplan("middle", 201)
    assert start_pose(other, 1) != a
    trav = traversable_map(plan.free, plan.solid, LIMO.radius + 0.02, plan.resolution)
    for x, y, th in (a, b):
        i, j = plan.world_to_cell(x, y)
        assert trav[i, j] and plan.reachable[i, j] and -math.pi <= th < math.pi


@pytest.mark.parametrize("bad", [-1, 1.5, True, "1"])
def test_start_pose_episode_is_checked(bad):
    with pytest.raises(ValueError, match="episode must be an integer >= 0"):
        start_pose(generate_floorplan("small", 1), bad)


def test_reset_takes_an_explicit_start():
    plan = generate_floorplan("small", 200)
    env = ExplorationEnv(plan=plan, config=make_config(sensor="depth", map_channels=False))
    pose = start_pose(plan, 1)
    env.reset(seed=1, options={"start": pose})
    assert env.start == pytest.approx(pose) and env.trajectory[0] == pytest.approx(pose[:2])
    with pytest.raises(ValueError, match="options\\['start'\\]"):
        env.reset(seed=1, options={"start": (1.0, 2.0)})


def test_a_wedged_robot_drives_clear_instead_of_turning_on_the_spot():
    occ = _wall_above()
    pose = (1.025, 1.02, 0.0)  # the wall's face 0.23 m above the centre, just past the band
    plain, robust = _policy(False), _policy(True)
    arcs = [(0.5, 0.0), (0.25, 0.0), (0.0, 0.5)]
    assert not plain._wedged(0.1, None, arcs)
    robust._no_progress = 2
    assert not robust._wedged(0.1, None, arcs)
    robust._no_progress = 3  # half of stuck_steps = 6
    assert robust._wedged(0.1, None, arcs)  # the arcs were blocked, no progress for 3 steps
    assert not robust._wedged(0.1, None, [(0.0, 0.5)])  # a plain turn, never reversed
    safety = Safety(robust, pose, occ)
    v, w = robust._escape(pose, safety, (0.0, 0.5))
    assert v > 0 and safety.ok(v, w)
    end = safety.clearance(arc_poses(pose, v, w, 0.25, 1))[0]
    assert end > safety.clearance(np.array([pose]))[0]  # it gains clearance


def test_a_wedged_robot_turns_one_way_until_it_can_drive_clear():
    # Below a wall's right end, 0.2 m from its face (inside the 0.215 m inflation band, where no
    # forward command may come closer), facing the wall a little to the right of straight up.
    # Turning right reaches a heading along the face sooner than turning left: the escape turns
    # right at w_max on every call until a forward command is safe, then drives it.
    occ = _wall_above()
    lp = _policy(True)
    x, y, th = 1.9, 1.05, 1.3
    signs = []
    for _ in range(30):
        safety = Safety(lp, (x, y, th), occ)
        assert not any(safety.ok(v, w) for v, w in lp._forward_lattice()) or signs
        v, w = lp._escape((x, y, th), safety, (0.0, 0.0))
        if v > 0.0:
            assert safety.ok(v, w)
            break
        assert abs(w) == LIMO.w_max
        signs.append(math.copysign(1.0, w))
        th += w * lp.dt
    else:
        pytest.fail("the escape never found a safe forward command")
    assert signs and set(signs) == {-1.0}


@pytest.mark.parametrize(
    "sensor, policy, category, plan_seed, episode",
    [("depth", "frontier-cost", "middle", 306, 1), ("lidar", "random", "large", 306, 1)],
)
def test_episodes_once_wedged_at_a_wall_end_now_explore(
    sensor, policy, category, plan_seed, episode
):
    # Before the escape turned one way, each of these robots swung between two headings at a
    # wall end until every frontier was blacklisted from there (coverage 0.58 and 0.17).
    from cso_tutorial.evaluation.runner import Task, run_task

    task = Task(
        policy=policy,
        scene=f"{category}-{plan_seed}",
        category=category,
        seed=episode,
        plan_category=category,
        plan_seed=plan_seed,
        sensor=sensor,
    )
    assert run_task(task).row["final_coverage"] >= 0.95
