"""The self-checking exercises of notebooks 00, 05, 09 and 09b.

For every checker: a stub that still raises ``NotImplementedError`` gets the "not attempted yet"
verdict without an exception; the reference solution in ``solutions/`` passes; typical wrong
answers (written here by hand: the near misses of each exercise) raise ``AssertionError``, with a
message that does not show the reference solution. The answers themselves are not part of the
package, and each notebook commits stubs, not answers.
"""

from __future__ import annotations

import ast
import inspect
import json
import textwrap

import numpy as np
import pytest
from solution_files import ROOT, load_solution, stub

from cso_tutorial.evaluation import exercises as eval_ex
from cso_tutorial.exploration import exercises as expl_ex


def raises_value_error(*args):
    raise ValueError("something else went wrong")


# ---------------------------------------------------------------- hand-written wrong answers
def _size(area, bounds=(30.0, 100.0, 260.0), names=("small", "middle", "large", "super-large")):
    for name, upper in zip(names, bounds, strict=False):
        if area < upper:
            return name
    return names[-1]


def size_le_boundary(area):  # a boundary value in the smaller category
    for name, upper in (("small", 30.0), ("middle", 100.0), ("large", 260.0)):
        if area <= upper:
            return name
    return "super-large"


def size_le_last_boundary(area):  # only 260 m^2 in the smaller category
    return "large" if area == 260.0 else _size(area)


def size_wrong_bound(area):  # 250 instead of 260
    return _size(area, bounds=(30.0, 100.0, 250.0))


def size_wrong_name(area):
    return _size(area, names=("small", "middle", "large", "super large"))


def _greedy_dist(d, info, mask, tol=0.05, strict=False):
    rows = np.flatnonzero(mask)
    near = d[rows] < d[rows].min() + tol if strict else d[rows] <= d[rows].min() + tol
    tied = rows[near]
    return int(tied[np.argmax(info[tied])])


def dist_strict_tie(d, info, mask):  # < instead of <=: exactly 5 cm is not tied
    return _greedy_dist(d, info, mask, strict=True)


def dist_no_tolerance(d, info, mask):  # the nearest, without the 5 cm tie
    return _greedy_dist(d, info, mask, tol=0.0)


def dist_tolerance_10cm(d, info, mask):
    return _greedy_dist(d, info, mask, tol=0.1)


def dist_ignores_mask(d, info, mask):
    return _greedy_dist(d, info, np.isfinite(d))


def dist_min_over_all_rows(d, info, mask):  # D_min over every row, then the mask
    tied = np.flatnonzero(mask & (d <= d.min() + 0.05))
    return int(tied[np.argmax(info[tied])])


def dist_smallest_entropy(d, info, mask):  # the tie goes the wrong way
    return _greedy_dist(d, -info, mask)


def dist_highest_row(d, info, mask):  # exact ties to the highest row
    rows = np.flatnonzero(mask)
    tied = rows[d[rows] <= d[rows].min() + 0.05][::-1]
    return int(tied[np.argmax(info[tied])])


def dist_index_among_valid(d, info, mask):  # the index into d[mask], not the row
    rows = np.flatnonzero(mask)
    return int(np.flatnonzero(rows == _greedy_dist(d, info, mask))[0])


def dist_chained_ties(d, info, mask):  # 5 cm from a neighbour, not from the nearest
    rows = np.flatnonzero(mask)
    order = rows[np.argsort(d[rows], kind="stable")]
    k = 1
    while k < len(order) and d[order[k]] - d[order[k - 1]] <= 0.05:
        k += 1
    tied = np.sort(order[:k])
    return int(tied[np.argmax(info[tied])])


def _greedy_info(d, info, mask, tie_key=None):
    rows = np.flatnonzero(mask)
    best = rows[info[rows] == info[rows].max()]
    key = d[best] if tie_key is None else tie_key(d[best], best)
    return int(best[np.argmin(key)])


