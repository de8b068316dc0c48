"""Planning time per decision on identical decision states: the CSO paper's Table 1, replayed.

The CSO paper's Table 1 gives each global policy's planning time per decision (s): Greedy 0.015,
ANS 0.004, UPEN (RRT) 0.878, ARiADNE 0.012, NeuralCoMapping 0.019, CSO 0.024. Timing each policy
in its own episodes would compare different states (a policy that explores further meets bigger
maps and more frontiers). Here one policy drives (:func:`record_states`: Greedy-Info by default)
and every decision's ``(obs, info)`` is kept, deep-copied, with the env's map channels built
(ANS reads ``obs["map"]``); :func:`time_policies` then runs every policy's
:meth:`~cso_tutorial.exploration.policies.GlobalPolicy.act` on exactly those states, in episode
order (``reset()`` before each episode, since ARiADNE keeps a trail and RRT a tree), ``repeats``
passes, and reports per policy the mean, median and 95th percentile over the states of each
state's median selection time.

What is timed is the policy's selection (``act``); the env's state part (traversable map,
frontiers, FMM from the robot, frontier distances and entropy, the valid-range mask, the map
channels) is shared by every policy and reported once, as :attr:`ReplayTimes.state_ms`, from the
recording episode. A policy whose checkpoint is missing is timed with freshly initialised
weights of its default architecture (the same compute) and marked ``untrained weights (same
compute)``; the oracle is skipped (it needs the live env and reads the ground truth).

:func:`ordering_agreement` says which pairs of the paper's rows keep their order in ours, and
:func:`planning_table` puts both side by side as markdown (``benchmarks/bench_planning_table.py``
prints it).
"""

from __future__ import annotations

import copy
import itertools
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exploration import ExplorationEnv, make_config, make_policy
from ..exploration.config import DEFAULT_SENSOR, check_sensor
from ..exploration.env import start_pose
from ..exploration.policies import GlobalPolicy, check_policy_name, policy_names
from .catalog import COMPARATORS
from .paper import PAPER_ROW, PAPER_TABLE1

#: Policies that cannot be replayed, and why.
SKIPPED: dict[str, str] = {
    "oracle": "skipped: privileged, it needs the live env (bound to the ground truth) to plan",
}
UNTRAINED = "untrained weights (same compute)"


@dataclass
class DecisionState:
    """One recorded decision: its episode, index in it, ``(obs, info)`` and the row taken."""

    episode: int
    index: int
    obs: dict
    info: dict
    action: int
    scene: str = ""


@dataclass
class PolicyTimes:
    """One policy's row: selection-time statistics over the states (ms), or why it has none."""

    name: str
    n_states: int = 0
    mean_ms: float = float("nan")
    median_ms: float = float("nan")
    p95_ms: float = float("nan")
    note: str = ""
    per_state_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    actions: list[int] = field(default_factory=list)

    @property
    def skipped(self) -> bool:
        return self.n_states == 0


@dataclass
class ReplayTimes:
    """:func:`time_policies`'s result: the rows, in the order asked, and the shared state part."""

    rows: list[PolicyTimes]
    state_ms: np.ndarray
    """the env's state part of each recorded decision (ms), shared by every policy"""
    repeats: int = 1

    def row(self, name: str) -> PolicyTimes:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(name)


# ----------------------------------------------------------------------------------------------
# Recording


def _plan(scene):
    """A floor plan from a :class:`~cso_tutorial.exploration.scenes.Scene` or a plan itself."""
    return scene.floorplan() if hasattr(scene, "floorplan") else scene


