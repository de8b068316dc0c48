"""Tables and figures of an evaluation run, from its ``episodes.csv`` and ``curves.csv``.

* ``by_category.{csv,md}``: per policy and size category, the mean final completeness (coverage)
  and the efficiency (local steps and path length to 90 % coverage; the mean over the episodes
  that got there, with how many did);
* ``planning_time.{csv,md}``: seconds per global decision, in the form of the CSO paper's
  Table 1, with mean and p95 in ms (one run, one machine: the numbers are comparable with each
  other);
* ``coverage_curves.png``: mean coverage against local steps per category (the CSO paper's
  Fig. 4); an episode that ended early holds its final coverage to the end of the budget;
* ``trajectories.png``: CSO and Greedy-Dist side by side on the same scenes (the CSO paper's
  Fig. 2);
* ``paired.{csv,md}``: every policy against Greedy-Info, per size category and metric: the mean
  per-scene paired difference (start poses averaged within a scene), its bootstrap 95 % interval
  over scenes, the relative difference with its interval, and a verdict that says "better" or
  "worse" only when the interval excludes zero (:mod:`.stats`). Privileged policies (the oracle,
  which reads the ground truth) are marked: they are a ceiling, not a baseline to beat;
* ``paired_vs_cso.{csv,md}``: the same table with CSO as the baseline (a positive difference in
  steps means the other policy is slower than CSO), written when the run holds CSO episodes: the
  comparison of the CSO paper's other systems with CSO.

Rows are matched to their ``trajectories/`` and ``decisions/`` files by their ``key`` column
(:func:`row_key`); folders of the older layout, without that column, are read with their old
``<policy>__<scene>__<seed>`` names. Every file is written atomically.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..files import atomic_open, atomic_savefig, atomic_write_text
from ..world.generate import CATEGORIES
from .stats import paired_difference

TRAJECTORY_PAIR = ("cso", "greedy-dist")
#: The policy every paired comparison is made against.
PAIRED_BASELINE = "greedy-info"
#: The second baseline: the CSO paper's comparators set against CSO itself.
CSO_BASELINE = "cso"
#: Metrics of the paired table, with True where lower is better.
PAIRED_METRICS = (
    ("steps_to_95", True),
    ("steps_to_90", True),
    ("path_to_95_m", True),
    ("final_coverage", False),
    ("coverage_auc", False),
)
#: Policies that read the ground truth (a ceiling, never a baseline).
PRIVILEGED = frozenset({"oracle"})


def read_csv(path: Path) -> list[dict]:
    with Path(path).open() as f:
        return list(csv.DictReader(f))


def _num(v) -> float | None:
    return None if v in (None, "", "None") else float(v)


def row_key(row: dict) -> str:
    """The task key of an ``episodes.csv`` or ``curves.csv`` row: its ``key`` column, or for a
    row of the older layout (no such column) ``<policy>__<scene>__<seed>``."""
    return row.get("key") or f"{row['policy']}__{row['scene']}__{row['seed']}"


def _episode(row: dict) -> tuple[str, str, str, str]:
    """What identifies an episode apart from its policy: scene, map id, budget and seed (the
    map id and budget are empty for rows of the older layout)."""
    return (row["scene"], row.get("map_id") or "", row.get("max_steps") or "", str(row["seed"]))


def category_table(rows: list[dict]) -> list[dict]:
    """Mean final coverage, steps and path to 90 % per (policy, category), plus "all"."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["policy"], r["category"])].append(r)
        groups[(r["policy"], "all")].append(r)
    out = []
    order = {c: k for k, c in enumerate((*CATEGORIES, "all"))}
    for (policy, cat), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], order[kv[0][1]])):
        cov = np.array([_num(r["final_coverage"]) for r in rs])
        s90 = [_num(r["steps_to_90"]) for r in rs if _num(r["steps_to_90"]) is not None]
        p90 = [_num(r["path_to_90_m"]) for r in rs if _num(r["path_to_90_m"]) is not None]
        out.append(
            {
                "policy": policy,
                "category": cat,
                "episodes": len(rs),
                "final_coverage": round(float(cov.mean()), 4),
                "reached_90": len(s90),
                "steps_to_90": round(float(np.mean(s90)), 1) if s90 else None,
                "path_to_90_m": round(float(np.mean(p90)), 2) if p90 else None,
            }
        )
    return out


