"""``ship-cso``: the shipped CSO checkpoint, picked among training seeds on validation only.

Reads every ``train-cso`` run folder given (one per training seed of the same command), picks the
one whose training-time validation (the 12 validation scenes, steps to 95 % in the pymunk env,
as the run recorded it) is lowest, and writes ``--out``:

* the picked run's ``config.json``, ``agent.pt`` and logs (``search_log.csv``, ``dagger_log.csv``,
  ``train_log.csv``, whichever it has): ``make_policy("cso")`` loads them;
* ``seeds/seed<k>/`` for every other seed (``config.json`` and ``agent.pt``), so that every seed
  can be evaluated on the test scenes (``evaluate --checkpoint cso-seed<k>=...``);
* ``seeds.csv``: per seed, its blend weights, validation score, decisions and wall time;
* ``README.md``: the card, generated from those files (the exact command, what was picked, how);
* ``.cso-manifest.json``: every file above. A rerun removes exactly those files; a non-empty
  ``--out`` without it, or one of the runs themselves, is refused before any work.

Test scenes are not read: the pick is made before any test episode runs.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

from ..files import ReplacedFolder, atomic_open, atomic_path, atomic_write_text, folder_lock

LOGS = ("search_log.csv", "dagger_log.csv", "train_log.csv", "episodes.csv")
SEED_COLUMNS = ["seed", "weight_info", "weight_dist", "val_steps_to_95", "decisions", "wall_s"]
SEED_COLUMNS += ["ppo_episodes"]
SEED_COLUMNS += ["shipped", "command"]


def validation_score(run: Path) -> float:
    """The run's own validation score of its final weights: mean steps to 95 % (lower better)."""
    meta = json.loads((run / "config.json").read_text())
    ppo = meta["train"].get("episodes", 0) > 0 and meta.get("val_metric") == "steps_to_95"
    if ppo and meta.get("val_auc") is not None:  # PPO kept its best weights, the start included
        return -float(meta["val_auc"])
    for stage in ("dagger", "search"):
        rows = [r for r in meta.get(stage) or [] if r.get("val_steps_to_95") not in ("", None)]
        if rows and stage == "dagger":
            return min(float(r["val_steps_to_95"]) for r in rows)
        if rows:
            kept = [r for r in rows if r.get("kept")]
            return float((kept or rows)[0]["val_steps_to_95"])
    if meta.get("val_metric") == "steps_to_95" and meta.get("val_auc") is not None:
        return -float(meta["val_auc"])
    raise ValueError(f"{run / 'config.json'}: no validation score by steps to 95 % recorded")


def seed_row(run: Path) -> dict:
    from ..cso.checkpoint import load_agent
    from .cso_ablation import experience

    meta = json.loads((run / "config.json").read_text())
    agent, _ = load_agent(run)
    weights = getattr(agent.actor, "prior_weights", None)
    weights = None if weights is None else weights.detach()
    decisions, seconds = experience(run)
    return {
        "seed": meta["train"]["seed"],
        "weight_info": "" if weights is None else round(float(weights[0]), 4),
        "weight_dist": "" if weights is None else round(float(weights[1]), 4),
        "val_steps_to_95": round(validation_score(run), 2),
        "decisions": decisions,
        "wall_s": round(seconds),
        "ppo_episodes": meta["train"].get("episodes", 0),
        "shipped": False,
        "command": meta.get("command", ""),
    }


#: The card's table of files.
FILES = "\n".join(
    [
        "| file | what |",
        "| --- | --- |",
        "| `config.json`, `agent.pt` | the shipped seed's checkpoint (architecture, training "
        "config, `command`, stage statistics; the `state_dict`) |",
        "| `search_log.csv` | one row per search generation: the weights' mean and spread, "
        "candidate scores in the model, decisions, validation |",
        "| `seeds.csv` | every training seed: its weights, validation score, decisions of "
        "experience, wall time |",
        "| `seeds/seed<k>/` | the other seeds' checkpoints, for `evaluate --checkpoint "
        "cso-seed<k>=...` |",
    ]
)


