"""Pictures for the CSO notebooks: the exploration graph over the map, and a training log."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..exploration.observation import UNREACHABLE_M, XY_SCALE_M


def graph_node_xy(obs: dict, robot_xy: tuple[float, float]) -> np.ndarray:
    """World coordinates ``(N, 2)`` (metres) of the graph's nodes; nan for padded rows."""
    xy = np.asarray(obs["nodes"])[:, :2] * XY_SCALE_M + np.asarray(robot_xy)[None]
    return np.where(np.asarray(obs["node_mask"]).astype(bool)[:, None], xy, np.nan)


def draw_graph(
    ax,
    obs: dict,
    robot_xy: tuple[float, float],
    probs: np.ndarray | None = None,
    label_distances: bool = True,
):
    """Overlay the graph G(F_t, Omega_t) of an observation on a map axes (world metres).

    Frontier nodes: circles sized by their entropy feature, filled blue when valid (inside the
    valid distance range), hollow grey when masked out; explored-path nodes: small black dots
    joined in order; the current robot node: a red square; robot-frontier edges: thin lines
    labelled with the geodesic distance ``l_ij`` (m). With ``probs`` (``(F,)`` policy
    probabilities) the valid nodes are coloured by probability instead.
    """
    f = len(obs["action_mask"])
    mask = np.asarray(obs["node_mask"]).astype(bool)
    valid = np.asarray(obs["action_mask"]).astype(bool)
    nodes = np.asarray(obs["nodes"])
    xy = graph_node_xy(obs, robot_xy)
    frontier = np.flatnonzero(mask[:f])
    path = f + np.flatnonzero(mask[f:])
    robot = int(np.flatnonzero(nodes[:, 3] > 0.5)[0])
    edges = np.asarray(obs["edges"])
    for i in frontier:
        if edges[robot, i] < UNREACHABLE_M:
            ax.plot(*zip(xy[robot], xy[i], strict=True), color="tab:blue", lw=0.5, alpha=0.5)
            if label_distances:
                mid = (xy[robot] + xy[i]) / 2
                ax.annotate(f"{edges[robot, i]:.1f}", mid, fontsize=6, color="tab:blue")
    ax.plot(xy[path, 0], xy[path, 1], ".-", color="k", ms=4, lw=0.6, label="explored path")
    sizes = 30 + 170 * np.clip(nodes[frontier, 4], 0, 1)
    inv = frontier[~valid[frontier]]
    ax.scatter(
        xy[inv, 0],
        xy[inv, 1],
        s=sizes[~valid[frontier]],
        facecolors="none",
        edgecolors="grey",
        label="frontier (masked out)",
        zorder=4,
    )
    ok = frontier[valid[frontier]]
    colour = (
        {"color": "tab:blue"}
        if probs is None
        else {"c": np.asarray(probs)[ok], "cmap": "viridis", "vmin": 0.0, "vmax": 1.0}
    )
    sc = ax.scatter(
        xy[ok, 0],
        xy[ok, 1],
        s=sizes[valid[frontier]],
        edgecolors="k",
        label="frontier (valid)",
        zorder=5,
        **colour,
    )
    ax.scatter(*xy[robot], marker="s", s=60, color="tab:red", label="robot node", zorder=6)
    if probs is not None:
        plt.colorbar(sc, ax=ax, fraction=0.046, pad=0.04, label="policy probability")
    return ax


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """A training CSV (``train_log.csv`` or ``episodes.csv``) as float columns (blank -> nan)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"training log not found: {path}")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no rows")

    def num(v: str) -> float:
        try:
            return float(v)
        except ValueError:
            return float("nan")

    return {k: np.array([num(r[k]) for r in rows]) for k in rows[0]}


def plot_training_log(log: dict[str, np.ndarray], axes=None, window: int = 5):
    """Panels over PPO updates: return and coverage (moving mean over ``window``), losses,
    approx_kl and clipfrac, explained variance, and (a fifth panel, when the log has validation
    runs) the validation coverage AUC. ``axes``: at least four (five for the validation)."""
    has_val = "val_auc" in log and np.isfinite(log["val_auc"]).any()
    if axes is None:
        _, axes = plt.subplots(1, 5 if has_val else 4, figsize=(24 if has_val else 20, 3.8))
    u = log["update"]

    def smooth(y):
        k = min(window, len(y))
        return np.convolve(y, np.ones(k) / k, mode="valid"), u[k - 1 :]

    y, x = smooth(log["mean_return"])
    axes[0].plot(x, y, label="return")
    ax2 = axes[0].twinx()
    y, x = smooth(log["mean_coverage"])
    ax2.plot(x, y, color="tab:green", label="final coverage")
    axes[0].set_title(f"episode return (blue), final coverage (green), mean of {window}")
    axes[1].plot(u, log["policy_loss"], label="policy loss")
    axes[1].plot(u, log["value_loss"], label="value loss")
    axes[1].set_yscale("symlog", linthresh=1e-3)
    axes[1].set_title("losses")
    axes[2].plot(u, log["approx_kl"], label="approx_kl")
    axes[2].plot(u, log["clipfrac"], label="clipfrac")
    axes[2].set_title("approx_kl, clipfrac")
    axes[3].plot(u, log["explained_variance"], label="explained variance")
    axes[3].set_ylim(-0.5, 1.05)
    axes[3].set_title("explained variance")
    if has_val and len(axes) > 4:
        ok = np.isfinite(log["val_auc"])
        axes[4].plot(u[ok], log["val_auc"][ok], "o-", color="tab:purple", label="validation")
        axes[4].set_title("validation coverage AUC")
    for ax in axes:
        ax.set_xlabel("PPO update")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="lower right")
    return axes
