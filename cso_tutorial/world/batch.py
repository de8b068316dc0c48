"""Many worlds stepped and scanned in one numpy pass: the fast path of batched training envs.

:meth:`World.step <cso_tutorial.world.sim.World.step>` and :meth:`World.scan
<cso_tutorial.world.sim.World.scan>` cost a few hundred microseconds each, most of it Python and
numpy call overhead on small arrays (a pymunk substep callback, a slab test over 61 beams). A
training loop that steps 16 envs pays it 16 times per step. :func:`drive` and :func:`scan` do the
same for a list of worlds at once:

* :func:`drive` integrates the diff-drive kinematics exactly as pymunk does with the velocity set
  in ``velocity_func`` (per substep: move with the velocity set from the heading at the start of
  the substep, turn, set the velocity from the new heading) and tests the footprint against the
  plan's boxes and circles after every substep (separating axes; the circle test of
  :meth:`World.circle_overlap <cso_tutorial.world.sim.World.circle_overlap>`). Without contact the
  pose is pymunk's to rounding (``tests/test_world_batch.py`` checks 1e-9 m). With contact it
  differs on purpose: pymunk's solver would push the robot along the wall, here the robot stops at
  its last free substep pose, and ``collided`` is True. The navigation envs end the episode on
  any contact, so the pose after it is never driven from. One trace of a contact does carry
  over: pymunk keeps the contact of the last substep until its next step, even across a
  ``reset`` in the same world, and ``World.step`` then lets the command act from the second
  substep only; :func:`drive` reproduces that latency, but not the contact impulse pymunk still
  applies in that substep, so the first step of an episode after one that ended in contact in the
  same world differs from pymunk's by millimetres.
* :func:`scan` casts every world's lidar with the beam-box pairs that can hit (the sparse slab
  test of :class:`~cso_tutorial.world.lidar.RayCaster`, for all worlds together) and the circles
  densely; the ranges equal each world's own ``scan().ranges`` (noise-free lidars only).

Both keep each world's pymunk body at the new pose (:meth:`World.place`), so ``world.pose`` and
everything reading it (rendering, a reset, a teacher) see the batched motion.
"""

from __future__ import annotations

import math

import numpy as np

from .lidar import TINY, beam_pairs
from .sim import StepResult, World, wrap_angle

#: Extra reach (metres) of the contact test's box filter beyond the footprint's half diagonal and
#: the step's travel.
_CONTACT_MARGIN = 0.05


class _Stack:
    """The boxes and circles of a list of worlds, stacked with the index of their world."""

    def __init__(self, worlds: list[World]) -> None:
        _check_same_kind(worlds)
        self.worlds = list(worlds)  # kept alive, so their ids stay theirs while cached
        boxes = [np.asarray(w.plan.boxes, float).reshape(-1, 4) for w in worlds]
        circles = [np.asarray(w.plan.circles, float).reshape(-1, 3) for w in worlds]
        self.box_env = np.repeat(np.arange(len(worlds)), [len(b) for b in boxes])
        self.circle_env = np.repeat(np.arange(len(worlds)), [len(c) for c in circles])
        b = np.concatenate(boxes) if boxes else np.zeros((0, 4))
        c = np.concatenate(circles) if circles else np.zeros((0, 3))
        self.x0, self.y0, self.x1, self.y1 = (b[:, k].copy() for k in range(4))
        self.cx, self.cy, self.cr = (c[:, k].copy() for k in range(3))


_CACHE: dict[tuple, _Stack] = {}


def _stack(worlds: list[World]) -> _Stack:
    """The (cached) :class:`_Stack` of ``worlds``; rebuilt when any world changes."""
    key = tuple(map(id, worlds))
    stack = _CACHE.get(key)
    if stack is None:
        _CACHE.clear()  # one batch of envs at a time: keep only the newest
        stack = _CACHE[key] = _Stack(worlds)
    return stack


def _check_same_kind(worlds: list[World]) -> World:
    if not worlds:
        raise ValueError("drive and scan need at least one world")
    first = worlds[0]
    for w in worlds[1:]:
        if (w.robot, w.dt, w.substeps) != (first.robot, first.dt, first.substeps) or (
            (w.lidar is None) != (first.lidar is None)
            or (
                w.lidar is not None
                and (w.lidar.spec, w.lidar.offset) != (first.lidar.spec, first.lidar.offset)
            )
        ):
            raise ValueError("batched worlds must share the robot, dt, substeps and lidar")
    return first


