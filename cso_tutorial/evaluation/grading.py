"""Grading a student's notebook: run it, then run each exercise's checker on the student's function.

:data:`EXERCISES` is the one table of the course's exercises: per notebook, each exercise's number,
the name of the function its stub defines and the dotted name of its checker (a ``check_*`` of an
``exercises`` module of the library). The checkers are named, not imported: this module loads
none of them, and ``python -m cso_tutorial grade`` imports each one only inside the kernel that
ran the student's notebook.

:func:`grade_notebook` executes a copy of the notebook with nbclient (the student's file is only
read), in a kernel whose working directory is the notebook's folder, with a per-cell timeout; a
cell that raises or runs past the timeout (it is interrupted) does not stop the others. Then, in
the same kernel, it runs one grading cell per exercise that imports the checker and prints
:func:`cso_tutorial.checking.verdict` of the student's function as one JSON line behind a marker
drawn afresh for each run. Each exercise is then passed, failed (the checker's reason: the first
failing case, or the error the student's function raised there) or not attempted (the stub still
raises ``NotImplementedError``). :func:`gradescope_results` words a :class:`Grade` in
Gradescope's ``results.json`` format.

The reference solutions (``solutions/``) play no part: a checker compares an answer with the
library's own implementation. The grader runs the student's code as it is, so it is a check of
the answers, not a sandbox: grade only notebooks you would run yourself.
"""

from __future__ import annotations

import copy
import json
import re
import secrets
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..checking import FAILED, NOT_ATTEMPTED, PASSED
from ..limits import MiB, read_bytes

#: The largest notebook the grader reads (bytes): an executed course notebook with its figures
#: is a few MiB.
MAX_NOTEBOOK_BYTES = 64 * MiB
#: The kernel every notebook runs in (the course's environment).
KERNEL_NAME = "python3"


@dataclass(frozen=True)
class Exercise:
    """One exercise: its number (``"01.2"``), the function its stub defines, its checker."""

    number: str
    function: str
    #: Dotted path of the checker, ``package.module.check_name``.
    checker: str

    @property
    def checker_module(self) -> str:
        return self.checker.rpartition(".")[0]

    @property
    def checker_name(self) -> str:
        return self.checker.rpartition(".")[2]


def _table(number: str, package: str, *pairs: tuple[str, str]) -> tuple[Exercise, ...]:
    """The exercises ``number.1``, ``number.2``, ... of ``(function, checker)`` pairs, the
    checkers in ``cso_tutorial.<package>.exercises``."""
    return tuple(
        Exercise(f"{number}.{k}", fn, f"cso_tutorial.{package}.exercises.{check}")
        for k, (fn, check) in enumerate(pairs, start=1)
    )


