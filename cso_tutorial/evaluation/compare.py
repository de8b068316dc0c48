"""Reading an evaluation run back and setting it against the CSO paper's claims (notebook 09).

* :func:`load_results` reads a run folder written by ``python -m cso_tutorial evaluate`` and
  fails with one line naming that command when the folder or its CSVs are missing;
* :func:`same_rows` checks that a table recomputed from ``episodes.csv`` equals the shipped one;
* :func:`coverage_gap` and :func:`early_late` measure the CSO paper's claim (supplement, section
  2.1) that the greedy heuristics explore faster early while CSO is ahead late: the mean coverage
  gap between two policies over the first and the last part of the step budget, and where the
  lead last changed; :func:`claim_verdict` reads such a row against the claim;
* :func:`pivot` and :func:`category_means` spread a table or an episode column over the size
  categories;
* :func:`planning_vs_paper` sets the planning-time table beside the CSO paper's Table 1;
* :func:`curve_difference` compares two runs' coverage curves on their common steps (a live
  re-run against the shipped one: episodes are deterministic, so they agree exactly);
* :func:`markdown_table` formats rows of dicts for display;
* :func:`comparison_policies` names the pair notebooks 00 and 09 run live: Greedy-Dist and CSO
  once CSO can run (registered, and its shipped checkpoint ``data/checkpoints/cso/config.json``
  exists, where :class:`~cso_tutorial.cso.policy.CsoPolicy` looks for it), else Greedy-Dist and
  Greedy-Info. Only the checkpoint's presence is tested: one that is there but does not load
  raises its own error when the policy is built.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..settings import repo_root
from ..world.generate import CATEGORIES
from .paper import PAPER_ROW, PAPER_TABLE1
from .report import read_csv

#: The baseline every comparison starts from (the CSO paper's supplement, section 1.3).
BASELINE = "greedy-dist"
#: The learned policy's registry name.
LEARNED = "cso"
#: The rival run live while the learned policy cannot run.
STAND_IN = "greedy-info"
#: The command that makes the shipped full run (``data/results/exploration``).
EVALUATE_COMMAND = "python -m cso_tutorial evaluate --out {out}"


def _ordered_categories(have: set[str]) -> list[str]:
    """The size categories smallest first, then any others sorted."""
    return [c for c in CATEGORIES if c in have] + sorted(have - set(CATEGORIES))


@dataclass
class Results:
    """One evaluation run read back from its folder.

    Attributes:
        folder: The run folder.
        episodes: Rows of ``episodes.csv`` (strings, as :func:`csv.DictReader` gives them).
        curves: Rows of ``curves.csv``.
        run: ``run.json`` (command, wall time, ...), empty if the file is absent.
    """

    folder: Path
    episodes: list[dict]
    curves: list[dict]
    run: dict = field(default_factory=dict)

    @property
    def policies(self) -> list[str]:
        """Policies in the run, sorted."""
        return sorted({r["policy"] for r in self.episodes})

    @property
    def categories(self) -> list[str]:
        """Size categories in the run, smallest first (others after, sorted)."""
        return _ordered_categories({r["category"] for r in self.episodes})


def load_results(folder: str | Path) -> Results:
    """Read ``episodes.csv``, ``curves.csv`` and ``run.json`` of an evaluation run.

    Raises:
        FileNotFoundError: the folder, ``episodes.csv`` or ``curves.csv`` is missing; the
            message names the ``evaluate`` command that writes them.
        ValueError: ``episodes.csv`` has no rows.
    """
    folder = Path(folder)
    try:  # name the folder as the command would be typed at the repository root
        out = f"{folder.resolve().relative_to(repo_root())}"
        where = " at the repository root"
    except ValueError:
        out, where = str(folder), ""
    make = f"`{EVALUATE_COMMAND.format(out=out)}`{where}"
    for name in ("episodes.csv", "curves.csv"):
        if not (folder / name).is_file():
            raise FileNotFoundError(
                f"no evaluation results in {folder} ({name} missing); make them with {make}"
            )
    episodes = read_csv(folder / "episodes.csv")
    if not episodes:
        raise ValueError(f"{folder / 'episodes.csv'} has no episodes; re-run {make}")
    run_json = folder / "run.json"
    run = json.loads(run_json.read_text()) if run_json.is_file() else {}
    return Results(folder, episodes, read_csv(folder / "curves.csv"), run)


def _same_value(a, b, rel: float) -> bool:
    if a in (None, "", "None") or b in (None, "", "None"):
        return a in (None, "", "None") and b in (None, "", "None")
    try:
        return bool(np.isclose(float(a), float(b), rtol=rel, atol=0.0))
    except (TypeError, ValueError):
        return str(a) == str(b)


def same_rows(recomputed: list[dict], shipped: list[dict], rel: float = 1e-9) -> bool:
    """True when two tables have the same rows in the same order, numbers equal within ``rel``
    (``shipped`` may hold the strings read back from its CSV; None matches an empty cell)."""
    if len(recomputed) != len(shipped):
        return False
    for a, b in zip(recomputed, shipped, strict=True):
        if set(a) != set(b) or not all(_same_value(a[k], b[k], rel) for k in a):
            return False
    return True


def markdown_table(rows: list[dict], columns: list[str] | None = None) -> str:
    """Rows of dicts as a Markdown table (None shows as ``-``, floats with up to 4 digits)."""
    if not rows:
        return "(no rows)"
    cols = columns or list(rows[0])

    def cell(v) -> str:
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def pivot(rows: list[dict], value: str, categories: list[str] | None = None) -> list[dict]:
    """A :func:`~.report.category_table` as one row per policy and one column per category.

    Args:
        rows: Rows of ``category_table`` (or its CSV).
        value: The column to spread, e.g. ``"final_coverage"`` or ``"steps_to_90"``.
        categories: Column order (default: as they appear).
    """
    if rows and value not in rows[0]:
        raise ValueError(f"value must be one of {sorted(rows[0])}, got {value!r}")
    cats = categories or list(dict.fromkeys(r["category"] for r in rows))
    table: dict[str, dict] = {}
    for r in rows:
        v = r[value]
        v = None if v in (None, "", "None") else float(v)
        table.setdefault(r["policy"], {"policy": r["policy"]})[r["category"]] = v
    return [{"policy": p, **{c: t.get(c) for c in cats}} for p, t in table.items()]


def coverage_gap(
    curves: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]], a: str, b: str, category: str
) -> tuple[np.ndarray, np.ndarray]:
    """Policy ``a``'s mean coverage minus ``b``'s at every local step of the longer curve.

    Args:
        curves: :func:`~.report.mean_curves` output.
        a: One policy (``"cso"`` in the CSO paper's claim).
        b: The other (``"greedy-dist"``).
        category: Size category (or any key the curves have).

    Returns:
        ``(steps, gap)``: ``steps = 0, 1, ..., horizon``; a curve that ends first holds its
        last value (an episode that ended keeps its final coverage).

    Raises:
        ValueError: a curve is missing.
    """
    for p in (a, b):
        if (p, category) not in curves:
            raise ValueError(f"no mean curve for ({p!r}, {category!r}); have {sorted(curves)}")
    (xa, ya), (xb, yb) = curves[(a, category)], curves[(b, category)]
    steps = np.arange(0, int(max(xa[-1], xb[-1])) + 1)
    return steps, np.interp(steps, xa, ya) - np.interp(steps, xb, yb)


def early_late(
    curves: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]],
    a: str,
    b: str,
    category: str,
    part: float = 0.25,
) -> dict:
    """How policy ``a``'s mean coverage curve compares with ``b``'s early and late.

    Args:
        curves: :func:`~.report.mean_curves` output.
        a: The policy said to be ahead late (``"cso"`` in the CSO paper).
        b: The policy said to be ahead early (``"greedy-dist"``).
        category: Size category (or any key the curves have).
        part: Fraction of the common horizon that counts as "early" (the first) and as "late"
            (the last).

    Returns:
        ``category``, ``horizon`` (local steps), ``early_gap`` and ``late_gap`` (mean of
        ``cov_a - cov_b`` over the first / last ``part`` of the horizon; negative early and
        positive late is the CSO paper's claim), ``max_gap_b`` (the largest lead of ``b``),
        ``a_ahead_from`` (the first step from which ``a`` is never behind ``b`` again, None if
        ``a`` is behind at the end).

    Raises:
        ValueError: a curve is missing or ``part`` is not in (0, 0.5].
    """
    if not 0.0 < part <= 0.5:
        raise ValueError(f"part must be in (0, 0.5], got {part}")
    steps, gap = coverage_gap(curves, a, b, category)
    n = max(1, int(round(part * len(steps))))
    behind = np.flatnonzero(gap < 0)
    if behind.size == 0:
        ahead_from = 0
    elif behind[-1] == len(steps) - 1:
        ahead_from = None
    else:
        ahead_from = int(steps[behind[-1] + 1])
    return {
        "category": category,
        "horizon": int(steps[-1]),
        "early_gap": round(float(gap[:n].mean()), 4),
        "late_gap": round(float(gap[-n:].mean()), 4),
        "max_gap_b": round(float(max(0.0, -gap.min())), 4),
        "a_ahead_from": ahead_from,
    }


def claim_verdict(row: dict, tol: float = 0.005) -> dict:
    """Read one :func:`early_late` row against the CSO paper's claim (greedy ahead early, the
    learned policy ahead late).

    Args:
        row: A row of :func:`early_late` (``a`` = the learned policy, ``b`` = the greedy one).
        tol: Gaps within ``+-tol`` (coverage fraction) count as level.

    Returns:
        ``early`` and ``late``: ``"b ahead"``, ``"level"`` or ``"a ahead"``; ``holds``: True
        when ``b`` is ahead early and ``a`` ahead late.
    """
    if tol < 0:
        raise ValueError(f"tol must be >= 0, got {tol}")

    def lead(gap: float) -> str:
        return "a ahead" if gap > tol else "b ahead" if gap < -tol else "level"

    early, late = lead(row["early_gap"]), lead(row["late_gap"])
    return {"early": early, "late": late, "holds": early == "b ahead" and late == "a ahead"}


def category_means(
    rows: list[dict], column: str, categories: list[str] | None = None
) -> list[dict]:
    """Mean of a per-episode column for each policy (rows) and size category (columns).

    Args:
        rows: Rows of ``episodes.csv``.
        column: A numeric column, e.g. ``"mean_planning_ms"`` or ``"path_m"``; empty cells
            (an episode that never reached 90 %) are left out of the mean.
        categories: Column order (default: smallest first, as :class:`Results` orders them).

    Raises:
        ValueError: unknown column.
    """
    if rows and column not in rows[0]:
        raise ValueError(f"column must be one of {sorted(rows[0])}, got {column!r}")
    values: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in rows:
        if r[column] not in (None, "", "None"):
            values[(r["policy"], r["category"])].append(float(r[column]))
    cats = categories or _ordered_categories({r["category"] for r in rows})
    out = []
    for policy in sorted({r["policy"] for r in rows}):
        row: dict = {"policy": policy}
        for c in cats:
            v = values.get((policy, c))
            row[c] = round(float(np.mean(v)), 3) if v else None
        out.append(row)
    return out


def planning_vs_paper(planning_rows: list[dict]) -> list[dict]:
    """The planning-time table beside the CSO paper's Table 1.

    Args:
        planning_rows: Rows of :func:`~.report.planning_table` (or its CSV).

    Returns:
        Per policy: ``policy``, ``ours_s`` (mean seconds per decision here), ``paper_method``
        and ``paper_s`` (its Table 1 counterpart, None for Random), ``ours_over_paper``; the
        ratios compare machines as much as methods, so read them against each other.
    """
    out = []
    for r in planning_rows:
        ours = float(r["planning_time_s"])
        method = PAPER_ROW.get(r["policy"])
        paper = PAPER_TABLE1.get(method) if method else None
        out.append(
            {
                "policy": r["policy"],
                "ours_s": ours,
                "paper_method": method,
                "paper_s": paper,
                "ours_over_paper": round(ours / paper, 2) if paper else None,
            }
        )
    return out


def curve_difference(a_rows: list[dict], b_rows: list[dict]) -> dict[tuple[str, str, str], float]:
    """Largest coverage difference per episode on the steps both runs recorded.

    Args:
        a_rows: Rows of one ``curves.csv``.
        b_rows: Rows of another.

    Returns:
        ``{(policy, scene, seed): max |cov_a - cov_b|}`` for the episodes in both runs.
    """

    def by_episode(rows):
        out: dict[tuple[str, str, str], dict[int, float]] = defaultdict(dict)
        for r in rows:
            out[(r["policy"], r["scene"], str(r["seed"]))][int(r["step"])] = float(r["coverage"])
        return out

    a, b = by_episode(a_rows), by_episode(b_rows)
    diff = {}
    for key in sorted(set(a) & set(b)):
        steps = sorted(set(a[key]) & set(b[key]))
        if steps:
            diff[key] = max(abs(a[key][s] - b[key][s]) for s in steps)
    return diff


def regime_results(root: str | Path) -> list[tuple[str, Path]]:
    """``(regime, folder)`` of every evaluation run under ``root``: one per subfolder holding an
    ``episodes.csv`` (``data/results/exploration/{depth,lidar}``), or ``root`` itself (named by
    the ``sensor`` of its rows, ``lidar`` for runs older than the regimes) when it holds one."""
    root = Path(root)
    found = [(p.name, p) for p in sorted(root.iterdir()) if (p / "episodes.csv").is_file()]
    if not found and (root / "episodes.csv").is_file():
        with (root / "episodes.csv").open() as f:
            first = next(csv.DictReader(f), {})
        found = [(first.get("sensor") or "lidar", root)]
    return found


def learned_policy_available() -> bool:
    """True when ``"cso"`` is a registered policy and its shipped checkpoint exists."""
    from ..cso import policy as cso_policy  # imported first: it may register "cso"
    from ..cso.checkpoint import CONFIG_FILE
    from ..exploration.policies import policy_names

    return LEARNED in policy_names() and (cso_policy.default_checkpoint() / CONFIG_FILE).is_file()


def comparison_policies() -> tuple[str, str]:
    """``("greedy-dist", "cso")`` when CSO can run, else ``("greedy-dist", "greedy-info")``."""
    return (BASELINE, LEARNED if learned_policy_available() else STAND_IN)
