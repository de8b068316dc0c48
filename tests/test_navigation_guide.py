"""The map guide: marking lidar hits, Fast Marching on them, the waypoint, and the env option."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cso_tutorial.navigation.baseline import GapFollower
from cso_tutorial.navigation.envs import R_SCALE, ShortRangeNavEnv, goal_range_bearing
from cso_tutorial.navigation.evaluate import run_episode
from cso_tutorial.navigation.guide import GUIDE_SETTINGS, MapGuide, scan_cells
from cso_tutorial.navigation.observations import ObservationOptions
from cso_tutorial.world.robots import PIONEER_3AT, PIONEER_LIDAR

MAX = PIONEER_LIDAR.range_max


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"cell": 0.0}, "cell must be a finite number > 0 metres, got 0.0"),
        ({"carrot": float("nan")}, "carrot must be a finite number > 0"),
        ({"clearance": -0.1}, "clearance must be a finite number >= 0 metres"),
        ({"replan_every": 0}, "replan_every must be an int >= 1, got 0"),
        ({"replan_every": True}, "replan_every must be an int >= 1"),
        ({"replan": "always"}, r"replan must be one of \('marks', 'route'\), got 'always'"),
        ({"reach": 0.0}, "reach must be a finite number > 0 metres, got 0.0"),
    ],
)
def test_bad_guide_arguments_raise_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MapGuide(**kwargs)


def test_the_env_rejects_an_unknown_guide_before_building_anything():
    with pytest.raises(
        ValueError, match=r"guide must be one of \('none', 'map', 'map_route'\), got 'gps'"
    ):
        ShortRangeNavEnv(guide="gps")


def test_a_beam_marks_the_cell_of_its_endpoint_once():
    guide = MapGuide(cell=0.2)
    guide.reset((0.0, 0.0, 0.0), (6.0, 0.0))
    ranges = np.full(PIONEER_LIDAR.n_beams, MAX)  # nothing in range: nothing marked
    assert guide.mark((0.0, 0.0, 0.0), ranges) == 0 and not guide.hits.any()
    mid = PIONEER_LIDAR.n_beams // 2  # the beam straight ahead
    ranges[mid] = 2.0
    assert guide.mark((0.0, 0.0, 0.0), ranges) == 1
    x = PIONEER_3AT.lidar_offset + 2.0  # the lidar sits ahead of the robot centre
    assert np.argwhere(guide.hits).tolist() == [list(guide.cell_of(x, 0.0))]
    assert guide.mark((0.0, 0.0, 0.0), ranges) == 0  # the same cell again: nothing new
    # the map's cell edges lie on multiples of the cell size in the world frame
    assert guide.origin == (pytest.approx(-4.0), pytest.approx(-4.0))


def test_an_endpoint_outside_the_map_is_dropped_not_clipped_to_its_edge():
    guide = MapGuide(cell=0.2, margin=1.0)
    guide.reset((0.0, 0.0, 0.0), (2.0, 0.0))
    ranges = np.full(PIONEER_LIDAR.n_beams, MAX)
    ranges[PIONEER_LIDAR.n_beams // 2] = 8.0  # far beyond the map's 1 m margin
    assert guide.mark((0.0, 0.0, 0.0), ranges) == 0 and not guide.hits.any()


def test_on_an_empty_map_the_waypoint_lies_on_the_straight_line_to_the_goal():
    guide = MapGuide(cell=0.2, carrot=0.8)
    guide.reset((0.0, 0.0, 0.0), (5.0, 0.0))
    wx, wy = guide.update((0.0, 0.0, 0.0), np.full(PIONEER_LIDAR.n_beams, MAX))
    assert guide.plans == 1
    assert abs(wy) <= 0.1 + 1e-9  # a cell centre on the line
    assert 0.8 <= math.hypot(wx, wy) <= 0.8 + 0.2 * math.sqrt(2)
    # within the carrot distance of the goal the waypoint is the goal itself
    assert guide.waypoint(4.5, 0.1) == (5.0, 0.0)


def test_the_waypoint_leads_through_the_gap_of_a_seen_wall():
    guide = MapGuide(cell=0.2, carrot=0.8)
    guide.reset((0.0, 0.0, 0.0), (4.0, 0.0))
    # a wall at x = 2 m from y = -3 to 3 m with a 1.2 m gap at y in [1.4, 2.6]
    for y in np.arange(-3.0, 3.0, 0.05):
        if not 1.4 <= y <= 2.6:
            i, j = guide.cell_of(2.0, y)
            guide.hits[i, j] = True
    guide.plan()
    x, y = 0.0, 0.0
    for _ in range(40):  # walk along the waypoints: through the gap to the goal
        wx, wy = guide.waypoint(x, y)
        if (wx, wy) == guide.goal:
            break
        step = 0.2 / math.hypot(wx - x, wy - y)
        x, y = x + (wx - x) * step, y + (wy - y) * step
        if abs(x - 2.0) < 0.1:
            assert 1.4 < y < 2.6  # it crosses the wall's line in the gap
    assert (wx, wy) == guide.goal
    first = guide.waypoint(0.0, 0.0)
    assert first[1] > 0.3  # the first waypoint already turns toward the gap, not the wall


def test_replanning_waits_for_new_hits_and_replan_every():
    guide = MapGuide(cell=0.2, replan_every=3)
    guide.reset((0.0, 0.0, 0.0), (5.0, 0.0))
    free = np.full(PIONEER_LIDAR.n_beams, MAX)
    guide.update((0.0, 0.0, 0.0), free)
    assert guide.plans == 1
    for _ in range(5):  # nothing new seen: no replanning
        guide.update((0.0, 0.0, 0.0), free)
    assert guide.plans == 1
    seen = free.copy()
    seen[PIONEER_LIDAR.n_beams // 2] = 2.0
    guide.update((0.0, 0.0, 0.0), seen)  # new hit, and more than 3 updates since the plan
    assert guide.plans == 2
    seen[PIONEER_LIDAR.n_beams // 2 + 5] = 2.0
    guide.update((0.0, 0.0, 0.0), seen)  # new hit, but only 1 update since the last plan
    assert guide.plans == 2
    guide.update((0.0, 0.0, 0.0), seen)
    guide.update((0.0, 0.0, 0.0), seen)  # the third update since: the pending hit is planned
    assert guide.plans == 3


def test_the_guided_env_observes_the_waypoint_in_the_goals_place():
    plain = ShortRangeNavEnv(layout_split="validation")
    guided = ShortRangeNavEnv(layout_split="validation", guide="map")
    assert guided.observation_space == plain.observation_space
    a, _ = plain.reset(seed=2_000_001)
    b, _ = guided.reset(seed=2_000_001)
    np.testing.assert_array_equal(a[2:], b[2:])  # the same episode, the same scan
    for _ in range(30):
        action = GapFollower().predict(b)[0]
        a, *_ = plain.step(action)
        b, _, terminated, truncated, info = guided.step(action)
        pose = guided.world.pose
        r, bearing = goal_range_bearing(pose, guided.waypoint)
        assert b[0] == np.float32(r / R_SCALE) and b[1] == np.float32(max(bearing / math.pi, -1))
        r, bearing = goal_range_bearing(plain.world.pose, plain.goal)
        assert a[0] == np.float32(r / R_SCALE)  # the plain env still observes the goal
        np.testing.assert_array_equal(a[2:], b[2:])
        assert info["distance_to_goal"] == pytest.approx(math.dist(pose[:2], guided.goal))
        if terminated or truncated:
            break
    assert guided.guide.hits.any() and plain.guide is None


@pytest.mark.parametrize("guide", ["map", "map_route"])
def test_the_guide_lets_the_gap_follower_reach_goals_it_misses_alone(guide):
    plain = ShortRangeNavEnv(layout_split="validation")
    guided = ShortRangeNavEnv(layout_split="validation", guide=guide)
    seeds = range(2_000_000, 2_000_020)
    alone = [run_episode(plain, GapFollower(), s).success for s in seeds]
    with_map = [run_episode(guided, GapFollower(), s).success for s in seeds]
    assert sum(with_map) >= sum(alone) + 3
    assert sum(with_map) >= 18


def _wall_ahead_and_far_to_the_side():
    """Scans from (0, 0) facing +x: nothing; a return 3 m to the left; one 2 m ahead."""
    free = np.full(PIONEER_LIDAR.n_beams, MAX)
    side = free.copy()
    side[-1] = 3.0  # the beam at +90 degrees: a cell 3 m from the straight route
    ahead = side.copy()
    ahead[PIONEER_LIDAR.n_beams // 2] = 2.0  # straight ahead: on the route
    return free, side, ahead


@pytest.mark.parametrize("replan, plans_after_side", [("marks", 2), ("route", 1)])
def test_route_replanning_ignores_marks_away_from_the_route(replan, plans_after_side):
    guide = MapGuide(cell=0.2, replan_every=3, replan=replan)
    guide.reset((0.0, 0.0, 0.0), (5.0, 0.0))
    free, side, ahead = _wall_ahead_and_far_to_the_side()
    pose = (0.0, 0.0, 0.0)
    for _ in range(4):
        guide.update(pose, free)
    assert guide.plans == 1
    for _ in range(4):  # a new mark 3 m off the route: a replan only when any mark counts
        before = guide.update(pose, side)
    assert guide.plans == plans_after_side
    after = guide.update(pose, ahead)  # a mark on the route, replan_every updates since the plan
    assert guide.plans == plans_after_side + 1
    assert abs(before[1]) <= 0.1 + 1e-9 and abs(after[1]) > 0.1  # the new route bends round it


def test_route_waypoints_are_the_fields_descent_from_the_robot():
    env = ShortRangeNavEnv(layout_split="validation", guide="map_route")
    follower = GapFollower()
    for seed in (2_000_003, 2_000_007):
        obs, _ = env.reset(seed=seed)
        follower.reset()
        guide, plans, done = env.guide, set(), False
        while not done:
            x, y, _ = env.world.pose
            # the waypoint read off the traced route is the descent on the current field
            assert env.waypoint == guide.waypoint(x, y)
            plans.add(guide.plans)
            obs, _, terminated, truncated, _ = env.step(follower.predict(obs)[0])
            done = terminated or truncated
        assert len(plans) >= 1 and guide.hits.any()


def test_the_band_march_agrees_with_the_full_march_wherever_it_reaches():
    guide = MapGuide(cell=0.2, replan="route")
    guide.reset((0.0, 0.0, 0.0), (6.0, 1.0))
    for y in np.arange(-3.0, 3.0, 0.05):  # a wall at x = 3 m with a gap at y in [1.4, 2.6]
        if not 1.4 <= y <= 2.6:
            guide.hits[guide.cell_of(3.0, y)] = True
    guide.plan()
    full = guide.field
    guide._plan_near(0.0, 0.0)  # stops at 1.5 times the robot's travel time plus 2 s
    band = guide.field
    reached = np.isfinite(band)
    assert 0 < reached.sum() < reached.size
    np.testing.assert_array_equal(band[reached], full[reached])
    i, j = guide.cell_of(0.0, 0.0)
    assert reached[i, j] and band[i, j] > 0
    # from a cell the band never reached, the route is traced on the full field
    far = np.unravel_index(np.argmax(np.where(reached, -np.inf, full)), full.shape)
    guide._trace(*guide.centre(*far))
    np.testing.assert_array_equal(guide.field, full)


def test_the_guide_is_recorded_in_the_card_options_and_names_the_env_kwargs():
    options = ObservationOptions(prev_action=True, guide="map")
    data = options.to_dict()
    assert data["guide"] == "map" and ObservationOptions.from_dict(data) == options
    assert options.env_kwargs == {"guide": "map"}
    plain = ObservationOptions(prev_action=True)
    assert "guide" not in plain.to_dict() and plain.env_kwargs == {}  # old cards read the same
    assert ObservationOptions(guide="map").identity  # no transform: the env's observation
    with pytest.raises(
        ValueError, match=r"card: guide must be one of \('none', 'map', 'map_route'\)"
    ):
        ObservationOptions.from_dict({"prev_action": False, "guide": "gps"}, where="card")


def test_the_guide_reaches_every_env_of_a_study_run():
    from cso_tutorial.navigation import study

    spec = study.RunSpec(env="complex", config="ppo_wide", layouts="procedural", guide="map")
    for purpose in ("train", "validation", "test"):
        assert study.env_options(spec, purpose)["guide"] == "map"
    env = study.make_env(spec, "validation")
    assert env.unwrapped.guide is not None and env.unwrapped.layout_split == "validation"
    assert spec.observation.env_kwargs == {"guide": "map"}  # what the saved card records
    plain = study.RunSpec(env="complex", config="ppo_wide", layouts="procedural")
    assert "guide" not in study.env_options(plain, "train")  # runs without it build as before


def test_a_goal_whose_neighbours_are_all_marked_still_gets_a_plan():
    # marks within the clearance of every neighbour of the goal's cell: the front has no zero
    # contour to start from unless the goal's 3 x 3 cells are opened (skfmm raised here before)
    guide = MapGuide(cell=0.2)
    guide.reset((0.0, 0.0, 0.0), (3.0, 0.0))
    gi, gj = guide.cell_of(3.0, 0.0)
    for a in (-2, 2):
        for b in range(-2, 3):
            guide.hits[gi + a, gj + b] = guide.hits[gi + b, gj + a] = True
    guide.plan()
    assert np.isfinite(guide.field).all() and guide.field[gi, gj] == guide.field.min()
    wx, wy = guide.waypoint(0.0, 0.0)
    assert wx > 0.7 and abs(wy) <= 0.1 + 1e-9  # still straight at the goal


def test_each_guide_builds_the_map_guide_of_its_settings():
    for guide, settings in GUIDE_SETTINGS.items():
        built = ShortRangeNavEnv(guide=guide).guide
        assert all(getattr(built, k) == v for k, v in settings.items())
    route = ShortRangeNavEnv(guide="map_route").guide
    assert (route.replan, route.replan_every, route.reach) == ("route", 20, 0.45)
    assert ShortRangeNavEnv(guide="map").guide.reach == pytest.approx(0.25 + 0.4)


def test_scan_cells_marks_what_each_guides_own_scan_would():
    rng = np.random.default_rng(0)
    starts = [(0.0, 0.0, 0.0), (13.3, -2.7, 1.0), (-5.1, 8.8, -2.5)]
    goals = [(6.0, 1.0), (9.0, 3.0), (-1.0, 2.0)]
    batched = [MapGuide(replan="route") for _ in starts]
    alone = [MapGuide(replan="route") for _ in starts]
    for g, h, start, goal in zip(batched, alone, starts, goals, strict=True):
        g.reset(start, goal)
        h.reset(start, goal)
    for _ in range(20):
        poses = np.array([(x + rng.normal(0, 0.5), y + rng.normal(0, 0.5), rng.uniform(-3, 3))
                          for x, y, _ in starts])  # fmt: skip
        ranges = rng.uniform(0.1, MAX * 1.2, size=(len(starts), PIONEER_LIDAR.n_beams))
        ranges = np.minimum(ranges, MAX)  # some beams return nothing
        scan_cells(batched, poses, ranges)
        assert all(g._ahead is not None for g in batched)  # what the next update uses
        for g, h, pose, row in zip(batched, alone, poses, ranges, strict=True):
            assert g.update(tuple(pose), row) == h.update(tuple(pose), row)
            np.testing.assert_array_equal(g.hits, h.hits)
            assert g.plans == h.plans
    assert all(g.hits.any() for g in batched)
    with pytest.raises(ValueError, match=r"scan_cells needs poses \(3, 3\) and ranges"):
        scan_cells(batched, poses[:2], ranges)