def info_ignores_mask(d, info, mask):
    return _greedy_info(d, info, np.ones_like(mask))


def info_no_distance_tie(d, info, mask):  # equal entropies: the lowest row, not the nearest
    rows = np.flatnonzero(mask)
    return int(rows[np.argmax(info[rows])])


def info_farthest_on_tie(d, info, mask):
    return _greedy_info(d, info, mask, tie_key=lambda dist, rows: -dist)


def info_highest_row(d, info, mask):  # exact ties to the highest row
    return _greedy_info(d, info, mask, tie_key=lambda dist, rows: dist - 1e-6 * rows)


def info_index_among_valid(d, info, mask):
    rows = np.flatnonzero(mask)
    return int(np.flatnonzero(rows == _greedy_info(d, info, mask))[0])


def steps_strict(step, coverage, threshold):  # > instead of >=
    hit = np.flatnonzero(coverage > threshold)
    return int(step[hit[0]]) if hit.size else None


def steps_index(step, coverage, threshold):  # the index, not the step
    hit = np.flatnonzero(coverage >= threshold)
    return int(hit[0]) if hit.size else None


def steps_never_minus_one(step, coverage, threshold):
    hit = np.flatnonzero(coverage >= threshold)
    return int(step[hit[0]]) if hit.size else -1


def steps_argmax(step, coverage, threshold):  # argmax of all False is 0
    return int(step[np.argmax(coverage >= threshold)])


def steps_last_step_if_never(step, coverage, threshold):
    hit = np.flatnonzero(coverage >= threshold)
    return int(step[hit[0]]) if hit.size else int(step[-1])


def reward_wrong_sign(new_m2, driven_m):
    return 0.02 * new_m2 + 0.01 * driven_m


def reward_swapped(new_m2, driven_m):
    return 0.01 * new_m2 - 0.02 * driven_m


def reward_no_path_cost(new_m2, driven_m):
    return 0.02 * new_m2


def reward_wrong_constant(new_m2, driven_m):
    return 0.02 * new_m2 - 0.1 * driven_m


def _early_late(cov_a, cov_b, n_early, n_late=None, late_end=None):
    gap = np.asarray(cov_a) - np.asarray(cov_b)
    n_late = n_early if n_late is None else n_late
    end = len(gap) if late_end is None else late_end
    return gap[:n_early].mean(), gap[end - n_late : end].mean()


def gap_floor(cov_a, cov_b, part):
    return _early_late(cov_a, cov_b, max(1, int(part * len(cov_a))))


def gap_ceil(cov_a, cov_b, part):
    return _early_late(cov_a, cov_b, max(1, int(np.ceil(part * len(cov_a)))))


def gap_h_not_h_plus_one(cov_a, cov_b, part):  # round(part * H)
    return _early_late(cov_a, cov_b, max(1, round(part * (len(cov_a) - 1))))


def gap_no_minimum(cov_a, cov_b, part):  # no "at least one": an empty window
    n = round(part * len(cov_a))
    gap = np.asarray(cov_a) - np.asarray(cov_b)
    return gap[:n].mean(), gap[len(gap) - n :].mean()


def gap_late_off_by_one(cov_a, cov_b, part):  # the late window stops one step early
    n = max(1, round(part * len(cov_a)))
    return _early_late(cov_a, cov_b, n, late_end=len(cov_a) - 1)


def gap_swapped(cov_a, cov_b, part):  # cov_b - cov_a
    n = max(1, round(part * len(cov_a)))
    return _early_late(cov_b, cov_a, n)


def gap_late_is_the_rest(cov_a, cov_b, part):  # everything after the early window
    n = max(1, round(part * len(cov_a)))
    gap = np.asarray(cov_a) - np.asarray(cov_b)
    return gap[:n].mean(), gap[n:].mean() if len(gap) > n else gap[-1]


def _grid(episodes, stride, end=None):
    last = max(int(s[-1]) for s, _ in episodes) if end is None else end
    return np.arange(0, last + 1, stride)


