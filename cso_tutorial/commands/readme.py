"""``python -m cso_tutorial readme``: the README's results tables, generated from the run files.

The README holds blocks between ``<!-- generated: NAME -->`` and ``<!-- end: NAME -->``; this
command rewrites each block from the shipped results in ``data/`` (``--check``: change nothing,
exit 1 when a block differs from what the files say). A test runs the check, so a number in the
README cannot drift from the files it comes from.

Blocks: ``exploration`` (every regime folder under ``data/results/exploration``: the policies over
all scenes, the paired comparison with Greedy-Info, and the privileged oracle's headroom per size
category), ``navigation`` (the study's runs,
``data/results/navigation/results.md``).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from ..evaluation.catalog import POLICY_TABLE
from ..files import atomic_write_text
from ..settings import data_dir, repo_root

BLOCK = re.compile(
    r"(<!-- generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- end: (?P=name) -->)", re.S
)
#: Display names of the registry names (the one policy table's titles).
POLICY_NAMES = {row.name: row.title for row in POLICY_TABLE}


def _fmt(value, digits: int) -> str:
    if value in (None, "", "None"):
        return "-"
    return f"{float(value):.{digits}f}"


def _pct(value) -> str:
    return f"{100 * float(value):+.1f}"


def exploration_block(root: Path) -> str:
    """Per regime: each policy over all scenes, and its paired difference with Greedy-Info."""
    from ..evaluation.compare import regime_results
    from ..evaluation.report import read_csv

    parts = []
    for regime, folder in regime_results(root):
        by_cat = {
            r["policy"]: r for r in read_csv(folder / "by_category.csv") if r["category"] == "all"
        }
        planning = {r["policy"]: r for r in read_csv(folder / "planning_time.csv")}
        paired_path = folder / "paired.csv"
        paired, headroom = {}, []
        if paired_path.is_file():
            for r in read_csv(paired_path):
                if r["metric"] != "steps_to_95":
                    continue
                if r["category"] == "all":
                    paired[r["policy"]] = r
                if r["privileged"] == "True":
                    headroom.append(r)
        rel = folder.relative_to(repo_root())
        lines = [
            f"**`{regime}` regime** ([{rel}]({rel})):",
            "",
            "| policy | episodes | final coverage | steps to 90 % | planning time per decision "
            "[ms], mean / p95 | steps to 95 % against Greedy-Info: relative difference "
            "[95 % interval] |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for policy, row in by_cat.items():
            plan = planning.get(policy, {})
            pd = paired.get(policy)
            versus = (
                "-"
                if pd is None
                else (
                    f"{_pct(pd['relative'])} % [{_pct(pd['relative_low'])}, "
                    f"{_pct(pd['relative_high'])}]: {pd['verdict']}"
                )
            )
            lines.append(
                f"| {display_name(policy)} | {row['episodes']} | "
                f"{_fmt(row['final_coverage'], 3)} | {_fmt(row['steps_to_90'], 1)} | "
                f"{_fmt(plan.get('mean_ms'), 1)} / {_fmt(plan.get('p95_ms'), 1)} | {versus} |"
            )
        if headroom:
            lines += [
                "",
                "Headroom above Greedy-Info (privileged oracle; steps to 95 %, paired over the "
                "scenes at the starts both ran):",
                "",
                "| policy | category | scenes | relative difference [95 % interval] | verdict |",
                "| --- | --- | --- | --- | --- |",
            ]
            lines += [
                f"| {POLICY_NAMES.get(r['policy'], r['policy'])} | {r['category']} | "
                f"{r['scenes']} | {_pct(r['relative'])} % [{_pct(r['relative_low'])}, "
                f"{_pct(r['relative_high'])}] | {r['verdict']} |"
                for r in headroom
            ]
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


#: The shipped checkpoint's training seeds in the evaluation folders: the shipped one ("cso")
#: and the other training seeds of the same command (``cso-seed<k>``).
SEED_POLICY = re.compile(r"^cso(-seed\d+)?$")


def display_name(policy: str) -> str:
    """A table name for a registry or ``--checkpoint`` name."""
    m = re.fullmatch(r"cso-seed(\d+)", policy)
    if m:
        return f"CSO (training seed {m.group(1)})"
    return POLICY_NAMES.get(policy, policy)


def cso_seeds_block(root: Path) -> str:
    """Per regime: CSO over its training seeds (each, and pooled per scene and start) against
    Greedy-Info and Greedy-Dist, steps to 95 % and final coverage."""
    from ..evaluation.compare import regime_results
    from ..evaluation.report import read_csv
    from ..evaluation.stats import paired_difference, pool_training_seeds

    lines = [
        "| regime | CSO | against | steps to 95 %: relative difference [95 % interval] | "
        "final coverage: difference [95 % interval] |",
        "| --- | --- | --- | --- | --- |",
    ]
    metrics = ("steps_to_95", "final_coverage")
    for regime, folder in regime_results(root):
        rows = read_csv(folder / "episodes.csv")
        seeds = sorted({r["policy"] for r in rows if SEED_POLICY.match(r["policy"])})
        if not seeds:
            continue
        pooled = pool_training_seeds(rows, seeds, "pooled", metrics)
        variants = [(s, display_name(s)) for s in seeds]
        if len(seeds) > 1:
            variants.append(("pooled", f"all {len(seeds)} training seeds, pooled"))
        for name, label in variants:
            for baseline in ("greedy-info", "greedy-dist"):
                data = rows + pooled
                steps = paired_difference(data, name, baseline, "steps_to_95")
                cov = paired_difference(
                    data, name, baseline, "final_coverage", lower_is_better=False
                )
                lines.append(
                    f"| `{regime}` | {label} | {display_name(baseline)} | "
                    f"{_pct(steps.relative)} % [{_pct(steps.relative_lo)}, "
                    f"{_pct(steps.relative_hi)}]: {steps.verdict} | {cov.mean:+.4f} "
                    f"[{cov.lo:+.4f}, {cov.hi:+.4f}]: {cov.verdict} |"
                )
    return "\n".join(lines) + "\n"


def file_block(path: Path) -> str:
    """A markdown file written by a committed command, as a block; "(not run yet)" without it."""
    return path.read_text().strip() + "\n" if path.is_file() else "(not run yet)\n"


def ablation_block(folder: Path) -> str:
    """The ablation table (``table.md``, written by ``cso-ablation`` from its runs)."""
    return file_block(folder / "table.md")


def comparators_block(root: Path) -> str:
    """Per regime: each of the CSO paper's comparators against CSO (``paired_vs_cso.csv``), all
    scenes: steps to 95 % (relative) and final coverage (difference)."""
    from ..evaluation.compare import regime_results
    from ..evaluation.report import read_csv

    lines = [
        "| regime | policy | steps to 95 % against CSO: relative difference [95 % interval] "
        "| final coverage against CSO: difference [95 % interval] |",
        "| --- | --- | --- | --- |",
    ]
    shown = ("ans", "neural-comapping", "ariadne", "rrt-info", "greedy-info", "greedy-dist")
    found = False
    for regime, folder in regime_results(root):
        path = folder / "paired_vs_cso.csv"
        if not path.is_file():
            continue
        rows = {(r["policy"], r["metric"]): r for r in read_csv(path) if r["category"] == "all"}
        for policy in shown:
            steps, cov = rows.get((policy, "steps_to_95")), rows.get((policy, "final_coverage"))
            if steps is None or cov is None:
                continue
            found = True
            lines.append(
                f"| `{regime}` | {display_name(policy)} | {_pct(steps['relative'])} % "
                f"[{_pct(steps['relative_low'])}, {_pct(steps['relative_high'])}]: "
                f"{steps['verdict']} | {float(cov['mean_diff']):+.4f} "
                f"[{float(cov['ci_low']):+.4f}, {float(cov['ci_high']):+.4f}]: {cov['verdict']} |"
            )
    return "\n".join(lines) + "\n" if found else "(not run yet)\n"


def planning_replay_block(folder: Path) -> str:
    """The planning-time table on identical decision states (``planning_replay/table.md``,
    written by ``benchmarks/bench_planning_table.py``)."""
    return file_block(folder / "table.md")


def full_budget_block(folder: Path) -> str:
    """CSO against both greedy policies with every episode run to its step budget (no 0.98
    stop; ``evaluate --coverage-goal 1``): coverage at the budget and steps to 95 %."""
    from ..evaluation.report import read_csv
    from ..evaluation.stats import paired_difference

    path = folder / "episodes.csv"
    if not path.is_file():
        return "(not run yet)\n"
    rows = read_csv(path)
    lines = [
        "| CSO against | episodes | coverage at the step budget: difference [95 % interval] "
        "| steps to 95 %: relative difference [95 % interval] |",
        "| --- | --- | --- | --- |",
    ]
    for baseline in ("greedy-info", "greedy-dist"):
        cov = paired_difference(rows, "cso", baseline, "final_coverage", lower_is_better=False)
        steps = paired_difference(rows, "cso", baseline, "steps_to_95")
        n = sum(r["policy"] == "cso" for r in rows)
        lines.append(
            f"| {display_name(baseline)} | {n} | {cov.mean:+.4f} [{cov.lo:+.4f}, {cov.hi:+.4f}]: "
            f"{cov.verdict} | {_pct(steps.relative)} % [{_pct(steps.relative_lo)}, "
            f"{_pct(steps.relative_hi)}]: {steps.verdict} |"
        )
    return "\n".join(lines) + "\n"


def navigation_block(folder: Path) -> str:
    """The study's table (``results.md``, itself generated from the run folders)."""
    return (folder / "results.md").read_text().strip() + "\n"