def _near(env: np.ndarray, x0, y0, x1, y1, px: np.ndarray, py: np.ndarray, reach: float):
    """Indices of the boxes (of world ``env[k]``) within ``reach`` of that world's ``(px, py)``."""
    qx, qy = px[env], py[env]
    dx = np.maximum(np.maximum(x0 - qx, qx - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - qy, qy - y1), 0.0)
    return np.flatnonzero(dx * dx + dy * dy <= reach * reach)


def _contacts(stack: _Stack, xs, ys, as_, x_start, y_start, robot, travel: float) -> np.ndarray:
    """``(steps, n)``: True where world ``i``'s footprint at substep pose ``k`` overlaps a box or
    a circle of its plan (separating axes for the boxes, the exact signed distance for circles).

    Args:
        xs, ys, as_: ``(steps, n)`` substep poses.
        x_start, y_start: ``(n,)`` positions before the step (the filter's centre).
        travel: Largest distance the centre moves in the step, metres.
    """
    steps, n = xs.shape
    hit = np.zeros((steps, n), dtype=bool)
    hl, hw = 0.5 * robot.length, 0.5 * robot.width
    reach = math.hypot(hl, hw) + travel + _CONTACT_MARGIN
    c, s = np.cos(as_), np.sin(as_)
    near = _near(stack.box_env, stack.x0, stack.y0, stack.x1, stack.y1, x_start, y_start, reach)
    if near.size:
        e = stack.box_env[near]
        x0, y0, x1, y1 = stack.x0[near], stack.y0[near], stack.x1[near], stack.y1[near]
        bx, by = 0.5 * (x1 - x0), 0.5 * (y1 - y0)  # (m,) boxes, against (steps, m) poses
        ddx, ddy = 0.5 * (x0 + x1) - xs[:, e], 0.5 * (y0 + y1) - ys[:, e]
        ce, se = c[:, e], s[:, e]
        ca, sa = np.abs(ce), np.abs(se)
        sep = np.abs(ddx) > bx + hl * ca + hw * sa
        sep |= np.abs(ddy) > by + hl * sa + hw * ca
        sep |= np.abs(ddx * ce + ddy * se) > hl + bx * ca + by * sa
        sep |= np.abs(-ddx * se + ddy * ce) > hw + bx * sa + by * ca
        for k in range(steps):
            hit[k, e[~sep[k]]] = True
    if len(stack.circle_env):
        e = stack.circle_env
        ddx, ddy = stack.cx - xs[:, e], stack.cy - ys[:, e]
        ce, se = c[:, e], s[:, e]
        u, v = ce * ddx + se * ddy, -se * ddx + ce * ddy  # centres in the robot frame
        ux, vy = np.abs(u) - hl, np.abs(v) - hw
        outside = np.hypot(np.maximum(ux, 0.0), np.maximum(vy, 0.0))
        signed = outside + np.minimum(np.maximum(ux, vy), 0.0)
        over = stack.cr - signed > 0.0
        for k in range(steps):
            hit[k, e[over[k]]] = True
    return hit


def _raw_poses(worlds: list[World]) -> np.ndarray:
    """``(n, 3)`` body positions and (unwrapped) angles."""
    out = np.empty((len(worlds), 3))
    for i, world in enumerate(worlds):
        body = world.body
        (out[i, 0], out[i, 1]), out[i, 2] = body.position, body.angle
    return out


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def drive(worlds: list[World], v, w) -> list[StepResult]:
    """Step every world ``i`` with the command ``(v[i], w[i])`` for its ``dt`` (see the module).

    Args:
        worlds: Worlds sharing the robot, ``dt`` and substeps.
        v, w: ``(n,)`` linear (m/s) and angular (rad/s) speeds, clipped to the robot's limits.

    Returns:
        One :class:`~cso_tutorial.world.sim.StepResult` per world, as ``World.step`` returns.
    """
    stack = _stack(worlds)
    first = worlds[0]
    robot, n = first.robot, len(worlds)
    v = np.clip(np.asarray(v, float).reshape(n), robot.v_min, robot.v_max)
    w = np.clip(np.asarray(w, float).reshape(n), -robot.w_max, robot.w_max)
    start = _raw_poses(worlds)
    x, y, a = start[:, 0], start[:, 1], start[:, 2]
    x_start, y_start = x, y
    sub, steps = first.dt / first.substeps, first.substeps
    # World.step sets the command before the first substep unless the robot touched a wall at
    # the end of its last step (pymunk's stale contact, still there after a reset, which leaves
    # the body at rest): then the command acts from the second substep on
    late = np.array([getattr(world, "_batch_contact", False) for world in worlds])
    xs, ys, as_ = np.empty((steps, n)), np.empty((steps, n)), np.empty((steps, n))
    for k in range(steps):
        vk, wk = (np.where(late, 0.0, v), np.where(late, 0.0, w)) if k == 0 else (v, w)
        x = x + vk * np.cos(a) * sub
        y = y + vk * np.sin(a) * sub
        a = a + wk * sub
        xs[k], ys[k], as_[k] = x, y, a
    travel = float(np.abs(v).max()) * first.dt
    hit = _contacts(stack, xs, ys, as_, x_start, y_start, robot, travel)
    collided = hit.any(axis=0)
    first_hit = np.where(collided, hit.argmax(axis=0), steps)  # substeps driven freely
    full = np.vstack([start[None], np.stack([xs, ys, as_], axis=-1)])  # (steps + 1, n, 3)
    end = full[first_hit, np.arange(n)].tolist()  # the last free pose
    dist = (np.abs(v) * sub * (first_hit - (late & (first_hit > 0)))).tolist()
    hits = collided.tolist()
    results = []
    for i, world in enumerate(worlds):
        px, py, pa = end[i]
        body = world.body
        body.position = (px, py)
        body.angle = pa
        world.space.reindex_shapes_for_body(body)
        world._batch_contact = hits[i]
        results.append(StepResult((px, py, _wrap(pa)), hits[i], dist[i]))
    return results


