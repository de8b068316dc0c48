"""Self-checking exercises of notebooks 06-08 (graph and masks, actor and critic, PPO).

Each ``check_*`` takes the reader's function, runs it on fixed boundary cases (the ones a near
miss gets wrong: a distance exactly at the edge of the valid range, an episode that ends on the
last step, a ratio beyond the clip range) and on seeded random cases, and compares it with the
library's own implementation: :func:`~cso_tutorial.exploration.observation.valid_distance_mask`,
:class:`~.masks.MaskedCategorical`, ``torch.nn.Conv2d``, :func:`~.ppo.compute_gae` and the policy
loss of :func:`~.ppo.ppo_update`. It returns a one-line verdict: "... correct on all N cases", or
"... not attempted yet" while the function still raises ``NotImplementedError``. A wrong answer
(a wrong value, shape, or an exception) raises ``AssertionError`` naming the first failing case
and what the library gives there, never how to compute it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ..checking import NotAttempted, call_case, not_attempted, passed
from ..exploration.observation import UNREACHABLE_M, valid_distance_mask
from .masks import MaskedCategorical
from .ppo import PPOConfig, compute_gae, make_optimizer, ppo_update


def _fmt(x: np.ndarray, digits: int = 3) -> list:
    return np.round(np.asarray(x, dtype=float), digits).tolist()


# ------------------------------------------------------------------------------ notebook 06
def _mask_cases(rng: np.random.Generator, n: int) -> Iterator[tuple[np.ndarray, float, str]]:
    """Boundary cases first (with what they test), then ``n`` random ones."""
    fixed = [
        ([2.0, 3.5, 3.6, 7.0], 1.5, "a frontier exactly at D_min + delta is valid"),
        ([2.0, 2.0, 2.5], 0.0, "delta = 0 keeps every frontier tied with the nearest"),
        ([5.0, 1.0, 2.0, 2.25], 1.0, "D_min is the nearest reachable frontier, in any row"),
        ([UNREACHABLE_M, 3.0, 1500.0, 999.0], np.inf, "1000 m and more is the unreachable mark"),
        ([np.nan, 2.0, 5.0], 1.0, "nan is unreachable and must not spoil D_min"),
        ([np.inf, 2.0, 50.0], np.inf, "inf is unreachable even with delta = inf"),
        ([np.inf, UNREACHABLE_M, np.nan], 4.0, "nothing reachable: an all-False mask"),
        ([7.0], 0.0, "a single reachable frontier is valid"),
    ]
    for d, delta, why in fixed:
        yield np.array(d, dtype=float), float(delta), why
    for _ in range(n):
        k = int(rng.integers(1, 20))
        d = rng.uniform(0.0, 25.0, size=k)
        d[rng.random(k) < 0.3] = rng.choice([np.inf, UNREACHABLE_M])
        yield d, float(rng.uniform(0.0, 8.0)), "random case"


def check_valid_distance_mask(fn: Callable[[np.ndarray, float], np.ndarray], n: int = 300) -> str:
    """Exercise 06.1: ``fn(distances_m, delta_m) -> (N,) bool``: a frontier is valid when it is
    reachable (finite and below the 1000 m mark) and ``D <= D_min + delta`` with ``D_min`` the
    nearest reachable frontier; all False when nothing is reachable."""
    name = "check_valid_distance_mask"
    cases = list(_mask_cases(np.random.default_rng(0), n))
    try:
        for d, delta, why in cases:
            case = f"distances {_fmt(d, 2)} m, delta {delta:.2f} m ({why})"
            want = valid_distance_mask(d, delta)
            got = np.asarray(call_case(fn, case, d.copy(), delta))
            assert got.shape == want.shape, f"{case}: shape {got.shape}, want {want.shape}"
            got = got.astype(bool)
            assert (got == want).all(), (
                f"{case}: got {got.astype(int).tolist()}, want {want.astype(int).tolist()}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


def _softmax_cases(
    rng: np.random.Generator, n: int
) -> Iterator[tuple[np.ndarray, np.ndarray, str]]:
    fixed = [
        ([0.3, -1.2, 2.0], [False, True, False], "a single valid entry gets probability 1"),
        ([1.0, 2.0, 1e4], [True, True, False], "a huge score on an invalid entry must not matter"),
        ([800.0, 790.0, -5.0], [True, True, True], "large scores: exp overflows unless shifted"),
        ([0.5, 0.5, 0.5, 0.5], [True, False, True, True], "equal scores: uniform over the valid"),
    ]
    for logits, mask, why in fixed:
        yield np.array(logits, dtype=float), np.array(mask, dtype=bool), why
    for _ in range(n):
        a = int(rng.integers(1, 12))
        mask = rng.random(a) < 0.5
        mask[rng.integers(a)] = True
        yield rng.normal(scale=3.0, size=a), mask, "random case"


def check_masked_softmax(fn: Callable[[np.ndarray, np.ndarray], np.ndarray], n: int = 200) -> str:
    """Exercise 06.2: ``fn(logits (A,), mask (A,) bool) -> (A,) probabilities``: the softmax over
    the valid entries only, exactly 0 on the invalid ones, as :class:`MaskedCategorical`."""
    name = "check_masked_softmax"
    cases = list(_softmax_cases(np.random.default_rng(1), n))
    try:
        for logits, mask, why in cases:
            case = f"logits {_fmt(logits, 2)}, mask {mask.astype(int).tolist()} ({why})"
            want = MaskedCategorical(torch.tensor(logits), torch.tensor(mask)).probs.numpy()
            with np.errstate(all="ignore"):
                got = np.asarray(call_case(fn, case, logits.copy(), mask.copy()), dtype=float)
            assert got.shape == want.shape, f"{case}: shape {got.shape}, want {want.shape}"
            assert (got[~mask] == 0).all(), f"{case}: invalid entries must be exactly 0, got {got}"
            assert np.allclose(got, want, atol=1e-9), (
                f"{case}: got {_fmt(got, 4)}, want {_fmt(want, 4)}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


# ------------------------------------------------------------------------------ notebook 07
def check_conv_output_side(fn: Callable[[int, int, int, int], int]) -> str:
    """Exercise 07.1: ``fn(side, kernel, stride, padding) -> int``, the output side of a square
    convolution as ``torch.nn.Conv2d`` computes it: a whole number (30, not 30.5)."""
    name = "check_conv_output_side"
    cases = 0
    try:
        for side in (7, 15, 23, 30, 60, 120, 480):
            for kernel in (1, 3, 5, 6):
                for stride in (1, 2, 3, 4):
                    for padding in (0, 1, 2):
                        if side + 2 * padding < kernel:
                            continue
                        x, w = torch.zeros(1, 1, side, side), torch.zeros(1, 1, kernel, kernel)
                        want = F.conv2d(x, w, stride=stride, padding=padding).shape[-1]
                        case = f"side {side}, kernel {kernel}, stride {stride}, padding {padding}"
                        got = call_case(fn, case, side, kernel, stride, padding)
                        assert got == want, f"{case}: got {got!r}, want {want}"
                        cases += 1
    except NotAttempted:
        return not_attempted(name)
    return passed(name, cases)


def _attention_weights(q: np.ndarray, k: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The library's answer: the masked categorical over the scaled dot products of each row."""
    logits = torch.tensor(q @ k.T / np.sqrt(q.shape[1]))
    return MaskedCategorical(logits, torch.tensor(mask).expand_as(logits)).probs.numpy()


