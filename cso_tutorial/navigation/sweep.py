"""A study's runs on the course's one executor (:class:`~cso_tutorial.parallel.Executor`).

Each run is a job, :class:`StudyJob` (its spec, the study folder, whether to resume), computed by
:func:`run_study_job`, which trains it with :func:`~.run_train.train_run`. A run depends only on
its spec (its seeds, its envs, its torch threads), never on the runs beside it, so
:func:`train_runs` writes the same run files whether the runs go one after another in this
process (``workers=1``, the default) or several at once in worker processes or on Ray. The
process backend's workers are not daemons, so a run's own env workers (``env_workers > 1``) can
start in them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..parallel import Executor
from .run_spec import RunSpec
from .run_train import train_run


@dataclass(frozen=True)
class StudyJob:
    """One run of a study, as a job of the executor.

    Attributes:
        spec: The run.
        out: The study folder (the run goes into ``out/<spec.name>/``).
        resume: Continue the run from its checkpoint, if it has one.
        progress_bar: SB3's progress bar (only where the runs go one at a time).
    """

    spec: RunSpec
    out: str
    resume: bool = False
    progress_bar: bool = False


def run_study_job(job: StudyJob) -> dict[str, Any]:
    """Train one run (:func:`~.run_train.train_run`); its ``eval.json`` content."""
    return train_run(job.spec, job.out, resume=job.resume, progress_bar=job.progress_bar)


def train_runs(
    specs: list[RunSpec],
    out: str | Path,
    resume: bool = False,
    progress_bar: bool = False,
    workers: int = 1,
    backend: str = "process",
    address: str | None = None,
) -> list[dict[str, Any]]:
    """Train every run of ``specs`` into ``out``, ``workers`` at once on ``backend`` (1: one
    after another in this process, with SB3's progress bar when ``progress_bar``); their
    ``eval.json`` contents, in the order of ``specs``."""
    here = workers <= 1 or len(specs) <= 1
    jobs = [StudyJob(spec, str(out), resume, progress_bar and here) for spec in specs]
    executor = Executor(backend=backend, workers=workers, address=address)
    return executor.map(run_study_job, jobs)
