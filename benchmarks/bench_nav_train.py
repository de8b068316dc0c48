"""End-to-end training throughput of the navigation study: PPO env steps per second with 1, 8
and 16 envs, stepped in the training process (``DummyVecEnv``) or in worker processes
(``--env-workers 2``: :class:`~cso_tutorial.navigation.vec.GroupedSubprocVecEnv`).

Each measurement is a real :func:`~cso_tutorial.navigation.study.train_run` (the study's own
code path: the vectorised envs, the callbacks, the final checkpoint) of ``--timesteps`` steps
from the same seed, with torch on one thread as ``train_run`` sets it. The rate is the steps
trained over the training wall time (``train_wall_s``; the evaluation afterwards, one episode,
is excluded), so it counts both the env steps and the PPO updates. The process-wide pool of
hospital layouts is generated before the first run (else only the first would pay for it); each
env's own pymunk worlds are built during its run, a start-up cost that grows with the envs and
that a long run amortises. SB3 finishes the rollout it has begun, so a run trains at least
``n_envs * n_steps`` steps (32768 for 16 envs and PPO's 2048 steps per env): the rate uses the
steps actually trained.

``--batched-env both`` also measures each setting with the physics and lidar of all envs of a
process computed in one numpy pass (:class:`~cso_tutorial.navigation.vec.BatchedNavVecEnv`).
``--guide both`` measures each setting without and with the map guide (``guide="map"``: the
lidar marking, Fast Marching replans and the waypoint of :mod:`~cso_tutorial.navigation.guide`);
``--guide all`` adds its route-replanning form (``guide="map_route"``).

A fresh policy is a poor stand-in for a study run's: its episodes are short (it collides), so
resets and first plans dominate, and it does not drive the routes a trained one does.
``--resume-from RUN_DIR`` measures instead a finished study run's own configuration continued
for ``--timesteps`` more steps from its final checkpoint (a copy of the run folder in a
temporary one; validation and checkpoints off): the training as the study's runs spend most of
it, with a warm policy. With ``--guide`` other than ``none`` each listed guide replaces the
run's in turn (the policy then acts on another guide's waypoints, for the cost only).

Prints one row per (env workers, batched or not, env count) and the speed-up over the first.
``--layouts procedural`` with ``--episodes-per-layout``, ``--shaping-weight`` and
``--curriculum success`` measure the study's configuration of issue-level runs (a new layout
every few episodes, the geodesic potential per episode, short early episodes). Run it on an
otherwise idle machine:

    python benchmarks/bench_nav_train.py [--timesteps 20000] [--n-envs 1 8 16]
        [--env-workers 1 2] [--env complex] [--config ppo_default] [--n-steps N]
        [--batched-env off|on|both] [--guide none|map|map_route|both|all]
        [--layouts procedural --episodes-per-layout 16 --shaping-weight 1 --curriculum success]
    python benchmarks/bench_nav_train.py --resume-from RUN_DIR [--timesteps 98304]
        [--guide none|map|map_route|both|all]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from dataclasses import fields
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from cso_tutorial.navigation.envs import ShortRangeNavEnv, hospital_layout  # noqa: E402
from cso_tutorial.navigation.study import ALGO_CONFIGS, ENVS, RunSpec, train_run  # noqa: E402


def rate(
    env: str, config: str, n_envs: int, timesteps: int, n_steps: int | None, **options
) -> tuple:
    """``(steps trained, training wall seconds, total wall seconds)`` of one short run;
    ``options`` are further :class:`RunSpec` fields."""
    extra = {} if n_steps is None else {"n_steps": n_steps}
    spec = RunSpec(
        env=env,
        config=config,
        timesteps=timesteps,
        n_envs=n_envs,
        eval_episodes=1,
        log_every=max(timesteps, 1),
        checkpoint_every=10**9,
        extra=extra,
        **options,
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        report = train_run(spec, tmp, log=lambda *_: None)
        total = time.perf_counter() - t0
    return report["timesteps"], report["train_wall_s"], total


def resumed_rate(run_dir: Path, timesteps: int, guide: str | None = None) -> tuple:
    """``(steps trained, training wall seconds, guide)`` of the finished run ``run_dir``
    continued for ``timesteps`` more steps from its final checkpoint, in a temporary copy."""
    spec_d = json.loads((run_dir / "spec.json").read_text())
    state = json.loads((run_dir / "state.json").read_text())
    spec_d |= {
        "timesteps": state["timesteps"] + timesteps,
        "eval_episodes": 1,
        "log_every": timesteps,
        "checkpoint_every": 10**9,
        "select_every": 0,
    }
    if guide is not None:
        spec_d["guide"] = guide
    spec = RunSpec(**{f.name: spec_d[f.name] for f in fields(RunSpec) if f.name in spec_d})
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copytree(run_dir, Path(tmp) / spec.name)
        train_run(spec, tmp, resume=True, log=lambda *_: None)
        after = json.loads((Path(tmp) / spec.name / "state.json").read_text())
    return after["timesteps"] - state["timesteps"], after["wall_s"] - state["wall_s"], spec.guide


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000, help="steps per run")
    parser.add_argument("--n-envs", type=int, nargs="+", default=[1, 8, 16])
    parser.add_argument("--env", choices=ENVS, default="complex")
    parser.add_argument(
        "--config",
        choices=[c for c in ALGO_CONFIGS if c.startswith("ppo")],
        default="ppo_default",
    )
    parser.add_argument(
        "--n-steps", type=int, default=None, help="PPO steps per env per rollout (default: config)"
    )
    parser.add_argument("--env-workers", type=int, nargs="+", default=[1])
    parser.add_argument("--layouts", choices=("fixed", "procedural"), default="fixed")
    parser.add_argument("--episodes-per-layout", type=int, default=1)
    parser.add_argument("--shaping-weight", type=float, default=0.0)
    parser.add_argument("--curriculum", choices=("steps", "success"), default=None)
    parser.add_argument("--batched-env", choices=("off", "on", "both"), default="off")
    parser.add_argument(
        "--guide", choices=("none", "map", "map_route", "both", "all"), default="none"
    )
    parser.add_argument(
        "--resume-from", type=Path, default=None, help="a finished study run's folder (see above)"
    )
    args = parser.parse_args()
    if args.resume_from is not None:
        if not (args.resume_from / "state.json").is_file():
            raise SystemExit(f"--resume-from: no finished run (state.json) in {args.resume_from}")
        listed = {"none": [None], "both": ["none", "map"], "all": ["none", "map", "map_route"]}
        print(
            f"{args.resume_from.name} continued for {args.timesteps} steps, torch on 1 thread; "
            f"load average {os.getloadavg()[0]:.2f} before"
        )
        for guide in listed.get(args.guide, [args.guide]):
            steps, wall, used = resumed_rate(args.resume_from, args.timesteps, guide)
            print(f"guide {used:9s}: {steps} steps in {wall:.1f} s = {steps / wall:.0f} steps/s")
        return
    batched = {"off": [False], "on": [True], "both": [False, True]}[args.batched_env]
    guides = {"both": ["none", "map"], "all": ["none", "map", "map_route"]}.get(
        args.guide, [args.guide]
    )
    options = {
        "layouts": args.layouts,
        "episodes_per_layout": args.episodes_per_layout,
        "shaping_weight": args.shaping_weight,
        "curriculum": args.curriculum or False,
    }
    if args.layouts == "fixed":
        for k in range(ShortRangeNavEnv.POOL_SIZE):  # the fixed pool, shared by every run
            hospital_layout(k)
    print(
        f"{args.config} on {args.env}, {args.timesteps} steps per run, torch on 1 thread, "
        f"options {options}; load average {os.getloadavg()[0]:.2f} before"
    )
    rates = []
    settings = [
        (workers, fast, guide, n)
        for workers in args.env_workers
        for fast in batched
        for guide in guides
        for n in args.n_envs
        if workers <= n
    ]
    for workers, fast, guide, n in settings:
        steps, wall, total = rate(
            args.env,
            args.config,
            n,
            args.timesteps,
            args.n_steps,
            env_workers=workers,
            batched_env=fast,
            guide=guide,
            **options,
        )
        rates.append(steps / wall)
        print(
            f"{workers} env worker(s), {'batched' if fast else 'per env':7s}, guide {guide:4s}, "
            f"{n:3d} envs: {steps:7d} steps in {wall:7.1f} s of training ({total:.1f} s with "
            f"setup and evaluation) = {rates[-1]:8.0f} steps/s, "
            f"x{rates[-1] / rates[0]:.2f} the first row's rate"
        )


if __name__ == "__main__":
    main()
