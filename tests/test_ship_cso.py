"""ship-cso: the shipped checkpoint is the training seed best on validation, with its card."""

from __future__ import annotations

import csv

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
