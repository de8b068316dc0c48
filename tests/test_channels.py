"""The critic's six channels and max pooling."""

from __future__ import annotations

import numpy as np
import pytest

from cso_tutorial.mapping import (
    CHANNELS,
    OccupancyGrid,
    canvas_factor,
    critic_channels,
    frontier_mask,
    max_pool,
    robot_mask,
    trajectory_mask,
)
from cso_tutorial.world import YDLIDAR_X2L, World, generate_floorplan


def test_max_pool():
    x = np.arange(2 * 8 * 8, dtype=np.float32).reshape(2, 8, 8)
    y = max_pool(x, 4)
    assert y.shape == (2, 2, 2) and y.dtype == np.float32
    assert y[0, 0, 0] == x[0, 3, 3] and y[1, 1, 1] == x[1, 7, 7]
    z = max_pool(np.ones((1, 5, 7)), 2)  # padded with zeros
    assert z.shape == (1, 3, 4) and (z == 1).all()
    assert np.array_equal(max_pool(x, 1), x)
    with pytest.raises(ValueError, match="k"):
        max_pool(x, 0)


def test_canvas_factor():
    assert canvas_factor((480, 480)) == 1 and canvas_factor((100, 300)) == 1
    assert canvas_factor((481, 10)) == 2 and canvas_factor((374, 1500)) == 4


def test_channels_of_a_small_map_sit_at_the_lower_left():
    plan = generate_floorplan("middle", 1)
    world = World(plan, lidar=YDLIDAR_X2L)
    grid = OccupancyGrid.for_plan(plan)
    traj = [world.pose[:2]]
    for _ in range(10):
        world.step(0.6, 0.2)
        grid.integrate(world.scan(), world.pose)
        traj.append(world.pose[:2])
    fm = frontier_mask(grid)
    ch = critic_channels(grid, plan.reachable, world.pose, np.array(traj), fm)
    assert ch.shape == (6, 480, 480) and ch.dtype == np.float32 and len(CHANNELS) == 6
    h, w = plan.shape
    assert not ch[:, h:, :].any() and not ch[:, :, w:].any()
    assert np.array_equal(ch[0, :h, :w], grid.occupied)
    assert np.array_equal(ch[1, :h, :w], fm)
    assert np.array_equal(ch[4, :h, :w], grid.known)
    assert np.array_equal(ch[5, :h, :w], plan.reachable)
    i, j = grid.world_to_cell(*world.pose[:2])
    assert ch[2, i, j] == 1 and ch[2].sum() == robot_mask(grid, world.pose).sum()
    for x, y in traj:
        assert ch[3][grid.world_to_cell(x, y)] == 1
    assert set(np.unique(ch)) <= {0.0, 1.0}
    pooled = max_pool(ch)
    assert pooled.shape == (6, 120, 120)


def test_a_big_map_is_pooled_to_fit():
    grid = OccupancyGrid((600, 500), 0.05)
    grid.log_odds[590:, 490:] = 3.0  # occupied corner block
    explorable = np.zeros(grid.shape, bool)
    explorable[0, 0] = True
    ch = critic_channels(
        grid, explorable, (1.0, 1.0, 0.0), np.zeros((0, 2)), np.zeros(grid.shape, bool)
    )
    assert ch.shape == (6, 480, 480)
    assert ch[0, 295:300, 245:250].all() and ch[0].sum() == 25  # 600/2 = 300, 500/2 = 250
    assert ch[5, 0, 0] == 1 and ch[5].sum() == 1
    assert not ch[:, 300:, :].any() and not ch[:, :, 250:].any()


def test_trajectory_mask_draws_the_whole_polyline():
    grid = OccupancyGrid((40, 40), 0.05)
    m = trajectory_mask(grid, np.array([[0.125, 0.125], [1.125, 0.125], [1.125, 1.125]]))
    i, j = np.nonzero(m)
    assert m.sum() == 21 + 20
    assert set(i[j == 22].tolist()) == set(range(2, 23))
    assert not trajectory_mask(grid, np.zeros((0, 2))).any()
    assert trajectory_mask(grid, np.array([[5.0, 5.0]])).sum() == 0  # outside: dropped


def test_shape_mismatch_is_a_clear_error():
    grid = OccupancyGrid((40, 40), 0.05)
    with pytest.raises(ValueError, match="explorable"):
        critic_channels(
            grid, np.zeros((3, 3), bool), (0.5, 0.5, 0), np.zeros((0, 2)), np.zeros((40, 40), bool)
        )


@pytest.mark.parametrize("shape", [(87, 133), (600, 500), (302, 532), (961, 20)])
def test_pooling_in_one_pass_equals_pooling_the_full_canvas(shape):
    rng = np.random.default_rng(sum(shape))
    grid = OccupancyGrid(shape, 0.05)
    grid.log_odds[:] = rng.choice([-3.0, 0.0, 3.0], size=shape)
    explorable = rng.random(shape) < 0.5
    frontier = rng.random(shape) < 0.05
    traj = rng.uniform(0, 0.05 * min(shape), size=(30, 2))
    pose = (*traj[-1], 0.3)
    full = critic_channels(grid, explorable, pose, traj, frontier)
    for pool in (2, 4):
        fast = critic_channels(grid, explorable, pose, traj, frontier, pool=pool)
        assert fast.dtype == np.float32 and fast.shape == (6, 480 // pool, 480 // pool)
        np.testing.assert_array_equal(fast, max_pool(full, pool))
    for bad in (0, 7, 2.0, True):
        with pytest.raises(ValueError, match="pool"):
            critic_channels(grid, explorable, pose, traj, frontier, pool=bad)
