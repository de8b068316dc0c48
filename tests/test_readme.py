"""The README's results tables are generated from the shipped run files and cannot drift."""

from __future__ import annotations

import pytest

from cso_tutorial.cli import main
from cso_tutorial.commands.readme import generated_blocks, render
from cso_tutorial.settings import repo_root


def test_readme_tables_match_the_run_files():
    assert main(["readme", "--check"]) == 0


def test_a_typed_number_in_a_block_is_caught(tmp_path, capsys):
    readme = (repo_root() / "README.md").read_text()
    blocks = generated_blocks()
    assert render(readme, blocks) == readme
    first_row = blocks["navigation"].splitlines()[2]
    edited = tmp_path / "README.md"
    edited.write_text(readme.replace(first_row, first_row.replace("|", "| 9.99 |", 2), 1))
    assert main(["readme", "--check", "--file", str(edited)]) == 1
    assert "out of date" in capsys.readouterr().out
    assert main(["readme", "--file", str(edited)]) == 0
    assert edited.read_text() == readme


def test_unknown_block_names_are_refused():
    with pytest.raises(ValueError, match="unknown"):
        render("<!-- generated: nope -->\nx\n<!-- end: nope -->", {"navigation": ""})


def _write(path, rows):
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def test_the_comparator_and_full_budget_blocks_read_their_files(tmp_path):
    from cso_tutorial.commands.readme import comparators_block, full_budget_block

    assert comparators_block(tmp_path) == "(not run yet)\n"
    assert full_budget_block(tmp_path / "none") == "(not run yet)\n"
    row = dict(policy="ans", category="all", mean_diff="0.01", ci_low="0.0", ci_high="0.02")
    row |= dict(relative="0.25", relative_low="0.1", relative_high="0.4", verdict="worse")
    rows = [row | {"metric": "steps_to_95"}, row | {"metric": "final_coverage"}]
    _write(tmp_path / "depth" / "paired_vs_cso.csv", rows)
    _write(tmp_path / "depth" / "episodes.csv", [{"policy": "ans"}])
    block = comparators_block(tmp_path)
    assert "| `depth` | ANS (Active Neural SLAM's global policy) | +25.0 % [+10.0, +40.0]" in block
    assert "+0.0100 [+0.0000, +0.0200]: worse |" in block
    eps = [
        {"policy": p, "scene": s, "seed": "0", "final_coverage": c, "steps_to_95": t}
        for p, s, c, t in [
            ("cso", "a", "0.99", "100"),
            ("cso", "b", "0.98", "200"),
            ("greedy-info", "a", "0.98", "110"),
            ("greedy-info", "b", "0.97", "220"),
            ("greedy-dist", "a", "0.99", "100"),
            ("greedy-dist", "b", "0.98", "200"),
        ]
    ]
    _write(tmp_path / "full" / "episodes.csv", eps)
    block = full_budget_block(tmp_path / "full")
    assert "| Greedy-Info | 2 | +0.0100 [+0.0100, +0.0100]: better | -9.1 %" in block
    assert (
        "| Greedy-Dist | 2 | +0.0000 [+0.0000, +0.0000]: no difference measured | +0.0 %" in block
    )