def check_masked_attention(
    fn: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray], n: int = 100
) -> str:
    """Exercise 07.2: ``fn(q (N, d), k (N, d), node_mask (N,) bool) -> (N, N)`` attention
    weights ``a_ij = softmax_j(q_i . k_j / sqrt(d))`` over the real nodes ``j`` (0 for padded
    ``j``); every row ``i``, padded or not, sums to 1."""
    name = "check_masked_attention"
    rng = np.random.default_rng(2)
    cases = []
    for nn_, d, m in (
        (3, 4, [True, True, True]),
        (4, 9, [True, False, True, False]),
        (1, 2, [True]),
    ):
        cases.append((rng.normal(size=(nn_, d)), rng.normal(size=(nn_, d)), np.array(m)))
    for _ in range(n):
        nn_, d = int(rng.integers(1, 10)), int(rng.integers(2, 9))
        mask = rng.random(nn_) < 0.6
        mask[rng.integers(nn_)] = True
        cases.append((rng.normal(size=(nn_, d)), rng.normal(size=(nn_, d)), mask))
    try:
        for q, k, mask in cases:
            case = f"N={len(q)}, d={q.shape[1]}, node mask {mask.astype(int).tolist()}"
            want = _attention_weights(q, k, mask)
            with np.errstate(all="ignore"):
                got = np.asarray(call_case(fn, case, q.copy(), k.copy(), mask.copy()), dtype=float)
            assert got.shape == want.shape, f"{case}: shape {got.shape}, want {want.shape}"
            assert (got[:, ~mask] == 0).all(), f"{case}: padded keys j must get weight exactly 0"
            bad = np.argwhere(~np.isclose(got, want, atol=1e-9))
            assert not len(bad), (
                f"{case}: row {bad[0][0]}: got {_fmt(got[bad[0][0]], 4)}, "
                f"want {_fmt(want[bad[0][0]], 4)}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


# ------------------------------------------------------------------------------ notebook 08
def _gae_cases(rng: np.random.Generator, n: int) -> Iterator[tuple]:
    """``(rewards, values, dones, next_value, gamma, lam, what it tests)``."""
    fixed = [
        ([1.0, 2.0, 3.0], [0.5, 1.0, 1.5], [0, 1, 0], 2.0, 0.9, 0.8, "the hand case above"),
        ([1.0], [0.4], [1], 50.0, 0.9, 0.8, "a done last step ignores next_value"),
        ([1.0], [0.4], [0], 2.0, 0.9, 0.8, "an open last step bootstraps with next_value"),
        (
            [0.0, 0.0, 1.0],
            [0.2, 0.3, 0.4],
            [0, 0, 1],
            100.0,
            0.99,
            0.95,
            "episode ends on the last step",
        ),
        (
            [1.0, -1.0, 0.5, 2.0],
            [0.1, 0.2, 0.3, 0.4],
            [1, 0, 1, 0],
            1.0,
            0.9,
            1.0,
            "a done cuts the trace",
        ),
        ([0.3, 0.6, -0.2], [1.0, -1.0, 0.5], [0, 0, 0], 0.7, 0.95, 0.0, "lambda = 0: one-step TD"),
        ([0.3, 0.6, -0.2], [1.0, -1.0, 0.5], [0, 0, 0], 0.7, 1.0, 1.0, "gamma = lambda = 1"),
    ]
    for r, v, dn, nv, g, lam, why in fixed:
        yield (np.array(r, float), np.array(v, float), np.array(dn, float), nv, g, lam, why)
    for _ in range(n):
        t = int(rng.integers(1, 30))
        dones = (rng.random(t) < 0.15).astype(float)
        yield (
            rng.normal(size=t),
            rng.normal(size=t),
            dones,
            float(rng.normal()),
            float(rng.uniform(0.8, 1.0)),
            float(rng.uniform()),
            "random case",
        )


def check_gae(fn: Callable[..., np.ndarray], n: int = 100) -> str:
    """Exercise 08.1: ``fn(rewards (T,), values (T,), dones (T,), next_value, gamma, lam) ->
    advantages (T,)`` (the advantages, not the returns), as :func:`~.ppo.compute_gae`:
    ``dones[t] = 1`` means the episode ended with step ``t``, so neither ``V(s_{t+1})`` nor the
    trace of later steps reaches step ``t``; ``next_value`` is ``V`` after the last step."""
    name = "check_gae"
    cases = list(_gae_cases(np.random.default_rng(3), n))
    try:
        for r, v, dones, nv, gamma, lam, why in cases:
            case = (
                f"T={len(r)}, dones {dones.astype(int).tolist()}, next_value {nv:.2f}, "
                f"gamma {gamma:.3f}, lambda {lam:.3f} ({why})"
            )
            want, _ = compute_gae(
                *(torch.tensor(x)[:, None] for x in (r, v, dones)),
                torch.tensor([nv], dtype=torch.float64),
                gamma,
                lam,
            )
            want = want[:, 0].numpy()
            got = np.asarray(
                call_case(fn, case, r.copy(), v.copy(), dones.copy(), nv, gamma, lam), dtype=float
            )
            assert got.shape == want.shape, f"{case}: shape {got.shape}, want {want.shape}"
            bad = np.flatnonzero(~np.isclose(got, want, atol=1e-8))
            assert not len(bad), (
                f"{case}: first wrong step t={bad[0]}: got {_fmt(got, 4)}, want {_fmt(want, 4)}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))


class _RatioAgent(nn.Module):
    """A stand-in policy for :func:`ppo_update`: the observation of each sample carries the log of
    its probability ratio, so the library's loss is computed on exactly the given ratios."""

    def __init__(self) -> None:
        super().__init__()
        self.actor = nn.Linear(1, 1, bias=False)
        self.critic = nn.Linear(1, 1, bias=False)

    def get_action_and_value(self, obs, action=None, generator=None):
        zero = 0.0 * (self.actor.weight.sum() + self.critic.weight.sum())  # keeps a graph
        log_ratio = obs[:, 0] + zero
        return action, log_ratio, torch.zeros_like(log_ratio) + zero, torch.zeros_like(log_ratio)

    def get_value(self, obs):
        return torch.zeros(obs.shape[0], dtype=obs.dtype)


def _library_policy_loss(ratio: np.ndarray, advantages: np.ndarray, eps: float) -> float:
    """The policy loss :func:`~.ppo.ppo_update` computes for these ratios and advantages.

    One epoch on one minibatch without advantage normalisation; the rollout has zero values and
    every step done, so GAE's advantages are the rewards, i.e. ``advantages``.
    """
    b = len(ratio)
    column = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float64))[:, None]  # noqa: E731
    rollout = {
        "obs": column(np.log(ratio))[..., None],  # (T, E=1, 1)
        "actions": torch.zeros(b, 1),
        "logprobs": torch.zeros(b, 1, dtype=torch.float64),
        "rewards": column(advantages),
        "dones": torch.ones(b, 1, dtype=torch.float64),
        "values": torch.zeros(b, 1, dtype=torch.float64),
    }
    config = PPOConfig(update_epochs=1, num_minibatches=1, norm_adv=False, ent_coef=0.0)
    agent = _RatioAgent()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the explained variance of a batch of one
        stats = ppo_update(
            agent, make_optimizer(agent, config), rollout, torch.zeros(1), config, clip_coef=eps
        )
    return stats["policy_loss"]