def record_states(
    scenes: Iterable,
    policy: str = "greedy-info",
    sensor: str = DEFAULT_SENSOR,
    max_decisions: int | None = None,
    max_steps: int | None = None,
    seed: int = 0,
) -> list[DecisionState]:
    """Every decision state of one episode per scene, ``policy`` driving.

    Args:
        scenes: split scenes (with ``floorplan()``) or floor plans.
        policy: the registered policy that drives (not privileged).
        sensor: the regime, ``"depth"`` (the comparison's) or ``"lidar"``.
        max_decisions: at most this many decisions per scene (None: to the episode's end).
        max_steps: local-step budget per episode (None: the env's default).
        seed: the episodes' reset seed and start pose (:func:`~.env.start_pose`; 0: the plan's
            start).

    Returns:
        The states in episode order, each ``(obs, info)`` deep-copied, with the map channels
        built, and the row the episode took from it.

    Raises:
        ValueError: unknown policy or regime, a privileged driver, or a bad ``max_decisions``.
    """
    check_policy_name(policy)
    check_sensor(sensor)
    if max_decisions is not None and (
        isinstance(max_decisions, bool) or not isinstance(max_decisions, int) or max_decisions < 1
    ):
        raise ValueError(f"max_decisions must be an integer >= 1 or None, got {max_decisions!r}")
    config = make_config(max_steps=max_steps, sensor=sensor, map_channels=True)
    driver = make_policy(policy, seed=seed)
    if getattr(driver, "privileged", False):
        raise ValueError(f"policy {policy!r} is privileged: it cannot drive the recording")
    states: list[DecisionState] = []
    for episode, scene in enumerate(scenes):
        plan = _plan(scene)
        env = ExplorationEnv(plan=plan, config=config)
        obs, info = env.reset(seed=seed, options={"start": start_pose(plan, seed, config)})
        driver.reset()
        done = not bool(np.asarray(obs["action_mask"]).any())
        index = 0
        while not done and (max_decisions is None or index < max_decisions):
            kept_obs, kept_info = copy.deepcopy(obs), copy.deepcopy(info)
            action, _ = driver.act(obs, info)
            states.append(DecisionState(episode, index, kept_obs, kept_info, action, plan.name))
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated or not bool(np.asarray(obs["action_mask"]).any())
            index += 1
    return states


# ----------------------------------------------------------------------------------------------
# Untrained fallbacks: a fresh network of the default architecture, saved where the policy loads


def _fresh_comparator(module_name: str) -> Callable[[Path], None]:
    def write(folder: Path) -> None:
        import importlib

        import torch

        from ..cso.comparators import save_comparator

        training = importlib.import_module(module_name).TRAINING
        torch.manual_seed(0)
        config = training.default_agent()
        save_comparator(folder, training.agent_cls(config), training.kind)

    return write


def _fresh_cso(folder: Path) -> None:
    import torch

    from ..cso.agents import CsoAgent
    from ..cso.checkpoint import save_checkpoint
    from ..cso.train_config import default_agent

    torch.manual_seed(0)
    save_checkpoint(folder, CsoAgent(default_agent()))


#: name -> writes a checkpoint of freshly initialised weights of the default architecture.
FRESH_CHECKPOINT: dict[str, Callable[[Path], None]] = {
    **{name: _fresh_comparator(module) for name, module in COMPARATORS.items()},
    "cso": _fresh_cso,
}


def build_policy(name: str, seed: int = 0, tmp: str | Path | None = None):
    """``(policy, note)``: ``make_policy(name)``, or, when its checkpoint is missing and
    :data:`FRESH_CHECKPOINT` knows the architecture, the policy on freshly initialised weights
    saved under ``tmp``, with the note :data:`UNTRAINED`."""
    try:
        return make_policy(name, seed=seed), ""
    except FileNotFoundError:
        if name not in FRESH_CHECKPOINT:
            raise
    folder = Path(tmp or tempfile.mkdtemp(prefix="planning-replay-")) / name
    FRESH_CHECKPOINT[name](folder)
    return make_policy(name, seed=seed, checkpoint=folder), UNTRAINED


# ----------------------------------------------------------------------------------------------
# Timing


def _episodes(states: Sequence[DecisionState]) -> list[list[int]]:
    """Indices of ``states`` grouped by episode, in order."""
    groups: list[list[int]] = []
    last = None
    for k, s in enumerate(states):
        if s.episode != last:
            groups.append([])
            last = s.episode
        groups[-1].append(k)
    return groups


def _replay(policy: GlobalPolicy, states: Sequence[DecisionState]) -> tuple[np.ndarray, list]:
    """One pass: ``act`` on every state (``reset()`` before each episode); ms and rows."""
    ms = np.zeros(len(states))
    actions = [0] * len(states)
    for group in _episodes(states):
        policy.reset()
        for k in group:
            # A copy per call, so that no policy can change the states the next one sees.
            obs, info = copy.deepcopy(states[k].obs), copy.deepcopy(states[k].info)
            actions[k], ms[k] = policy.act(obs, info)
    return ms, actions


