"""Jobs in worker processes, results that never depend on how they ran: the course's one executor.

An :class:`Executor` runs a function over a list of jobs on one of two backends:

- ``"process"`` (the default): a :class:`~concurrent.futures.ProcessPoolExecutor` on this
  machine, its workers started by ``fork`` (fast, they inherit the parent's state) or ``spawn``
  (fresh interpreters); they are not daemons, so a job may start processes of its own (a
  study run's env workers);
- ``"ray"``: `Ray <https://docs.ray.io>`_ actors, for sweeps that outgrow one machine. With
  ``address=None`` the executor starts a small local Ray instance for the call and stops it
  after; with the address of a running cluster (``ray start --head`` on one machine,
  ``ray start --address HEAD:6379`` on the others, then ``"auto"`` or ``"HEAD:6379"`` here) the
  jobs run on its nodes, each of which needs this package installed. Ray is the optional extra
  ``pip install 'cso_tutorial[ray]'`` and is imported only when this backend runs.

Every job is computed by the same function, in a worker that ran the same ``initializer`` once
before its first job, so a result depends on neither the backend nor the number of workers.
:meth:`Executor.map` returns the results in the jobs' order; :meth:`Executor.imap_unordered`
yields each result as soon as it is finished, for a caller that records every one at once (an
interrupted run then resumes where it stopped). One worker, or one job, runs in this process,
whatever the backend, after the ``initializer`` ran here.

A job is a small picklable value (a dataclass or a tuple), ``fn`` and ``initializer`` are
module-level functions. Ray's workers import them by their module's name: from an installed
package (this one), or from the driver's script folder or working directory. Like
:mod:`cso_tutorial.files`, this module imports nothing else of the package: every layer may use
it (:func:`map_in_order` is the short form most of them need).
"""

from __future__ import annotations

import importlib.util
import logging
import multiprocessing as mp
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

#: The executor's backends.
BACKENDS = ("process", "ray")
#: How to install what the ``ray`` backend needs.
RAY_EXTRA = "pip install 'cso_tutorial[ray]'"
#: Object store of a local Ray instance: the jobs' results are small (Ray's minimum is 75 MiB).
RAY_OBJECT_STORE_BYTES = 128 * 2**20


def ray_installed() -> bool:
    """Whether the optional extra of the ``ray`` backend is installed (without importing it)."""
    return importlib.util.find_spec("ray") is not None


