"""``study``'s flags generated from :class:`RunSpec` (``commands/study.py``'s ``OPTIONS``), its
recorded command lines, and its runs on the executor (``--parallel-runs``), whose files do not
depend on how many train at once."""

from __future__ import annotations

import csv
import dataclasses
import json
import re
from pathlib import Path

import pytest

from cso_tutorial.cli import build_parser, main, subparsers_of
from cso_tutorial.commands import study as study_cmd
from cso_tutorial.commands.options import field_docs, plain
from cso_tutorial.navigation.run_spec import (
    MAX_FRAME_STACK,
    MAX_N_ENVS,
    MAX_UPDATE_THREADS,
    SUCCESS_DOWN,
    SUCCESS_UP,
    SUCCESS_WINDOW,
    RunSpec,
)

#: RunSpec fields without a flag: the sweep's axes (``--env``, ``--algos``, ``--seeds``) and the
#: fields only a spec written in Python sets.
NOT_FLAGS = {"env", "config", "seed", "select_episodes", "extra"}
REPO = Path(__file__).resolve().parents[1]


def test_every_run_spec_field_but_the_sweeps_axes_has_its_flag():
    exposed = {o.path for o in study_cmd.FLAGS}
    assert exposed == {f.name for f in dataclasses.fields(RunSpec)} - NOT_FLAGS
    assert len(exposed) == len(study_cmd.FLAGS)  # one flag per field


def test_every_flag_is_in_the_help_with_its_fields_docstring_and_default(capsys):
    with pytest.raises(SystemExit) as done:
        main(["study", "--help"])
    assert done.value.code == 0
    text = re.sub(r"\s+", "", capsys.readouterr().out)  # argparse wraps lines, at hyphens too
    actions = {a.dest: a for a in subparsers_of(build_parser())["study"]._actions}
    docs = field_docs(RunSpec)
    for option in study_cmd.FLAGS:
        doc, default = plain(docs[option.path]), getattr(study_cmd.DEFAULTS, option.path)
        assert doc, option.path
        action = actions[option.dest]
        assert option.name in action.option_strings
        assert action.help.replace("%%", "%").startswith(doc)
        assert f"(default {'none' if default is None else default})" in action.help
        assert option.name in text and re.sub(r"\s+", "", doc) in text, option.name
        # the parsed default is the field's, of the field's type
        assert action.default == default and type(action.default) is type(default), option.path


def test_a_call_without_flags_makes_the_default_spec():
    args = build_parser().parse_args(["study", "--env", "complex", "--algos", "sac"])
    assert study_cmd.study_specs(args) == [RunSpec(env="complex", config="sac")]


def test_the_numbers_in_the_docstrings_are_the_constants():
    docs = field_docs(RunSpec)
    assert f"{SUCCESS_UP:g} (:data:`SUCCESS_UP`)" in docs["curriculum"]
    assert f"{SUCCESS_DOWN:g} (:data:`SUCCESS_DOWN`)" in docs["curriculum"]
    assert f"{SUCCESS_WINDOW} (:data:`SUCCESS_WINDOW`)" in docs["curriculum"]
    assert f"1-{MAX_FRAME_STACK} " in docs["frame_stack"]
    assert f"1 to {MAX_N_ENVS} " in docs["n_envs"]
    assert f"1-{MAX_UPDATE_THREADS} " in docs["update_threads"]


@pytest.mark.parametrize("folder", ["navigation", "navigation_procedural"])
def test_the_shipped_commands_txt_is_regenerated_word_for_word(folder, monkeypatch):
    monkeypatch.chdir(REPO)  # the recorded --out is the folder relative to the repository
    out = Path("data/results") / folder
    lines = []
    for command, wall in study_cmd.study_command_entries(out):
        lines.append(command + "\n")
        if wall is not None:
            lines.append(f"    # wall time {wall:.0f} s\n")
    assert "".join(lines) == (out / "commands.txt").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--parallel-runs", "0"], "error: --parallel-runs must be an integer >= 1, got 0"),
        (["--ray-address", "auto"], "error: --ray-address needs --backend ray"),
    ],
)
def test_bad_parallel_options_are_refused_before_any_run(argv, message, tmp_path, capsys):
    out = tmp_path / "study"
    assert main(["study", *argv, "--out", str(out), "--no-progress"]) == 2
    assert capsys.readouterr().err.strip() == message
    assert not out.exists()


WALL = {"wall_s", "train_wall_s"}


def _without_wall(obj):
    if isinstance(obj, dict):
        return {k: _without_wall(v) for k, v in obj.items() if k not in WALL}
    return obj


def _run_files(run: Path) -> dict:
    """What must not depend on how many runs trained at once: the spec, the curve and the
    evaluation without their wall times, and the episodes."""
    with open(run / "curve.csv", newline="") as fh:
        curve = [_without_wall(row) for row in csv.DictReader(fh)]
    return {
        "spec": (run / "spec.json").read_text(),
        "curve": curve,
        "eval": _without_wall(json.loads((run / "eval.json").read_text())),
        "episodes": (run / "eval_episodes.csv").read_text(),
    }


def test_a_study_writes_the_same_runs_one_at_a_time_and_two_at_once(tmp_path):
    argv = ["study", "--env", "simple", "--algos", "a2c_default", "--seeds", "2"]
    argv += ["--timesteps", "64", "--n-envs", "1", "--eval-episodes", "2", "--log-every", "32"]
    argv += ["--checkpoint-every", "32", "--no-progress"]
    files = {}
    for runs in (1, 2):
        out = tmp_path / f"parallel{runs}"
        assert main([*argv, "--parallel-runs", str(runs), "--out", str(out)]) == 0
        folders = sorted(p.parent.name for p in out.glob("*/spec.json"))
        assert folders == ["simple_sparse_a2c_default_s0", "simple_sparse_a2c_default_s1"]
        files[runs] = {name: _run_files(out / name) for name in folders}
    assert files[1] == files[2]
    assert files[1]["simple_sparse_a2c_default_s0"] != files[1]["simple_sparse_a2c_default_s1"]
