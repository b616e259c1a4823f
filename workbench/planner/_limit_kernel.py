"""The joint-limit damper rows of ``limits.JointLimitDamper.rows`` in one compiled loop (numba, cached on disk),
the per-iteration step bounds of ``limits.step_bounds``, and those bounds with the goal step of
``task.goal_step`` in one call (``goal_and_bounds``: each is a few microseconds of Python or of a call's entry).

The numpy form builds them with a dozen array operations (about 12 µs when a joint is near a limit, which on
the bookshelf problems is most iterations); this loop writes the same rows in about 1 µs. Same arithmetic,
same row order (the rows toward the lower limits first, then toward the upper ones, by joint).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit("Tuple((float64[:, :], float64[:]))(float64[:], float64[:], float64[:], float64, float64, float64[:])",
      cache=True)
def limit_rows(q, lower, upper, xi_rad, d_i_rad, d_s_rad):
    nv = q.shape[0]
    n = 0
    for j in range(nv):
        if q[j] - lower[j] < d_i_rad:
            n += 1
        if upper[j] - q[j] < d_i_rad:
            n += 1
    G = np.zeros((n, nv))
    h = np.empty(n)
    r = 0
    for side in range(2):
        for j in range(nv):
            dist = q[j] - lower[j] if side == 0 else upper[j] - q[j]
            if dist < d_i_rad:
                G[r, j] = -1.0 if side == 0 else 1.0  # -dq_j (toward lower), +dq_j (toward upper)
                h[r] = xi_rad * (dist - d_s_rad[j]) / (d_i_rad - d_s_rad[j])
                r += 1
    return G, h


@njit("Tuple((float64[:], float64[:]))(float64[:], float64[:], float64[:], float64)", cache=True)
def step_bounds(q, lower, upper, step_rad):
    """``limits.step_bounds``: |dq_j| <= step_rad within the position limits, 0 always allowed (rad)."""
    nv = q.shape[0]
    lb = np.empty(nv)
    ub = np.empty(nv)
    for j in range(nv):
        lb[j] = min(max(-step_rad, lower[j] - q[j]), 0.0)
        ub[j] = max(min(step_rad, upper[j] - q[j]), 0.0)
    return lb, ub


@njit("Tuple((float64[:], float64[:], float64[:]))(float64[:], float64[:], float64[:], float64[:], float64)",
      cache=True)
def goal_and_bounds(q, target, lower, upper, step_rad):
    """(``task.goal_step(q, target, step_rad)``, then ``step_bounds``'s lb and ub), the same arithmetic: the
    step along the straight line to ``target`` whose largest joint moves min(step_rad, max_i |q_i - target_i|)
    (eq. 2, 3, 6), and |dq_j| <= step_rad within the position limits (rad)."""
    nv = q.shape[0]
    goal = np.zeros(nv)
    largest = 0.0
    for j in range(nv):
        largest = max(largest, abs(q[j] - target[j]))
    if largest >= 1e-12:
        scale = min(step_rad, largest)
        for j in range(nv):
            goal[j] = -(q[j] - target[j]) / largest * scale
    lb, ub = step_bounds(q, lower, upper, step_rad)
    return goal, lb, ub
