"""An oracle ceiling for the global policy: lookahead on the ground truth, privileged.

:class:`OraclePolicy` (registry name ``oracle``, label "Oracle (privileged)") reads the
ground-truth floor plan, which no real policy can: it is a ceiling that shows how much the goal
choice can matter, never a baseline to beat. At each decision it scores every valid frontier
(the shared valid-distance-range mask, the action space Greedy-Dist, Greedy-Info and CSO choose
from; or, with ``max_candidates``, Greedy-Info's choice and the nearest others) by lookahead
rollouts in the decision-level model (:class:`~.decision_model.DecisionModel`, built from the
live env: the env's own decisions, local policy and sensor, without physics):

1. drive to the candidate (one global decision);
2. continue with Greedy-Info until the coverage reaches ``target`` (default 0.95, the second
   threshold of the CSO paper's tables; once the live coverage is past it, the env's
   ``coverage_goal``), the episode ends, or ``horizon_steps`` local steps have passed (default
   150, six global steps);
3. cost (``score``): ``"shortfall"`` (default), the coverage missing to the target summed over
   the local steps, ``sum_t max(target - c_t, 0)`` (coverage x steps; a rollout that ends short
   of the target pays its last shortfall for every step left to the horizon); ``"steps"``, the
   local steps to the target (a rollout short of it costs its horizon times ``1 + shortfall``);
   ``"auc"``, ``sum_t (1 - c_t)`` over exactly the horizon.

Exploration is chaotic: one rollout's steps to 95 % change by up to a factor 2 when the start
heading changes by 0.02 rad (the greedy tail takes other goals). So each candidate's cost is the
mean of ``samples`` rollouts from the robot's heading and the heading turned by
``+-jitter_rad``, ``+-2 jitter_rad``, ...; the shortfall, which weighs the last steps before the
threshold by how little is missing, varies less than the crossing step itself. The candidate with
the lowest mean cost wins, unless it is less than ``margin`` (5 %) cheaper than Greedy-Info's own
choice, which is then kept (ties: Greedy-Info's order: largest entropy, then nearest). This is a
one-step rollout (policy improvement) of Greedy-Info: with one sample, the ``"steps"`` cost and
an exact model of a deterministic env it could never be worse than Greedy-Info itself; the
samples and the margin keep it close to that where the env is chaotic.

Cost: candidates are rolled out in Greedy-Info's order of preference and a candidate is dropped
as soon as its summed cost exceeds the best so far (branch and bound), so a decision costs about
(valid frontiers) x ``samples`` x (decisions left to the target) model decisions, fewer with the
pruning (``benchmarks/bench_oracle.py`` measures it).

The defaults are what the shipped evaluation runs (``evaluate --policies oracle``): one sample,
Greedy-Info's choice and its 2 nearest rivals, a 150-step horizon. A decision then costs a few
dozen model decisions (``benchmarks/bench_oracle.py`` prints the time; the 29-scene evaluation
from one start pose fits in an hour on 2 cores); more samples, all candidates and the whole
episode as the horizon make a stronger, slower oracle. Whatever the setting, the oracle's gain
over Greedy-Info is a lower bound on the room above it: its goal sequence is one that some
policy could choose, and the best one is at least as good.

The policy needs the env: the episode loop calls :meth:`OraclePolicy.bind` for every policy whose
``privileged`` attribute is true; :func:`run_privileged_episode` does that around
:func:`~.metrics.run_episode`.
"""

from __future__ import annotations

import math

import numpy as np

from ..world.sim import wrap_angle
from .decision_model import DecisionModel
from .env import ExplorationEnv
from .metrics import EpisodeResult, run_episode
from .policies import GlobalPolicy, GreedyInfoPolicy, register_policy

#: Registry name of the oracle.
ORACLE_NAME = "oracle"
#: Rollout costs of the lookahead (see the module docstring).
SCORES = ("steps", "shortfall", "auc")


