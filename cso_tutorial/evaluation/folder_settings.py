"""The settings a results folder's episodes were run with, recorded in ``settings.json``.

Besides the task key, an episode depends on the step budget, the regime, the coverage goal, the
package version, the content id of its scene's map and, for a learned policy, its checkpoint
(:func:`policy_fingerprint`); :func:`run_settings` collects them. A resume whose settings differ
from the folder's is refused before any episode runs, naming the setting and both values
(:func:`check_settings`): another ``--max-steps``, a map edited under the same name or a retrained
checkpoint under the same policy name would otherwise average old and new episodes into one
table. Folders written before ``settings.json`` existed are checked against what their rows
record (:func:`recorded_settings`).
"""

from __future__ import annotations

import csv
import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

from cso_tutorial import __version__

from ..exploration import make_policy
from ..files import atomic_write_text
from .results_folder import check_results_folder, csv_header
from .task_keys import key_goal
from .tasks import Task

#: The file of a results folder that records the settings its episodes were run with.
SETTINGS_FILE = "settings.json"
#: Settings one results folder holds a single value of (:func:`run_settings`).
FOLDER_SETTINGS = ("max_steps", "sensor", "coverage_goal", "version")


def policy_fingerprint(name: str) -> str:
    """What a policy's episodes depend on beyond its name: ``built-in`` for a policy without a
    checkpoint, else ``sha-`` and 12 hex digits of the SHA-256 of its checkpoint's
    ``config.json`` and weight files (``*.pt`` but the optimiser's ``train_state.pt``).

    The policy is made once here, so a checkpoint that does not load fails now, before any
    episode runs.
    """
    folder = getattr(make_policy(name, seed=0), "checkpoint", None)
    if folder is None:
        return "built-in"
    h = hashlib.sha256()
    files = [Path(folder) / "config.json", *sorted(Path(folder).glob("*.pt"))]
    for path in files:
        if path.name != "train_state.pt" and path.is_file():
            h.update(path.name.encode() + b"\0" + path.read_bytes())
    return f"sha-{h.hexdigest()[:12]}"


def run_settings(tasks: Sequence[Task], fingerprints: dict[str, str] | None = None) -> dict:
    """The settings ``tasks`` run with: one value each of :data:`FOLDER_SETTINGS`, the map id
    of every map file (by its path as given) or generated scene (by name), and the fingerprint
    of every policy (:func:`policy_fingerprint`, computed here unless given).

    Raises:
        ValueError: the tasks mix budgets.
    """
    budgets = {t.max_steps for t in tasks}
    if len(budgets) > 1:
        raise ValueError("run_tasks: the tasks mix step budgets; one folder holds one budget")
    policies = sorted({t.policy for t in tasks})
    given = fingerprints or {}
    return {
        "max_steps": next(iter(budgets), None),
        "sensor": tasks[0].sensor if tasks else None,
        "coverage_goal": tasks[0].coverage_goal if tasks else None,
        "version": __version__,
        "maps": {t.map_path or t.scene: t.map_id for t in tasks},
        "policies": {p: given.get(p) or policy_fingerprint(p) for p in policies},
    }


def recorded_settings(out: Path) -> dict | None:
    """The settings of the episodes already in ``out``: its ``settings.json``, or for a folder
    written before that file existed, what its rows record (budget, regime, goal, map ids; no
    version or policy fingerprints). None when the folder holds no episode.

    Raises:
        ValueError: ``settings.json`` is unreadable or malformed, naming the file and field.
    """
    path = Path(out) / SETTINGS_FILE
    if path.is_file():
        return read_settings(path)
    if csv_header(Path(out) / "episodes.csv") is None:
        return None
    check_results_folder(out)
    with (Path(out) / "episodes.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    held: dict = {"maps": {}, "policies": {}}
    budgets = {int(r["max_steps"]) if r["max_steps"] else None for r in rows}
    goals = {key_goal(r["key"]) for r in rows}
    for field, values in (("max_steps", budgets), ("sensor", {r["sensor"] for r in rows})):
        held[field] = next(iter(values)) if len(values) == 1 else sorted(values, key=str)
    held["coverage_goal"] = next(iter(goals)) if len(goals) == 1 else sorted(goals, key=str)
    for r in rows:
        held["maps"].setdefault(r["map_path"] or r["scene"], r["map_id"])
    return held


def read_settings(path: Path) -> dict:
    """The settings a ``settings.json`` holds, checked to be a JSON object whose ``maps`` and
    ``policies`` are objects.

    Raises:
        ValueError: the file is unreadable or malformed, naming it (and the field).
    """
    try:
        held = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not readable JSON ({err})") from None
    if not isinstance(held, dict):
        raise ValueError(f"{path}: must hold a JSON object, not {type(held).__name__}")
    for field in ("maps", "policies"):
        if not isinstance(held.get(field), dict):
            raise ValueError(f"{path}: field {field!r} must be an object of names to ids")
    return held


def check_settings(out: Path, settings: dict, ignore_policies: Sequence[str] = ()) -> None:
    """Refuse to add episodes run with ``settings`` to ``out`` when its episodes were run with
    other ones (:func:`recorded_settings`); the policies in ``ignore_policies`` are about to be
    dropped (``--replace``) and are not compared.

    Raises:
        ValueError: naming the folder, the setting and both values.
    """
    held = recorded_settings(out)
    if held is None:
        return
    for field in FOLDER_SETTINGS:
        if field in held and held[field] != settings[field]:
            _refuse(out, field, held[field], settings[field])
    for group, what in (("maps", "the map id of"), ("policies", "the checkpoint of policy")):
        for name, value in settings[group].items():
            old = held[group].get(name)
            if old is not None and old != value and name not in ignore_policies:
                _refuse(out, f"{what} {name!r}", old, value)


def _refuse(out: Path, setting: str, held, asked) -> None:
    raise ValueError(
        f"{Path(out)}: its episodes were run with {setting} = {_shown(held)}, this run has "
        f"{_shown(asked)}: one results folder holds one setting; evaluate into another --out "
        "folder (or --replace the policy whose checkpoint changed)"
    )


def _shown(value) -> str:
    return "the default" if value is None else json.dumps(value)


def write_settings(out: Path, settings: dict, drop_policies: Sequence[str] = ()) -> Path:
    """Record ``settings`` in ``out/settings.json``, merged with what it held (the maps and
    policies of earlier runs stay, but those in ``drop_policies``)."""
    held = recorded_settings(out) or {"maps": {}, "policies": {}}
    merged = {**held, **{f: settings[f] for f in FOLDER_SETTINGS}}
    merged["maps"] = {**held["maps"], **settings["maps"]}
    policies = {p: v for p, v in held["policies"].items() if p not in drop_policies}
    merged["policies"] = {**policies, **settings["policies"]}
    text = json.dumps(merged, indent=1, sort_keys=True) + "\n"
    return atomic_write_text(Path(out) / SETTINGS_FILE, text)