def _surrogate_cases(rng: np.random.Generator, n: int) -> Iterator[tuple]:
    fixed = [
        ([1.5], [2.0], 0.2, "A > 0, r > 1 + eps: the gain is capped"),
        ([0.5], [2.0], 0.2, "A > 0, r < 1 - eps: not capped"),
        ([0.5], [-2.0], 0.2, "A < 0, r < 1 - eps: the gain is capped"),
        ([1.5], [-2.0], 0.2, "A < 0, r > 1 + eps: not capped"),
        ([1.0, 1.1, 0.95], [0.3, -0.7, 1.2], 0.2, "every ratio inside the clip range"),
        ([2.0, 0.3, 1.3, 0.7], [1.0, 1.0, -1.0, -1.0], 0.1, "a batch: the mean over samples"),
    ]
    for r, a, eps, why in fixed:
        yield np.array(r, float), np.array(a, float), eps, why
    for _ in range(n):
        b = int(rng.integers(1, 50))
        yield (
            np.exp(rng.normal(scale=0.4, size=b)),
            rng.normal(size=b),
            float(rng.uniform(0.05, 0.3)),
            "random case",
        )


def check_clipped_surrogate(
    fn: Callable[[np.ndarray, np.ndarray, float], float], n: int = 200
) -> str:
    """Exercise 08.2: ``fn(ratio (B,), advantages (B,), eps) -> float``: PPO's policy loss, the
    negated clipped surrogate averaged over the batch, as :func:`~.ppo.ppo_update` computes it."""
    name = "check_clipped_surrogate"
    cases = list(_surrogate_cases(np.random.default_rng(4), n))
    try:
        for ratio, adv, eps, why in cases:
            case = f"B={len(ratio)}, eps {eps:.3f} ({why})"
            if len(ratio) <= 4:
                case += f", ratios {_fmt(ratio)}, advantages {_fmt(adv)}"
            want = _library_policy_loss(ratio, adv, eps)
            got = call_case(fn, case, ratio.copy(), adv.copy(), eps)
            got_f = (
                float(np.asarray(got, dtype=float).reshape(-1)[0]) if np.size(got) == 1 else None
            )
            assert got_f is not None, f"{case}: want one number, got {np.shape(got)}"
            assert np.isclose(got_f, want, rtol=1e-9, atol=1e-10), (
                f"{case}: got {got_f:.6f}, want {want:.6f}"
            )
    except NotAttempted:
        return not_attempted(name)
    return passed(name, len(cases))
