"""Writing into a results folder: each finished task's results appended, atomically, and a
policy's episodes removed again.

A finished task (:func:`save_result`) writes its trajectory to ``trajectories/<key>.npy``, the
planning time of each decision to ``decisions/<key>.npy``, its coverage curve to ``curves.csv``
and, last, its row to ``episodes.csv``: the row marks the task done, so a run stopped between
the writes runs the task again (:func:`drop_unfinished_curves` removes the orphan curve first).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..files import atomic_open, atomic_write_text
from .episode import TaskResult
from .folder_settings import SETTINGS_FILE, read_settings
from .results_folder import CURVE_COLUMNS, EPISODE_COLUMNS, check_results_folder, csv_header


def _csv_text(columns: Sequence[str], rows: list[dict], header: bool) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns))
    if header:
        writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _append(path: Path, columns: Sequence[str], rows: list[dict]) -> None:
    """Append ``rows`` to the CSV ``path`` (header first if new), atomically: the old content
    and the new rows replace the file in one step."""
    old = path.read_bytes() if path.exists() else b""
    text = _csv_text(columns, rows, header=not old)
    with atomic_open(path, "wb") as f:
        f.write(old)
        f.write(text.encode("utf-8"))


def _save_npy(path: Path, array: np.ndarray) -> None:
    with atomic_open(path, "wb") as f:
        np.save(f, array)


def save_result(out: Path, result: TaskResult) -> None:
    """Write one finished task's files into the results folder ``out`` (its ``trajectories``
    and ``decisions`` folders must exist): trajectory, decision times, curve rows and, last
    (it marks the task done), its ``episodes.csv`` row."""
    key = result.row["key"]
    _save_npy(out / "trajectories" / f"{key}.npy", result.trajectory)
    _save_npy(out / "decisions" / f"{key}.npy", result.decision_ms)
    _append(out / "curves.csv", CURVE_COLUMNS, result.curve)
    _append(out / "episodes.csv", EPISODE_COLUMNS, [result.row])  # last: marks the task done


def drop_unfinished_curves(out: Path, done: set[str]) -> None:
    """Remove the ``curves.csv`` rows of tasks without an ``episodes.csv`` row (a run stopped
    between the two appends), so that their re-run does not add the curve twice."""
    path = out / "curves.csv"
    if csv_header(path) is None:
        return
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    keep = [r for r in rows if r["key"] in done]
    if len(keep) < len(rows):
        with atomic_open(path, "w", newline="", encoding="utf-8") as f:
            f.write(_csv_text(CURVE_COLUMNS, keep, header=True))


def drop_policies(out: Path, policies: Sequence[str]) -> int:
    """Remove every episode of ``policies`` from the results folder ``out`` (its rows in
    ``episodes.csv`` and ``curves.csv``, its trajectory, decision and GIF files), so that a
    retrained checkpoint under the same name runs again; returns the episodes removed.
    ``episodes.csv`` is rewritten first: a stop half-way leaves orphan files, never a row
    without its curve."""
    out = Path(out)
    path = out / "episodes.csv"
    if csv_header(path) is None:
        return 0
    check_results_folder(out)
    drop = set(policies)
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    gone = [r for r in rows if r["policy"] in drop]
    if not gone:
        return 0
    with atomic_open(path, "w", newline="", encoding="utf-8") as f:
        f.write(_csv_text(EPISODE_COLUMNS, [r for r in rows if r["policy"] not in drop], True))
    drop_unfinished_curves(out, {r["key"] for r in rows if r["policy"] not in drop})
    if (out / SETTINGS_FILE).is_file():
        held = read_settings(out / SETTINGS_FILE)
        held["policies"] = {p: v for p, v in held["policies"].items() if p not in drop}
        atomic_write_text(out / SETTINGS_FILE, json.dumps(held, indent=1, sort_keys=True) + "\n")
    _drop_files(out, gone, drop, {r["scene"] for r in rows})
    return len(gone)


def _drop_files(out: Path, gone: list[dict], policies: set[str], scenes: set[str]) -> None:
    """Remove the trajectory and decision files of the rows ``gone`` and the GIFs of
    ``policies`` on ``scenes``."""
    for row in gone:
        for sub in ("trajectories", "decisions"):
            (out / sub / f"{row['key']}.npy").unlink(missing_ok=True)
    for policy in policies:  # exactly its GIFs: <policy>_<scene>.gif (cso's, never cso_v2's)
        for scene in scenes:
            (out / "gifs" / f"{policy}_{scene}.gif").unlink(missing_ok=True)