#: Per notebook (its file stem), the exercises of its Exercises section, in order.
EXERCISES: dict[str, tuple[Exercise, ...]] = {
    "00_overview": (
        Exercise("00.1", "size_category", "cso_tutorial.evaluation.exercises.check_size_category"),
        Exercise("00.2", "greedy_dist", "cso_tutorial.exploration.exercises.check_greedy_dist"),
    ),
    "01_world_robots_lidar": _table(
        "01",
        "world",
        ("ray_box", "check_ray_box"),
        ("diff_drive", "check_diff_drive"),
        ("pixel_class", "check_pixel_class"),
    ),
    "02_occupancy_mapping": _table(
        "02",
        "mapping",
        ("update", "check_log_odds_update"),
        ("probability", "check_probability"),
        ("coverage", "check_coverage"),
    ),
    "03_frontiers_and_entropy": _table(
        "03",
        "mapping",
        ("entropy", "check_cell_entropy"),
        ("frontier_cells", "check_frontier_cells"),
        ("unknown_disc_info", "check_unknown_disc_entropy"),
    ),
    "04_fast_marching_local_policy": _table(
        "04",
        "planning",
        ("seed_phi", "check_seed_disc"),
        ("coarsening_factor", "check_coarsen_factor"),
        ("pursuit_w", "check_pure_pursuit"),
    ),
    "05_greedy_exploration": _table(
        "05",
        "exploration",
        ("my_greedy_dist", "check_greedy_dist"),
        ("my_greedy_info", "check_greedy_info"),
        ("my_steps_to", "check_steps_to"),
        ("my_reward", "check_reward"),
    ),
    "06_graph_and_action_masks": _table(
        "06",
        "cso",
        ("valid_mask", "check_valid_distance_mask"),
        ("masked_softmax", "check_masked_softmax"),
    ),
    "07_gnn_actor_cnn_critic": _table(
        "07",
        "cso",
        ("conv_side", "check_conv_output_side"),
        ("masked_attention", "check_masked_attention"),
    ),
    "08_ppo_training": _table(
        "08",
        "cso",
        ("gae", "check_gae"),
        ("clipped_surrogate_loss", "check_clipped_surrogate"),
    ),
    "09_evaluation": _table(
        "09",
        "evaluation",
        ("early_late_gap", "check_early_late_gap"),
        ("mean_curve", "check_mean_curve"),
        ("pooled_ms", "check_pooled_planning_ms"),
    ),
    "09b_comparators": (
        Exercise(
            "09b.1",
            "ordering_agreement",
            "cso_tutorial.evaluation.exercises.check_ordering_agreement",
        ),
    ),
    "10_short_range_env": _table(
        "10",
        "navigation",
        ("denormalise", "check_denormalise"),
        ("goal_polar", "check_goal_polar"),
        ("sparse_reward", "check_sparse_reward"),
    ),
    "11_ppo_vs_a2c_study": _table("11", "navigation", ("shaped_return", "check_shaped_return")),
}


@dataclass(frozen=True)
class ExerciseResult:
    """The verdict on one exercise: ``status`` is PASSED, FAILED or NOT_ATTEMPTED."""

    exercise: Exercise
    status: str
    output: str

    @property
    def score(self) -> int:
        return int(self.status == PASSED)


@dataclass(frozen=True)
class Grade:
    """One graded notebook: which course notebook it is, the verdicts, what went wrong in its
    cells (``"cell 5: ZeroDivisionError: division by zero"``, counting every cell from 1), the
    wall time and the executed copy (with the grading cells at its end)."""

    source: Path
    notebook: str
    results: tuple[ExerciseResult, ...]
    cell_errors: tuple[str, ...]
    seconds: float
    executed: Any = field(repr=False, compare=False)

    @property
    def score(self) -> int:
        return sum(r.score for r in self.results)


# -------------------------------------------------------------------- reading the submission
def read_notebook(path: str | Path):
    """The notebook at ``path`` (an ``nbformat`` v4 node), read and validated.

    Raises:
        FileNotFoundError: no such file.
        ValueError: a folder, not a ``.ipynb`` file, too large, or not a valid notebook.
    """
    import nbformat

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise ValueError(f"{path}: a folder, not a notebook; give one .ipynb file")
    if path.suffix != ".ipynb":
        raise ValueError(f"{path}: not a Jupyter notebook (.ipynb)")
    data = read_bytes(path, MAX_NOTEBOOK_BYTES, "a notebook", "MAX_NOTEBOOK_BYTES")
    try:
        # Warnings only for a schema detail an older Jupyter wrote differently: it still runs.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            nb = nbformat.reads(data.decode("utf-8"), as_version=4)
    except Exception as err:  # not UTF-8, not JSON, not a notebook's structure
        reason = _first_line(str(err), 200) or type(err).__name__
        raise ValueError(f"{path}: not a valid Jupyter notebook ({reason})") from None
    if not isinstance(nb.get("cells"), list):
        raise ValueError(f"{path}: not a valid Jupyter notebook (it has no list of cells)")
    return nb


