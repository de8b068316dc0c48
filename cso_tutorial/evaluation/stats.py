"""Paired statistics that can tell two exploration policies apart.

Every scene is explored by both policies from the same start poses, so the honest comparison is
*paired*: for each scene, the mean over its start poses of ``metric(policy) - metric(baseline)``;
then a percentile bootstrap over scenes (resampling scenes with replacement) gives a 95 %
interval for the mean difference. A verdict says "better" or "worse" only when that interval
excludes zero, and "no difference measured" otherwise.

Scenes, not episodes, are resampled: the start poses of one scene share its layout, so they are
not independent draws (treating them as such would shrink the interval).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: Verdict words (used verbatim in tables and notebooks).
BETTER, WORSE, NO_DIFFERENCE = "better", "worse", "no difference measured"


@dataclass(frozen=True)
class PairedDifference:
    """The paired difference of a metric between a policy and a baseline over scenes.

    Attributes:
        policy: The policy compared.
        baseline: The policy it is compared with.
        metric: The metric (a column of ``episodes.csv``).
        n_scenes: Scenes where both policies have a value at every start they share there.
        mean: Mean over scenes of the per-scene difference (policy - baseline).
        lo: Lower end of the bootstrap interval.
        hi: Upper end of the bootstrap interval.
        relative: ``mean`` over the baseline's mean of the same scenes (nan if that is 0).
        relative_lo: Lower end of the bootstrap interval of ``relative`` (the same resamples).
        relative_hi: Upper end of that interval.
        verdict: :data:`BETTER`, :data:`WORSE` or :data:`NO_DIFFERENCE`.
    """

    policy: str
    baseline: str
    metric: str
    n_scenes: int
    mean: float
    lo: float
    hi: float
    relative: float
    relative_lo: float
    relative_hi: float
    verdict: str


def bootstrap_interval(
    values: Iterable[float], level: float = 0.95, n_boot: int = 10_000, seed: int = 0
) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean of ``values`` and its percentile-bootstrap interval.

    Args:
        values: One number per independent unit (here: per scene); nan is not allowed.
        level: Coverage of the interval, in (0, 1).
        n_boot: Bootstrap resamples.
        seed: Seed of the resampling (the same values and seed give the same interval).
    """
    x = np.asarray(list(values), dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"bootstrap_interval needs a non-empty 1-D sequence, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError("bootstrap_interval: values must be finite (drop missing scenes first)")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    tail = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return float(x.mean()), float(lo), float(hi)


def bootstrap_ratio_interval(
    diffs: Iterable[float],
    base: Iterable[float],
    level: float = 0.95,
    n_boot: int = 10_000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(ratio, lo, hi)`` of ``sum(diffs) / sum(base)`` (a relative difference of means) and its
    percentile-bootstrap interval, resampling the paired units together."""
    d = np.asarray(list(diffs), dtype=np.float64)
    b = np.asarray(list(base), dtype=np.float64)
    if d.shape != b.shape or d.ndim != 1 or d.size == 0:
        raise ValueError("bootstrap_ratio_interval needs two non-empty 1-D sequences of one length")
    if not (np.isfinite(d).all() and np.isfinite(b).all()):
        raise ValueError("bootstrap_ratio_interval: values must be finite")
    if b.sum() == 0:
        nan = float("nan")
        return nan, nan, nan
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, d.size, size=(n_boot, d.size))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = d[idx].sum(axis=1) / b[idx].sum(axis=1)
    tail = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.nanpercentile(ratios, [tail, 100.0 - tail])
    return float(d.sum() / b.sum()), float(lo), float(hi)


def verdict(lo: float, hi: float, lower_is_better: bool = True) -> str:
    """Read an interval of ``policy - baseline``: better, worse, or no difference measured."""
    if lo > 0.0:
        return WORSE if lower_is_better else BETTER
    if hi < 0.0:
        return BETTER if lower_is_better else WORSE
    return NO_DIFFERENCE


def per_scene_means(
    rows: Iterable[Mapping], policy: str, metric: str, starts: set[str] | None = None
) -> dict[str, float]:
    """Mean of ``metric`` over the start poses of each scene, for one policy.

    A scene with a missing value (an empty cell: the episode never reached the threshold) at any
    of its starts is left out rather than averaged over fewer starts.
    """
    values: dict[str, list[float | None]] = defaultdict(list)
    for row in rows:
        if row["policy"] != policy or (starts is not None and str(row["seed"]) not in starts):
            continue
        raw = row.get(metric)
        values[row["scene"]].append(None if raw in (None, "") else float(raw))
    return {scene: float(np.mean(v)) for scene, v in values.items() if v and None not in v}


def paired_rows(rows: Iterable[Mapping], policy: str, baseline: str) -> list[Mapping]:
    """The rows of ``policy`` and ``baseline`` at the start poses both have *in the same scene*.

    Pairing is per scene: a start that one policy ran in another scene does not pair a scene
    where only the other policy ran it (a partial run would otherwise compare a mean over more
    starts with a mean over fewer).
    """
    rows = list(rows)
    starts: dict[tuple[str, str], set[str]] = defaultdict(set)
    for r in rows:
        if r["policy"] in (policy, baseline):
            starts[(r["policy"], r["scene"])].add(str(r["seed"]))
    return [
        r
        for r in rows
        if r["policy"] in (policy, baseline)
        and str(r["seed"]) in starts[(policy, r["scene"])] & starts[(baseline, r["scene"])]
    ]


def paired_difference(
    rows: Iterable[Mapping],
    policy: str,
    baseline: str,
    metric: str,
    lower_is_better: bool = True,
    level: float = 0.95,
    seed: int = 0,
) -> PairedDifference:
    """The per-scene paired difference ``policy - baseline`` of ``metric`` and its interval.

    Args:
        rows: Episode rows with ``policy``, ``scene``, ``seed`` (the episode index: which start
            pose) and ``metric`` columns (``episodes.csv`` of an evaluation run).
        policy: The policy compared.
        baseline: The policy it is compared with.
        metric: The column compared (for example ``steps_to_95`` or ``final_coverage``).
        lower_is_better: True for steps and path lengths, False for coverage.
        level: Interval coverage.
        seed: Bootstrap seed.
    """
    paired = paired_rows(rows, policy, baseline)
    a = per_scene_means(paired, policy, metric)
    b = per_scene_means(paired, baseline, metric)
    scenes = sorted(set(a) & set(b))
    if not scenes:
        raise ValueError(
            f"no scene has {metric!r} for both {policy!r} and {baseline!r} at every shared start"
        )
    diffs = [a[s] - b[s] for s in scenes]
    mean, lo, hi = bootstrap_interval(diffs, level=level, seed=seed)
    rel, rel_lo, rel_hi = bootstrap_ratio_interval(
        diffs, [b[s] for s in scenes], level=level, seed=seed
    )
    return PairedDifference(
        policy=policy,
        baseline=baseline,
        metric=metric,
        n_scenes=len(scenes),
        mean=mean,
        lo=lo,
        hi=hi,
        relative=rel,
        relative_lo=rel_lo,
        relative_hi=rel_hi,
        verdict=verdict(lo, hi, lower_is_better),
    )


def pool_training_seeds(
    rows: Iterable[Mapping], policies: Sequence[str], name: str, metrics: Sequence[str]
) -> list[dict]:
    """Episode rows of a virtual policy ``name``: per (scene, start), the mean over the training
    seeds ``policies`` (one registered checkpoint each) of every metric in ``metrics``.

    A learned result is a distribution over training seeds: pooled this way, the paired
    difference to a baseline (:func:`paired_difference`) averages the seeds within each scene,
    so the interval over scenes holds the seeds' spread too. An episode that one seed did not
    run is left out; a missing value at any seed leaves that metric empty (never reached).
    """
    by_key: dict[tuple[str, str], dict[str, Mapping]] = defaultdict(dict)
    for row in rows:
        if row["policy"] in policies:
            by_key[(row["scene"], str(row["seed"]))][row["policy"]] = row
    out = []
    for (scene, seed), got in sorted(by_key.items()):
        if len(got) != len(policies):
            continue
        first = next(iter(got.values()))
        pooled = {"policy": name, "scene": scene, "seed": seed, "category": first["category"]}
        for metric in metrics:
            values = [got[p].get(metric) for p in policies]
            missing = any(v in (None, "") for v in values)
            pooled[metric] = "" if missing else float(np.mean([float(v) for v in values]))
        out.append(pooled)
    return out
