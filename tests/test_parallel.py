"""The one executor: results in job order, the same on every backend and for every worker count.

The Ray tests need the optional extra (``pip install 'cso_tutorial[ray]'``, which CI installs)
and skip without it; they start a local Ray instance each.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from cso_tutorial import parallel
from cso_tutorial.cli import main
from cso_tutorial.parallel import BACKENDS, Executor, check_backend, map_in_order

#: Set in each worker by :func:`set_offset`, so a result shows that the initializer ran there.
OFFSET = {"value": 0}
JOBS = list(range(7))


def set_offset(value: int) -> None:
    OFFSET["value"] = value


def square_plus_offset(job: int) -> int:
    return job * job + OFFSET["value"]


def expected(offset: int) -> list[int]:
    return [j * j + offset for j in JOBS]


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_map_in_order_keeps_the_jobs_order_whatever_the_workers(workers):
    assert map_in_order(square_plus_offset, JOBS, workers) == expected(0)


@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_every_worker_runs_the_initializer_first(start_method):
    executor = Executor(
        workers=2, initializer=set_offset, initargs=(100,), start_method=start_method
    )
    assert executor.map(square_plus_offset, JOBS) == expected(100)
    assert sorted(executor.imap_unordered(square_plus_offset, JOBS)) == expected(100)


def test_one_worker_runs_the_jobs_here_after_the_initializer():
    try:
        executor = Executor(workers=1, initializer=set_offset, initargs=(5,))
        assert list(executor.imap_unordered(square_plus_offset, JOBS)) == expected(5)
        assert OFFSET["value"] == 5
    finally:
        set_offset(0)


def test_backends_are_checked():
    with pytest.raises(ValueError, match="backend must be one of process, ray"):
        Executor(backend="dask")
    with pytest.raises(ValueError, match="needs the ray backend"):
        Executor(address="auto")


def test_ray_without_its_extra_is_one_clear_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(parallel, "ray_installed", lambda: False)
    with pytest.raises(ValueError, match=r"pip install 'cso_tutorial\[ray\]'"):
        check_backend("ray")
    out = tmp_path / "ev"
    assert main(["evaluate", "--backend", "ray", "--no-gifs", "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        "error: --backend: EvaluationConfig.backend ray needs the optional extra: "
        "pip install 'cso_tutorial[ray]'\n"
    )
    assert not out.exists()  # refused before any work


def test_a_ray_address_needs_the_ray_backend(tmp_path, capsys):
    argv = ["evaluate", "--ray-address", "auto", "--no-gifs", "--out", str(tmp_path / "ev")]
    assert main(argv) == 2
    assert "--ray-address: EvaluationConfig.ray_address needs the ray backend" in (
        capsys.readouterr().err
    )


def test_ray_gives_the_process_pools_results_in_order(monkeypatch):
    ray = pytest.importorskip("ray")
    # Ray's workers import the job function by its module's name from the driver's working
    # directory (or script's): here this test file's folder.
    monkeypatch.chdir(Path(__file__).parent)
    executor = Executor(backend="ray", workers=3, initializer=set_offset, initargs=(100,))
    assert executor.map(square_plus_offset, JOBS) == expected(100)
    assert not ray.is_initialized()  # the local instance is shut down after the call


#: Columns of ``episodes.csv`` that time the run rather than describe it.
TIMING = {"wall_s", "mean_planning_ms", "p95_planning_ms"}


def evaluate_into(out: Path, *backend: str) -> None:
    argv = ["evaluate", "--policies", "greedy-dist", "random", "--split", "val", "--scenes", "2",
            "--episodes", "1", "--max-steps", "60", "--workers", "2", "--no-gifs",
            "--out", str(out), *backend]  # fmt: skip
    assert main(argv) == 0


def episode_rows(out: Path) -> list[dict]:
    with (out / "episodes.csv").open(newline="") as f:
        rows = [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(f)]
    return sorted(rows, key=lambda r: r["key"])


def test_ray_gives_the_same_evaluate_rows_as_the_process_pool(tmp_path):
    pytest.importorskip("ray")
    evaluate_into(tmp_path / "process")
    evaluate_into(tmp_path / "ray", "--backend", "ray")
    rows = episode_rows(tmp_path / "process")
    assert len(rows) == 4  # 2 policies x 2 scenes x 1 episode
    assert episode_rows(tmp_path / "ray") == rows
    curves = [sorted((tmp_path / b / "curves.csv").read_text().splitlines()) for b in BACKENDS]
    assert curves[0] == curves[1]
    for row in rows:
        name = f"trajectories/{row['key']}.npy"
        a, b = (np.load(tmp_path / backend / name) for backend in BACKENDS)
        assert a.dtype == b.dtype and np.array_equal(a, b)


def test_ci_installs_the_ray_extra_it_tests():
    import tomllib

    root = Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    [pin] = project["optional-dependencies"]["ray"]
    assert f'pip install "{pin}"' in (root / ".ci" / "run").read_text()
