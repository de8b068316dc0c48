"""Procedural layout splits: hospital seeds for training, validation and test that never overlap.

A policy trained on the fixed pool of 16 hospital layouts (``ShortRangeNavEnv(n_layouts=16)``)
can memorise them. With ``ShortRangeNavEnv(layout_split="train")`` every episode instead draws its
layout from a split of :data:`LAYOUT_SPLITS` (a million training layouts, ten thousand each for
validation and test), generated lazily from the layout's hospital seed when an episode first
needs it (:func:`~cso_tutorial.navigation.hospital.generate_hospital`, identical for the same
seed) and kept in a small per-env cache, never all at once.

Disjoint by construction: layout ``k`` of the split with number ``n`` (train 1, validation 2,
test 3) has hospital seed ``n * SPLIT_STRIDE + k`` with ``0 <= k < size <= SPLIT_STRIDE``, so
``seed // SPLIT_STRIDE`` names the split (:func:`split_of_seed`) and no seed belongs to two
splits. The fixed pools the study uses today (seeds ``0-15`` for training and ``1000-1015`` held
out) lie below ``SPLIT_STRIDE``: outside every split too.

Cost: a new layout costs a hospital plan, its masks and a pymunk world (about 20-30 ms on one
core, against about a millisecond for a reset in a cached layout of the fixed pool);
:func:`~cso_tutorial.navigation.complex_env.reset_cost_ms` measures it.
``ShortRangeNavEnv(episodes_per_layout=m)`` amortises it over ``m`` consecutive unseeded episodes
of one layout. This module only numbers seeds: it imports nothing of the package (the env imports
it).
"""

from __future__ import annotations

#: Hospital seeds per split slot: split ``n`` owns ``[n * SPLIT_STRIDE, (n + 1) * SPLIT_STRIDE)``.
SPLIT_STRIDE = 10_000_000
#: Split number (the slot of its seeds) and number of layouts of each split.
SPLIT_SLOTS = {"train": (1, 1_000_000), "validation": (2, 10_000), "test": (3, 10_000)}
#: The hospital seeds of each split, as ranges (a range is lazy: no list of a million seeds).
LAYOUT_SPLITS: dict[str, range] = {
    name: range(slot * SPLIT_STRIDE, slot * SPLIT_STRIDE + size)
    for name, (slot, size) in SPLIT_SLOTS.items()
}


def check_split(split: str) -> str:
    """``split`` if it names a split of :data:`LAYOUT_SPLITS`.

    Raises:
        ValueError: Another value.
    """
    if split not in LAYOUT_SPLITS:
        raise ValueError(f"layout_split must be one of {tuple(LAYOUT_SPLITS)}, got {split!r}")
    return split


def split_size(split: str) -> int:
    """Number of layouts of ``split``."""
    return len(LAYOUT_SPLITS[check_split(split)])


def split_layout_seed(split: str, index: int) -> int:
    """The hospital seed of layout ``index`` of ``split``: ``slot * SPLIT_STRIDE + index``.

    Raises:
        ValueError: An unknown split, or ``index`` outside ``[0, split_size(split))``.
    """
    seeds = LAYOUT_SPLITS[check_split(split)]
    if not 0 <= int(index) < len(seeds):
        raise ValueError(f"layout index must be in [0, {len(seeds)}) for {split!r}, got {index}")
    return seeds[int(index)]


def split_of_seed(seed: int) -> str | None:
    """The split a hospital seed belongs to, or None (e.g. the seeds of the fixed pools)."""
    slot, index = divmod(int(seed), SPLIT_STRIDE)
    for name, (n, size) in SPLIT_SLOTS.items():
        if slot == n and index < size:
            return name
    return None
