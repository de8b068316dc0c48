"""Reference solutions of notebook 01 (the world: floor plans, robots and lidar).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.world.exercises`` and compare an answer with the library, not with this file.
"""

import math


def ray_box(x, y, angle, box):
    """Exercise 01.1: distance along the ray to the box ``(xmin, ymin, xmax, ymax)``; inf on a
    miss (the slab method)."""
    d = (math.cos(angle), math.sin(angle))
    p = (x, y)
    near, far = -math.inf, math.inf
    for axis in (0, 1):
        lo, hi = box[axis], box[axis + 2]
        if d[axis] == 0.0:  # parallel to this slab: inside it for every t, or never
            if not lo <= p[axis] <= hi:
                return math.inf
            continue
        t0, t1 = (lo - p[axis]) / d[axis], (hi - p[axis]) / d[axis]
        near, far = max(near, min(t0, t1)), min(far, max(t0, t1))
    if near > far or far < 0:
        return math.inf
    return max(near, 0.0)


def diff_drive(pose, v, w, dt):
    """Exercise 01.2: the pose after holding ``(v, w)`` for ``dt`` seconds, exactly."""
    x, y, th = pose
    if w == 0:  # a straight segment
        return (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th)
    r = v / w  # a circular arc of radius |r| around the instantaneous centre
    return (
        x + r * (math.sin(th + w * dt) - math.sin(th)),
        y - r * (math.cos(th + w * dt) - math.cos(th)),
        th + w * dt,
    )


def pixel_class(grey, negate, occupied_thresh, free_thresh):
    """Exercise 01.3: 0 free, 1 occupied, -1 unknown, as map_server's trinary mode reads a pixel."""
    p = grey / 255 if negate else (255 - grey) / 255
    if p > occupied_thresh:
        return 1
    if p < free_thresh:
        return 0
    return -1
