"""Running an episode and measuring it: coverage curve, path length, steps to 90 / 95 / 99 %,
coverage at fractions of the step budget, the area under the coverage curve, decisions, and the
planning time per global decision.

A *step* is a local step (one ``(v, w)`` command, one scan), the unit of the coverage curves of
Active Neural SLAM and of the CSO paper's real-world runs. The curve has one row per local step,
row 0 being the state after the first scan. The planning time of a decision is the env's state time
(frontiers, entropy, FMM from the robot, valid-range mask, graph) plus the policy's selection
time; the critic's map channels are not part of it (no policy at inference needs them but CSO's
critic, which is used in training only).

Budget-relative measures (the CSO paper's Fig. 4 compares early and late exploration): with ``B``
the episode's local-step budget and ``c(s)`` the coverage after local step ``s``, carried forward
after the episode ended (a finished episode keeps its final coverage),

* ``coverage_at_25`` ... ``coverage_at_100``: ``c(floor(f B))`` for ``f`` in
  :data:`BUDGET_FRACTIONS` (0.25, 0.5, 0.75, 1.0);
* ``coverage_auc``: ``(1 / B) * integral_0^B c(s) ds`` by the trapezoid rule over the local steps,
  in [0, 1] (1 only for a map fully known from the first scan on);
* ``decisions_to_90``: the global decisions taken before the coverage first reached 90 %
  (the decision whose drive crossed 90 % counts; 0 if the first scan already did).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from .config import DEFAULT_SENSOR
from .env import ExplorationEnv
from .policies import GlobalPolicy

#: Fractions of the step budget at which the coverage is reported (``coverage_at_25`` ...).
BUDGET_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
#: Coverage thresholds of the ``steps_to_*`` and ``path_to_*_m`` fields.
COVERAGE_THRESHOLDS = (0.90, 0.95, 0.99)


class Termination(StrEnum):
    """Why an episode ended (:attr:`EpisodeResult.termination`, the ``termination`` column of
    the evaluation tables; a ``str`` Enum, so ``Termination.COVERAGE == "coverage"``).

    Attributes:
        COVERAGE: The coverage reached the env's ``coverage_goal``.
        NO_FRONTIER: No valid frontier was left to go to.
        STEP_BUDGET: The local-step budget was used up first.
    """

    COVERAGE = "coverage"
    NO_FRONTIER = "no frontier"
    STEP_BUDGET = "step budget"


@dataclass
class EpisodeResult:
    """One episode's measurements.

    Attributes:
        policy: Policy name.
        map_name: Floor plan name.
        step: ``(T,)`` local step index (0 = after the first scan).
        explored_m2: ``(T,)`` known area, m^2.
        coverage: ``(T,)`` explored and explorable over explorable.
        path_m: ``(T,)`` path length driven so far, metres.
        decision_ms: Planning time of each global decision, ms (state + selection).
        state_ms: The env's state part of each decision, ms.
        select_ms: The policy's selection part of each decision, ms.
        reward: Sum of the rewards.
        termination: Why it ended: a :class:`Termination` (``"coverage"``, ``"no frontier"``,
            ``"step budget"``).
        frames: Snapshots for the animation (see :meth:`ExplorationEnv.snapshot`), if recorded.
        max_steps: The episode's local-step budget ``B`` (None: unknown; the budget-relative
            measures then use the last step).
        decision_step: ``(D,)`` the local step at which each global decision was taken (None:
            unknown; ``decisions_to`` is then None).
        sensor: The regime (``"lidar"`` or ``"depth"``).
        start: The start pose ``(x, y, theta)``, metres and radians (None: unknown).
    """

    policy: str
    map_name: str
    step: np.ndarray
    explored_m2: np.ndarray
    coverage: np.ndarray
    path_m: np.ndarray
    decision_ms: np.ndarray
    state_ms: np.ndarray
    select_ms: np.ndarray
    reward: float
    termination: Termination
    frames: list[dict] = field(default_factory=list)
    max_steps: int | None = None
    decision_step: np.ndarray | None = None
    sensor: str = DEFAULT_SENSOR
    start: tuple[float, float, float] | None = None

    @property
    def steps(self) -> int:
        return int(self.step[-1])

    @property
    def final_coverage(self) -> float:
        return float(self.coverage[-1])

    def steps_to(self, coverage: float) -> int | None:
        """First local step at which the coverage reaches ``coverage``; None if never."""
        hit = np.flatnonzero(self.coverage >= coverage)
        return int(self.step[hit[0]]) if hit.size else None

    def path_to(self, coverage: float) -> float | None:
        """Path length driven when the coverage first reaches ``coverage``, m; None if never."""
        hit = np.flatnonzero(self.coverage >= coverage)
        return float(self.path_m[hit[0]]) if hit.size else None

    @property
    def budget(self) -> int:
        """The step budget ``B`` of the budget-relative measures: ``max_steps``, or the last
        step when it is unknown (at least 1)."""
        return max(int(self.max_steps if self.max_steps is not None else self.steps), 1)

    def coverage_at_step(self, step: int) -> float:
        """Coverage after local step ``step`` (>= 0), carried forward after the episode's end."""
        if step < 0:
            raise ValueError(f"coverage_at_step: step must be >= 0, got {step}")
        k = int(np.searchsorted(self.step, step, side="right")) - 1
        return float(self.coverage[max(k, 0)])

    def coverage_at(self, fraction: float) -> float:
        """Coverage at ``floor(fraction * budget)`` local steps, ``fraction`` in [0, 1]."""
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"coverage_at: fraction must be in [0, 1], got {fraction}")
        return self.coverage_at_step(int(math.floor(fraction * self.budget + 1e-9)))

    def coverage_auc(self) -> float:
        """Area under the coverage curve over the budget, over the budget: in [0, 1].

        The curve is carried forward from the last step to the budget (a finished episode keeps
        its final coverage) and cut at the budget; trapezoids between local steps.
        """
        b = self.budget
        s = np.asarray(self.step, dtype=float)
        c = np.asarray(self.coverage, dtype=float)
        keep = s <= b
        s, c = s[keep], c[keep]
        if s[-1] < b:
            s, c = np.r_[s, b], np.r_[c, c[-1]]
        area = float(np.sum(0.5 * (c[1:] + c[:-1]) * np.diff(s)))
        return area / b

    def decisions_to(self, coverage: float) -> int | None:
        """Global decisions taken before the coverage first reached ``coverage`` (the one whose
        drive reached it included); None if never reached or ``decision_step`` is unknown."""
        hit = self.steps_to(coverage)
        if hit is None or self.decision_step is None:
            return None
        return int(np.count_nonzero(np.asarray(self.decision_step) < hit))

    def summary(self) -> dict:
        """The ``summary.json`` fields (times in ms, lengths in m, None where not reached)."""
        ms = self.decision_ms

        def rnd(v, nd=3):
            return None if v is None else round(float(v), nd)

        start = None if self.start is None else [round(float(v), 4) for v in self.start]
        return {
            "policy": self.policy,
            "map": self.map_name,
            "steps": self.steps,
            "final_coverage": rnd(self.final_coverage, 4),
            "steps_to_90": self.steps_to(0.90),
            "path_to_90_m": rnd(self.path_to(0.90)),
            "steps_to_95": self.steps_to(0.95),
            "path_to_95_m": rnd(self.path_to(0.95)),
            "path_m": rnd(self.path_m[-1]),
            "explored_m2": rnd(self.explored_m2[-1]),
            "decisions": int(ms.size),
            "mean_planning_ms": rnd(ms.mean() if ms.size else 0.0),
            "p95_planning_ms": rnd(np.percentile(ms, 95) if ms.size else 0.0),
            "mean_state_ms": rnd(self.state_ms.mean() if ms.size else 0.0),
            "mean_select_ms": rnd(self.select_ms.mean() if ms.size else 0.0),
            "reward": rnd(self.reward, 4),
            "termination": self.termination,
            "steps_to_99": self.steps_to(0.99),
            "path_to_99_m": rnd(self.path_to(0.99)),
            **{
                f"coverage_at_{round(f * 100)}": rnd(self.coverage_at(f), 4)
                for f in BUDGET_FRACTIONS
            },
            "coverage_auc": rnd(self.coverage_auc(), 4),
            "decisions_to_90": self.decisions_to(0.90),
            "max_steps": self.max_steps,
            "sensor": self.sensor,
            "start": start,
        }


