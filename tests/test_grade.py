"""``python -m cso_tutorial grade``: a student's notebook is run, each exercise's checker judges the
student's function in that kernel, and results.json is in Gradescope's format.

The graded notebooks are small ones built here from the real exercise cells: the stub cell of the
course's notebook, the reference solution (``solutions/``, which only the tests read), and
deliberately wrong answers, as the exercise tests do for the checkers themselves.
"""

from __future__ import annotations

import importlib
import inspect
import json
import math

import nbformat
import pytest
from solution_files import ROOT, stub

from cso_tutorial.checking import FAILED, NOT_ATTEMPTED, PASSED, verdict
from cso_tutorial.cli import main
from cso_tutorial.evaluation.grading import EXERCISES, identify, read_notebook
from cso_tutorial.world.exercises import check_diff_drive

S01, S03 = "01_world_robots_lidar", "03_frontiers_and_entropy"
#: The library's checker that no notebook stub uses: 04's traversable_by_dilation is worked code
#: of its Build-it section, not an exercise.
NOT_AN_EXERCISE = {"cso_tutorial.planning.exercises.check_traversable"}
EXERCISE_MODULES = [
    f"cso_tutorial.{p}.exercises"
    for p in ("world", "mapping", "planning", "exploration", "navigation", "cso", "evaluation")
]
WRONG_DIFF_DRIVE = """
import math


def diff_drive(pose, v, w, dt):  # one Euler step: wrong on every arc
    x, y, th = pose
    return (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th + w * dt)
"""
STUB_PIXEL_CLASS = """
def pixel_class(grey, negate, occupied_thresh, free_thresh):
    raise NotImplementedError
"""


def euler(pose, v, w, dt):
    x, y, th = pose
    return (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th + w * dt)


def stub_cell(stem: str) -> str:
    """The exercise cell of the course's notebook ``stem``: the one with the stubs."""
    nb = nbformat.read(ROOT / "notebooks" / f"{stem}.ipynb", as_version=4)
    cells = [c.source for c in nb.cells if c.cell_type == "code"]
    return [s for s in cells if "raise NotImplementedError" in s][-1]


def solution(stem: str) -> str:
    return (ROOT / "solutions" / f"{stem}.py").read_text()


def write_notebook(path, *sources: str):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# A submission")]
    nb.cells += [nbformat.v4.new_code_cell(s) for s in sources]
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nbformat.write(nb, path)
    return path


def grade(path, out, *options, capsys):
    rc = main(["grade", str(path), "--out", str(out), *options])
    captured = capsys.readouterr()
    results = json.loads((out / "results.json").read_text()) if rc == 0 else None
    return rc, results, captured


def assert_gradescope_shape(results: dict, n: int) -> None:
    assert set(results) >= {"score", "tests"}
    assert len(results["tests"]) == n
    for test in results["tests"]:
        assert set(test) >= {"name", "score", "max_score", "status", "output"}
        assert test["status"] in ("passed", "failed") and test["max_score"] == 1
        assert test["score"] == (1 if test["status"] == "passed" else 0)
        assert isinstance(test["name"], str) and isinstance(test["output"], str)
    assert results["score"] == sum(t["score"] for t in results["tests"])


# ------------------------------------------------------------------------- the one table
def test_the_table_names_every_notebook_and_its_stubs():
    assert sorted(EXERCISES) == sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    for stem, exercises in EXERCISES.items():
        cell = stub_cell(stem)
        assert cell.count("raise NotImplementedError") == len(exercises), stem
        for exercise in exercises:
            assert f"def {exercise.function}(" in cell, (stem, exercise.function)
            assert f"{exercise.checker_name}({exercise.function}" in cell, (stem, exercise)
            assert exercise.number.startswith(stem.split("_")[0] + ".")


def test_every_checker_of_the_library_is_in_the_table_once():
    named = [e.checker for exercises in EXERCISES.values() for e in exercises]
    in_library = {
        f"{m}.{name}"
        for m in EXERCISE_MODULES
        for name, fn in inspect.getmembers(importlib.import_module(m), inspect.isfunction)
        if name.startswith("check_") and fn.__module__ == m
    }
    counts = {c: named.count(c) for c in named}
    # 00 reuses the greedy-dist checker of 05
    assert all(n == 1 for c, n in counts.items() if not c.endswith("check_greedy_dist")), counts
    assert set(named) == in_library - NOT_AN_EXERCISE


@pytest.mark.parametrize(
    "exercise", [e for es in EXERCISES.values() for e in es], ids=lambda e: e.number
)
def test_each_checker_reads_a_stub_as_not_attempted(exercise):
    module = importlib.import_module(exercise.checker_module)
    check = getattr(module, exercise.checker_name)
    got = verdict(check, {exercise.function: stub}, exercise.function)
    assert got["status"] == NOT_ATTEMPTED and "not attempted yet" in got["output"]


def test_verdict_outside_a_kernel():
    with pytest.raises(AssertionError) as err:
        check_diff_drive(euler)
    assert verdict(check_diff_drive, {"f": euler}, "f") == {
        "status": FAILED,
        "output": str(err.value),
    }
    assert verdict(check_diff_drive, {}, "f")["output"] == "the notebook defines no function f()"
    assert (
        verdict(check_diff_drive, {"f": 3}, "f")["output"] == "f is not a function (its type: int)"
    )
    assert verdict(check_diff_drive, {"f": lambda *a: 1 / 0}, "f")["status"] == FAILED
    assert "ZeroDivisionError" in verdict(check_diff_drive, {"f": lambda *a: 1 / 0}, "f")["output"]


