"""No command deletes, mixes or loses what it did not make: evaluate's settings, names and lock."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from cso_tutorial.cli import main
from cso_tutorial.cso.actor import ActorConfig
from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig
from cso_tutorial.cso.checkpoint import save_checkpoint
from cso_tutorial.files import LOCK, check_output_dir, folder_lock


def _checkpoint(folder: Path, weight: float = 0.0) -> Path:
    agent = CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-mix")))
    with torch.no_grad():
        agent.actor.prior_weights[1] = weight
    save_checkpoint(folder, agent, {"train": {"seed": 0}})
    return folder


def _evaluate(out: Path, *extra: str, scenes: int = 1, steps: int = 8) -> int:
    argv = ["evaluate", "--split", "test", "--scenes", str(scenes), "--episodes", "1"]
    argv += ["--max-steps", str(steps), "--workers", "1", "--out", str(out), *extra]
    return main(argv)


def _rows(out: Path) -> list[dict]:
    with (out / "episodes.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_a_retrained_checkpoint_under_the_same_name_is_refused_until_replaced(tmp_path, capsys):
    ckpt = _checkpoint(tmp_path / "ckpt")
    out = tmp_path / "ev"
    args = ("--policies", "greedy-dist", "--checkpoint", f"mine={ckpt}", "--no-gifs")
    assert _evaluate(out, *args) == 0
    _checkpoint(ckpt, weight=1.5)  # retrained in place
    capsys.readouterr()
    assert _evaluate(out, *args) == 2
    err = capsys.readouterr().err.strip()
    assert "the checkpoint of policy 'mine' = \"sha-" in err and len(err.splitlines()) == 1
    assert len(_rows(out)) == 2
    assert _evaluate(out, *args, "--replace", "mine") == 0
    assert "1 episodes run (1 already done)" in capsys.readouterr().out
    assert sorted(r["policy"] for r in _rows(out)) == ["greedy-dist", "mine"]


def test_a_checkpoint_that_does_not_load_fails_before_any_episode(tmp_path, capsys):
    bad = _checkpoint(tmp_path / "bad")
    (bad / "agent.pt").write_bytes(b"not a state dict")
    out = tmp_path / "ev"
    args = ("--policies", "greedy-dist", "--checkpoint", f"bad={bad}", "--no-gifs")
    assert _evaluate(out, *args) == 2
    assert "agent.pt" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("name", ["../../../x", "a/b", "", ".hidden", "x y", "é"])
def test_a_checkpoint_name_is_an_identifier(tmp_path, capsys, name):
    ckpt = _checkpoint(tmp_path / "ckpt")
    out = tmp_path / "deep" / "er" / "ev"
    assert _evaluate(out, "--checkpoint", f"{name}={ckpt}", "--no-gifs") == 2
    assert "--checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "deep").exists() and not (tmp_path / "x").exists()


def test_replace_deletes_exactly_that_policys_gifs(tmp_path):
    ckpt = _checkpoint(tmp_path / "ckpt")
    out = tmp_path / "ev"
    args = ("--policies", "greedy-dist", "--checkpoint", f"greedy-dist_v2={ckpt}")
    assert _evaluate(out, *args) == 0
    gifs = sorted(p.name for p in (out / "gifs").iterdir())
    assert gifs == ["greedy-dist_small-300.gif", "greedy-dist_v2_small-300.gif"]
    v2 = (out / "gifs" / "greedy-dist_v2_small-300.gif").read_bytes()
    assert _evaluate(out, *args, "--no-gifs", "--replace", "greedy-dist") == 0
    assert sorted(p.name for p in (out / "gifs").iterdir()) == ["greedy-dist_v2_small-300.gif"]
    assert (out / "gifs" / "greedy-dist_v2_small-300.gif").read_bytes() == v2


def test_a_folder_another_run_holds_is_refused_at_once(tmp_path, capsys):
    out = check_output_dir(tmp_path / "ev")
    child = "from cso_tutorial.files import folder_lock; import sys, time\n"
    child += f"with folder_lock({str(out)!r}, 'evaluate'):\n    print('held', flush=True)\n"
    child += "    sys.stdin.read()\n"
    holder = subprocess.Popen(
        [sys.executable, "-c", child], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        assert _evaluate(out, "--policies", "greedy-dist", "--no-gifs") == 2
        err = capsys.readouterr().err.strip()
        assert "evaluate (pid" in err and "is writing into this folder now" in err
        assert sorted(p.name for p in out.iterdir()) == [LOCK]
    finally:
        holder.communicate("")
    assert holder.returncode == 0 and list(out.iterdir()) == []  # released, and removed
    assert _evaluate(out, "--policies", "greedy-dist", "--no-gifs") == 0


def test_folder_lock_is_reentrant_in_one_process(tmp_path):
    with folder_lock(tmp_path, "a"), folder_lock(tmp_path, "a"):
        assert (tmp_path / LOCK).is_file()
    assert not (tmp_path / LOCK).exists()


def test_two_evaluate_runs_into_one_folder_keep_every_row(tmp_path):
    out = tmp_path / "ev"
    argv = [sys.executable, "-m", "cso_tutorial", "evaluate", "--policies", "greedy-dist"]
    argv += ["random", "--split", "test", "--scenes", "3", "--episodes", "2", "--max-steps"]
    argv += ["40", "--workers", "1", "--no-gifs", "--out", str(out)]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    runs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)]
    runs.append(subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env))
    results = [(p.wait(), p.stderr.read().decode()) for p in runs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for code, err in results:
        if code == 2:  # refused at once, with one line
            assert "is writing into this folder now" in err.strip().splitlines()[-1]
    keys = [r["key"] for r in _rows(out)]
    assert len(keys) == len(set(keys)) == 2 * 3 * 2  # every task once, none lost or doubled


def test_an_empty_out_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["explore", "--out", ""]) == 2
    assert "--out: an empty path" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