def card(rows: list[dict], shipped: dict) -> str:
    from ..evaluation.compare import markdown_table

    table = markdown_table(rows, [c for c in SEED_COLUMNS if c != "command"])
    recipe = (
        "The GNN residual is not trained by this recipe (it stays at zero, so the weights above "
        "are the whole policy)."
    )
    if int(shipped["ppo_episodes"]):
        recipe = (
            "PPO then fine-tuned the GNN residual and the two weights from the searched blend "
            "(`train_log.csv`; the flags below: the reward, the KL penalty to the blend, the "
            "augmentation), keeping the weights best on validation, the blend itself included."
        )
    return f"""# data/checkpoints/cso: the pretrained CSO global policy (depth regime)

`python -m cso_tutorial explore --policy cso` (and `make_policy("cso")`) loads this folder. Written
by `python -m cso_tutorial ship-cso` from the training runs of every seed below; the shipped seed
is the one with the lowest validation steps to 95 % (12 validation scenes, the pymunk env), so no
test scene took part in the pick.

The actor is the GNN over frontier and path nodes with the `greedy-mix` prior: its logits are
`w_info * (Greedy-Info's rank) + w_dist * (Greedy-Dist's rank) + GNN residual`. The run started
at exactly Greedy-Info (`w_info = 2`, `w_dist = 0`, residual 0) and the cross-entropy search
(`search_log.csv`) moved the two weights on training scenes in the decision-level model. {recipe}
`data/results/cso_ablation` compares it with the other recipes.

{FILES}

Seeds (shipped: seed {shipped["seed"]}):

{table}

Each seed was trained by (with its `--seed`):

```
{shipped["command"]}
```
"""


def ship_cso(args: argparse.Namespace) -> int:
    runs = [Path(r) for r in args.runs]
    for run in runs:
        if not (run / "config.json").is_file():
            raise ValueError(f"{run}: not a finished train-cso run (no config.json)")
    # Before any work: the folder is new, empty or an earlier ship-cso's, and none of the runs.
    out = ReplacedFolder(args.out, "ship-cso", inputs=tuple(runs))
    rows = [seed_row(run) for run in runs]
    seeds = [r["seed"] for r in rows]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"ship-cso: two runs share a training seed ({seeds})")
    best = min(range(len(rows)), key=lambda k: (rows[k]["val_steps_to_95"], rows[k]["seed"]))
    rows[best]["shipped"] = True
    with folder_lock(out.folder, "ship-cso"):
        out.clear()
        for name in ("config.json", "agent.pt", *LOGS):
            if (runs[best] / name).is_file():
                _copy(runs[best] / name, out.path(name))
        for k, run in enumerate(runs):
            if k != best:
                for name in ("config.json", "agent.pt"):
                    _copy(run / name, out.path(f"seeds/seed{rows[k]['seed']}/{name}"))
        with atomic_open(out.path("seeds.csv"), "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=SEED_COLUMNS)
            w.writeheader()
            w.writerows(rows)
        atomic_write_text(out.path("README.md"), card(rows, rows[best]))
        out.commit()
    print(f"shipped seed {rows[best]['seed']} to {out.folder}; seeds.csv:")
    for r in rows:
        print({k: v for k, v in r.items() if k != "command"})
    return 0


def _copy(source: Path, target: Path) -> None:
    """Copy ``source`` to ``target`` whole or not at all."""
    with atomic_path(target) as tmp:
        shutil.copy2(source, tmp)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ship-cso", help="ship the CSO checkpoint picked among seeds on validation")
    p.add_argument("runs", nargs="+", help="train-cso run folders, one per training seed")
    p.add_argument("--out", default="data/checkpoints/cso", help="the shipped folder")
    p.set_defaults(func=ship_cso)
