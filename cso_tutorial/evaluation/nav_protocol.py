"""The navigation study's protocol table: configurations over training seeds, on unseen layouts.

One protocol for every short-range navigation result (``study --report-only`` writes it as
``protocol.md`` and ``protocol.csv``; notebook 11 and the README read those files):

* **The checkpoint** of a run is the one chosen on validation episodes only (``eval.json``'s
  ``selection``: final or best checkpoint by deterministic validation success,
  :func:`~cso_tutorial.navigation.study.select_on_validation`); runs made before the selection
  existed count their final model.
* **The headline** is the deterministic policy's success on layouts no training episode used:
  the test split of procedural layouts (``layouts="procedural"``), or the held-out pool for
  fixed-pool runs. Test episodes are scored once, after training.
* **Seeds**: a configuration is a run name without its ``_s<seed>``; its row averages its
  training seeds, with a 95 % Student-t interval over them (none with one seed).
* **Against the gap follower**: on the same test episodes (the same seeds, so the same layouts,
  starts and goals), the per-episode success averaged over the training seeds minus the gap
  follower's, with a percentile-bootstrap 95 % interval over episodes
  (:func:`~cso_tutorial.evaluation.stats.bootstrap_interval`); "better" or "worse" only when the
  interval excludes zero. It needs the follower's per-episode file of ``nav-baseline``
  (``baseline_test_episodes.csv``) and runs on procedural layouts.
* **Against the guided gap follower**: the same paired difference to the gap follower acting in
  the env with the map guide (``guide="map"``, :mod:`~cso_tutorial.navigation.guide`; its file
  ``baseline_mapguide_test_episodes.csv``): the scripted reference for the runs that observe the
  guide's waypoint. A run with the route-replanning guide (``guide="map_route"``) is paired with
  the follower in that env instead (``baseline_mapguide-route_test_episodes.csv``): each guided
  run against the follower that sees the same waypoints.
* **Scripted rows**: with those files the table opens with the scripted controllers' own rows
  (``scripted: gap follower``, ``scripted: gap follower + map guide`` and
  ``scripted: gap follower + map guide (route replanning)``; no training, so no seeds, steps or
  interval over seeds).
* Success, collision, timeout and out-of-range rates are all shown; the path ratio is the path
  over (start distance - goal radius), over successful episodes.
* **Experience**: ``steps`` counts the RL steps; ``warm_start_steps`` the env steps of a
  behaviour-cloning warm start (the expert's demonstrations and the DAgger rounds, ``bc.json``),
  so the experience a row used is their sum.
* **Speed**: ``steps_per_s`` is the RL steps over the RL training wall time (``train_wall_s``:
  the env steps, the updates, the validations and the checkpoints; not the warm start before
  nor the test evaluation after), the mean over the seeds, on the machine that trained them.
"""

from __future__ import annotations

import csv
import math
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..navigation.envs import GOAL_RADIUS
from ..navigation.guide import GUIDES
from ..navigation.runfiles import CHECKPOINTS, RunFile
from ..navigation.study import ENVS, LAYOUTS
from .report import read_csv
from .stats import bootstrap_interval, verdict

#: Columns of :func:`protocol_rows` (``protocol.csv``).
PROTOCOL_COLUMNS = (
    "configuration",
    "env",
    "seeds",
    "steps",
    "warm_start_steps",
    "train_wall_s",
    "steps_per_s",
    "layouts",
    "success",
    "success_low",
    "success_high",
    "success_stochastic",
    "collision",
    "timeout",
    "out_of_range",
    "path_ratio",
    "episodes",
    "vs_gap_follower",
    "vs_low",
    "vs_high",
    "verdict",
    "vs_guided_follower",
    "vs_guided_low",
    "vs_guided_high",
    "verdict_guided",
    "chosen",
)
#: Names of the scripted rows (:func:`scripted_rows`).
SCRIPTED = (
    "scripted: gap follower",
    "scripted: gap follower + map guide",
    "scripted: gap follower + map guide (route replanning)",
)
_SEED = re.compile(r"_s(\d+)$")


def configuration_of(run: str) -> str:
    """A run name without its ``_s<seed>`` suffix."""
    return _SEED.sub("", run)


def _truth(v) -> bool:
    return str(v).strip().lower() in ("true", "1", "1.0")