def paired_table(rows: list[dict], baseline: str = PAIRED_BASELINE) -> list[dict]:
    """Every other policy against ``baseline`` per size category (and "all") and metric of
    :data:`PAIRED_METRICS` present in ``rows``: paired differences with bootstrap intervals."""
    if not rows or baseline not in {r["policy"] for r in rows}:
        return []
    metrics = [(m, lower) for m, lower in PAIRED_METRICS if m in rows[0]]
    have = {r["category"] for r in rows}
    cats = [c for c in CATEGORIES if c in have] + sorted(have - set(CATEGORIES)) + ["all"]
    out = []
    for policy in sorted({r["policy"] for r in rows} - {baseline}):
        for cat in cats:
            sel = [r for r in rows if cat == "all" or r["category"] == cat]
            for metric, lower in metrics:
                try:
                    d = paired_difference(sel, policy, baseline, metric, lower_is_better=lower)
                except ValueError:  # no scene where both have the metric
                    continue
                out.append(
                    {
                        "policy": policy,
                        "privileged": policy in PRIVILEGED,
                        "baseline": baseline,
                        "category": cat,
                        "metric": metric,
                        "scenes": d.n_scenes,
                        "mean_diff": round(d.mean, 4),
                        "ci_low": round(d.lo, 4),
                        "ci_high": round(d.hi, 4),
                        "relative": round(d.relative, 4),
                        "relative_low": round(d.relative_lo, 4),
                        "relative_high": round(d.relative_hi, 4),
                        "verdict": d.verdict,
                    }
                )
    return out


def planning_table(
    rows: list[dict], decision_ms: dict[str, np.ndarray] | None = None
) -> list[dict]:
    """Mean and p95 planning time per decision for each policy.

    The mean pools the episode means weighted by their decision counts. The p95 is over every
    decision of the policy when ``decision_ms`` (policy -> all its decision times, ms; see
    :func:`read_decision_ms`) is given, else the median of the episodes' p95s.
    """
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        groups[r["policy"]].append(r)
    out = []
    for policy, rs in sorted(groups.items()):
        n = np.array([_num(r["decisions"]) for r in rs])
        mean = np.array([_num(r["mean_planning_ms"]) for r in rs])
        pooled = float((mean * n).sum() / max(n.sum(), 1))
        if decision_ms is not None and len(decision_ms.get(policy, ())):
            p95 = float(np.percentile(decision_ms[policy], 95))
        else:
            p95 = float(np.median([_num(r["p95_planning_ms"]) for r in rs]))
        out.append(
            {
                "policy": policy,
                "planning_time_s": round(pooled / 1e3, 4),
                "mean_ms": round(pooled, 2),
                "p95_ms": round(p95, 2),
                "decisions": int(n.sum()),
            }
        )
    return out


def read_decision_ms(out: Path, rows: list[dict]) -> dict[str, np.ndarray]:
    """Every decision time (ms) of each policy, from ``out/decisions/<key>.npy`` (the key of
    :func:`row_key`)."""
    found: dict[str, list[np.ndarray]] = defaultdict(list)
    for r in rows:
        path = Path(out) / "decisions" / f"{row_key(r)}.npy"
        if path.exists():
            found[r["policy"]].append(np.load(path))
    return {p: np.concatenate(v) for p, v in found.items()}