def _code(nb) -> str:
    return "\n".join(c.source for c in nb.cells if c.cell_type == "code")


def _defines(code: str, function: str) -> bool:
    return re.search(rf"^def {re.escape(function)}\(", code, re.M) is not None


def identify(path: str | Path, nb) -> str:
    """Which course notebook ``nb`` (read from ``path``) is: the one its file name contains
    (``01_world_robots_lidar.ipynb``, ``alice-01_world_robots_lidar.ipynb``), else the one whose
    every exercise function its code defines (a submission renamed ``submission.ipynb``).

    Raises:
        ValueError: neither names one notebook of the course, listing the allowed ones.
    """
    name = Path(path).stem
    by_name = [stem for stem in EXERCISES if stem in name]
    if len(by_name) == 1:
        return by_name[0]
    code = _code(nb)
    by_code = [
        stem
        for stem, exercises in EXERCISES.items()
        if all(_defines(code, e.function) for e in exercises)
    ]
    if len(by_code) == 1:
        return by_code[0]
    raise ValueError(
        f"{path}: no exercises of this course found (neither its name nor its functions match "
        f"one notebook); allowed notebooks: {', '.join(EXERCISES)}"
    )


# ------------------------------------------------------------------------------- grading
def grading_cell(exercise: Exercise, marker: str) -> str:
    """The source of the cell that checks ``exercise`` in the student's kernel."""
    # Written to sys.stdout itself, not by print: a notebook may have rebound print.
    return (
        "from cso_tutorial.checking import verdict_line\n"
        f"from {exercise.checker_module} import {exercise.checker_name}\n\n"
        f"__import__('sys').stdout.write(verdict_line({marker!r}, {exercise.checker_name}, "
        f"globals(), {exercise.function!r}) + '\\n')\n"
    )


def _stdout(cell) -> str:
    return "".join(
        o.get("text", "") for o in cell.get("outputs", []) if o.get("output_type") == "stream"
    )


def _error(cell) -> dict | None:
    for o in cell.get("outputs", []):
        if o.get("output_type") == "error":
            return o
    return None


def _first_line(text: str, limit: int = 300) -> str:
    line = next((s for s in str(text).splitlines() if s.strip()), "")
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _describe_error(error: dict, timeout: int) -> str:
    if error.get("ename") == "KeyboardInterrupt":
        return f"ran past the {timeout} s timeout (interrupted)"
    return f"{error.get('ename', 'Error')}: {_first_line(error.get('evalue', ''))}"


def read_verdict(cell, marker: str) -> dict | None:
    """The verdict a grading cell printed behind ``marker``, or None if it printed none."""
    found = None
    for line in _stdout(cell).splitlines():
        if line.startswith(marker + " "):
            try:
                value = json.loads(line[len(marker) + 1 :])
            except json.JSONDecodeError:
                continue
            ok = isinstance(value, dict) and isinstance(value.get("output"), str)
            if ok and value.get("status") in (PASSED, FAILED, NOT_ATTEMPTED):
                found = value
    return found


def _missing_reason(cell, timeout: int, died: str | None) -> str:
    """Why a grading cell printed no verdict."""
    error = _error(cell)
    if error is not None:
        return f"the check {_describe_error(error, timeout)}"
    if died:
        return f"not checked: {died}"
    return "the check printed no verdict"


def _with_context(result: dict, exercise: Exercise, student_cells: list, timeout: int) -> str:
    """A missing function's output, with the error of the cell that should define it."""
    output = result["output"]
    if not output.startswith("the notebook defines no function"):
        return output
    for index, cell in student_cells:
        if cell.cell_type == "code" and _defines(cell.source, exercise.function):
            error = _error(cell)
            where = f"{output}: cell {index + 1}, which defines it,"
            if error is not None:
                return f"{where} {_describe_error(error, timeout)}"
            if cell.get("execution_count") is None:
                return f"{where} did not run"
    return output