def curve_zero_after_end(episodes, stride):
    grid = _grid(episodes, stride)
    return grid, np.mean([np.interp(grid, s, c, right=0.0) for s, c in episodes], axis=0)


def curve_running_only(episodes, stride):  # the mean of the episodes still running
    grid = _grid(episodes, stride)
    ys = [np.interp(grid, s, c, right=np.nan) for s, c in episodes]
    return grid, np.nanmean(ys, axis=0)


def curve_shortest(episodes, stride):  # cut at the shortest episode
    grid = _grid(episodes, stride, end=min(int(s[-1]) for s, _ in episodes))
    return grid, np.mean([np.interp(grid, s, c) for s, c in episodes], axis=0)


def curve_grid_without_last(episodes, stride):
    grid = np.arange(0, max(int(s[-1]) for s, _ in episodes), stride)
    return grid, np.mean([np.interp(grid, s, c) for s, c in episodes], axis=0)


def curve_index_grid(episodes, stride):  # grid in points, not steps
    grid = _grid(episodes, stride)
    return np.arange(len(grid)), np.mean([np.interp(grid, s, c) for s, c in episodes], axis=0)


def curve_median(episodes, stride):
    grid = _grid(episodes, stride)
    return grid, np.median([np.interp(grid, s, c) for s, c in episodes], axis=0)


def pooled_unweighted(decisions, mean_ms):  # the mean of the episode means
    return float(np.mean(mean_ms))


def pooled_median(decisions, mean_ms):
    return float(np.median(mean_ms))


def pooled_over_episodes(decisions, mean_ms):  # weighted sum over the episode count
    return float((decisions * mean_ms).sum() / len(decisions))


def pooled_inverse_weights(decisions, mean_ms):
    return float(np.average(mean_ms, weights=1.0 / decisions))


def _order(x, y):
    return "<" if x < y else ">" if x > y else "="


def _pairs(paper, ours, rows=None, keep_ties=False, agree=None, ours_order=_order):
    rows = [r for r in ours if r in paper and np.isfinite(ours[r])] if rows is None else rows
    out = []
    for k, a in enumerate(rows):
        for b in rows[k + 1 :]:
            p, o = _order(paper[a], paper[b]), ours_order(ours[a], ours[b])
            if p != "=" or keep_ties:
                out.append((a, b, p, o, p == o if agree is None else agree(p, o)))
    return out


def order_keeps_paper_ties(paper, ours):  # a tie in the paper kept as a pair
    return _pairs(paper, ours, keep_ties=True)


def order_keeps_nan(paper, ours):  # a row with no time (NaN) still paired
    return _pairs(paper, ours, rows=[r for r in ours if r in paper])


def order_of_the_paper(paper, ours):  # the rows in the paper's order, not ours
    return _pairs(paper, ours, rows=[r for r in paper if r in ours and np.isfinite(ours[r])])


def order_equal_counts_as_agree(paper, ours):  # "=" in ours taken as agreeing
    return _pairs(paper, ours, agree=lambda p, o: p == o or o == "=")


def order_reversed_ours(paper, ours):  # ours compared b against a
    return _pairs(paper, ours, ours_order=lambda x, y: _order(y, x))


def order_no_equal(paper, ours):  # equal times in ours read as ">"
    return _pairs(paper, ours, ours_order=lambda x, y: "<" if x < y else ">")


# ---------------------------------------------------------------- the checkers, by notebook
S00, S05, S09 = "00_overview", "05_greedy_exploration", "09_evaluation"
S09B = "09b_comparators"

