"""Envs stepped in a few worker processes, each stepping its share in sequence.

SB3's ``SubprocVecEnv`` gives every env its own process: with 8-16 envs on a 2-core machine that
is 8-16 processes taking turns and a pipe round trip per env and step. SB3's ``DummyVecEnv``
steps them all in the training process, one core. :class:`GroupedSubprocVecEnv` sits between:
``n_workers`` processes (one per core), each holding a ``DummyVecEnv`` of a contiguous slice of
the envs. A step sends each worker its slice of the actions and gathers the results, so the
envs of the two slices step at the same time and the pipe cost is paid once per worker, not per
env.

Because every worker runs SB3's own ``DummyVecEnv`` code (its auto-reset, ``terminal_observation``
and ``TimeLimit.truncated`` infos, seeds and options used once), the transitions are exactly those
of a ``DummyVecEnv`` over the same env functions: the study's results do not depend on
``n_workers`` (``tests/test_navigation_vec.py``). Only flat ``Box`` observations are supported
(the navigation envs' kind).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from ..world import batch
from .actions import denormalise_action
from .complex_env import ShortRangeNavEnv
from .guide import scan_cells

__all__ = ["BatchedNavVecEnv", "GroupedSubprocVecEnv", "split_evenly"]


class BatchedNavVecEnv(DummyVecEnv):
    """A ``DummyVecEnv`` of :class:`~cso_tutorial.navigation.complex_env.ShortRangeNavEnv` s
    (behind any gymnasium wrappers) whose physics and lidar are computed for all envs in one numpy
    pass.

    Before the envs step one by one (as in SB3's ``DummyVecEnv.step_wait``: wrappers, auto-reset,
    infos; the infos are not deep-copied, since each step's are new dicts),
    :func:`cso_tutorial.world.batch.drive` moves every robot and
    :func:`cso_tutorial.world.batch.scan` reads every lidar, and each env is handed its result
    (:meth:`~cso_tutorial.navigation.base.ShortRangeNavBase.prefetch`) instead of stepping pymunk
    and casting its own rays. Without contact the motion is pymunk's to rounding and the ranges are
    the env's own; on contact the robot stops at its last free substep pose instead of sliding
    (the episode ends there either way). ``benchmarks/bench_nav_train.py`` measures the speed.

    Raises:
        ValueError: An env that is not a ``ShortRangeNavEnv`` (the simplified env has no lidar).
    """

    def __init__(self, env_fns: list[Callable]) -> None:
        super().__init__(env_fns)
        self.navs = [env.unwrapped for env in self.envs]
        for nav in self.navs:
            if not isinstance(nav, ShortRangeNavEnv):
                raise ValueError(
                    f"BatchedNavVecEnv batches ShortRangeNavEnv only, got {type(nav).__name__}"
                )
        # the envs with a map guide (fixed at construction), for scan_cells
        self._guided = [k for k, nav in enumerate(self.navs) if nav.guide is not None]

    def step_wait(self):
        commands = np.array([denormalise_action(a) for a in self.actions])  # raises first
        worlds = [nav.world for nav in self.navs]
        results = batch.drive(worlds, commands[:, 0], commands[:, 1])
        ranges = batch.scan(worlds)
        for nav, result, row in zip(self.navs, results, ranges, strict=True):
            nav.prefetch(result, row)
        guided = self._guided
        if guided:  # the map guides' cells of these scans, in one pass too
            scan_cells(
                [self.navs[k].guide for k in guided],
                np.array([results[k].pose for k in guided]),
                ranges[guided],
            )
        # SB3's DummyVecEnv.step_wait, less its deep copy of the infos: every env returns a new
        # info dict each step, so a copy of the list holds the same values (the deep copy of 16
        # envs' infos took about a fifth of the unguided env's step time)
        for k, env in enumerate(self.envs):
            obs, self.buf_rews[k], terminated, truncated, info = env.step(self.actions[k])
            self.buf_dones[k] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[k]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[k] = env.reset()
            self.buf_infos[k] = info
            self._save_obs(k, obs)
        return (
            self._obs_from_buf(),
            np.copy(self.buf_rews),
            np.copy(self.buf_dones),
            list(self.buf_infos),
        )


def split_evenly(n: int, parts: int) -> list[range]:
    """``n`` indices cut into ``parts`` contiguous ranges whose sizes differ by at most one (the
    first ranges get the extra ones)."""
    if parts < 1 or n < parts:
        raise ValueError(f"need 1 <= parts <= n, got parts={parts}, n={n}")
    base, extra = divmod(n, parts)
    out, start = [], 0
    for k in range(parts):
        size = base + (k < extra)
        out.append(range(start, start + size))
        start += size
    return out


def _worker(remote, parent_remote, fns_wrapper, batched: bool = False) -> None:
    """One worker: a ``DummyVecEnv`` (or :class:`BatchedNavVecEnv`) of its env functions, driven
    by commands on ``remote``."""
    parent_remote.close()
    venv = (BatchedNavVecEnv if batched else DummyVecEnv)(fns_wrapper.var)
    try:
        while True:
            cmd, data = remote.recv()
            if cmd == "step":
                venv.step_async(data)
                remote.send(venv.step_wait())
            elif cmd == "reset":
                seeds, options = data
                venv._seeds, venv._options = list(seeds), list(options)
                obs = venv.reset()
                remote.send((obs, list(venv.reset_infos)))
            elif cmd == "env_method":
                name, args, kwargs, indices = data
                remote.send(venv.env_method(name, *args, indices=indices, **kwargs))
            elif cmd == "get_attr":
                remote.send(venv.get_attr(*data))
            elif cmd == "set_attr":
                remote.send(venv.set_attr(*data))
            elif cmd == "is_wrapped":
                remote.send(venv.env_is_wrapped(*data))
            elif cmd == "spaces":
                remote.send((venv.observation_space, venv.action_space))
            elif cmd == "call":  # a module-level function and its arguments (run_in_workers)
                fn, args = data
                remote.send(fn(*args))
            elif cmd == "close":
                venv.close()
                remote.close()
                break
            else:
                raise NotImplementedError(f"unknown command {cmd!r}")
    except (EOFError, KeyboardInterrupt):
        pass


class GroupedSubprocVecEnv(VecEnv):
    """``len(env_fns)`` envs in ``n_workers`` processes (see the module docstring).

    Args:
        env_fns: Functions that each build one env (as for ``DummyVecEnv``).
        n_workers: Worker processes, 1 to ``len(env_fns)``.
        start_method: ``multiprocessing`` start method (default ``"forkserver"`` where available,
            as SB3's ``SubprocVecEnv``, else ``"spawn"``).

    Raises:
        ValueError: ``n_workers`` outside ``[1, len(env_fns)]``; observations that are not a
            flat ``Box``.
    """

    def __init__(
        self,
        env_fns: Sequence[Callable],
        n_workers: int = 2,
        start_method: str | None = None,
        batched: bool = False,
    ) -> None:
        n = len(env_fns)
        if isinstance(n_workers, bool) or not isinstance(n_workers, int | np.integer):
            raise ValueError(f"n_workers must be an int in [1, {n}], got {n_workers!r}")
        if not 1 <= int(n_workers) <= n:
            raise ValueError(f"n_workers must be in [1, {n}] (the envs), got {n_workers}")
        if start_method is None:
            methods = mp.get_all_start_methods()
            start_method = "forkserver" if "forkserver" in methods else "spawn"
        ctx = mp.get_context(start_method)
        self.slices = split_evenly(n, int(n_workers))
        self.remotes, self.processes = [], []
        self.closed = False
        for sl in self.slices:
            remote, work_remote = ctx.Pipe()
            fns = CloudpickleWrapper([env_fns[i] for i in sl])
            args = (work_remote, remote, fns, bool(batched))
            proc = ctx.Process(target=_worker, args=args, daemon=True)
            proc.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(proc)
        self.remotes[0].send(("spaces", None))
        obs_space, act_space = self.remotes[0].recv()
        if not isinstance(obs_space, spaces.Box):
            self.close()
            raise ValueError(
                f"GroupedSubprocVecEnv supports Box observations only, got {obs_space}"
            )
        super().__init__(n, obs_space, act_space)
        self._actions: np.ndarray | None = None

    # --------------------------------------------------------------------- stepping
    def run_in_workers(self, fn: Callable, args: Sequence[tuple]) -> list:
        """``fn(*args[k])`` in worker ``k``, all workers at once; the results in worker order.

        ``fn`` must be picklable by reference (a module-level function); the workers' envs are
        untouched. The training uses it to spread validation episodes over the idle workers.

        Raises:
            ValueError: Not one argument tuple per worker.
        """
        if len(args) != len(self.remotes):
            raise ValueError(
                f"run_in_workers needs {len(self.remotes)} argument tuples, got {len(args)}"
            )
        for remote, a in zip(self.remotes, args, strict=True):
            remote.send(("call", (fn, tuple(a))))
        return [remote.recv() for remote in self.remotes]

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for remote, sl in zip(self.remotes, self.slices, strict=True):
            remote.send(("step", actions[sl.start : sl.stop]))

    def step_wait(self):
        results = [remote.recv() for remote in self.remotes]
        obs = np.concatenate([r[0] for r in results])
        rews = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos: list[dict[str, Any]] = [i for r in results for i in r[3]]
        return obs, rews, dones, infos

    def reset(self):
        for remote, sl in zip(self.remotes, self.slices, strict=True):
            seeds = [self._seeds[i] for i in sl]
            options = [self._options[i] for i in sl]
            remote.send(("reset", (seeds, options)))
        results = [remote.recv() for remote in self.remotes]
        self.reset_infos = [i for r in results for i in r[1]]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([r[0] for r in results])

    def close(self) -> None:
        if self.closed:
            return
        for remote in self.remotes:
            try:
                remote.send(("close", None))
            except (BrokenPipeError, EOFError):
                pass
        for proc in self.processes:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        self.closed = True

    # ------------------------------------------------------------- env access
    def _by_worker(self, indices) -> list[tuple[int, list[int]]]:
        """``(worker, local indices)`` for the global ``indices`` (all when None)."""
        wanted = self._get_indices(indices)
        out = []
        for w, sl in enumerate(self.slices):
            local = [i - sl.start for i in wanted if i in sl]
            if local:
                out.append((w, local))
        return out

    def _ask(self, cmd: str, make_data, indices) -> list[Any]:
        targets = self._by_worker(indices)
        for w, local in targets:
            self.remotes[w].send((cmd, make_data(local)))
        return [v for w, _ in targets for v in self.remotes[w].recv()]

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        return self._ask(
            "env_method", lambda loc: (method_name, method_args, method_kwargs, loc), indices
        )

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return self._ask("get_attr", lambda loc: (attr_name, loc), indices)

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        targets = self._by_worker(indices)
        for w, local in targets:
            self.remotes[w].send(("set_attr", (attr_name, value, local)))
        for w, _ in targets:
            self.remotes[w].recv()

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return self._ask("is_wrapped", lambda loc: (wrapper_class, loc), indices)

    def get_images(self):
        raise NotImplementedError("GroupedSubprocVecEnv does not render")
