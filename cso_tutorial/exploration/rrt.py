"""RRT-Info: an RRT planner in the known map, paths scored by information gain (UPEN-style).

The CSO paper compares with UPEN, "Uncertainty-driven Planner for Exploration and Navigation"
(Georgakis et al., ICRA 2022). UPEN grows RRT paths in the map it has built, scores each path by
the uncertainty of the *predicted* occupancy along it (the disagreement of an ensemble of learned
occupancy predictors that hallucinate the map beyond what was seen) and follows the best one.
Training such an ensemble does not fit this course's budget, so :class:`RRTInfoPolicy` (registry
name ``rrt-info``) keeps UPEN's planner and replaces the ensemble's uncertainty by the
**information gain** along the path: the unknown cells within a sensor radius of the path's
nodes. It is named for what it is, an RRT scored by information gain, not UPEN.

One decision (:meth:`RRTInfoPolicy.select`):

1. **Tree.** An RRT grows from the robot's position in the known free space: ``n_samples``
   points (default 300) drawn uniformly from the bounding box of the traversable cells by the
   policy's seeded numpy generator; each one pulls its nearest tree node at most ``step_m``
   (default 0.5 m) towards it, and the new node and edge are kept only if every cell they cross
   is traversable. Traversable is the env's map of the decision (``info["known_map"]
   ["traversable"]``): known free cells farther than the local policy's inflation (robot radius
   plus safety margin) from every known obstacle, exactly the map the FMM and the local policy
   plan on; unknown and occupied cells are blocked. An edge is checked at points half a cell
   apart, all at once with numpy. When the robot's own cell is not traversable (it stands inside
   the inflation band of a wall) the root is the nearest traversable cell centre.
2. **Score.** Every node ``v`` scores its tree path ``root -> v``:

       score(v) = gain(v) - length_cost * length(v)

   with ``gain(v)`` the area (m^2) of the unknown cells within ``sensor_range_m`` of any node of
   the path (a disc mask per node; a cell seen from several nodes counts once; default radius:
   the env's frontier-entropy radius ``info["known_map"]["r_info_m"]``, 2 m, the disc of
   ``frontier_info``) and ``length(v)`` the path's length in metres; ``length_cost`` (default
   1 m^2 per m) is the area a metre of driving must reveal to be worth it. A difference, not
   UPEN's other option, the ratio gain / length: the ratio rewards the shortest path that
   touches any unknown cell, the difference lets a longer path win when each extra metre pays
   more than ``length_cost``. The best score wins (ties: the shorter path, then the older node).
   The gains of all nodes come from one depth-first pass over the tree that marks and unmarks
   the cells each node adds.
3. **Decision.** The env's action space is a frontier row under the valid-distance mask
   ``obs["action_mask"]``: the RRT chooses *where* to go, the frontier row is how the shared env
   executes it. The best path's end maps to the valid frontier row whose goal point
   (``info["frontier_xy"]``) is nearest to it in a straight line; goal points within ``tie_tol_m``
   of the nearest tie, and the smallest geodesic ``frontier_distance_m`` wins among them (then the
   lowest row). If no cell is traversable at all (no tree) the nearest valid frontier by geodesic
   distance is taken; if no path scores above the root's own, the path's end is the root and the
   valid frontier nearest the robot is taken.

The gain is a disc count, not a visibility count (as ``frontier_info``: unknown cells behind a
wall next to a node count too). ``last_tree`` keeps the decision's tree and scores for plots and
tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mapping.disc import disc_mask
from .policies import GlobalPolicy, best_with_ties, finite_nonnegative, valid_actions

#: Registry name of the RRT information-gain planner.
RRT_INFO_NAME = "rrt-info"
#: Largest ``n_samples`` accepted (a decision's cost grows linearly with it).
MAX_SAMPLES = 100_000
#: Keys of ``info["known_map"]`` the policy reads.
KNOWN_MAP_KEYS = ("pose", "traversable", "unknown", "origin", "resolution", "r_info_m")


@dataclass
class RRTTree:
    """One decision's RRT and its path scores (node 0 is the root).

    Attributes:
        xy: ``(N, 2)`` node positions, metres.
        parent: ``(N,)`` parent node of each node, -1 for the root.
        length_m: ``(N,)`` length of the tree path root -> node, metres.
        gain_m2: ``(N,)`` area of the unknown cells within the sensor radius of the path's nodes
            (counted once), m^2.
        score: ``(N,)`` ``gain_m2 - length_cost * length_m``.
        best: The winning node.
    """

    xy: np.ndarray
    parent: np.ndarray
    length_m: np.ndarray
    gain_m2: np.ndarray
    score: np.ndarray
    best: int

    @property
    def n(self) -> int:
        return len(self.parent)

    def path(self, node: int | None = None) -> np.ndarray:
        """``(P, 2)`` node positions of the tree path root -> ``node`` (default: the best)."""
        k = self.best if node is None else int(node)
        chain = []
        while k >= 0:
            chain.append(k)
            k = int(self.parent[k])
        return self.xy[chain[::-1]]


class RRTInfoPolicy(GlobalPolicy):
    """An RRT in the known free space, the path with the best information gain minus length cost
    mapped to the nearest valid frontier row (see the module docstring).

    Based on UPEN, "Uncertainty-driven Planner for Exploration and Navigation"
    (Georgakis et al., ICRA 2022), with its ensemble of occupancy predictors replaced by
    information gain (unknown cells within ``sensor_range_m`` of the path), hence the name
    RRT-Info.

    Args:
        n_samples: RRT samples per decision, an integer in ``[1, MAX_SAMPLES]`` (the tree has
            at most ``n_samples + 1`` nodes).
        step_m: Longest edge, metres, a finite number > 0.
        length_cost: ``lambda`` of ``gain - lambda * length``, m^2 per metre, a finite number
            >= 0 (0: the largest gain wins, however far).
        sensor_range_m: Radius of the information-gain disc around each path node, metres, a
            finite number > 0; None: the env's frontier-entropy radius
            (``info["known_map"]["r_info_m"]``).
        tie_tol_m: Frontier goal points this close (metres, a finite number >= 0) to the
            nearest one tie; the geodesic distance decides among them.
        seed: Seed of the numpy generator that draws the samples (None or an integer >= 0);
            :meth:`reset` restarts it, so the same seed on the same states makes the same
            decisions.

    Attributes:
        label: ``"RRT-Info (UPEN-style)"``, for tables and plots.
        last_tree: The last decision's :class:`RRTTree` (None before the first, or when no cell
            was traversable).
        last_target_xy: The last decision's path end, metres.
    """

    name = RRT_INFO_NAME
    label = "RRT-Info (UPEN-style)"

    def __init__(
        self,
        n_samples: int = 300,
        step_m: float = 0.5,
        length_cost: float = 1.0,
        sensor_range_m: float | None = None,
        tie_tol_m: float = 0.05,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        cls = type(self).__name__
        if (
            isinstance(n_samples, bool)
            or not isinstance(n_samples, int | np.integer)
            or not 1 <= n_samples <= MAX_SAMPLES
        ):
            raise ValueError(
                f"{cls}.n_samples must be an integer in [1, {MAX_SAMPLES}], got {n_samples!r}"
            )
        self.n_samples = int(n_samples)
        self.step_m = _finite_positive(f"{cls}.step_m", step_m)
        self.length_cost = finite_nonnegative(f"{cls}.length_cost", length_cost)
        self.sensor_range_m = (
            None
            if sensor_range_m is None
            else _finite_positive(f"{cls}.sensor_range_m", sensor_range_m, "or None")
        )
        self.tie_tol_m = finite_nonnegative(f"{cls}.tie_tol_m", tie_tol_m)
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
        ):
            raise ValueError(f"{cls}.seed must be None or an integer >= 0, got {seed!r}")
        self.seed = None if seed is None else int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.last_tree: RRTTree | None = None
        self.last_target_xy: tuple[float, float] | None = None

    def reset(self) -> None:
        """Restart the sample generator from the seed and forget the last tree."""
        self.rng = np.random.default_rng(self.seed)
        self.last_tree = None
        self.last_target_xy = None

    # ------------------------------------------------------------------------- decision
    def select(self, obs: dict, info: dict) -> int:
        valid = valid_actions(obs)
        km = _known_map(info)
        d_geo = np.asarray(info["frontier_distance_m"], float)
        tree = self.plan(km)
        self.last_tree = tree
        if tree is None:  # nowhere to grow a tree: the nearest valid frontier
            self.last_target_xy = None
            rows = np.flatnonzero(valid)
            return int(rows[np.argmin(d_geo[rows])])
        end = tree.xy[tree.best]
        self.last_target_xy = (float(end[0]), float(end[1]))
        fxy = np.asarray(info["frontier_xy"], float)
        euclid = np.hypot(fxy[:, 0] - end[0], fxy[:, 1] - end[1])
        return best_with_ties(euclid, d_geo, valid, self.tie_tol_m)

    def plan(self, known_map: dict) -> RRTTree | None:
        """Grow the RRT on ``known_map`` (``info["known_map"]``) and score its paths; None when
        no cell is traversable. Draws ``n_samples`` points from the generator."""
        trav = np.asarray(known_map["traversable"], dtype=bool)
        res = float(known_map["resolution"])
        origin = (float(known_map["origin"][0]), float(known_map["origin"][1]))
        x, y = float(known_map["pose"][0]), float(known_map["pose"][1])
        root = _root(trav, (x, y), origin, res)
        if root is None:
            return None
        xy, parent, length = self._grow(trav, root, origin, res)
        radius_m = self.sensor_range_m
        if radius_m is None:
            radius_m = float(known_map["r_info_m"])
        unknown = np.asarray(known_map["unknown"], dtype=bool)
        ij = _cells(xy, origin, res)
        gain = path_gains(ij, parent, unknown, radius_m / res) * res**2
        score = gain - self.length_cost * length
        best = int(np.lexsort((np.arange(len(score)), length, -score))[0])
        return RRTTree(xy, parent, length, gain, score, best)

    def _grow(
        self, trav: np.ndarray, root: tuple[float, float], origin: tuple[float, float], res: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The RRT: ``(xy (N, 2), parent (N,), length_m (N,))``, node 0 the root."""
        rows, cols = np.flatnonzero(trav.any(axis=1)), np.flatnonzero(trav.any(axis=0))
        lo = (origin[0] + cols[0] * res, origin[1] + rows[0] * res)
        hi = (origin[0] + (cols[-1] + 1) * res, origin[1] + (rows[-1] + 1) * res)
        samples = self.rng.uniform(lo, hi, size=(self.n_samples, 2))
        n = self.n_samples + 1
        xy = np.empty((n, 2))
        parent = np.full(n, -1, dtype=np.int64)
        length = np.zeros(n)
        xy[0] = root
        k = 1
        for s in samples:
            diff = xy[:k] - s
            near = int(np.argmin(np.einsum("ij,ij->i", diff, diff)))
            a = xy[near]
            v = s - a
            dist = math.hypot(v[0], v[1])
            if dist < 1e-9:
                continue
            b = a + v * min(1.0, self.step_m / dist)
            if not _segment_free(trav, a, b, origin, res):
                continue
            xy[k], parent[k] = b, near
            length[k] = length[near] + min(dist, self.step_m)
            k += 1
        return xy[:k].copy(), parent[:k].copy(), length[:k].copy()


