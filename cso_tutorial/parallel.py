"""Jobs in worker processes, results in job order: the course's one way to fan out.

:func:`map_in_order` runs ``fn`` over a list of jobs, in this process (one worker, or one job)
or in a pool of forked workers, and returns the results in the jobs' order, so a result never
depends on the number of workers. A job is a small picklable value (a dataclass or a tuple) and
``fn`` a module-level function. Like :mod:`cso_tutorial.files`, this module imports nothing else
of the package: every layer may use it.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any


def map_in_order(fn: Callable[[Any], Any], jobs: Sequence, workers: int) -> list:
    """``[fn(job) for job in jobs]``, in ``workers`` forked processes (at most one per job;
    ``workers <= 1`` or a single job: in this process)."""
    if workers <= 1 or len(jobs) <= 1:
        return [fn(j) for j in jobs]
    with mp.get_context("fork").Pool(min(workers, len(jobs))) as pool:
        return pool.map(fn, jobs, chunksize=1)
