"""What an exploration env shows of its state: the observation, the info dict, a snapshot.

:func:`observation` builds the CSO policy's input (sizes and scale in :mod:`.observation`): the
critic's map channels, the frontier and explored-path nodes, their distances and the action
mask; :func:`info` the info dict the greedy policies read; :func:`snapshot` what a picture
needs. Each reads an :class:`~.drive.Explorer` (the env's or the decision model's) and
changes nothing.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..mapping.channels import critic_channels
from .decision import Decision
from .drive import Explorer
from .observation import (
    F_MAX,
    MAP_POOL,
    N_MAX,
    NODE_FEATURES,
    P_MAX,
    UNREACHABLE_M,
    XY_SCALE_M,
    empty_map,
)


def action_mask(decision: Decision | None) -> np.ndarray:
    """``(F_MAX,)`` bool, the valid frontier rows of ``decision`` (all False for None)."""
    mask = np.zeros(F_MAX, dtype=bool)
    if decision is not None:
        mask[: decision.n] = decision.valid
    return mask


def observation(ex: Explorer) -> tuple[dict[str, np.ndarray], float]:
    """The env's observation of ``ex``'s current decision (see the env's Observation Space),
    and the wall time it took to build, ms."""
    t0 = time.perf_counter()
    cfg, st = ex.config, ex.state
    dec = st.decision
    x, y, _ = ex.world.pose
    nodes = np.zeros((N_MAX, len(NODE_FEATURES)), np.float32)
    node_mask = np.zeros(N_MAX, np.int8)
    xy = np.full((N_MAX, 2), np.nan)
    n = dec.n
    xy[:n] = dec.goal_xy
    nodes[:n, 2] = 1.0
    nodes[:n, 4] = dec.info_bits_m2 / (math.pi * cfg.r_info_m**2)
    node_mask[:n] = 1
    path = np.asarray(st.path_nodes[-P_MAX:])
    p = len(path)
    xy[F_MAX : F_MAX + p] = path
    xy[F_MAX + p - 1] = (x, y)
    nodes[F_MAX + p - 1, 3] = 1.0
    node_mask[F_MAX : F_MAX + p] = 1
    real = node_mask.astype(bool)
    nodes[real, 0] = (xy[real, 0] - x) / XY_SCALE_M
    nodes[real, 1] = (xy[real, 1] - y) / XY_SCALE_M
    edges = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    robot = F_MAX + p - 1
    geo = np.where(np.isfinite(dec.distance_m), dec.distance_m, UNREACHABLE_M)
    edges[robot, :n] = geo
    edges[:n, robot] = geo
    edges = np.where(np.isfinite(edges), np.minimum(edges, UNREACHABLE_M), UNREACHABLE_M)
    if cfg.map_channels:
        map_obs = critic_channels(  # == max_pool(full canvas, MAP_POOL), in one pass
            st.grid,
            ex.plan.reachable,
            ex.world.pose,
            np.asarray(st.trajectory),
            dec.frontier,
            pool=MAP_POOL,
        )
    else:
        map_obs = empty_map()
    map_ms = (time.perf_counter() - t0) * 1e3
    obs = {
        "map": map_obs.astype(np.float32, copy=False),
        "nodes": nodes,
        "node_mask": node_mask,
        "edges": edges.astype(np.float32),
        "action_mask": action_mask(dec).astype(np.int8),
    }
    return obs, map_ms


def info(ex: Explorer, map_ms: float) -> dict:
    """The env's info dict of ``ex``'s current decision (see the env's Info section), with
    ``map_ms`` the wall time of the last observation, ms."""
    st = ex.state
    dec = st.decision
    n = dec.n

    def pad(a: np.ndarray, fill: float) -> np.ndarray:
        out = np.full((F_MAX, *a.shape[1:]), fill, dtype=np.float64)
        out[:n] = a
        return out

    return {
        "action_mask": action_mask(dec).astype(np.int8),
        "frontier_distance_m": pad(dec.distance_m, np.inf),
        "frontier_info": pad(dec.info_bits_m2, 0.0),
        "frontier_size_m": pad(dec.size_m, 0.0),
        "frontier_xy": pad(dec.goal_xy, 0.0),
        "n_frontiers": n,
        "coverage": ex.coverage(),
        "explored_m2": st.grid.explored_area_m2(),
        "path_m": st.path_m,
        "steps": st.steps,
        "global_steps": st.global_steps,
        "planning_ms": dec.state_ms,
        "map_ms": map_ms,
        "known_map": {
            "pose": tuple(float(v) for v in ex.world.pose),
            "traversable": dec.traversable,
            "unknown": st.grid.unknown,
            "origin": st.grid.origin,
            "resolution": st.grid.resolution,
            "r_info_m": float(ex.config.r_info_m),
        },
    }


def snapshot(ex: Explorer) -> dict:
    """What a picture of the current state needs (small: int8 map states and points)."""
    st = ex.state
    states = np.full(st.grid.shape, -1, np.int8)
    states[st.grid.free] = 0
    states[st.grid.occupied] = 1
    dec = st.decision
    return {
        "states": states,
        "extent": st.grid.extent,
        "trajectory": np.asarray(st.trajectory),
        "frontier_xy": dec.goal_xy.copy(),
        "valid": dec.valid.copy(),
        "goal_xy": st.last_goal_xy,
        "pose": ex.world.pose,
        "coverage": ex.coverage(),
        "steps": st.steps,
        "robot": ex.config.robot,
    }