# ----------------------------------------------------------------------------- helpers
def _finite_positive(name: str, value, extra: str = "") -> float:
    """``value`` as a float if it is a finite real number > 0, else a ValueError naming
    ``name`` and the allowed range."""
    real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    if not (real and math.isfinite(value) and value > 0):
        allowed = "a finite number > 0" + (f" {extra}" if extra else "")
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return float(value)


def _known_map(info: dict) -> dict:
    """``info["known_map"]``, checked for the keys the policy reads."""
    km = info.get("known_map")
    if not isinstance(km, dict) or any(k not in km for k in KNOWN_MAP_KEYS):
        raise ValueError(
            "RRTInfoPolicy needs info['known_map'] with keys "
            f"{', '.join(KNOWN_MAP_KEYS)} (ExplorationEnv's info has it)"
        )
    return km


def _cells(xy: np.ndarray, origin: tuple[float, float], res: float) -> np.ndarray:
    """``(N, 2)`` cell indices ``(i, j)`` of world points (the FloorPlan convention)."""
    i = np.floor((xy[:, 1] - origin[1]) / res).astype(np.int64)
    j = np.floor((xy[:, 0] - origin[0]) / res).astype(np.int64)
    return np.stack([i, j], axis=1)


def _root(
    trav: np.ndarray, xy: tuple[float, float], origin: tuple[float, float], res: float
) -> tuple[float, float] | None:
    """The tree's root: the robot's position if its cell is traversable, else the nearest
    traversable cell centre; None if no cell is traversable."""
    (i, j), (h, w) = _cells(np.asarray([xy]), origin, res)[0], trav.shape
    if 0 <= i < h and 0 <= j < w and trav[i, j]:
        return xy
    ii, jj = np.nonzero(trav)
    if ii.size == 0:
        return None
    cx = origin[0] + (jj + 0.5) * res
    cy = origin[1] + (ii + 0.5) * res
    k = int(np.argmin((cx - xy[0]) ** 2 + (cy - xy[1]) ** 2))
    return float(cx[k]), float(cy[k])


