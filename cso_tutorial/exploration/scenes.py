"""The scene splits: disjoint train, validation and test floor plans in the CSO paper's proportions.

The CSO paper (supplementary §1.2) splits Matterport3D by traversable area into small
(< 30 m^2), middle (30-100 m^2), large (100-260 m^2) and super-large (> 260 m^2) scenes: 61
training scenes (8, 27, 16, 10) and 29 test scenes (4, 12, 10, 3); the validation set has the
test set's make-up. Here every
scene is a generated floor plan ``generate_floorplan(category, seed)``; the splits draw their seeds
from disjoint ranges (train 100+, validation 200+, test 300+ within each category), none of them
the seed 1 of the shipped demo maps. Training (``train-cso``) and every evaluation read the splits
from this one module.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..world import FloorPlan, generate_floorplan

#: Scenes per size category in each split (the CSO paper's supplement, section 1.2).
SPLIT_COUNTS: dict[str, dict[str, int]] = {
    "train": {"small": 8, "middle": 27, "large": 16, "super-large": 10},
    "val": {"small": 4, "middle": 12, "large": 10, "super-large": 3},
    "test": {"small": 4, "middle": 12, "large": 10, "super-large": 3},
}
#: First generator seed of each split (per category); the ranges cannot overlap (< 100 scenes).
SPLIT_SEED_BASE = {"train": 100, "val": 200, "test": 300}


@dataclass(frozen=True)
class Scene:
    """One generated scene of a split."""

    split: str
    """train, val or test"""
    category: str
    """size category: small, middle, large, super-large"""
    seed: int
    """the floor-plan generator's seed"""

    @property
    def name(self) -> str:
        return f"{self.category}-{self.seed}"

    def floorplan(self) -> FloorPlan:
        """The scene's floor plan (deterministic in ``category`` and ``seed``)."""
        return generate_floorplan(self.category, self.seed)


def scenes(split: str, categories: tuple[str, ...] | None = None) -> list[Scene]:
    """The scenes of a split, category by category in size order.

    Args:
        split: ``"train"`` (61 scenes), ``"val"`` (29) or ``"test"`` (29).
        categories: keep only these size categories (default: all).

    Raises:
        ValueError: unknown split or category.
    """
    if split not in SPLIT_COUNTS:
        raise ValueError(f"split must be one of {sorted(SPLIT_COUNTS)}, got {split!r}")
    counts = SPLIT_COUNTS[split]
    if categories is not None:
        unknown = [c for c in categories if c not in counts]
        if unknown:
            raise ValueError(f"unknown categories {unknown}; allowed: {list(counts)}")
    base = SPLIT_SEED_BASE[split]
    return [
        Scene(split, category, base + k)
        for category, n in counts.items()
        if categories is None or category in categories
        for k in range(n)
    ]
