"""FMM geodesic distance and the local policy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cso_tutorial.mapping.disc import disc_mask
from cso_tutorial.planning.drive import drive_to_goal, random_start_goal
from cso_tutorial.planning.fmm import (
    coarsen_factor,
    distance_at_ij,
    geodesic_distance,
    geodesic_field,
    march,
    nearest_cell_ij,
    traversable_map,
    world_to_fractional_ij,
)
from cso_tutorial.planning.local_policy import (
    STATUSES,
    LocalPolicy,
    LocalPolicyConfig,
    Status,
    arc_poses,
    footprint_hits,
)
from cso_tutorial.world import LIMO, World, generate_floorplan

RES = 0.05


# ----------------------------------------------------------------------------------- FMM
@pytest.mark.parametrize("source", [(40.0, 40.0), (30.3, 52.7), (5.5, 70.2)])
def test_fmm_matches_euclidean_on_open_grid(source):
    trav = np.ones((80, 90), bool)
    d = geodesic_distance(trav, source, RES)
    ii, jj = np.mgrid[:80, :90]
    exact = np.hypot(ii - source[0], jj - source[1]) * RES
    far = exact > 0.25
    rel = np.abs(d[far] - exact[far]) / exact[far]
    assert rel.max() < 0.05
    assert np.isfinite(d).all()


def test_fmm_matches_shortest_path_around_a_wall():
    # A 3-cell thick wall (columns 59..61) from the bottom up to row 89; the shortest path from
    # the left to the right wraps over the wall's top corners A and B (cell squares' corners).
    trav = np.ones((120, 120), bool)
    trav[:90, 59:62] = False
    s = np.array([30.0, 30.0])
    d = geodesic_distance(trav, tuple(s), RES)
    a, b = np.array([89.5, 58.5]), np.array([89.5, 61.5])
    ii, jj = np.mgrid[:80, 66:120]
    t = np.stack([ii.ravel(), jj.ravel()], 1)
    exact = (np.linalg.norm(a - s) + np.linalg.norm(b - a) + np.linalg.norm(t - b, axis=1)) * RES
    got = d[t[:, 0], t[:, 1]]
    rel = np.abs(got - exact) / exact
    assert rel.max() < 0.05
    assert np.isinf(d[~trav]).all()


def test_unreachable_cells_are_inf_never_zero():
    trav = np.ones((50, 50), bool)
    trav[20:31, 20] = trav[20:31, 30] = trav[20, 20:31] = trav[30, 20:31] = False  # closed box
    d = geodesic_distance(trav, (5.0, 5.0), RES)
    assert np.isinf(d[21:30, 21:30]).all()
    assert np.isinf(d[~trav]).all()
    assert d.min() >= 0.0 and (d == 0.0).sum() == 1  # only the source cell reads 0
    inside = geodesic_distance(trav, (25.0, 25.0), RES)
    assert np.isfinite(inside[21:30, 21:30]).all()
    assert np.isinf(inside[:19]).all() and np.isinf(inside[:, 32:]).all()


def test_walled_in_source_and_far_off_source():
    trav = np.zeros((20, 20), bool)
    trav[10, 10] = True
    d = geodesic_distance(trav, (10.0, 10.0), RES)
    assert d[10, 10] == 0.0
    assert np.isinf(d[0, 0])
    trav = np.zeros((40, 40), bool)
    trav[:, 30:] = True
    assert np.isinf(geodesic_distance(trav, (20.0, 5.0), RES)).all()


def _disc_phi(shape, centre, radius):
    """Signed distance (cells) to a disc: the zero contour :func:`march` starts from."""
    ii, jj = np.ogrid[: shape[0], : shape[1]]
    return np.hypot(ii - centre[0], jj - centre[1]) - radius


def test_march_distances_times_masks_and_narrow_band():
    phi = _disc_phi((60, 60), (30.0, 30.0), 3.0)
    passable = np.ones((60, 60), bool)
    passable[:, 45] = False  # a wall the front cannot cross
    d = march(phi, passable, RES)
    assert d.dtype == np.float64 and np.isinf(d[:, 45]).all() and np.isinf(d[:, 46:]).all()
    ring = np.abs(phi) < 20  # away from the seed, first-order FMM is close to Euclidean
    ring &= passable & (np.arange(60) < 44)[None, :]
    np.testing.assert_allclose(d[ring], phi[ring] * RES, atol=2 * RES)
    # at half speed every time doubles; a narrow band leaves far cells infinite
    # (travel times are not signed: inside the seed disc they count up from its rim too)
    t = march(phi, passable, RES, speed=np.full((60, 60), 0.5))
    np.testing.assert_allclose(t[np.isfinite(d)], 2 * np.abs(d[np.isfinite(d)]), rtol=1e-9)
    near = march(phi, passable, RES, narrow=0.3)
    assert np.isinf(near[d > 0.4]).all()
    assert np.array_equal(near[d < 0.2], d[d < 0.2])


def test_march_raises_when_the_source_is_walled_in():
    phi = _disc_phi((20, 20), (10.0, 10.0), 1.5)
    passable = phi > 2.5  # the disc and its rim masked off: no zero contour left
    with pytest.raises(ValueError):
        march(phi, passable, RES)


def test_source_just_off_the_traversable_map_is_snapped():
    trav = np.ones((40, 40), bool)
    trav[:, :10] = False
    d = geodesic_distance(trav, (20.0, 8.0), RES)  # two cells into the band
    assert d[20, 10] == pytest.approx(2 * RES, abs=1e-9)
    assert np.isfinite(d[:, 12:]).all()


def test_crop_is_exact_and_coarsening_stays_close():
    trav = np.zeros((300, 300), bool)
    trav[100:160, 50:150] = True  # only this box is explored
    full = geodesic_distance(trav, (130.0, 60.0), RES, max_cells=None, margin_cells=1000)
    crop = geodesic_distance(trav, (130.0, 60.0), RES, max_cells=None)
    np.testing.assert_allclose(crop, full)
    coarse = geodesic_distance(trav, (130.0, 60.0), RES, max_cells=1500)
    assert coarsen_factor((64, 104), 1500) == 3
    finite = np.isfinite(full)
    assert (np.isfinite(coarse) == finite).all()
    far = finite & (full > 1.0)
    assert (np.abs(coarse[far] - full[far]) / full[far]).max() < 0.08


@pytest.mark.parametrize("max_cells", [None, 1500, 400])
def test_field_reads_at_cells_equal_the_full_array(max_cells):
    trav = np.zeros((120, 150), bool)
    trav[10:70, 20:130] = True
    trav[30:60, 70:74] = False
    field = geodesic_field(trav, (40.2, 30.7), RES, max_cells=max_cells)
    cells = np.random.default_rng(0).integers(0, (120, 150), size=(500, 2))
    np.testing.assert_array_equal(field.at_ij(cells), field.full()[cells[:, 0], cells[:, 1]])


def test_traversable_map_dilates_by_radius_plus_one_cell():
    free = np.ones((21, 21), bool)
    occ = np.zeros((21, 21), bool)
    occ[10, 10] = True
    free[10, 10] = False
    trav = traversable_map(free, occ, robot_radius_m=0.1, resolution=RES)  # 2 + 1 cells
    blocked = ~trav
    assert blocked.sum() == disc_mask(3.0).sum() == 29
    assert not trav[10, 7] and trav[10, 6]
    unknown = np.zeros((5, 5), bool)
    assert not traversable_map(unknown, unknown, 0.2, RES).any()
    with pytest.raises(ValueError, match="resolution"):
        traversable_map(free, occ, 0.1, 0.0)


def test_reading_distances_at_cells():
    d = np.array([[0.0, 1.0], [np.inf, 2.0]])
    np.testing.assert_array_equal(
        distance_at_ij(d, [[0, 1], [1, 0], [5, 5], [-1, 0]]), [1.0, np.inf, np.inf, np.inf]
    )
    best, cell = nearest_cell_ij(d, np.array([[1, 0], [1, 1], [0, 1]]))
    assert best == 1.0 and tuple(cell) == (0, 1)
    assert world_to_fractional_ij(1.025, 2.025, (1.0, 2.0), RES) == pytest.approx((0.0, 0.0))


# --------------------------------------------------------------------------- local policy
def test_arc_poses_straight_and_circle():
    p = arc_poses((1.0, 2.0, 0.0), 1.0, 0.0, 0.5, 5)
    np.testing.assert_allclose(p[-1], [1.5, 2.0, 0.0])
    q = arc_poses((0.0, 0.0, 0.0), 1.0, 1.0, math.pi, 4)  # half circle of radius 1
    np.testing.assert_allclose(q[-1], [0.0, 2.0, math.pi], atol=1e-12)
    np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 1] - 1.0), 1.0)


def test_footprint_hits_exactly_at_the_margin():
    occ = np.zeros((40, 40), bool)
    occ[:, 30] = True  # a wall whose face is at x = 1.5 m
    half = 0.5 * LIMO.length
    x = 1.5 - half - 0.03  # 3 cm gap to the wall
    assert not footprint_hits(np.array([[x, 1.0, 0.0]]), occ, RES, (0.0, 0.0), LIMO, 0.02)
    assert footprint_hits(np.array([[x, 1.0, 0.0]]), occ, RES, (0.0, 0.0), LIMO, 0.04)
    assert footprint_hits(np.array([[0.05, 1.0, 0.0]]), occ, RES, (0.0, 0.0), LIMO)  # off grid


def test_local_policy_reaches_goals_in_generated_mazes():
    # 50 seeded trials on generated small and middle plans (rooms, doors, furniture), the ground
    # truth as the known map; goals 2-8 m away along the geodesic.
    results = []
    for seed in range(50):
        plan = generate_floorplan("small" if seed % 2 else "middle", seed // 2)
        trav = traversable_map(plan.free, plan.solid, LIMO.radius + 0.02, plan.resolution)
        start, goal, _ = random_start_goal(plan, np.random.default_rng(seed), trav)
        r = drive_to_goal(plan, start, goal)
        assert all(
            abs(c.v) <= LIMO.v_max + 1e-12 and abs(c.w) <= LIMO.w_max + 1e-12 for c in r.commands
        )
        results.append((r.reached, r.collided))
    ok = sum(reached and not collided for reached, collided in results)
    assert ok >= 48  # >= 95 % of 50
    assert not any(collided for _, collided in results)


def test_local_policy_is_deterministic():
    plan = generate_floorplan("small", 3)
    runs = []
    for _ in range(2):
        lp = LocalPolicy(LIMO, 0.25, plan.resolution, plan.origin)
        trav = traversable_map(plan.free, plan.solid, lp.inflation_m, plan.resolution)
        world = World(plan, LIMO, None, dt=0.25)
        ii, jj = np.nonzero(trav)
        gx, gy = plan.cell_to_world(ii[-1], jj[-1])
        lp.set_goal((float(gx), float(gy)), trav)
        poses = []
        for _ in range(30):
            c = lp.command(world.pose, trav, plan.solid)
            poses.append(world.step(c.v, c.w).pose)
        runs.append(poses)
    assert runs[0] == runs[1]


def test_local_policy_never_drives_into_a_known_obstacle():
    # The goal is straight ahead behind a wall 0.3 m in front of the robot; the field (built on a
    # map that does not know the wall) says "go straight", the obstacle check must refuse.
    free = np.ones((60, 100), bool)
    occ = np.zeros((60, 100), bool)
    occ[:, 50] = True
    lp = LocalPolicy(LIMO, 0.25, RES, (0.0, 0.0))
    lp.set_goal((4.0, 1.5), free)
    pose = (2.5 - 0.5 * LIMO.length - 0.1, 1.5, 0.0)
    c = lp.command(pose, free, occ)
    sweep = arc_poses(pose, c.v, c.w, 0.25, 20)
    assert not footprint_hits(sweep, occ, RES, (0.0, 0.0), LIMO)


def test_unreachable_goal_and_stuck_status():
    trav = np.ones((40, 80), bool)
    trav[:, 40:43] = False
    lp = LocalPolicy(LIMO, 0.25, RES, (0.0, 0.0))
    lp.set_goal((3.0, 1.0), trav)  # across a full-height wall
    assert lp.command((1.0, 1.0, 0.0), trav, np.zeros_like(trav)).status == "unreachable"
    # Boxed in by obstacles on every side: the robot cannot move, the status is "stuck".
    occ = np.ones((40, 80), bool)
    occ[18:23, 18:23] = False
    free = ~occ
    lp2 = LocalPolicy(LIMO, 0.25, RES, (0.0, 0.0), LocalPolicyConfig(stuck_steps=3))
    lp2.set_goal((1.5, 1.0), np.ones_like(free))
    assert lp2.command((1.025, 1.025, 0.0), np.ones_like(free), occ).status == "stuck"


def test_status_is_a_str_enum_that_compares_with_strings():
    plan = generate_floorplan("small", 3)
    trav = traversable_map(plan.free, plan.solid, LIMO.radius + 0.02, plan.resolution)
    start, goal, _ = random_start_goal(plan, np.random.default_rng(1), trav)
    drive = drive_to_goal(plan, start, goal)
    assert all(isinstance(c.status, Status) for c in drive.commands)
    # What notebook 04 counts: plain-string comparisons keep working.
    counts = {s: sum(c.status == s for c in drive.commands) for s in ("moving", "stuck", "reached")}
    assert counts["reached"] == 1 and counts["moving"] >= 1
    assert sum(counts.values()) == len(drive.commands)
    assert f"{drive.commands[-1].status}" == "reached" and Status("stuck") is Status.STUCK
    assert STATUSES == ("moving", "reached", "stuck", "unreachable")


def test_reached_within_tolerance():
    trav = np.ones((40, 40), bool)
    lp = LocalPolicy(LIMO, 0.25, RES, (0.0, 0.0))
    lp.set_goal((1.0, 1.0), trav)
    c = lp.command((1.2, 1.0, 0.0), trav, np.zeros_like(trav))
    assert c.status == "reached" and c.v == 0.0 and c.w == 0.0


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="stg_radius_m"):
        LocalPolicyConfig(stg_radius_m=0.0)
    with pytest.raises(ValueError, match="set_goal"):
        LocalPolicy(LIMO, 0.25, RES, (0.0, 0.0)).command(
            (0, 0, 0), np.ones((4, 4), bool), np.zeros((4, 4), bool)
        )


def test_exercise_checkers_accept_the_reference_and_reject_a_wrong_answer():
    from cso_tutorial.planning import exercises as ex
    from cso_tutorial.world.sim import wrap_angle

    def phi(shape, s, r0):
        ii, jj = np.mgrid[: shape[0], : shape[1]]
        return np.hypot(ii - s[0], jj - s[1]) - r0

    def pursuit(pose, target, v):
        err = float(wrap_angle(math.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]))
        return 2 * v * math.sin(err) / math.hypot(target[0] - pose[0], target[1] - pose[1])

    assert "within 5 %" in ex.check_seed_disc(phi)
    assert "match" in ex.check_traversable(traversable_map)
    assert "end on their target" in ex.check_pure_pursuit(pursuit)
    with pytest.raises(AssertionError):
        ex.check_seed_disc(lambda shape, s, r0: phi(shape, s, r0) + 3.0)
    with pytest.raises(AssertionError):
        ex.check_traversable(lambda free, occ, r, res: free & ~occ)
    with pytest.raises(AssertionError):
        ex.check_pure_pursuit(lambda pose, target, v: 0.0)


def test_footprint_perimeter_points_are_cached_read_only_and_exact():
    from cso_tutorial.planning.local_policy import footprint_perimeter_cells, perimeter_points
    from cso_tutorial.world import LIMO

    a = perimeter_points(0.2, 0.15, 0.025)
    assert a is perimeter_points(0.2, 0.15, 0.025)  # one array per footprint
    assert not a.flags.writeable
    # 17 points along each long side, 13 along each short side, corners included.
    assert a.shape == (2 * 17 + 2 * 13, 2)
    assert a[:, 0].min() == -0.2 and a[:, 0].max() == 0.2
    assert a[:, 1].min() == -0.15 and a[:, 1].max() == 0.15
    i, j = footprint_perimeter_cells(np.array([[1.0, 1.0, 0.0]]), 0.05, (0.0, 0.0), LIMO)
    assert i.shape == j.shape and i.shape[0] == 1


def test_replan_on_the_same_map_and_goal_keeps_the_field(monkeypatch):
    """FMM is a function of the map and the goal: a replan on an equal traversable map towards
    the same goal keeps the field (no FMM run); a changed map, a new goal or a field replaced
    from outside computes it again, and it equals a fresh policy's."""
    from cso_tutorial.planning import local_field as lp_module  # where replan reads it

    calls = []
    real = lp_module.geodesic_distance

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(lp_module, "geodesic_distance", counting)
    trav = np.ones((40, 80), bool)
    trav[10:30, 40] = False
    lp = LocalPolicy(LIMO, 0.25, RES, (0.0, 0.0))
    lp.set_goal((3.0, 1.0), trav)
    field = lp.field
    lp.replan(trav.copy())  # an equal map, another array
    assert len(calls) == 1 and lp.field is field
    changed = trav.copy()
    changed[5, 5] = False
    lp.replan(changed)
    assert len(calls) == 2 and lp.field is not field
    fresh = LocalPolicy(LIMO, 0.25, RES, (0.0, 0.0))
    fresh.set_goal((3.0, 1.0), changed)
    np.testing.assert_array_equal(lp.field, fresh.field)
    lp.set_goal((2.0, 1.5), changed)  # a new goal
    assert len(calls) == 4
    lp.field = lp.field.copy()  # replaced from outside: not trusted
    lp.replan(changed)
    assert len(calls) == 5