def _segment_free(
    trav: np.ndarray, a: np.ndarray, b: np.ndarray, origin: tuple[float, float], res: float
) -> bool:
    """True when every point of segment ``a -> b``, sampled half a cell apart (both ends
    included), lies in a traversable cell inside the grid."""
    m = max(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / (0.5 * res)), 1)
    t = np.linspace(0.0, 1.0, m + 1)[:, None]
    ij = _cells(a + t * (b - a), origin, res)
    h, w = trav.shape
    i, j = ij[:, 0], ij[:, 1]
    if not ((i >= 0) & (i < h) & (j >= 0) & (j < w)).all():
        return False
    return bool(trav[i, j].all())


def path_gains(
    ij: np.ndarray, parent: np.ndarray, unknown: np.ndarray, radius_cells: float
) -> np.ndarray:
    """``(N,)`` number of unknown cells within ``radius_cells`` of any node on each node's tree
    path (root included; a cell counts once per path).

    One depth-first pass: entering a node marks the unknown cells of its disc that no ancestor
    marked (their count is the node's gain over its parent's), leaving it unmarks them.
    """
    mask = disc_mask(radius_cells)
    r = mask.shape[0] // 2
    padded = np.zeros((unknown.shape[0] + 2 * r, unknown.shape[1] + 2 * r), dtype=bool)
    padded[r : r + unknown.shape[0], r : r + unknown.shape[1]] = unknown
    seen = np.zeros_like(padded)
    n = len(parent)
    children: list[list[int]] = [[] for _ in range(n)]
    for k in range(1, n):
        children[int(parent[k])].append(k)
    gain = np.zeros(n)
    added: dict[int, np.ndarray] = {}
    stack: list[tuple[int, bool]] = [(0, True)]
    side = 2 * r + 1
    while stack:
        k, entering = stack.pop()
        # Node cell (i, j) is padded cell (i + r, j + r): its disc window starts at (i, j).
        i, j = int(ij[k, 0]), int(ij[k, 1])
        win = (slice(i, i + side), slice(j, j + side))
        if entering:
            new = mask & padded[win] & ~seen[win]
            seen[win] |= new
            gain[k] = (gain[parent[k]] if k else 0.0) + np.count_nonzero(new)
            added[k] = new
            stack.append((k, False))
            stack.extend((c, True) for c in reversed(children[k]))
        else:
            seen[win] &= ~added.pop(k)
    return gain


def make_rrt_policy(seed: int | None = None, **kwargs) -> RRTInfoPolicy:
    """Registry factory of :class:`RRTInfoPolicy` (``make_policy("rrt-info")``): UPEN's RRT
    planner ("Uncertainty-driven Planner for Exploration and Navigation", Georgakis et al.,
    ICRA 2022) with the occupancy-predictor ensemble replaced by information gain."""
    return RRTInfoPolicy(seed=seed, **kwargs)


__all__ = ["KNOWN_MAP_KEYS", "RRT_INFO_NAME", "RRTInfoPolicy", "RRTTree", "make_rrt_policy"]