def grade_notebook(path: str | Path, nb, notebook: str, timeout: int) -> Grade:
    """Execute ``nb`` (read from ``path``; the file is not written) and grade the exercises of
    course notebook ``notebook`` in its kernel (see the module's docstring). ``timeout``: the
    seconds each cell may run, the grading cells included."""
    import nbformat
    from jupyter_client.kernelspec import NoSuchKernel
    from nbclient import NotebookClient
    from nbclient.exceptions import DeadKernelError

    path = Path(path)
    start = time.perf_counter()
    exercises = EXERCISES[notebook]
    marker = f"cso-grade-{secrets.token_hex(8)}"
    executed = copy.deepcopy(nb)  # the graded copy; the student's notebook stays as it is
    n_student = len(executed.cells)
    for exercise in exercises:
        executed.cells.append(nbformat.v4.new_code_cell(grading_cell(exercise, marker)))
    current = {"index": None}

    def on_cell_start(cell, cell_index):
        current["index"] = cell_index

    client = NotebookClient(
        executed,
        timeout=timeout,
        interrupt_on_timeout=True,
        allow_errors=True,
        kernel_name=KERNEL_NAME,
        resources={"metadata": {"path": str(path.resolve().parent)}},
        on_cell_start=on_cell_start,
    )
    died = None
    try:
        client.execute()
    except NoSuchKernel:
        raise ValueError(
            f"no Jupyter kernel named {KERNEL_NAME!r} (install one for this environment: "
            f"python -m ipykernel install --user --name {KERNEL_NAME})"
        ) from None
    except DeadKernelError:
        index = current["index"]
        where = "" if index is None else f" in cell {index + 1}"
        died = f"the kernel died{where}"
    student_cells = list(enumerate(executed.cells[:n_student]))
    cell_errors = [
        f"cell {index + 1}: {_describe_error(error, timeout)}"
        for index, cell in student_cells
        if cell.cell_type == "code" and (error := _error(cell)) is not None
    ]
    if died and (current["index"] or 0) < n_student:
        cell_errors.append(died)
    results = []
    for exercise, cell in zip(exercises, executed.cells[n_student:], strict=True):
        found = read_verdict(cell, marker)
        if found is None:
            reason = _missing_reason(cell, timeout, died)
            results.append(ExerciseResult(exercise, FAILED, reason))
        else:
            output = _with_context(found, exercise, student_cells, timeout)
            results.append(ExerciseResult(exercise, found["status"], output))
    return Grade(
        source=path,
        notebook=notebook,
        results=tuple(results),
        cell_errors=tuple(cell_errors),
        seconds=time.perf_counter() - start,
        executed=executed,
    )


# --------------------------------------------------------------------------- the report
def gradescope_name(exercise: Exercise) -> str:
    """A Gradescope test's name: ``"01.1 ray_box (check_ray_box)"``."""
    return f"{exercise.number} {exercise.function} ({exercise.checker_name})"


def gradescope_results(grade: Grade) -> dict:
    """``grade`` in Gradescope's ``results.json`` format: one test per exercise (``max_score``
    1; ``status`` "passed" or "failed", a not attempted exercise failed with that output), the
    total ``score``, the ``execution_time`` and, as ``output``, the notebook and its cells'
    errors."""
    tests = []
    for r in grade.results:
        output = r.output if r.status != NOT_ATTEMPTED else f"not attempted: {r.output}"
        tests.append(
            {
                "name": gradescope_name(r.exercise),
                "number": r.exercise.number,
                "score": float(r.score),
                "max_score": 1.0,
                "status": PASSED if r.status == PASSED else FAILED,
                "output": output,
            }
        )
    lines = [f"{grade.source.name}: notebook {grade.notebook}", *grade.cell_errors]
    return {
        "score": float(grade.score),
        "execution_time": round(grade.seconds, 1),
        "output": "\n".join(lines),
        "tests": tests,
    }
