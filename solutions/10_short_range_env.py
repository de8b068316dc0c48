"""Reference solutions of notebook 10 (the short-range navigation environment).

Plain functions for the notebook's exercises; the checkers live in
``cso_tutorial.navigation.exercises`` and compare an answer with the env, not with this file.
"""

import math


def denormalise(a):
    """Exercise 10.1: a normalised action to (v, w); v_max = w_max = 1 for the Pioneer 3-AT."""
    return (float(a[0]) + 1.0) / 2.0 * 1.0, float(a[1]) * 1.0


def goal_polar(pose, goal):
    """Exercise 10.2: (r / 10, theta / pi), theta in the robot frame, wrapped to [-pi, pi)."""
    x, y, th = pose
    dx, dy = goal[0] - x, goal[1] - y
    bearing = (math.atan2(dy, dx) - th + math.pi) % (2 * math.pi) - math.pi
    return math.hypot(dx, dy) / 10.0, bearing / math.pi


def sparse_reward(distance, min_range, contact):
    """Exercise 10.3: (reward, terminated); a collision is judged before the goal."""
    if min_range < 0.25 or contact:
        return -1.0, True
    if distance < 0.4:
        return 1.0, True
    return 0.0, False