class OraclePolicy(GlobalPolicy):
    """Picks the valid frontier whose lookahead on the ground truth reaches ``target`` soonest.

    Args:
        target: Coverage the lookahead races to, in (0, 1]; once the live coverage is past it,
            the env's ``coverage_goal``.
        horizon_steps: Local steps a rollout may run past the decision (None: to the episode's
            step budget).
        max_candidates: Score only this many valid frontiers, Greedy-Info's choice and the nearest
            others (None: all valid frontiers).
        refresh_every: The decision model's traversable-map period, local steps (None: the
            model's default, the local policy's ``replan_every``).
        score: The rollout cost, one of :data:`SCORES` (see the module docstring).
        samples: Rollouts per candidate, from headings jittered by multiples of
            ``jitter_rad``.
        jitter_rad: The heading jitter between two samples, radians.
        margin: A candidate must be this fraction cheaper than Greedy-Info's choice to replace
            it, in [0, 1).
        seed: Unused (the oracle is deterministic); accepted for the registry's signature.

    Attributes:
        privileged: True: it reads the ground truth (the episode loop binds the env).
        label: ``"Oracle (privileged)"``, for tables and plots.
        env: The bound env (None before :meth:`bind`).
        last_scores: After each decision, ``{row: mean cost}`` of the candidates scored
            (``inf``: dropped by the bound).
        lookahead_decisions: Model decisions run by each selection.
    """

    name = ORACLE_NAME
    label = "Oracle (privileged)"
    privileged = True

    def __init__(
        self,
        target: float = 0.95,
        horizon_steps: int | None = 150,
        max_candidates: int | None = 3,
        refresh_every: int | None = None,
        score: str = "shortfall",
        samples: int = 1,
        jitter_rad: float = 0.02,
        margin: float = 0.05,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        if score not in SCORES:
            raise ValueError(
                f"OraclePolicy.score must be one of {', '.join(SCORES)}, got {score!r}"
            )
        self.score = score
        real = isinstance(target, int | float | np.integer | np.floating) and not isinstance(
            target, bool
        )
        if not (real and 0.0 < float(target) <= 1.0):
            raise ValueError(f"OraclePolicy.target must be a coverage in (0, 1], got {target!r}")
        for name, value in (
            ("horizon_steps", horizon_steps),
            ("max_candidates", max_candidates),
            ("refresh_every", refresh_every),
            ("samples", samples),
        ):
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1
            ):
                raise ValueError(
                    f"OraclePolicy.{name} must be an integer >= 1 or None, got {value!r}"
                )
        if not (isinstance(jitter_rad, int | float) and math.isfinite(jitter_rad)):
            raise ValueError(f"OraclePolicy.jitter_rad must be a finite angle, got {jitter_rad!r}")
        if not (isinstance(margin, int | float) and 0.0 <= margin < 1.0):
            raise ValueError(f"OraclePolicy.margin must be in [0, 1), got {margin!r}")
        self.samples, self.jitter_rad = int(samples), float(jitter_rad)
        self.margin = float(margin)
        self.target = float(target)
        self.horizon_steps = horizon_steps
        self.max_candidates = max_candidates
        self.refresh_every = refresh_every
        self.env: ExplorationEnv | None = None
        self.last_scores: dict[int, float] = {}
        self.lookahead_decisions: list[int] = []
        self._greedy = GreedyInfoPolicy()

    def bind(self, env: ExplorationEnv) -> None:
        """Give the oracle the env whose observations it will be asked about (its ground truth
        and state; the oracle never changes it)."""
        if not isinstance(env, ExplorationEnv):
            raise ValueError(f"OraclePolicy.bind needs an ExplorationEnv, got {type(env).__name__}")
        self.env = env

    def reset(self) -> None:
        """Forget the last scores (the bound env is kept)."""
        self.last_scores = {}

    def select(self, obs: dict, info: dict) -> int:
        env = self.env
        if env is None:
            raise ValueError(
                "OraclePolicy is privileged: call bind(env) before select (run_episode does it "
                "for policies with privileged = True)"
            )
        mask = np.asarray(obs["action_mask"]).astype(bool)
        if not mask.any():
            raise ValueError("no valid frontier in obs['action_mask']: the episode is over")
        if not np.array_equal(mask, env.action_masks()):
            raise ValueError(
                "OraclePolicy: obs['action_mask'] is not the bound env's current mask; bind the "
                "env the observations come from"
            )
        rows = self._candidates(mask, info)
        self.last_scores = {}
        if len(rows) == 1:
            self.lookahead_decisions.append(0)
            return int(rows[0])
        model = DecisionModel.from_env(env, refresh_every=self.refresh_every)
        cfg = env.config
        target = self.target if model.coverage() < self.target else cfg.coverage_goal
        limit = model.max_steps
        if self.horizon_steps is not None:
            limit = min(limit, model.steps + self.horizon_steps)
        starts = [model] + [_turned(model, self.jitter_rad * k) for k in _jitters(self.samples)]
        best = math.inf  # the lowest total cost over the samples so far
        decisions = 0
        for row in rows:
            total, pruned = 0.0, False
            for base in starts:
                cost, n = self._cost(base.copy(), int(row), target, limit, best - total)
                decisions += n
                total += cost
                if total >= best:  # cannot win any more: stop (branch and bound)
                    pruned = True
                    break
            self.last_scores[int(row)] = math.inf if pruned else total / len(starts)
            if not pruned:
                best = total
        self.lookahead_decisions.append(decisions)
        # Lowest mean cost; ties (and a state where every candidate was pruned after the
        # first): Greedy-Info's order.
        order = {int(r): k for k, r in enumerate(rows)}
        scores = self.last_scores
        best_row = min(scores, key=lambda r: (scores[r], order[r]))
        greedy = int(rows[0])  # Greedy-Info's own choice, always scored in full
        if scores[best_row] > (1.0 - self.margin) * scores[greedy]:
            return greedy  # not clearly better than the base policy: keep its choice
        return best_row

    def _cost(
        self, model: DecisionModel, row: int, target: float, limit: int, bound: float
    ) -> tuple[float, int]:
        """One rollout: drive to ``row``, then Greedy-Info, until ``target`` coverage, the
        episode's end or local step ``limit``; stopped once its cost exceeds ``bound``.

        Returns:
            ``(cost, decisions run)``: ``"shortfall"``, ``sum_t max(target - c_t, 0)`` over the
            local steps until the target (a rollout that ends short of it adds its last
            shortfall for every step left to ``limit``); ``"steps"``, the local steps to
            ``target`` (short of it: the horizon ``limit - now`` times ``1 + shortfall``);
            ``"auc"``, ``sum_t (1 - c_t)`` over the local steps up to ``limit`` (carried
            forward after the episode's end). A rollout stopped by ``bound`` returns its cost
            so far (more than ``bound``).
        """
        start = model.steps
        horizon = max(limit - start, 1)
        obs, _, terminated, truncated, info = model.step(row)
        decisions = 1
        missing = 0.0
        while True:
            curve = info["local_curve"]
            cov = curve["coverage"]
            end = terminated or truncated or model.steps >= limit
            if self.score == "steps":
                hit = np.flatnonzero(cov >= target)
                if hit.size:
                    return float(curve["step"][hit[0]] - start), decisions
                if end:
                    return horizon * (1.0 + max(target - float(info["coverage"]), 0.0)), decisions
                if model.steps - start > bound:
                    return float(model.steps - start), decisions
            elif self.score == "shortfall":
                short = np.maximum(target - cov, 0.0)
                hit = np.flatnonzero(short == 0.0)
                missing += float(np.sum(short[: hit[0]] if hit.size else short))
                if hit.size or end or missing > bound:
                    left = 0 if hit.size else max(limit - model.steps, 0)
                    return missing + left * max(target - float(info["coverage"]), 0.0), decisions
            else:
                keep = max(len(cov) - max(model.steps - limit, 0), 0)
                missing += float(np.sum(1.0 - cov[:keep]))
                if end or missing > bound:
                    left = max(limit - model.steps, 0)
                    return missing + left * (1.0 - float(info["coverage"])), decisions
            obs, _, terminated, truncated, info = model.step(self._greedy.select(obs, info))
            decisions += 1

    def _candidates(self, mask: np.ndarray, info: dict) -> np.ndarray:
        """The valid rows to score, in Greedy-Info's order of preference (largest entropy,
        then nearest, then lowest row). With ``max_candidates``: Greedy-Info's own choice and
        the ``max_candidates - 1`` nearest other valid frontiers (so the base policy's choice is
        always among them, and so is Greedy-Dist's)."""
        rows = np.flatnonzero(mask)
        d = np.asarray(info["frontier_distance_m"], float)
        i = np.asarray(info["frontier_info"], float)
        rows = rows[np.lexsort((rows, d[rows], -i[rows]))]
        if self.max_candidates is not None and len(rows) > self.max_candidates:
            others = rows[1:]
            nearest = others[np.lexsort((others, d[others]))[: self.max_candidates - 1]]
            keep = np.isin(rows, nearest)
            keep[0] = True
            rows = rows[keep]
        return rows