def check_backend(backend: str, option: str = "backend") -> str:
    """``backend`` if it names a backend that can run here; ``option`` names it in the error.

    Raises:
        ValueError: an unknown backend, or ``ray`` without its optional extra installed.
    """
    if backend not in BACKENDS:
        raise ValueError(f"{option} must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray" and not ray_installed():
        raise ValueError(f"{option} ray needs the optional extra: {RAY_EXTRA}")
    return backend


@dataclass(frozen=True)
class Executor:
    """Runs ``fn`` over jobs on a backend (see the module's docstring).

    Attributes:
        backend: ``"process"`` or ``"ray"``.
        workers: Jobs running at once: processes of the pool or Ray actors (at most one per
            job, and on Ray one per CPU of the cluster; ``<= 1``: in this process).
        initializer: Called as ``initializer(*initargs)`` once in every worker before its
            first job (in this process when it runs the jobs itself), or None.
        initargs: Its arguments, picklable.
        start_method: How the process backend starts its workers, ``"fork"`` or ``"spawn"``.
        address: The ray backend's cluster (``"auto"``, ``"HOST:PORT"``), or None for a local
            instance with ``workers`` CPUs.
    """

    backend: str = "process"
    workers: int = 1
    initializer: Callable[..., Any] | None = None
    initargs: tuple = ()
    start_method: str = "fork"
    address: str | None = None

    def __post_init__(self) -> None:
        check_backend(self.backend)
        if self.address is not None and self.backend != "ray":
            raise ValueError(f"a Ray address needs the ray backend, not {self.backend!r}")

    def map(self, fn: Callable[[Any], Any], jobs: Iterable) -> list:
        """``[fn(job) for job in jobs]``, computed by the workers, in the jobs' order."""
        jobs = list(jobs)
        if self._runs_here(jobs):
            return list(self._run_here(fn, jobs))
        if self.backend == "process":
            with self._process_pool(jobs) as pool:
                return list(pool.map(fn, jobs))
        results = [None] * len(jobs)
        for index, result in self._ray_stream(fn, jobs):
            results[index] = result
        return results

    def imap_unordered(self, fn: Callable[[Any], Any], jobs: Iterable) -> Iterator:
        """``fn(job)`` of every job, each as soon as a worker has finished it."""
        jobs = list(jobs)
        if self._runs_here(jobs):
            yield from self._run_here(fn, jobs)
        elif self.backend == "process":
            with self._process_pool(jobs) as pool:
                for future in as_completed([pool.submit(fn, job) for job in jobs]):
                    yield future.result()
        else:
            for _, result in self._ray_stream(fn, jobs):
                yield result

    def _runs_here(self, jobs: Sequence) -> bool:
        return self.workers <= 1 or len(jobs) <= 1

    def _run_here(self, fn: Callable[[Any], Any], jobs: Sequence) -> Iterator:
        """The jobs in this process, in order, after the initializer."""
        if self.initializer is not None:
            self.initializer(*self.initargs)
        for job in jobs:
            yield fn(job)

    @contextmanager
    def _process_pool(self, jobs: Sequence) -> Iterator[ProcessPoolExecutor]:
        """A pool of ``workers`` processes (at most one per job), each initialised once; when
        the caller fails (or stops early), the jobs not started yet are cancelled."""
        pool = ProcessPoolExecutor(
            min(self.workers, len(jobs)),
            mp_context=mp.get_context(self.start_method),
            initializer=self.initializer,
            initargs=self.initargs,
        )
        try:
            yield pool
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def _ray_stream(self, fn: Callable[[Any], Any], jobs: Sequence) -> Iterator[tuple[int, Any]]:
        """``(index, fn(jobs[index]))`` of every job as it finishes, on ``workers`` Ray actors
        of one CPU each (at most one per job and per CPU of the cluster: an actor that does not
        fit would wait forever), each initialised once and running one job at a time."""
        count = min(self.workers, len(jobs))
        with _ray_session(self.address, count) as ray:
            count = min(count, max(1, int(ray.cluster_resources().get("CPU", 1))))
            actor = ray.remote(num_cpus=1)(_RayWorker)
            idle = [actor.remote(fn, self.initializer, self.initargs) for _ in range(count)]
            waiting = deque(enumerate(jobs))
            running: dict = {}  # a result's ObjectRef -> (job index, the actor computing it)
            while waiting or running:
                while idle and waiting:
                    index, job = waiting.popleft()
                    worker = idle.pop()
                    running[worker.run.remote(job)] = (index, worker)
                [done], _ = ray.wait(list(running), num_returns=1)
                index, worker = running.pop(done)
                idle.append(worker)
                yield index, ray.get(done)


class _RayWorker:
    """The body of one Ray actor: a worker process, initialised once, then running jobs."""

    def __init__(self, fn: Callable[[Any], Any], initializer, initargs: tuple) -> None:
        if initializer is not None:
            initializer(*initargs)
        self.fn = fn

    def run(self, job):
        return self.fn(job)


@contextmanager
def _ray_session(address: str | None, workers: int) -> Iterator:
    """Ray, in a session for the ``with`` block: the caller's own when one is running (left
    running), else a quiet new one, shut down after (:func:`_start_ray`)."""
    check_backend("ray")
    if address is None:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # a local instance reports nothing
    import ray

    if ray.is_initialized():
        yield ray
        return
    _start_ray(ray, address, workers)
    try:
        yield ray
    finally:
        ray.shutdown()


def _start_ray(ray, address: str | None, workers: int) -> None:
    """``ray.init``, quiet: a new local instance of ``workers`` CPUs with a small object store
    and no dashboard (``address=None``), or a connection to the cluster at ``address``."""
    if address is None:
        ray.init(
            address="local",  # always a new instance, never a cluster found on this machine
            num_cpus=workers,
            object_store_memory=RAY_OBJECT_STORE_BYTES,
            include_dashboard=False,
            logging_level=logging.WARNING,
        )
    else:
        ray.init(address=address, logging_level=logging.WARNING)


def map_in_order(
    fn: Callable[[Any], Any], jobs: Sequence, workers: int, backend: str = "process"
) -> list:
    """``[fn(job) for job in jobs]`` on ``workers`` workers of ``backend`` (forked processes
    by default; at most one per job; ``workers <= 1`` or a single job: in this process)."""
    return Executor(backend=backend, workers=workers).map(fn, jobs)