def scan(worlds: list[World]) -> np.ndarray:
    """``(n, beams)`` lidar ranges of every world at its current pose (metres), equal to each
    world's ``scan().ranges``."""
    stack = _stack(worlds)
    first = worlds[0]
    if first.lidar is None:
        raise ValueError("these worlds have no lidar")
    lidar, n = first.lidar, len(worlds)
    spec, angles = lidar.spec, lidar.angles
    b = angles.size
    pose = _raw_poses(worlds)
    th = wrap_angle(pose[:, 2])  # as World.pose reports it, so the rays are bit for bit its own
    lx = pose[:, 0] + lidar.offset * np.cos(th)
    ly = pose[:, 1] + lidar.offset * np.sin(th)
    directions = th[:, None] + angles[None, :]
    cos, sin = np.cos(directions), np.sin(directions)
    cos = np.where(cos == 0.0, TINY, cos)
    sin = np.where(sin == 0.0, TINY, sin)
    inv_x, inv_y = 1.0 / cos, 1.0 / sin
    out = np.full(n * b, np.inf)
    if len(stack.box_env):
        e = stack.box_env
        ox, oy = lx[e], ly[e]
        x0, y0, x1, y1 = stack.x0, stack.y0, stack.x1, stack.y1
        step = float(angles[1] - angles[0])
        cen = np.arctan2(0.5 * (y0 + y1) - oy, 0.5 * (x0 + x1) - ox)
        corners = np.arctan2(
            np.stack([y0, y0, y1, y1], 1) - oy[:, None], np.stack([x0, x1, x0, x1], 1) - ox[:, None]
        )
        dev = (corners - cen[:, None] + np.pi) % (2 * np.pi) - np.pi
        lo, hi = dev.min(axis=1), dev.max(axis=1)
        inside = (x0 <= ox) & (ox <= x1) & (y0 <= oy) & (oy <= y1)
        lo[inside], hi[inside] = -np.pi, np.pi
        rel = (cen - directions[e, 0]) % (2 * np.pi)
        pair_box, beam = beam_pairs(rel, lo, hi, step, b)
        pe = e[pair_box]
        ix, iy = inv_x[pe, beam], inv_y[pe, beam]
        px, py = lx[pe], ly[pe]
        tx1, tx2 = (x0[pair_box] - px) * ix, (x1[pair_box] - px) * ix
        ty1, ty2 = (y0[pair_box] - py) * iy, (y1[pair_box] - py) * iy
        t_near = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
        t_far = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
        t = np.where((t_near <= t_far) & (t_far >= 0.0), np.maximum(t_near, 0.0), np.inf)
        np.minimum.at(out, pe * b + beam, t)
    if len(stack.circle_env):
        e = stack.circle_env
        ox = (lx[e] - stack.cx)[:, None]
        oy = (ly[e] - stack.cy)[:, None]
        c, s = cos[e], sin[e]
        bb = c * ox + s * oy
        cc = ox * ox + oy * oy - (stack.cr**2)[:, None]
        disc = bb * bb - cc
        root = np.sqrt(np.maximum(disc, 0.0))
        t = -bb - root
        t = np.where(cc < 0.0, 0.0, t)  # starts inside
        t = np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)
        idx = (e[:, None] * b + np.arange(b)[None, :]).ravel()
        np.minimum.at(out, idx, t.ravel())
    return np.clip(out.reshape(n, b), spec.range_min, spec.range_max)