CHECKERS = {
    "size_category": (
        eval_ex.check_size_category,
        [(S00, "size_category")],
        [size_le_boundary, size_le_last_boundary, size_wrong_bound, size_wrong_name],
    ),
    "greedy_dist": (
        expl_ex.check_greedy_dist,
        [(S00, "greedy_dist"), (S05, "my_greedy_dist")],
        [
            dist_strict_tie,
            dist_no_tolerance,
            dist_tolerance_10cm,
            dist_ignores_mask,
            dist_min_over_all_rows,
            dist_smallest_entropy,
            dist_highest_row,
            dist_index_among_valid,
            dist_chained_ties,
        ],
    ),
    "greedy_info": (
        expl_ex.check_greedy_info,
        [(S05, "my_greedy_info")],
        [
            info_ignores_mask,
            info_no_distance_tie,
            info_farthest_on_tie,
            info_highest_row,
            info_index_among_valid,
        ],
    ),
    "steps_to": (
        expl_ex.check_steps_to,
        [(S05, "my_steps_to")],
        [steps_strict, steps_index, steps_never_minus_one, steps_argmax, steps_last_step_if_never],
    ),
    "reward": (
        expl_ex.check_reward,
        [(S05, "my_reward")],
        [reward_wrong_sign, reward_swapped, reward_no_path_cost, reward_wrong_constant],
    ),
    "early_late_gap": (
        eval_ex.check_early_late_gap,
        [(S09, "early_late_gap")],
        [
            gap_floor,
            gap_ceil,
            gap_h_not_h_plus_one,
            gap_no_minimum,
            gap_late_off_by_one,
            gap_swapped,
            gap_late_is_the_rest,
        ],
    ),
    "mean_curve": (
        eval_ex.check_mean_curve,
        [(S09, "mean_curve")],
        [
            curve_zero_after_end,
            curve_running_only,
            curve_shortest,
            curve_grid_without_last,
            curve_index_grid,
            curve_median,
        ],
    ),
    "pooled_planning_ms": (
        eval_ex.check_pooled_planning_ms,
        [(S09, "pooled_ms")],
        [pooled_unweighted, pooled_median, pooled_over_episodes, pooled_inverse_weights],
    ),
    "ordering_agreement": (
        eval_ex.check_ordering_agreement,
        [(S09B, "ordering_agreement")],
        [
            order_keeps_paper_ties,
            order_keeps_nan,
            order_of_the_paper,
            order_equal_counts_as_agree,
            order_reversed_ours,
            order_no_equal,
        ],
    ),
}
REFERENCES = [(name, s, fn) for name, (_, refs, _) in CHECKERS.items() for s, fn in refs]
WRONG = [(name, fn) for name, (_, _, wrongs) in CHECKERS.items() for fn in wrongs]


def reference(name: str):
    stem, fn_name = CHECKERS[name][1][0]
    return getattr(load_solution(stem), fn_name)


def body_lines(fn) -> list[str]:
    """The code lines of ``fn``'s body (no docstring, no blank lines)."""
    source = textwrap.dedent(inspect.getsource(fn))
    node = ast.parse(source).body[0]
    body = node.body[1:] if ast.get_docstring(node) else node.body
    lines = source.splitlines()[body[0].lineno - 1 :]
    return [line.split("#")[0].strip() for line in lines if line.split("#")[0].strip()]


@pytest.mark.parametrize("name", CHECKERS)
def test_stub_is_not_attempted(name):
    verdict = CHECKERS[name][0](stub)  # must not raise
    assert "not attempted yet" in verdict


@pytest.mark.parametrize(("name", "stem", "fn_name"), REFERENCES)
def test_reference_solution_passes(name, stem, fn_name):
    verdict = CHECKERS[name][0](getattr(load_solution(stem), fn_name))
    assert "correct on all" in verdict


@pytest.mark.parametrize(("name", "wrong"), WRONG, ids=[f"{n}-{w.__name__}" for n, w in WRONG])
def test_wrong_answer_is_rejected_without_the_solution(name, wrong):
    with pytest.raises(AssertionError) as err:
        CHECKERS[name][0](wrong)
    message = str(err.value)
    assert message, "the message must say what went wrong"
    ref = reference(name)
    assert inspect.getsource(ref) not in message
    for line in body_lines(ref):
        if len(line) > 12:  # a line of code, not a bare `return name`
            assert line not in message, f"the message shows the solution's line {line!r}"