def t_interval(values, level: float = 0.95) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean and its Student-t interval (NaN ends for fewer than 2)."""
    from scipy import stats

    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        raise ValueError("t_interval needs at least one value")
    m = float(x.mean())
    if x.size < 2:
        return m, float("nan"), float("nan")
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return m, m - half, m + half


def _train_wall_s(rep: RunFile) -> float:
    """``train_wall_s``: >= 0, and > 0 for a run that trained (the speed column divides by it)."""
    wall = rep.number("train_wall_s", minimum=0.0)
    if wall == 0 and rep.integer("timesteps") > 0:
        raise rep.error("train_wall_s", "must be > 0 for a run of more than 0 steps")
    return wall


def run_record(run_dir: Path) -> dict:
    """One finished run: its spec, the chosen checkpoint and its test summaries and episodes.

    ``unseen``: the summary on unseen layouts (the test split for procedural runs, the held-out
    pool for fixed-pool runs); ``episodes``: that evaluation's per-episode rows when the run
    wrote them (procedural runs), else None.

    Raises:
        ValueError: ``eval.json``, ``spec.json`` or ``bc.json`` is not valid JSON or lacks a
            field the table reads, or holds one of the wrong kind (the message names the file
            and the field).
    """
    run_dir = Path(run_dir)
    rep = RunFile.read(run_dir / "eval.json")
    spec = RunFile.read(run_dir / "spec.json")
    env = spec.choice("env", ENVS)
    procedural = spec.choice("layouts", LAYOUTS, default="fixed") == "procedural"
    chosen = rep.section("selection", default={}).choice("chosen", CHECKPOINTS, "model.zip")
    prefix = "best_" if chosen == "best_model.zip" else ""
    unseen_key = (
        f"{prefix}eval" if procedural or env != "complex" else f"{prefix}eval_heldout_layouts"
    )
    episodes_file = run_dir / ("best_eval_episodes.csv" if prefix else "eval_episodes.csv")
    episodes = read_csv(episodes_file) if procedural and episodes_file.is_file() else None
    return {
        "run": run_dir.name,
        "spec": spec.data,
        "report": rep.data,
        "env": env,
        "guide": spec.choice("guide", GUIDES, default="none"),
        "timesteps": rep.integer("timesteps"),
        "train_wall_s": _train_wall_s(rep),
        "chosen": chosen,
        "layouts": "test split"
        if procedural
        else ("held-out pool" if env == "complex" else "room"),
        "unseen": rep.summary(unseen_key),
        "unseen_stochastic": rep.summary(f"{unseen_key}_stochastic", ("success_rate",), {}),
        "episodes": episodes,
        "warm_start_steps": _warm_start_steps(run_dir / "bc.json"),
    }


def _warm_start_steps(path: Path) -> int:
    """The env steps of a run's behaviour-cloning warm start (``bc.json``: ``env_steps``, or
    ``samples`` in a file of one round, where every sample is a step); 0 without the file."""
    if not path.is_file():
        return 0
    bc = RunFile.read(path)
    steps = bc.integer("env_steps", default=None)
    return bc.integer("samples") if steps is None else steps


def path_ratio_of(rows: list[dict]) -> float:
    """Mean path over (start distance - goal radius) over the successful episode rows."""
    r = [
        float(e["path_length"]) / max(float(e["start_distance"]) - GOAL_RADIUS, 1e-9)
        for e in rows
        if _truth(e["success"])
    ]
    return float(np.mean(r)) if r else float("nan")


def protocol_rows(
    folder: str | Path,
    baseline_episodes: list[dict] | None = None,
    guided_episodes: list[dict] | None = None,
    route_episodes: list[dict] | None = None,
) -> list[dict]:
    """One row per configuration of the study ``folder`` (:data:`PROTOCOL_COLUMNS`), after
    the scripted rows of the baselines given (:func:`scripted_rows`).

    Args:
        folder: A study folder (``<run>/eval.json`` and ``spec.json`` per finished run).
        baseline_episodes: The gap follower's per-episode rows on the test split
            (``nav-baseline``'s ``baseline_test_episodes.csv``), or None.
        guided_episodes: The same for the gap follower with the map guide
            (``baseline_mapguide_test_episodes.csv``), or None.
        route_episodes: The same with the route-replanning map guide
            (``baseline_mapguide-route_test_episodes.csv``), or None: the reference of the
            ``guide="map_route"`` runs' guided column.
    """
    groups: dict[str, list[dict]] = defaultdict(list)
    for path in sorted(Path(folder).glob("*/eval.json")):
        if not (path.parent / "spec.json").is_file():
            continue
        rec = run_record(path.parent)
        groups[configuration_of(rec["run"])].append(rec)
    base = _successes(baseline_episodes)
    guided = {"map": _successes(guided_episodes), "map_route": _successes(route_episodes)}
    out = scripted_rows(baseline_episodes, guided_episodes, route_episodes)
    for config, recs in sorted(groups.items()):
        succ = [r["unseen"]["success_rate"] for r in recs]
        mean, lo, hi = t_interval(succ)
        row = {
            "configuration": config,
            "env": recs[0]["env"],
            "seeds": len(recs),
            "steps": int(np.mean([r["timesteps"] for r in recs])),
            "warm_start_steps": int(np.mean([r["warm_start_steps"] for r in recs])),
            "train_wall_s": round(float(np.mean([r["train_wall_s"] for r in recs])), 1),
            "steps_per_s": round(
                float(np.mean([r["timesteps"] / r["train_wall_s"] for r in recs]))
            ),
            "layouts": recs[0]["layouts"],
            "success": round(mean, 4),
            "success_low": round(lo, 4),
            "success_high": round(hi, 4),
            "success_stochastic": round(
                float(np.mean([r["unseen_stochastic"].get("success_rate", np.nan) for r in recs])),
                4,
            ),
            "collision": round(float(np.mean([r["unseen"]["collision_rate"] for r in recs])), 4),
            "timeout": round(float(np.mean([r["unseen"]["timeout_rate"] for r in recs])), 4),
            "out_of_range": round(
                float(np.mean([r["unseen"]["out_of_range_rate"] for r in recs])), 4
            ),
            "path_ratio": float("nan"),
            "episodes": int(recs[0]["unseen"]["episodes"]),
            "vs_gap_follower": float("nan"),
            "vs_low": float("nan"),
            "vs_high": float("nan"),
            "verdict": "",
            **_EMPTY_GUIDED,
            "chosen": " ".join(sorted({r["chosen"] for r in recs})),
        }
        eps = [r["episodes"] for r in recs]
        if all(e is not None for e in eps):
            row["path_ratio"] = round(path_ratio_of([e for rows in eps for e in rows]), 4)
            row.update(_against(eps, base, _PLAIN_KEYS))
            guide = recs[0]["guide"]
            row.update(
                _against(eps, guided["map_route" if guide == "map_route" else "map"], _GUIDED_KEYS)
            )
        out.append(row)
    return out


#: The columns of the two paired comparisons (difference, interval ends, verdict).
_PLAIN_KEYS = ("vs_gap_follower", "vs_low", "vs_high", "verdict")
_GUIDED_KEYS = ("vs_guided_follower", "vs_guided_low", "vs_guided_high", "verdict_guided")
_EMPTY_GUIDED = dict(zip(_GUIDED_KEYS, (float("nan"),) * 3 + ("",), strict=True))


def _successes(episodes: list[dict] | None) -> dict[int, float] | None:
    """``{seed: 1.0 or 0.0}`` of a baseline's episode rows (None without rows)."""
    if not episodes:
        return None
    return {int(e["seed"]): float(_truth(e["success"])) for e in episodes}


def scripted_rows(
    baseline_episodes: list[dict] | None,
    guided_episodes: list[dict] | None,
    route_episodes: list[dict] | None = None,
) -> list[dict]:
    """The rows of the scripted gap follower and of the gap follower with the map guide and with
    the route-replanning map guide (each when its episodes are given), in
    :data:`PROTOCOL_COLUMNS`: the plain follower paired against the map-guided one, the guided
    ones against the plain one.

    ``seeds``, ``steps`` and ``warm_start_steps`` are 0 (nothing is trained), the interval over
    seeds is empty and the stochastic rate is the deterministic one (the controllers are).
    """
    named = [
        (SCRIPTED[0], baseline_episodes),
        (SCRIPTED[1], guided_episodes),
        (SCRIPTED[2], route_episodes),
    ]
    base, guided = _successes(baseline_episodes), _successes(guided_episodes)
    out = []
    for name, eps in named:
        if not eps:
            continue
        row = dict.fromkeys(PROTOCOL_COLUMNS, float("nan"))
        row |= {
            "configuration": name,
            "env": "complex",
            "seeds": 0,
            "steps": 0,
            "warm_start_steps": 0,
            "train_wall_s": 0.0,
            "steps_per_s": 0,
            "layouts": "test split",
            "success": _rate(eps, "success"),
            "success_stochastic": _rate(eps, "success"),
            "collision": _rate(eps, "collision"),
            "timeout": _rate(eps, "timeout"),
            "out_of_range": _rate(eps, "out_of_range"),
            "path_ratio": round(path_ratio_of(eps), 4),
            "episodes": len(eps),
            "verdict": "",
            "verdict_guided": "",
            "chosen": "",
        }
        if name == SCRIPTED[0]:
            row.update(_against([eps], guided, _GUIDED_KEYS))
        else:
            row.update(_against([eps], base, _PLAIN_KEYS))
        out.append(row)
    return out


def _rate(episodes: list[dict], key: str) -> float:
    """The share of episode rows whose boolean ``key`` is true (4 decimals)."""
    return round(sum(_truth(e[key]) for e in episodes) / len(episodes), 4)


def _against(eps: list[list[dict]], base: dict[int, float] | None, keys=_PLAIN_KEYS) -> dict:
    """Per test episode: success averaged over the seeds minus the baseline's; bootstrap.
    The result goes in ``keys`` (difference, interval ends, verdict); nothing without a
    baseline or shared episodes."""
    if base is None:
        return {}
    per_seed = [_successes(rows) for rows in eps]
    shared = sorted(set(base).intersection(*per_seed))
    if not shared:
        return {}
    diffs = [np.mean([s[k] for s in per_seed]) - base[k] for k in shared]
    m, lo, hi = bootstrap_interval(diffs)
    values = (round(m, 4), round(lo, 4), round(hi, 4), verdict(lo, hi, lower_is_better=False))
    return dict(zip(keys, values, strict=True))


def _f(x, digits: int = 2) -> str:
    return (
        "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"
    )


def protocol_table(rows: list[dict]) -> str:
    """The markdown form of :func:`protocol_rows`."""
    lines = [
        "| configuration | seeds | steps (RL + warm start) | RL steps/s | layouts "
        "| success (det.) [95 % CI over seeds] "
        "| success (stoch.) | collision | timeout | out of range | path ratio "
        "| vs gap follower [95 % CI] | verdict | vs gap follower + map guide [95 % CI] | verdict |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---|",
    ]
    for r in rows:
        ci = (
            ""
            if not math.isfinite(r["success_low"])
            else (f" [{_f(r['success_low'])}, {_f(r['success_high'])}]")
        )
        vs = _paired(r, _PLAIN_KEYS)
        vs_guided = _paired(r, _GUIDED_KEYS)
        warm = int(r.get("warm_start_steps", 0) or 0)
        steps = f"{r['steps']}" + (f" + {warm}" if warm else "")
        seeds = r["seeds"] if r["seeds"] else "-"
        rate = f"{int(r['steps_per_s']):,}" if r["seeds"] else "-"
        if not r["seeds"]:
            steps = "-"
        lines.append(
            f"| {r['configuration']} | {seeds} | {steps} | {rate} | {r['layouts']} "
            f"| {_f(r['success'])}{ci} | {_f(r['success_stochastic'])} | {_f(r['collision'])} "
            f"| {_f(r['timeout'])} | {_f(r['out_of_range'])} | {_f(r['path_ratio'])} | {vs} "
            f"| {r['verdict'] or '-'} | {vs_guided} | {r.get('verdict_guided') or '-'} |"
        )
    return "\n".join(lines) + "\n"


def _paired(r: dict, keys: tuple[str, ...]) -> str:
    """A paired difference and its interval as the table shows them (``-`` when missing)."""
    m, lo, hi = (r.get(k, float("nan")) for k in keys[:3])
    if not isinstance(m, float | int) or not math.isfinite(m):
        return "-"
    return f"{m:+.2f} [{lo:+.2f}, {hi:+.2f}]"


def _read_optional(path: str | Path | None) -> list[dict] | None:
    return read_csv(Path(path)) if path and Path(path).is_file() else None


def write_protocol(
    folder: str | Path,
    baseline_csv: str | Path | None = None,
    guided_csv: str | Path | None = None,
    route_csv: str | Path | None = None,
) -> list[Path]:
    """``protocol.csv`` and ``protocol.md`` in ``folder``; returns the files written.

    ``baseline_csv``, ``guided_csv`` and ``route_csv``: the gap follower's test episodes without
    the map guide, with it, and with its route-replanning form (``nav-baseline``); each is
    skipped when missing.
    """
    from ..files import atomic_open, atomic_write_text

    folder = Path(folder)
    rows = protocol_rows(
        folder, _read_optional(baseline_csv), _read_optional(guided_csv), _read_optional(route_csv)
    )
    with atomic_open(folder / "protocol.csv", newline="") as f:
        w = csv.DictWriter(f, fieldnames=PROTOCOL_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    atomic_write_text(folder / "protocol.md", protocol_table(rows))
    return [folder / "protocol.csv", folder / "protocol.md"]
