"""The command layer: map options, output folders, atomic files, provenance, env registration."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from collections import namedtuple

import numpy as np
import pytest
from PIL import Image

import cso_tutorial
from cso_tutorial import files
from cso_tutorial.cli import main
from cso_tutorial.commands.provenance import PROGRAM, append_command_log, command_line
from cso_tutorial.world import generate_floorplan, save_map


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    return save_map(generate_floorplan("small", 2), tmp_path_factory.mktemp("maps") / "s.yaml")


def explore(*args: str) -> int:
    return main(["explore", "--policy", "greedy-dist", "--max-steps", "30", "--no-progress", *args])


# ------------------------------------------------------------------------- registration
def test_import_cso_tutorial_registers_every_env_in_a_fresh_process():
    ids = list(cso_tutorial.ENVIRONMENTS)
    code = (
        "import gymnasium as gym, cso_tutorial\n"
        f"for i in {ids!r}:\n"
        "    env = gym.make(i) if 'Exploration' not in i else gym.make(i, category='small')\n"
        "    print(i, type(env.unwrapped).__name__)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == [
        "cso_tutorial/Exploration-v0",
        "ExplorationEnv",
        "cso_tutorial/ShortRangeNav-v0",
        "ShortRangeNavEnv",
        "cso_tutorial/ShortRangeNavSimple-v0",
        "ShortRangeNavSimpleEnv",
    ]


# ---------------------------------------------------------------------------- map options
def test_start_option_moves_the_start(tmp_path, small_map):
    plan = generate_floorplan("small", 2)
    free_i, free_j = np.nonzero(plan.clearance() > 0.4)
    x, y = (float(v) for v in plan.cell_to_world(free_i[0], free_j[0]))
    assert (
        explore("--map", str(small_map), "--start", str(x), str(y), "1.5", "--out", str(tmp_path))
        == 0
    )
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["start"] == [round(x, 4), round(y, 4), 1.5]


def test_start_in_a_wall_fails_before_any_work(tmp_path, small_map, capsys):
    plan = generate_floorplan("small", 2)
    wall_i, wall_j = np.nonzero(~plan.free)
    x, y = (float(v) for v in plan.cell_to_world(wall_i[0], wall_j[0]))
    out = tmp_path / "never"
    assert explore("--map", str(small_map), "--start", str(x), str(y), "0", "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert "--start" in err and "not on a free cell" in err and "occupied" in err
    assert "Traceback" not in err
    assert not out.exists()
    assert explore("--map", str(small_map), "--start", "nan", "0", "0", "--out", str(out)) == 2
    assert "finite" in capsys.readouterr().err


def test_bare_image_takes_resolution(tmp_path, capsys):
    plan = generate_floorplan("small", 2)
    grey = np.where(plan.free, 254, 0).astype(np.uint8)[::-1]  # image rows run top-down
    png = tmp_path / "room.png"
    Image.fromarray(grey).save(png)
    out = tmp_path / "out"
    assert main(["show-map", "--map", str(png), "--out", str(out)]) == 2
    assert "--resolution" in capsys.readouterr().err and not out.exists()
    assert main(["show-map", "--map", str(png), "--resolution", "-1", "--out", str(out)]) == 2
    assert "--resolution must be" in capsys.readouterr().err
    assert main(["show-map", "--map", str(png), "--resolution", "0.05", "--out", str(out)]) == 0
    assert (out / "room.png").stat().st_size > 0
    assert main(["explore", "--category", "small", "--resolution", "0.05"]) == 2
    assert "--resolution applies to --map" in capsys.readouterr().err


# --------------------------------------------------------------------------- output folder
def test_out_that_is_a_file_fails_before_any_work(tmp_path, small_map, capsys):
    a_file = tmp_path / "taken"
    a_file.write_text("keep me")
    assert explore("--map", str(small_map), "--out", str(a_file)) == 2
    assert "is a file" in capsys.readouterr().err
    assert a_file.read_text() == "keep me"
    assert explore("--map", str(small_map), "--out", str(a_file / "sub")) == 2
    assert "cannot create" in capsys.readouterr().err


def test_full_disk_fails_before_any_work(tmp_path, small_map, capsys, monkeypatch):
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(files.shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 1000, 1000))
    out = tmp_path / "out"
    assert explore("--map", str(small_map), "--out", str(out)) == 2
    assert "MiB free" in capsys.readouterr().err
    assert list(out.iterdir()) == []  # the check made the folder, nothing was written in it


def test_atomic_open_leaves_the_old_file_on_failure(tmp_path):
    target = files.atomic_write_text(tmp_path / "a.txt", "old")
    with pytest.raises(RuntimeError), files.atomic_open(target) as fh:
        fh.write("half of the new")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]  # no temporary left
    files.atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"new"
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask  # as a plain open() would make it
    with pytest.raises(ValueError, match="mode"):
        with files.atomic_open(target, "a"):
            pass


def test_disk_error_mid_write_is_one_line_and_leaves_no_partial_file(
    tmp_path, small_map, capsys, monkeypatch
):
    from cso_tutorial.commands import explore as explore_cmd

    def no_space(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(explore_cmd, "write_gif", no_space, raising=False)
    monkeypatch.setattr("cso_tutorial.exploration.render.write_gif", no_space)
    out = tmp_path / "out"
    assert explore("--map", str(small_map), "--out", str(out)) == 1
    err = capsys.readouterr().err
    assert "No space left" in err and "Traceback" not in err
    assert not any(p.name.startswith(".") for p in out.iterdir())  # no temporaries left


# ------------------------------------------------------------------------------ provenance
def test_command_line_round_trips_through_the_shell():
    argv = ["explore", "--map", "my maps/a b.yaml", "--seed", "3"]
    line = command_line(argv)
    assert line.startswith(PROGRAM + " ")
    assert shlex.split(line)[3:] == argv
    with pytest.raises(TypeError):
        command_line("explore --seed 3")


def parsed(argv):
    from cso_tutorial.cli import build_parser, subparsers_of

    parser = build_parser()
    args = parser.parse_args(argv)
    args.subparser = subparsers_of(parser)[args.subcommand]
    return args


def test_canonical_command_spells_out_every_option_and_reparses_to_the_same_args():
    from cso_tutorial.commands.evaluate import evaluation_config

    argv = ["evaluate", "--policies", "greedy-dist", "random", "--no-gifs", "--out", "a b"]
    line = command_line(parsed(argv))
    assert line == (
        "python -m cso_tutorial evaluate --policies greedy-dist random --split test "
        "--sensor depth --episodes 3 --workers 2 --backend process --out 'a b' --no-gifs"
    )
    again = parsed(shlex.split(line)[3:])
    assert evaluation_config(again) == evaluation_config(parsed(argv))
    assert (again.out, again.no_gifs) == ("a b", True)
    assert command_line(again) == line
    # A bool option is written both ways; display-only options are not recorded.
    study = command_line(parsed(["study", "--curriculum", "--no-progress"]))
    assert "--curriculum" in study and "progress" not in study
    assert command_line(parsed(["train-cso", "--episodes", "3"])) == (
        "python -m cso_tutorial train-cso --episodes 3 --out runs/cso"
    )


def test_append_command_log(tmp_path):
    append_command_log(tmp_path, "python -m cso_tutorial a", 12.4)
    append_command_log(tmp_path, "python -m cso_tutorial b")
    assert (tmp_path / "commands.txt").read_text() == (
        "python -m cso_tutorial a\n    # wall time 12 s\npython -m cso_tutorial b\n"
    )


def test_evaluate_records_its_command_line(tmp_path, small_map):
    out = tmp_path / "ev"
    argv = ["evaluate", "--policies", "greedy-dist", "--split", "none", "--maps", str(small_map),
            "--max-steps", "20", "--workers", "1", "--no-gifs", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    assert json.loads((out / "run.json").read_text())["command"] == command_line(parsed(argv))
    assert os.path.isfile(out / "episodes.csv")
    # A second command into the same folder (another policy) keeps the first one's record.
    argv2 = [*argv[:2], "greedy-info", *argv[3:]]
    assert main(argv2) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["command"] == command_line(parsed(argv2))
    assert [r["command"] for r in run["runs"]] == [
        command_line(parsed(argv)),
        command_line(parsed(argv2)),
    ]
    assert run["ran_now"] == run["runs"][0]["ran_now"] == 3  # three start poses each


def test_study_commands_are_regenerated_from_the_run_folders(tmp_path):
    import shutil

    from cso_tutorial.settings import data_dir

    run = "complex_shaped_ppo_anneal_curriculum_s0"
    shutil.copytree(data_dir() / "results" / "navigation" / run, tmp_path / run)
    (tmp_path / "commands.txt").write_text("typed by hand\n")
    assert main(["study", "--report-only", "--out", str(tmp_path)]) == 0
    lines = (tmp_path / "commands.txt").read_text().splitlines()
    assert lines[0] == f"# {run}"
    assert lines[2] == "    # wall time 1793 s"
    argv = shlex.split(lines[1])[3:]
    args = parsed(argv)  # the recorded line parses, and names this run's settings
    spec = json.loads((tmp_path / run / "spec.json").read_text())
    assert (args.env, args.algos, args.timesteps, args.reward, args.curriculum) == (
        [spec["env"]],
        [spec["config"]],
        spec["timesteps"],
        spec["reward"],
        spec["curriculum"],
    )
    assert args.select_every == spec["select_every"] and args.seeds == spec["seed"] + 1


def test_atomic_path_for_writers_that_need_a_file_name(tmp_path):
    target = tmp_path / "model.zip"
    with files.atomic_path(target) as tmp:
        assert tmp.suffix == ".zip" and tmp.parent == tmp_path and tmp != target
        tmp.write_bytes(b"v1")
    assert target.read_bytes() == b"v1"
    with pytest.raises(KeyboardInterrupt), files.atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise KeyboardInterrupt
    assert target.read_bytes() == b"v1" and sorted(p.name for p in tmp_path.iterdir()) == [
        "model.zip"
    ]