def _jitters(samples: int) -> list[int]:
    """Multiples of the jitter for samples 2 .. ``samples``: +1, -1, +2, -2, ..."""
    return [(k + 1) // 2 * (1 if k % 2 else -1) for k in range(1, samples)]


def _turned(model: DecisionModel, dtheta: float) -> DecisionModel:
    """A copy of ``model`` with the robot's heading turned by ``dtheta`` radians."""
    other = model.copy()
    x, y, th = other.world.pose
    other.world.pose = (x, y, float(wrap_angle(th + dtheta)))
    return other


def make_oracle_policy(seed: int | None = None, **kwargs) -> OraclePolicy:
    """Registry factory of :class:`OraclePolicy` (``make_policy("oracle")``)."""
    return OraclePolicy(seed=seed, **kwargs)


def register_oracle() -> None:
    """Add the oracle to the policy registry under ``"oracle"`` (idempotent)."""
    register_policy(ORACLE_NAME, make_oracle_policy)


def run_privileged_episode(
    env: ExplorationEnv, policy: GlobalPolicy, seed: int | None = None, **kwargs
) -> EpisodeResult:
    """:func:`~.metrics.run_episode`, with a privileged policy bound to ``env`` first (for an
    episode loop that does not bind privileged policies itself). ``kwargs`` go to
    ``run_episode``."""
    if getattr(policy, "privileged", False):
        policy.bind(env)
    return run_episode(env, policy, seed=seed, **kwargs)


__all__ = [
    "ORACLE_NAME",
    "OraclePolicy",
    "make_oracle_policy",
    "register_oracle",
    "run_privileged_episode",
]
