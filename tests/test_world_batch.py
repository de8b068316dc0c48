"""The batched fast path (:mod:`cso_tutorial.world.batch`) against pymunk and the own lidar."""

from __future__ import annotations

import numpy as np
import pytest

from cso_tutorial.navigation.envs import DT, hospital_layout
from cso_tutorial.world import batch
from cso_tutorial.world.floorplan import FloorPlan
from cso_tutorial.world.robots import LIMO, PIONEER_3AT, PIONEER_LIDAR
from cso_tutorial.world.sim import World


def _worlds(n: int, seed: int = 0) -> list[World]:
    """``n`` Pioneer worlds in hospital layouts, each at a free start pose."""
    rng = np.random.default_rng(seed)
    worlds = []
    for k in range(n):
        plan, masks = hospital_layout(100 + k % 3)
        world = World(plan, PIONEER_3AT, PIONEER_LIDAR, dt=DT)
        while True:
            i, j = masks.start_cells[rng.integers(len(masks.start_cells))]
            x, y = plan.cell_to_world(i, j)
            try:
                world.reset((float(x), float(y), float(rng.uniform(-np.pi, np.pi))))
                break
            except ValueError:
                continue
        worlds.append(world)
    return worlds


def test_scan_equals_each_worlds_own_scan():
    worlds = _worlds(7)
    for _ in range(5):
        got = batch.scan(worlds)
        want = np.stack([w.scan().ranges for w in worlds])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        batch.drive(worlds, np.full(7, 0.5), np.linspace(-1, 1, 7))


def test_drive_follows_pymunk_until_contact_and_then_stops():
    rng = np.random.default_rng(3)
    fast, slow = _worlds(6, seed=1), _worlds(6, seed=1)
    live = np.ones(6, dtype=bool)
    contacts = 0
    for _ in range(150):
        v, w = rng.uniform(0, 1, 6), rng.uniform(-1, 1, 6)
        got = batch.drive(fast, v, w)
        for i in np.flatnonzero(live):
            want = slow[i].step(float(v[i]), float(w[i]))
            if want.collided or got[i].collided:
                # contact: both see it in the same step, and the fast path stops short of it
                assert want.collided == got[i].collided
                assert fast[i].penetration() == 0.0
                live[i] = False
                contacts += 1
                continue
            np.testing.assert_allclose(got[i].pose, want.pose, rtol=0, atol=1e-9)
            assert got[i].distance == pytest.approx(want.distance, abs=1e-9)
            assert fast[i].pose == pytest.approx(want.pose, abs=1e-9)
    assert contacts >= 3  # random driving in hospitals meets walls: the contact path is tested


def test_worlds_of_different_kinds_are_refused():
    plan = FloorPlan(np.zeros((40, 40), dtype=np.int8), 0.05, name="room")
    a = World(plan, PIONEER_3AT, PIONEER_LIDAR, dt=DT)
    b = World(plan, LIMO, PIONEER_LIDAR, dt=DT)
    with pytest.raises(ValueError, match="must share the robot"):
        batch.drive([a, b], [0.1, 0.1], [0.0, 0.0])
    with pytest.raises(ValueError, match="no lidar"):
        batch.scan([World(plan, PIONEER_3AT, None, dt=DT)])