@pytest.mark.parametrize("name", CHECKERS)
def test_other_exceptions_fail_with_a_message(name):
    with pytest.raises(AssertionError, match="your function raised ValueError"):
        CHECKERS[name][0](raises_value_error)


def test_every_checker_has_wrong_answers():
    assert all(len(wrongs) >= 3 for _, _, wrongs in CHECKERS.values())
    public = {m.__name__: {n for n in dir(m) if n.startswith("check_")} for m in (eval_ex, expl_ex)}
    covered = {m: set() for m in public}
    for check, _, _ in CHECKERS.values():
        covered[check.__module__].add(check.__name__)
    assert covered == public


@pytest.mark.parametrize(
    ("pattern", "checker", "wrong"),
    [
        ("boundary belongs to the larger", eval_ex.check_size_category, size_le_boundary),
        ("exactly 5 cm included", expl_ex.check_greedy_dist, dist_strict_tie),
        ("not valid", expl_ex.check_greedy_info, info_ignores_mask),
        ("smallest distance wins", expl_ex.check_greedy_info, info_no_distance_tie),
        ("lowest row wins", expl_ex.check_greedy_dist, dist_highest_row),
        ("not an index", expl_ex.check_steps_to, steps_index),
        ("answer is None", expl_ex.check_steps_to, steps_never_minus_one),
        ("hold their final coverage", eval_ex.check_mean_curve, curve_zero_after_end),
        ("more decisions counts more", eval_ex.check_pooled_planning_ms, pooled_unweighted),
        ("a tie in the paper", eval_ex.check_ordering_agreement, order_keeps_paper_ties),
        ("no time in ours", eval_ex.check_ordering_agreement, order_keeps_nan),
        ("order of ours", eval_ex.check_ordering_agreement, order_of_the_paper),
    ],
)
def test_messages_name_the_rule(pattern, checker, wrong):
    with pytest.raises(AssertionError, match=pattern):
        checker(wrong)


ANSWERS = {
    S00: ["size_category", "greedy_dist"],
    S05: ["my_greedy_dist", "my_greedy_info", "my_steps_to", "my_reward"],
    S09: ["early_late_gap", "mean_curve", "pooled_ms"],
    S09B: ["ordering_agreement"],
}


@pytest.mark.parametrize("module", [eval_ex, expl_ex])
def test_answers_are_not_in_the_package(module):
    import cso_tutorial.evaluation as evaluation
    import cso_tutorial.exploration as exploration

    for names in ANSWERS.values():
        for name in names:
            for where in (module, evaluation, exploration):
                found = getattr(where, name, None)
                # size_category is the library's own (world.floorplan), not an answer
                assert found is None or found.__module__ == "cso_tutorial.world.floorplan", (
                    f"{where.__name__} exports {name}"
                )
    public = [n for n in vars(module) if not n.startswith("_") and callable(getattr(module, n))]
    own = [n for n in public if getattr(getattr(module, n), "__module__", "") == module.__name__]
    assert all(n.startswith("check_") for n in own), own


@pytest.mark.parametrize("stem", ANSWERS)
def test_notebook_commits_stubs(stem):
    """The exercise cell of each notebook defines stubs and runs their checkers."""
    nb = json.loads((ROOT / "notebooks" / f"{stem}.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code)
    exercise = "".join(code[-1]["source"])
    for fn in ANSWERS[stem]:
        assert f"def {fn}(" in exercise, f"{stem}: no stub {fn}"
    assert exercise.count("raise NotImplementedError") == len(ANSWERS[stem])
    assert exercise.count("# TODO") >= len(ANSWERS[stem])
    assert "print(check_" in exercise
    text = "".join(
        "".join(c["source"]) for c in nb["cells"] if "## Exercises" in "".join(c["source"])
    )
    assert f"solutions/{stem}.py" in text and "not attempted yet" in text
    assert "Reference solutions are filled in" not in text