def run_episode(
    env: ExplorationEnv,
    policy: GlobalPolicy,
    seed: int | None = None,
    record_frames: bool = False,
    on_step: Callable[[dict], None] | None = None,
    start: tuple[float, float, float] | None = None,
) -> EpisodeResult:
    """Run one episode of ``policy`` in ``env`` to its end.

    Args:
        env: The exploration env (its config sets the step budget).
        policy: A global policy; its :meth:`~GlobalPolicy.reset` is called first.
        seed: Passed to ``env.reset``.
        record_frames: Keep one :meth:`ExplorationEnv.snapshot` per global step.
        on_step: Called with the info dict after every global step (progress bars).
        start: Start pose ``(x, y, theta)`` (``env.reset``'s ``options["start"]``; see
            :func:`~.env.start_pose`); None: the env's own start.
    """
    if start is None:
        obs, info = env.reset(seed=seed)
    else:
        obs, info = env.reset(seed=seed, options={"start": start})
    policy.reset()
    if getattr(policy, "privileged", False):  # the oracle reads the env's ground truth
        policy.bind(env)
    step, explored, cov, path = [0], [info["explored_m2"]], [info["coverage"]], [0.0]
    if "local_curve" in info:  # a look-around at the start (depth regime): row 0 and its steps
        curve = info["local_curve"]
        step, explored = curve["step"].tolist(), curve["explored_m2"].tolist()
        cov, path = curve["coverage"].tolist(), curve["path_m"].tolist()
    state_ms, select_ms, total = [], [], 0.0
    decision_step: list[int] = []
    frames = [env.snapshot()] if record_frames else []
    terminated = truncated = not bool(np.asarray(obs["action_mask"]).any())
    while not (terminated or truncated):
        action, ms = policy.act(obs, info)
        decision_step.append(int(info["steps"]))
        state_ms.append(info["planning_ms"])
        select_ms.append(ms)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        curve = info["local_curve"]
        step.extend(curve["step"].tolist())
        explored.extend(curve["explored_m2"].tolist())
        cov.extend(curve["coverage"].tolist())
        path.extend(curve["path_m"].tolist())
        if record_frames:
            frames.append(env.snapshot())
        if on_step is not None:
            on_step(info)
    if info["coverage"] >= env.config.coverage_goal:
        reason = Termination.COVERAGE
    elif not np.asarray(obs["action_mask"]).any():
        reason = Termination.NO_FRONTIER
    else:
        reason = Termination.STEP_BUDGET
    s, m = np.asarray(state_ms, float), np.asarray(select_ms, float)
    return EpisodeResult(
        policy.name,
        env.plan.name,
        np.asarray(step),
        np.asarray(explored),
        np.asarray(cov),
        np.asarray(path),
        s + m,
        s,
        m,
        total,
        reason,
        frames,
        max_steps=int(env.max_steps),
        decision_step=np.asarray(decision_step, dtype=np.int64),
        sensor=env.config.sensor,
        start=env.start,
    )