def time_policies(
    states: Sequence[DecisionState],
    names: Sequence[str] | None = None,
    repeats: int = 3,
    seed: int = 0,
    warmup: bool = True,
) -> ReplayTimes:
    """Each policy's selection time on the same recorded states.

    Args:
        states: :func:`record_states`'s list.
        names: registered policy names (default every one).
        repeats: passes over the states; a state's time is its median over the passes.
        seed: the policies' seed.
        warmup: one untimed ``act`` on the first state before the passes (the first call of a
            network pays one-off costs).

    Returns:
        One :class:`PolicyTimes` per name, in order (a skipped one has ``n_states == 0`` and its
        reason in ``note``; an untrained one the note :data:`UNTRAINED`), and the shared state
        part of each decision.
    """
    if not states:
        raise ValueError("no states to replay: record_states returned none")
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    names = policy_names() if names is None else list(names)
    for name in names:
        check_policy_name(name)
    rows = []
    with tempfile.TemporaryDirectory(prefix="planning-replay-") as tmp:
        for name in names:
            if name in SKIPPED:
                rows.append(PolicyTimes(name, note=SKIPPED[name]))
                continue
            policy, note = build_policy(name, seed, tmp)
            if getattr(policy, "privileged", False):
                rows.append(PolicyTimes(name, note=SKIPPED["oracle"]))
                continue
            if warmup:  # the first call of a network pays one-off costs: not a decision's time
                policy.reset()
                policy.act(copy.deepcopy(states[0].obs), copy.deepcopy(states[0].info))
            passes = []
            for _ in range(repeats):
                ms, actions = _replay(policy, states)
                passes.append(ms)
            per_state = np.median(np.stack(passes), axis=0)
            rows.append(
                PolicyTimes(
                    name,
                    n_states=len(states),
                    mean_ms=float(per_state.mean()),
                    median_ms=float(np.median(per_state)),
                    p95_ms=float(np.percentile(per_state, 95)),
                    note=note,
                    per_state_ms=per_state,
                    actions=actions,
                )
            )
    state_ms = np.array([float(s.info.get("planning_ms", np.nan)) for s in states])
    return ReplayTimes(rows, state_ms, repeats)


# ----------------------------------------------------------------------------------------------
# The table


@dataclass(frozen=True)
class PairOrder:
    """One pair of rows: the paper's order, ours, and whether they agree."""

    a: str
    b: str
    paper: str
    """``"<"``, ``">"`` or ``"="`` (a against b)"""
    ours: str
    agree: bool


def _order(x: float, y: float) -> str:
    return "<" if x < y else ">" if x > y else "="


def ordering_agreement(paper: dict[str, float], ours: dict[str, float]) -> list[PairOrder]:
    """Which pairs of rows keep the paper's order in ours.

    Args:
        paper: row -> the paper's time, for every row of ``ours`` that has one (rows of ours
            mapped to the same paper row, e.g. both greedy policies, share its value).
        ours: row -> our time (NaN: no time, left out).

    Returns:
        Every pair of rows present in both with different paper values (a tie in the paper says
        nothing about order), in the order of ``ours``; ``agree`` when the order is the same.
    """
    rows = [r for r in ours if r in paper and np.isfinite(ours[r])]
    out = []
    for a, b in itertools.combinations(rows, 2):
        p = _order(paper[a], paper[b])
        if p == "=":
            continue
        o = _order(ours[a], ours[b])
        out.append(PairOrder(a, b, p, o, p == o))
    return out


def paper_pairs(times: ReplayTimes) -> list[PairOrder]:
    """:func:`ordering_agreement` of ``times``' rows that stand for a paper row (mean select
    ms, rounded to 3 decimals as :func:`times_rows` writes them, against the paper's
    seconds): :func:`pairs_from_rows` of :func:`times_rows`, so the pairs recomputed from a
    shipped ``times.csv`` are these."""
    return pairs_from_rows(times_rows(times))


def _state_mean_ms(times: ReplayTimes) -> float:
    """The shared state part's mean over the recorded decisions (NaN without any)."""
    return float(np.nanmean(times.state_ms)) if len(times.state_ms) else float("nan")


def _in_paper_order(times: ReplayTimes) -> list[PolicyTimes]:
    """The rows in the order of the paper's Table 1, then ours (stable within a paper row)."""
    order = list(PAPER_TABLE1)
    return sorted(
        times.rows,
        key=lambda r: order.index(PAPER_ROW[r.name]) if r.name in PAPER_ROW else len(order),
    )


