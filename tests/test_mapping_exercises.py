"""The notebook exercises' checkers accept right answers, reject wrong ones, skip stubs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from cso_tutorial.mapping import OccupancyGrid, logit
from cso_tutorial.mapping import exercises as ex
from cso_tutorial.world import FREE, OCCUPIED, UNKNOWN, generate_floorplan


def stub(*args):
    raise NotImplementedError


def test_log_odds_update():
    def right(lo, hit):
        return float(np.clip(lo + (logit(0.9) if hit else logit(0.3)), -2.0, 3.5))

    assert "correct" in ex.check_log_odds_update(right)
    assert "not attempted" in ex.check_log_odds_update(stub)
    with pytest.raises(AssertionError, match="clamp"):
        ex.check_log_odds_update(lambda lo, hit: lo + (logit(0.9) if hit else logit(0.3)))


def test_probability():
    assert "correct" in ex.check_probability(lambda lo: 1 / (1 + np.exp(-lo)))
    assert "not attempted" in ex.check_probability(stub)
    with pytest.raises(AssertionError):
        ex.check_probability(lambda lo: np.exp(lo))


def test_coverage():
    plan = generate_floorplan("small", 1)
    grid = OccupancyGrid.for_plan(plan)
    grid.log_odds[: plan.shape[0] // 2] = -2.0
    right = lambda known, explorable: (known & explorable).sum() / explorable.sum()
    assert "correct" in ex.check_coverage(right, grid, plan)
    assert "not attempted" in ex.check_coverage(stub, grid, plan)
    with pytest.raises(AssertionError, match="explorable"):
        ex.check_coverage(lambda k, e: k.sum() / e.sum(), grid, plan)


def test_cell_entropy():
    def right(p):
        p = np.clip(p, 1e-300, 1)
        q = np.clip(1 - p, 1e-300, 1)
        return -(p * np.log2(p) + q * np.log2(q))

    assert "correct" in ex.check_cell_entropy(right)
    assert "not attempted" in ex.check_cell_entropy(stub)
    with pytest.raises(AssertionError, match="nan"):
        with np.errstate(divide="ignore", invalid="ignore"):
            ex.check_cell_entropy(lambda p: -(p * np.log2(p) + (1 - p) * np.log2(1 - p)))


def test_frontier_cells():
    def right(states, clearance):
        unknown = np.pad(states == UNKNOWN, 1)
        near = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
        out = (states == FREE) & near
        if clearance > 0:
            r = int(np.floor(clearance + 1e-9))
            di, dj = np.mgrid[-r : r + 1, -r : r + 1]
            disc = di**2 + dj**2 <= clearance**2 + 1e-9
            out &= ~ndimage.binary_dilation(states == OCCUPIED, structure=disc)
        return out

    def eight(states, clearance):  # wrong: 8-neighbourhood (and no clearance)
        near = ndimage.binary_dilation(states == UNKNOWN, np.ones((3, 3), bool))
        return (states == FREE) & near

    assert "correct" in ex.check_frontier_cells(right)
    assert "not attempted" in ex.check_frontier_cells(stub)
    with pytest.raises(AssertionError, match="diagonal neighbour does not count"):
        ex.check_frontier_cells(eight)
    with pytest.raises(AssertionError, match="within the clearance"):
        ex.check_frontier_cells(lambda states, clearance: right(states, 0.0))


def test_unknown_disc_entropy():
    assert "correct" in ex.check_unknown_disc_entropy(lambda r: np.pi * r**2)
    assert "not attempted" in ex.check_unknown_disc_entropy(stub)
    with pytest.raises(AssertionError):
        ex.check_unknown_disc_entropy(lambda r: 2 * np.pi * r)
