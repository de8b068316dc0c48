"""``python -m cso_tutorial grade NOTEBOOK.ipynb``: grade a student's notebook's exercises.

Runs a copy of the notebook (the student's file is only read) in a kernel whose working folder is
the notebook's, each cell within ``--timeout`` seconds; a cell that raises does not stop the
others. Then it runs each exercise's checker on the student's function in that kernel
(:mod:`cso_tutorial.evaluation.grading`) and reports, per exercise, passed, failed (the checker's
reason) or not attempted. It prints a summary and writes ``--out``/``results.json`` in
Gradescope's format (one test per exercise, 1 point each) and the executed copy,
``--out``/``executed.ipynb``. The reference solutions play no part. Exit 0 once the notebook is
graded, whatever the score; a bad input is one line, exit 2, before any work.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..checking import NOT_ATTEMPTED
from ..evaluation.grading import (
    Grade,
    grade_notebook,
    gradescope_results,
    identify,
    read_notebook,
)
from ..files import atomic_write_text, check_output_dir, folder_lock

#: The files ``grade`` writes into ``--out``.
RESULTS, EXECUTED = "results.json", "executed.ipynb"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "grade",
        help="grade a student's notebook: run it, check each exercise, write results.json",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("notebook", metavar="NOTEBOOK.ipynb", help="the student's notebook")
    p.add_argument(
        "--out",
        help="folder for results.json and executed.ipynb (default: out/grade/<notebook's name>)",
    )
    p.add_argument("--timeout", type=int, default=600, help="seconds a cell may run (default: 600)")
    p.set_defaults(func=run)


def summary(grade: Grade, results_path: Path) -> str:
    """The text report: one line per exercise, the cells that raised, the score."""
    n = len(grade.results)
    lines = [
        f"grade: {grade.source} as notebook {grade.notebook} ({n} exercises, {grade.seconds:.1f} s)"
    ]
    width = max(len(f"{r.exercise.number} {r.exercise.function}") for r in grade.results)
    for r in grade.results:
        label = f"{r.exercise.number} {r.exercise.function}".ljust(width)
        detail = "" if r.status == NOT_ATTEMPTED else f"  {r.output}"
        lines.append(f"  {label}  {r.status}{detail}")
    for error in grade.cell_errors:
        lines.append(f"  {error}")
    lines.append(f"score: {grade.score}/{n}; {results_path}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.timeout < 1:
        raise ValueError(f"--timeout must be at least 1 second, got {args.timeout}")
    source = Path(args.notebook)
    nb = read_notebook(source)
    notebook = identify(source, nb)
    out = check_output_dir(args.out or Path("out") / "grade" / source.stem)
    results_path, executed_path = out / RESULTS, out / EXECUTED
    if executed_path.resolve() == source.resolve():
        raise ValueError(f"--out: {out} would overwrite the notebook {source}; choose another")
    with folder_lock(out, "grade"):
        grade = grade_notebook(source, nb, notebook, args.timeout)
        atomic_write_text(executed_path, _notebook_text(grade))
        atomic_write_text(results_path, json.dumps(gradescope_results(grade), indent=2) + "\n")
    print(summary(grade, results_path))
    return 0


def _notebook_text(grade: Grade) -> str:
    import nbformat

    return nbformat.writes(grade.executed)