def write_table(rows: list[dict], path_stem: Path, title: str) -> None:
    """Write ``rows`` as ``<stem>.csv`` and a Markdown table ``<stem>.md``, each atomically."""
    if not rows:
        return
    cols = list(rows[0])
    with atomic_open(path_stem.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    lines = [f"### {title}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join("-" if r[c] is None else str(r[c]) for c in cols) + " |")
    atomic_write_text(path_stem.with_suffix(".md"), "\n".join(lines) + "\n")


def mean_curves(curves: list[dict]) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """Mean coverage against step per (policy, category) on a common step grid (the episodes
    told apart by :func:`row_key`)."""
    per_ep: dict[tuple[str, str, str], list[tuple[int, float]]] = defaultdict(list)
    for r in curves:
        per_ep[(r["policy"], r["category"], row_key(r))].append(
            (int(r["step"]), float(r["coverage"]))
        )
    by_group: dict[tuple[str, str], list[list[tuple[int, float]]]] = defaultdict(list)
    for (policy, cat, _), pts in per_ep.items():
        by_group[(policy, cat)].append(sorted(pts))
    out = {}
    for key, eps in by_group.items():
        horizon = max(p[-1][0] for p in eps)
        grid = np.arange(0, horizon + 1, 10)
        ys = [np.interp(grid, [s for s, _ in p], [c for _, c in p]) for p in eps]  # holds last
        out[key] = (grid, np.mean(ys, axis=0))
    return out


def plot_coverage_curves(curves: list[dict], path: Path) -> None:
    import matplotlib.pyplot as plt

    mc = mean_curves(curves)
    cats = [c for c in CATEGORIES if any(k[1] == c for k in mc)]
    cats += sorted({k[1] for k in mc} - set(CATEGORIES))
    fig, axes = plt.subplots(1, len(cats), figsize=(4.2 * len(cats), 3.4), squeeze=False)
    for ax, cat in zip(axes[0], cats, strict=True):
        for (policy, c), (x, y) in sorted(mc.items()):
            if c == cat:
                ax.plot(x, y, label=policy, lw=1.6 if policy == "cso" else 1.1)
        ax.set_title(cat)
        ax.set_xlabel("local steps")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("mean coverage")
    axes[0][-1].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def plot_trajectories(out: Path, rows: list[dict], path: Path, n_scenes: int = 3) -> bool:
    """CSO and Greedy-Dist side by side on up to ``n_scenes`` shared episodes (the CSO paper's
    Fig. 2): the same scene, map, step budget and seed."""
    import matplotlib.pyplot as plt

    from ..viz.plots import draw_floorplan
    from .runner import Task

    a, b = TRAJECTORY_PAIR
    have = {(r["policy"], *_episode(r)): r for r in rows}
    shared = sorted({tuple(ep) for (p, *ep) in have if p == a and (b, *ep) in have})
    if not shared:
        return False
    by_cat: dict[str, tuple[str, ...]] = {}
    for ep in shared:  # one scene per category, largest first
        by_cat.setdefault(have[(a, *ep)]["category"], ep)
    picks = [by_cat[c] for c in reversed(CATEGORIES) if c in by_cat][:n_scenes]
    fig, axes = plt.subplots(len(picks), 2, figsize=(10, 4.2 * len(picks)), squeeze=False)
    for row_axes, ep in zip(axes, picks, strict=True):
        r = have[(a, *ep)]
        scene, seed = r["scene"], r["seed"]
        map_path = r.get("map_path") or None
        task = Task(
            a,
            scene,
            r["category"],
            int(seed),
            map_path=map_path,
            plan_category=None if map_path else scene.rsplit("-", 1)[0],
            plan_seed=None if map_path else int(scene.rsplit("-", 1)[1]),
        )
        plan = task.floorplan()
        for ax, policy in zip(row_axes, TRAJECTORY_PAIR, strict=True):
            rr = have[(policy, *ep)]
            traj = np.load(out / "trajectories" / f"{row_key(rr)}.npy")
            draw_floorplan(plan, ax)
            ax.set_title(
                f"{policy} on {scene}\ncoverage {float(rr['final_coverage']):.2f}, "
                f"path {float(rr['path_m']):.0f} m",
                fontsize=10,
            )
            ax.plot(traj[:, 0], traj[:, 1], color="tab:red", lw=0.9)
            ax.plot(*traj[0], "o", color="tab:green", ms=5)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=90)
    plt.close(fig)
    return True


def write_report(out: Path) -> list[Path]:
    """Write every table and figure of ``out`` from its CSVs; returns the files written."""
    out = Path(out)
    rows = read_csv(out / "episodes.csv")
    curves = read_csv(out / "curves.csv")
    write_table(
        category_table(rows),
        out / "by_category",
        "Final completeness and efficiency by size category",
    )
    write_table(
        planning_table(rows, read_decision_ms(out, rows)),
        out / "planning_time",
        "Planning time per global decision (the CSO paper's Table 1 form)",
    )
    paired = paired_table(rows)
    if paired:
        write_table(
            paired,
            out / "paired",
            f"Paired per-scene differences against {PAIRED_BASELINE} (95 % bootstrap intervals)",
        )
    plot_coverage_curves(curves, out / "coverage_curves.png")
    files = [
        out / n
        for n in (
            "by_category.csv",
            "by_category.md",
            "planning_time.csv",
            "planning_time.md",
            "coverage_curves.png",
        )
    ]
    if paired:
        files += [out / "paired.csv", out / "paired.md"]
    vs_cso = paired_table(rows, baseline=CSO_BASELINE)
    if vs_cso:
        write_table(
            vs_cso,
            out / "paired_vs_cso",
            f"Paired per-scene differences against {CSO_BASELINE} (95 % bootstrap intervals)",
        )
        files += [out / "paired_vs_cso.csv", out / "paired_vs_cso.md"]
    if plot_trajectories(out, rows, out / "trajectories.png"):
        files.append(out / "trajectories.png")
    return files
