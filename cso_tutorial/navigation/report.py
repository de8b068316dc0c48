"""Tables and figures of a study folder: the short-range paper's Figs. 5-10, a results table."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .runfiles import RunFile


def read_curve(path: str | Path) -> dict[str, np.ndarray]:
    """A ``curve.csv`` of :class:`~cso_tutorial.navigation.study` as columns of floats."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"learning curve {path} does not exist")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def runs_in(folder: str | Path) -> dict[str, dict]:
    """``{run name: eval.json content}`` for every finished run below ``folder``.

    Raises:
        ValueError: An ``eval.json`` that is not valid JSON or not a JSON object.
    """
    out = {}
    for p in sorted(Path(folder).glob("*/eval.json")):
        out[p.parent.name] = RunFile.read(p).data
    return out


#: The fields of an evaluation summary the results table shows.
TABLE_FIELDS = ("success_rate", "collision_rate", "timeout_rate", "path_ratio")


def eval_table(folder: str | Path) -> str:
    """A markdown table of every finished run: steps, wall time, evaluation rates.

    Success columns: the mean action (deterministic) and sampled actions (stochastic, seeded), on
    the training layout pool and on held-out layouts (complex env).

    Raises:
        ValueError: An ``eval.json`` without a field the table shows, or with one of the wrong
            kind (the message names the file and the field).
    """
    lines = [
        "| run | steps | train wall [s] | success (det.) | collision | timeout | path/straight | "
        "success (stoch.) | held-out success (det. / stoch.) | best checkpoint: steps, "
        "success (det. / stoch.) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for path in sorted(Path(folder).glob("*/eval.json")):
        lines.append(_table_row(path.parent.name, RunFile.read(path)))
    return "\n".join(lines) + "\n"


def _table_row(name: str, rep: RunFile) -> str:
    """The results-table row of run ``name``, from its checked ``eval.json``."""
    e = rep.summary("eval", TABLE_FIELDS)
    st = rep.summary("eval_stochastic", ("success_rate",), {}).get("success_rate", float("nan"))
    held = rep.summary("eval_heldout_layouts", ("success_rate",), None)
    held_st = rep.summary("eval_heldout_layouts_stochastic", ("success_rate",), None)
    held_txt = (
        f"{held['success_rate']:.2f} / {held_st['success_rate'] if held_st else float('nan'):.2f}"
        if held
        else "-"
    )
    return (
        f"| {name} | {rep.integer('timesteps')} | {rep.number('train_wall_s', 0.0):.0f} | "
        f"{e['success_rate']:.2f} | {e['collision_rate']:.2f} | {e['timeout_rate']:.2f} | "
        f"{e['path_ratio']:.2f} | {st:.2f} | {held_txt} | {_best_txt(rep)} |"
    )


def _best_txt(rep: RunFile) -> str:
    """The best-checkpoint cell: its steps and its deterministic and stochastic success."""
    if "best" not in rep.data:
        return "-"
    steps = rep.section("best").integer("timesteps")
    det = rep.summary("best_eval", ("success_rate",))["success_rate"]
    stoch = rep.summary("best_eval_stochastic", ("success_rate",))["success_rate"]
    return f"{steps}, {det:.2f} / {stoch:.2f}"


def plot_curves(folder: str | Path, env: str, ax_reward=None, ax_length=None, ax_success=None):
    """Mean reward, mean episode length and success rate against steps for every run of ``env``
    (``"simple"`` or ``"complex"``) below ``folder`` (the short-range paper's Figs. 5-10).
    Returns the figure."""
    import matplotlib.pyplot as plt

    fig = None
    if ax_reward is None:
        fig, (ax_reward, ax_length, ax_success) = plt.subplots(1, 3, figsize=(15, 4))
    for p in sorted(Path(folder).glob(f"{env}_*/curve.csv")):
        c = read_curve(p)
        if not c:
            continue
        label = p.parent.name.removeprefix(f"{env}_")
        ax_reward.plot(c["timesteps"], c["mean_reward"], label=label)
        ax_length.plot(c["timesteps"], c["mean_length"], label=label)
        if ax_success is not None:
            ax_success.plot(c["timesteps"], c["success_rate"], label=label)
    for ax, what in (
        (ax_reward, "mean reward"),
        (ax_length, "mean episode length"),
        (ax_success, "success rate (last 100 episodes)"),
    ):
        if ax is not None:
            ax.set_xlabel("training steps")
            ax.set_ylabel(what)
            ax.set_title(f"{env}: {what}")
            ax.grid(alpha=0.3)
    ax_reward.legend(fontsize=7)
    return fig if fig is not None else ax_reward.figure