#: Columns of :func:`times_rows` (the shipped ``times.csv``).
TIMES_COLUMNS = (
    "policy",
    "paper_row",
    "paper_s",
    "mean_ms",
    "median_ms",
    "p95_ms",
    "with_state_ms",
    "states",
    "note",
)


def times_rows(times: ReplayTimes) -> list[dict]:
    """One dict per policy (:data:`TIMES_COLUMNS`; ms rounded to 3 decimals, NaN as ""), in
    the order of the paper's rows, then ours: the CSV form of :func:`planning_table`."""
    state = _state_mean_ms(times)
    out = []
    for r in _in_paper_order(times):
        paper_row = PAPER_ROW.get(r.name, "")
        total = r.mean_ms + state if not r.skipped else float("nan")
        out.append(
            {
                "policy": r.name,
                "paper_row": paper_row,
                "paper_s": PAPER_TABLE1.get(paper_row, ""),
                "mean_ms": _fmt(r.mean_ms, 3),
                "median_ms": _fmt(r.median_ms, 3),
                "p95_ms": _fmt(r.p95_ms, 3),
                "with_state_ms": _fmt(total, 3),
                "states": r.n_states,
                "note": r.note,
            }
        )
    return out


def pairs_from_rows(rows: Sequence[dict]) -> list[PairOrder]:
    """:func:`ordering_agreement` recomputed from :func:`times_rows`' dicts (or the CSV read
    back: strings): every pair of paper rows by mean selection time."""
    order = list(PAPER_ROW)
    timed = sorted(
        (r for r in rows if r["policy"] in PAPER_ROW and str(r["mean_ms"]) != ""),
        key=lambda r: order.index(r["policy"]),
    )
    ours = {r["policy"]: float(r["mean_ms"]) for r in timed}
    paper = {name: PAPER_TABLE1[PAPER_ROW[name]] for name in ours}
    return ordering_agreement(paper, ours)


def _fmt(x: float, digits: int = 2) -> str:
    return "" if not np.isfinite(x) else f"{x:.{digits}f}"


def planning_table(times: ReplayTimes, sensor: str = DEFAULT_SENSOR, scenes: str = "") -> str:
    """The markdown table: the paper's figure beside ours, then the ordering agreement."""
    state = _state_mean_ms(times)
    n = max((r.n_states for r in times.rows), default=0)
    lines = [
        f"Planning time per decision on {n} identical decision states"
        f" ({sensor} regime{', ' + scenes if scenes else ''}; {times.repeats} passes, a state's "
        "time is its median).",
        "",
        "| paper row | paper (s) | policy | ours mean (ms) | median (ms) | p95 (ms) "
        "| + shared state (ms) | states | note |",
        "| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in _in_paper_order(times):
        paper_row = PAPER_ROW.get(r.name, "(ours only)")
        paper_s = f"{PAPER_TABLE1[paper_row]:.3f}" if paper_row in PAPER_TABLE1 else ""
        total = r.mean_ms + state if not r.skipped else float("nan")
        lines.append(
            f"| {paper_row} | {paper_s} | {r.name} | {_fmt(r.mean_ms)} | {_fmt(r.median_ms)} "
            f"| {_fmt(r.p95_ms)} | {_fmt(total)} | {r.n_states} | {r.note} |"
        )
    lines += [
        "",
        f"Shared state part (env: traversable map, frontiers, FMM, distances, entropy, mask, map "
        f"channels), from the recording episode: mean {_fmt(state)} ms per decision. "
        "'ours' is the policy's selection (`act`) alone.",
        "",
    ]
    pairs = paper_pairs(times)
    agree = sum(p.agree for p in pairs)
    lines += [
        f"Ordering agreement with the paper (mean selection time): {agree} of {len(pairs)} "
        "pairs keep the paper's order.",
        "",
        "| pair | paper | ours | agree |",
        "| --- | :---: | :---: | :---: |",
    ]
    for p in pairs:
        a, b = f"{p.a} ({PAPER_ROW[p.a]})", f"{p.b} ({PAPER_ROW[p.b]})"
        lines.append(f"| {a} vs {b} | {p.paper} | {p.ours} | {'yes' if p.agree else 'no'} |")
    return "\n".join(lines) + "\n"
