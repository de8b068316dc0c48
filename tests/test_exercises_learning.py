"""The self-checking exercises of notebooks 06, 07, 08, 10 and 11.

For every checker: a stub that still raises ``NotImplementedError`` gets the "not attempted yet"
verdict without an exception; the reference solution in ``solutions/`` passes; typical wrong
answers (written here by hand) raise ``AssertionError``. The answers themselves are not part of
the package, and each notebook commits stubs, not answers.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from solution_files import ROOT, load_solution, stub

from cso_tutorial.cso import exercises as cso_ex
from cso_tutorial.navigation import exercises as nav_ex


# ---------------------------------------------------------------- hand-written wrong answers
def _reachable(d):
    return np.isfinite(d) & (d < 1000.0)


def mask_strict(d, delta):  # < instead of <=
    r = _reachable(d)
    return r & (d < d[r].min() + delta) if r.any() else r


def mask_no_sentinel(d, delta):  # 1000 m counted as reachable
    r = np.isfinite(d)
    return r & (d <= d[r].min() + delta) if r.any() else r


def mask_min_over_all(d, delta):  # D_min over every entry (nan spoils it)
    return _reachable(d) & (d <= d.min() + delta)


def mask_no_reachability(d, delta):  # inf <= D_min + inf passes
    return d <= np.nanmin(d) + delta


def mask_first_row(d, delta):  # D_min taken from row 0
    return _reachable(d) & (d <= d[0] + delta)


def softmax_no_renorm(logits, mask):
    e = np.exp(logits - logits.max())
    return np.where(mask, e / e.sum(), 0.0)


def softmax_no_shift(logits, mask):
    e = np.where(mask, np.exp(logits), 0.0)
    return e / e.sum()


def softmax_global_shift(logits, mask):
    e = np.where(mask, np.exp(logits - logits.max()), 0.0)
    return e / e.sum()


def softmax_zeroed_logits(logits, mask):
    z = logits * mask
    e = np.exp(z - z.max())
    return e / e.sum()


def conv_float(side, kernel, stride, padding):
    return (side + 2 * padding - kernel) / stride + 1


def conv_ceil(side, kernel, stride, padding):
    return math.ceil((side + 2 * padding - kernel) / stride) + 1


def conv_padding_once(side, kernel, stride, padding):
    return (side + padding - kernel) // stride + 1


def conv_no_plus_one(side, kernel, stride, padding):
    return (side + 2 * padding - kernel) // stride


def _softmax_rows(logits):
    w = np.exp(logits - logits.max(axis=1, keepdims=True))
    return w / w.sum(axis=1, keepdims=True)


def attention_columns(q, k, mask):  # normalised over the queries
    logits = q @ k.T / np.sqrt(q.shape[1])
    logits[:, ~mask] = -np.inf
    w = np.exp(logits - logits.max(axis=0, keepdims=True))
    return w / w.sum(axis=0, keepdims=True)


def attention_scaled_by_d(q, k, mask):
    logits = q @ k.T / q.shape[1]
    logits[:, ~mask] = -np.inf
    return _softmax_rows(logits)


def attention_unmasked(q, k, mask):
    return _softmax_rows(q @ k.T / np.sqrt(q.shape[1]))


def attention_masks_queries(q, k, mask):
    logits = q @ k.T / np.sqrt(q.shape[1])
    logits[~mask, :] = -1e9
    return _softmax_rows(logits)


def _gae(r, v, dones, nv, gamma, lam, bootstrap_done=True, trace_done=True, shift=0):
    adv, last, t_max = np.zeros(len(r)), 0.0, len(r) - 1
    for t in reversed(range(len(r))):
        nxt = nv if t == t_max else v[t + 1]
        d = dones[min(t + shift, t_max)]
        delta = r[t] + gamma * nxt * ((1 - d) if bootstrap_done else 1.0) - v[t]
        last = delta + gamma * lam * ((1 - d) if trace_done else 1.0) * last
        adv[t] = last
    return adv


def gae_trace_not_cut(r, v, dones, nv, gamma, lam):
    return _gae(r, v, dones, nv, gamma, lam, trace_done=False)


def gae_bootstrap_not_cut(r, v, dones, nv, gamma, lam):
    return _gae(r, v, dones, nv, gamma, lam, bootstrap_done=False)


def gae_no_next_value(r, v, dones, nv, gamma, lam):
    return _gae(r, v, dones, 0.0, gamma, lam)


def gae_returns(r, v, dones, nv, gamma, lam):
    return _gae(r, v, dones, nv, gamma, lam) + v


def gae_next_done(r, v, dones, nv, gamma, lam):  # off by one: the done of step t + 1
    return _gae(r, v, dones, nv, gamma, lam, shift=1)


def surrogate_min(ratio, adv, eps):
    return np.mean(np.minimum(-adv * ratio, -adv * np.clip(ratio, 1 - eps, 1 + eps)))


def surrogate_objective(ratio, adv, eps):  # the objective, not the loss
    return np.mean(np.minimum(adv * ratio, adv * np.clip(ratio, 1 - eps, 1 + eps)))


def surrogate_clip_product(ratio, adv, eps):  # clip applied to r A
    return np.mean(np.maximum(-adv * ratio, -np.clip(adv * ratio, 1 - eps, 1 + eps)))


def surrogate_sum(ratio, adv, eps):
    return np.sum(np.maximum(-adv * ratio, -adv * np.clip(ratio, 1 - eps, 1 + eps)))


def surrogate_clipped_only(ratio, adv, eps):
    return -np.mean(adv * np.clip(ratio, 1 - eps, 1 + eps))


def denorm_no_shift(a):
    return float(a[0]), float(a[1])


def denorm_no_halving(a):
    return float(a[0]) + 1.0, float(a[1])


def denorm_swapped(a):
    return float(a[1]), (float(a[0]) + 1.0) / 2.0


def denorm_w_sign(a):
    return (float(a[0]) + 1.0) / 2.0, -float(a[1])


def _polar(pose, goal, heading=True, wrap="floor", scale=True, sign=1.0):
    x, y, th = pose
    dx, dy = goal[0] - x, goal[1] - y
    b = math.atan2(dy, dx) - (th if heading else 0.0)
    if wrap == "floor":
        b = (b + math.pi) % (2 * math.pi) - math.pi
    elif wrap == "atan2":
        b = math.atan2(math.sin(b), math.cos(b))  # (-pi, pi]
    r = math.hypot(dx, dy)
    return (r / 10.0, sign * b / math.pi) if scale else (r, sign * b)


def polar_world_frame(pose, goal):
    return _polar(pose, goal, heading=False)


def polar_no_wrap(pose, goal):
    return _polar(pose, goal, wrap=None)


def polar_wrap_to_plus_pi(pose, goal):
    return _polar(pose, goal, wrap="atan2")


def polar_unscaled(pose, goal):
    return _polar(pose, goal, scale=False)


def polar_clockwise(pose, goal):
    return _polar(pose, goal, sign=-1.0)


def reward_goal_first(distance, min_range, contact):
    if distance < 0.4:
        return 1.0, True
    if min_range < 0.25 or contact:
        return -1.0, True
    return 0.0, False


def reward_le_collision(distance, min_range, contact):
    if min_range <= 0.25 or contact:
        return -1.0, True
    return (1.0, True) if distance < 0.4 else (0.0, False)


def reward_no_contact(distance, min_range, contact):
    if min_range < 0.25:
        return -1.0, True
    return (1.0, True) if distance < 0.4 else (0.0, False)


def reward_le_goal(distance, min_range, contact):
    if min_range < 0.25 or contact:
        return -1.0, True
    return (1.0, True) if distance <= 0.4 else (0.0, False)


def reward_collision_continues(distance, min_range, contact):
    if min_range < 0.25 or contact:
        return -1.0, False
    return (1.0, True) if distance < 0.4 else (0.0, False)


def shaped_sign(d, terminal):
    return 0.1 * (d[-1] - d[0]) + terminal


def shaped_no_terminal(d, terminal):
    return 0.1 * (d[0] - d[-1])


def shaped_weight_one(d, terminal):
    return (d[0] - d[-1]) + terminal


def shaped_off_by_one(d, terminal):
    return 0.1 * (d[0] - d[-2]) + terminal


def raises_value_error(*args):
    raise ValueError("something else went wrong")


# ---------------------------------------------------------------- the checkers, by notebook
S06, S07, S08 = "06_graph_and_action_masks", "07_gnn_actor_cnn_critic", "08_ppo_training"
S10, S11 = "10_short_range_env", "11_ppo_vs_a2c_study"

CHECKERS = {
    "valid_distance_mask": (
        cso_ex.check_valid_distance_mask,
        (S06, "valid_mask"),
        [mask_strict, mask_no_sentinel, mask_min_over_all, mask_no_reachability, mask_first_row],
    ),
    "masked_softmax": (
        cso_ex.check_masked_softmax,
        (S06, "masked_softmax"),
        [softmax_no_renorm, softmax_no_shift, softmax_global_shift, softmax_zeroed_logits],
    ),
    "conv_output_side": (
        cso_ex.check_conv_output_side,
        (S07, "conv_side"),
        [conv_float, conv_ceil, conv_padding_once, conv_no_plus_one],
    ),
    "masked_attention": (
        cso_ex.check_masked_attention,
        (S07, "masked_attention"),
        [attention_columns, attention_scaled_by_d, attention_unmasked, attention_masks_queries],
    ),
    "gae": (
        cso_ex.check_gae,
        (S08, "gae"),
        [
            gae_trace_not_cut,
            gae_bootstrap_not_cut,
            gae_no_next_value,
            gae_returns,
            gae_next_done,
        ],
    ),
    "clipped_surrogate": (
        cso_ex.check_clipped_surrogate,
        (S08, "clipped_surrogate_loss"),
        [
            surrogate_min,
            surrogate_objective,
            surrogate_clip_product,
            surrogate_sum,
            surrogate_clipped_only,
        ],
    ),
    "denormalise": (
        nav_ex.check_denormalise,
        (S10, "denormalise"),
        [denorm_no_shift, denorm_no_halving, denorm_swapped, denorm_w_sign],
    ),
    "goal_polar": (
        nav_ex.check_goal_polar,
        (S10, "goal_polar"),
        [
            polar_world_frame,
            polar_no_wrap,
            polar_wrap_to_plus_pi,
            polar_unscaled,
            polar_clockwise,
        ],
    ),
    "sparse_reward": (
        nav_ex.check_sparse_reward,
        (S10, "sparse_reward"),
        [
            reward_goal_first,
            reward_le_collision,
            reward_no_contact,
            reward_le_goal,
            reward_collision_continues,
        ],
    ),
    "shaped_return": (
        nav_ex.check_shaped_return,
        (S11, "shaped_return"),
        [shaped_sign, shaped_no_terminal, shaped_weight_one, shaped_off_by_one],
    ),
}
WRONG = [(name, fn) for name, (_, _, wrongs) in CHECKERS.items() for fn in wrongs]


@pytest.mark.parametrize("name", CHECKERS)
def test_stub_is_not_attempted(name):
    check = CHECKERS[name][0]
    verdict = check(stub)  # must not raise
    assert "not attempted yet" in verdict


@pytest.mark.parametrize("name", CHECKERS)
def test_reference_solution_passes(name):
    check, (stem, fn_name), _ = CHECKERS[name]
    verdict = check(getattr(load_solution(stem), fn_name))
    assert "correct on all" in verdict


@pytest.mark.parametrize(("name", "wrong"), WRONG, ids=[f"{n}-{w.__name__}" for n, w in WRONG])
def test_wrong_answer_is_rejected(name, wrong):
    with pytest.raises(AssertionError):
        CHECKERS[name][0](wrong)


@pytest.mark.parametrize("name", CHECKERS)
def test_other_exceptions_fail_with_a_message(name):
    with pytest.raises(AssertionError, match="your function raised ValueError"):
        CHECKERS[name][0](raises_value_error)


def test_every_checker_has_wrong_answers():
    assert all(len(wrongs) >= 3 for _, _, wrongs in CHECKERS.values())
    public = {m.__name__: {n for n in dir(m) if n.startswith("check_")} for m in (cso_ex, nav_ex)}
    covered = {c.__module__: set() for c, _, _ in CHECKERS.values()}
    for check, _, _ in CHECKERS.values():
        covered[check.__module__].add(check.__name__)
    assert covered == public


def test_valid_mask_rejects_strict_bound_with_a_message():
    with pytest.raises(AssertionError, match="exactly at D_min \\+ delta"):
        cso_ex.check_valid_distance_mask(mask_strict)


@pytest.mark.parametrize(
    ("module", "names"),
    [
        (nav_ex, ["goal_polar", "sparse_reward", "shaped_return", "denormalise"]),
        (
            cso_ex,
            [
                "valid_mask",
                "masked_softmax",
                "conv_side",
                "masked_attention",
                "gae",
                "clipped_surrogate_loss",
                "library_policy_loss",
            ],
        ),
    ],
)
def test_answers_are_not_in_the_package(module, names):
    for name in names:
        assert not hasattr(module, name), f"{module.__name__} still exports {name}"
    public = [n for n in vars(module) if not n.startswith("_") and callable(getattr(module, n))]
    own = [n for n in public if getattr(getattr(module, n), "__module__", "") == module.__name__]
    assert all(n.startswith("check_") for n in own), own


@pytest.mark.parametrize("stem", [S06, S07, S08, S10, S11])
def test_notebook_commits_stubs(stem):
    """The exercise cell of each notebook defines stubs and runs their checkers."""
    nb = json.loads((ROOT / "notebooks" / f"{stem}.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code)
    exercise = "".join(code[-1]["source"])
    names = [fn for check, (s, fn), _ in CHECKERS.values() if s == stem]
    for fn in names:
        assert f"def {fn}(" in exercise, f"{stem}: no stub {fn}"
    assert exercise.count("raise NotImplementedError") == len(names)
    assert exercise.count("# TODO") >= len(names)