# ----------------------------------------------------------------------- graded notebooks
def test_stubs_are_not_attempted_and_score_zero(tmp_path, capsys):
    path = write_notebook(tmp_path / f"{S01}.ipynb", stub_cell(S01))
    before = path.read_bytes()
    rc, results, captured = grade(path, tmp_path / "out", "--timeout", "120", capsys=capsys)
    assert rc == 0, captured.err
    assert path.read_bytes() == before  # the student's file is only read
    assert_gradescope_shape(results, 3)
    assert results["score"] == 0
    assert all(t["output"].startswith("not attempted: ") for t in results["tests"])
    assert captured.out.count(NOT_ATTEMPTED) == 3 and "score: 0/3" in captured.out
    assert (tmp_path / "out" / "executed.ipynb").is_file()


def test_reference_solutions_pass_in_a_renamed_submission(tmp_path, capsys):
    (tmp_path / "student").mkdir()
    path = write_notebook(
        tmp_path / "student" / "submission.ipynb",
        stub_cell(S03),
        solution(S03),
        "import os\nprint('cwd', os.getcwd())",
    )
    assert identify(path, read_notebook(path)) == S03  # by its functions, not its name
    rc, results, captured = grade(path, tmp_path / "out", "--timeout", "120", capsys=capsys)
    assert rc == 0, captured.err
    assert_gradescope_shape(results, 3)
    assert results["score"] == 3
    assert [t["status"] for t in results["tests"]] == [PASSED] * 3
    assert all("correct on all" in t["output"] for t in results["tests"])
    assert "score: 3/3" in captured.out
    executed = (tmp_path / "out" / "executed.ipynb").read_text()
    assert f"cwd {tmp_path / 'student'}" in executed  # the kernel ran in the notebook's folder


def test_a_wrong_answer_fails_with_the_checkers_reason_and_errors_do_not_stop(tmp_path, capsys):
    path = write_notebook(
        tmp_path / f"{S01}.ipynb",
        "1 / 0",
        stub_cell(S01),
        solution(S01),
        WRONG_DIFF_DRIVE,
        STUB_PIXEL_CLASS,
    )
    rc, results, captured = grade(path, tmp_path / "out", "--timeout", "120", capsys=capsys)
    assert rc == 0, captured.err
    assert_gradescope_shape(results, 3)
    ray_box, diff_drive, pixel_class = results["tests"]
    assert ray_box["status"] == "passed" and ray_box["score"] == 1
    with pytest.raises(AssertionError) as err:
        check_diff_drive(euler)
    assert diff_drive["status"] == "failed" and diff_drive["output"] == str(err.value)
    assert pixel_class["status"] == "failed" and pixel_class["output"].startswith("not attempted")
    assert results["score"] == 1
    assert "cell 2: ZeroDivisionError: division by zero" in results["output"]
    assert "cell 2: ZeroDivisionError" in captured.out and "score: 1/3" in captured.out


def test_a_function_past_the_timeout_fails_and_a_missing_one_is_named(tmp_path, capsys):
    path = write_notebook(
        tmp_path / f"{S01}.ipynb",
        "import cso_tutorial.world.exercises",
        "def ray_box(x, y, angle, box):\n    while True:\n        pass",
    )
    rc, results, captured = grade(path, tmp_path / "out", "--timeout", "6", capsys=capsys)
    assert rc == 0, captured.err
    ray_box, diff_drive, _ = results["tests"]
    assert ray_box["status"] == "failed" and "timeout" in ray_box["output"], ray_box
    assert diff_drive["output"] == "the notebook defines no function diff_drive()"
    assert results["score"] == 0


# ---------------------------------------------------------------------------- bad inputs
def _bad_inputs(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    broken = tmp_path / "broken.ipynb"
    broken.write_text("{ not json")
    other = write_notebook(tmp_path / "homework.ipynb", "x = 1")
    good = write_notebook(tmp_path / f"{S01}.ipynb", stub_cell(S01))
    taken = tmp_path / "taken"
    taken.write_text("keep me")
    return {
        "missing": ([str(tmp_path / "nope.ipynb")], "no such file"),
        "a folder": ([str(tmp_path)], "a folder"),
        "not a notebook": ([str(text)], "not a Jupyter notebook"),
        "broken json": ([str(broken)], "not a valid Jupyter notebook"),
        "no exercises": ([str(other)], "allowed notebooks: 00_overview, 01_world_robots_lidar"),
        "out is a file": ([str(good), "--out", str(taken)], "is a file"),
        "timeout": ([str(good), "--timeout", "0"], "--timeout"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing",
        "a folder",
        "not a notebook",
        "broken json",
        "no exercises",
        "out is a file",
        "timeout",
    ],
)
def test_bad_input_is_refused_in_one_line(tmp_path, capsys, case):
    argv, message = _bad_inputs(tmp_path)[case]
    out = tmp_path / "results"
    if "--out" not in argv:
        argv = [*argv, "--out", str(out)]
    assert main(["grade", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    assert not (out / "results.json").exists()
    assert (tmp_path / "taken").read_text() == "keep me"