def navigation_protocol_block(folder: Path) -> str:
    """The protocol table of the procedural-layout study (``protocol.md``, written by ``study
    --report-only`` from its run folders and the gap follower's test episodes)."""
    return file_block(folder / "protocol.md")


def generated_blocks() -> dict[str, str]:
    """Every block's content, from the files in ``data/``."""
    results = data_dir() / "results"
    return {
        "exploration": exploration_block(results / "exploration"),
        "cso-seeds": cso_seeds_block(results / "exploration"),
        "cso-ablation": ablation_block(results / "cso_ablation"),
        "comparators": comparators_block(results / "exploration"),
        "planning-replay": planning_replay_block(results / "exploration" / "planning_replay"),
        "full-budget": full_budget_block(results / "exploration_full_budget" / "depth"),
        "navigation": navigation_block(results / "navigation"),
        "navigation-protocol": navigation_protocol_block(results / "navigation_procedural"),
    }


def render(text: str, blocks: dict[str, str]) -> str:
    """``text`` with every known block replaced by its generated content."""

    def fill(m: re.Match) -> str:
        name = m.group("name")
        if name not in blocks:
            raise ValueError(f"README block {name!r} is unknown; known: {', '.join(blocks)}")
        return m.group(1) + blocks[name] + m.group(4)

    return BLOCK.sub(fill, text)


def readme(args: argparse.Namespace) -> int:
    path = Path(args.file)
    text = path.read_text()
    new = render(text, generated_blocks())
    if args.check:
        if new != text:
            print(f"{path}: generated blocks are out of date; run `python -m cso_tutorial readme`")
            return 1
        print(f"{path}: generated blocks match the run files")
        return 0
    if new != text:
        atomic_write_text(path, new)
    print(f"{path}: {'rewritten' if new != text else 'already up to date'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("readme", help="regenerate the README's results tables from data/")
    p.add_argument("--file", default=str(repo_root() / "README.md"), help="the README to update")
    p.add_argument("--check", action="store_true", help="only check; exit 1 if out of date")
    p.set_defaults(func=readme)
