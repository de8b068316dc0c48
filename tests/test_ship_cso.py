"""ship-cso: the shipped checkpoint is the training seed best on validation, with its card."""

from __future__ import annotations

import csv
import json

from cso_tutorial.cli import main
from cso_tutorial.cso.actor import ActorConfig
from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig
from cso_tutorial.cso.checkpoint import load_agent, save_checkpoint


def _run(folder, seed: int, val: float, w_dist: float) -> None:
    agent = CsoAgent(CsoAgentConfig(actor=ActorConfig(prior="greedy-mix")))
    agent.actor.prior_weights.data[1] = w_dist
    search = [
        {
            "generation": 1,
            "decisions": 100 + seed,
            "seconds": 5.0,
            "val_steps_to_95": val,
            "kept": "searched",
        },
        {"generation": 0, "seconds": 6.0, "val_steps_to_95": 700.0, "kept": ""},
    ]
    extra = {"train": {"seed": seed}, "command": f"train-cso --seed {seed}", "search": search}
    save_checkpoint(folder, agent, extra)
    (folder / "search_log.csv").write_text("generation\n1\n")


def test_ship_cso_picks_the_seed_best_on_validation(tmp_path, capsys):
    for seed, val in ((0, 600.0), (1, 550.0), (2, 650.0)):
        _run(tmp_path / f"s{seed}", seed, val, float(seed))
    out = tmp_path / "shipped"
    runs = [str(tmp_path / f"s{k}") for k in range(3)]
    assert main(["ship-cso", *runs, "--out", str(out)]) == 0
    agent, meta = load_agent(out)
    assert meta["train"]["seed"] == 1 and float(agent.actor.prior_weights[1]) == 1.0
    assert sorted(p.name for p in (out / "seeds").iterdir()) == ["seed0", "seed2"]
    rows = list(csv.DictReader(open(out / "seeds.csv")))
    assert [r["shipped"] for r in rows] == ["False", "True", "False"]
    assert [float(r["val_steps_to_95"]) for r in rows] == [600.0, 550.0, 650.0]
    assert int(rows[0]["decisions"]) == 100 and (out / "search_log.csv").is_file()
    card = (out / "README.md").read_text()
    assert "shipped: seed 1" in card and "train-cso --seed 1" in card
    _run(tmp_path / "dup", 1, 500.0, 0.0)
    assert main(["ship-cso", runs[1], str(tmp_path / "dup"), "--out", str(out)]) == 2
    assert "share a training seed" in capsys.readouterr().err
    assert main(["ship-cso", str(tmp_path / "none"), "--out", str(out)]) == 2


def test_a_seed_fine_tuned_by_ppo_is_scored_by_its_ppo_validation(tmp_path):
    for seed, ppo_val in ((0, 540.0), (1, 580.0)):
        folder = tmp_path / f"s{seed}"
        _run(folder, seed, 600.0, float(seed))  # the search's kept score: 600 for both
        meta = folder / "config.json"
        d = json.loads(meta.read_text())
        d["train"]["episodes"] = 80
        d.update(val_metric="steps_to_95", val_auc=-ppo_val)  # PPO stores -steps as its score
        meta.write_text(json.dumps(d))
    out = tmp_path / "shipped"
    assert main(["ship-cso", str(tmp_path / "s0"), str(tmp_path / "s1"), "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "seeds.csv")))
    assert [float(r["val_steps_to_95"]) for r in rows] == [540.0, 580.0]
    assert [r["shipped"] for r in rows] == ["True", "False"]
    assert [r["ppo_episodes"] for r in rows] == ["80", "80"]
    assert "PPO then fine-tuned the GNN residual" in (out / "README.md").read_text()


def _three_runs(tmp_path) -> list[str]:
    for seed, val in ((0, 600.0), (1, 550.0), (2, 650.0)):
        _run(tmp_path / f"s{seed}", seed, val, float(seed))
    return [str(tmp_path / f"s{k}") for k in range(3)]


def _tree(folder) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


def test_ship_cso_refuses_to_write_over_its_own_input_run(tmp_path, capsys):
    runs = _three_runs(tmp_path)
    before = _tree(tmp_path / "s1")
    assert main(["ship-cso", *runs, "--out", runs[1]]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --out:") and len(err.splitlines()) == 1
    assert _tree(tmp_path / "s1") == before
    # A folder around the runs is an input's parent: refused too, nothing deleted.
    assert main(["ship-cso", *runs, "--out", str(tmp_path)]) == 2
    assert "input" in capsys.readouterr().err and _tree(tmp_path / "s1") == before


def test_ship_cso_refuses_a_non_empty_folder_it_did_not_make(tmp_path, capsys):
    runs = _three_runs(tmp_path)
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("precious")
    assert main(["ship-cso", *runs, "--out", str(thesis)]) == 2
    err = capsys.readouterr().err
    assert "is not empty (it holds chapter1.tex)" in err and "ship-cso" in err
    assert _tree(thesis) == {"chapter1.tex": b"precious"}


def test_a_rerun_removes_exactly_the_files_ship_cso_wrote(tmp_path):
    runs = _three_runs(tmp_path)
    out = tmp_path / "shipped"
    assert main(["ship-cso", *runs, "--out", str(out)]) == 0
    manifest = json.loads((out / ".cso-manifest.json").read_text())
    assert manifest["command"] == "ship-cso"
    assert set(manifest["files"]) == set(_tree(out)) - {".cso-manifest.json"}
    assert "seeds/seed2/agent.pt" in manifest["files"]
    (out / "notes.txt").write_text("mine")
    (out / "seeds" / "seed2" / "mine.txt").write_text("mine too")
    # Now only two seeds: seed 2's checkpoint goes, the user's files stay.
    assert main(["ship-cso", *runs[:2], "--out", str(out)]) == 0
    files = _tree(out)
    assert files["notes.txt"] == b"mine" and files["seeds/seed2/mine.txt"] == b"mine too"
    assert "seeds/seed2/agent.pt" not in files and "seeds/seed0/agent.pt" in files
    assert sorted(json.loads((out / ".cso-manifest.json").read_text())["files"]) == sorted(
        set(files) - {"notes.txt", "seeds/seed2/mine.txt", ".cso-manifest.json"}
    )


def test_the_shipped_checkpoint_folder_is_one_ship_cso_may_replace():
    from cso_tutorial.files import ReplacedFolder
    from cso_tutorial.settings import data_dir

    folder = ReplacedFolder(data_dir() / "checkpoints" / "cso", "ship-cso")
    listed = set(folder.old)
    on_disk = {
        p.relative_to(folder.folder).as_posix()
        for p in folder.folder.rglob("*")
        if p.is_file() and p.name != ".cso-manifest.json"
    }
    assert listed == on_disk
