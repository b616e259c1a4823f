"""Time parameterisation of a joint-space path with TOPP-RA (toppra), under velocity and acceleration limits.

TOPP-RA computes the time-optimal speed profile along a path: a well-kept library is better here than a
hand-written trapezoid per segment. The path is a cubic spline through the waypoints, parameterised by
cumulative joint-space arc length; TOPP-RA's grid is the waypoints themselves, so every waypoint gets its own
time stamp, velocity and acceleration and the positions are the waypoints exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import TrajectoryError

MIN_SEGMENT_RAD = 1e-9
MIN_GRID_POINTS = 5


@dataclass(frozen=True)
class TimedPath:
    positions: np.ndarray  # (K, n) rad
    velocities: np.ndarray  # (K, n) rad/s
    accelerations: np.ndarray  # (K, n) rad/s^2
    times: np.ndarray  # (K,) s


def dedupe(path: np.ndarray) -> np.ndarray:
    keep = [0]
    for i in range(1, len(path)):
        if np.linalg.norm(path[i] - path[keep[-1]]) > MIN_SEGMENT_RAD:
            keep.append(i)
    return path[keep]


def time_parameterize(path: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, *, safety: float = 0.98) -> TimedPath:
    """Time stamps for ``path`` (K, n) respecting |v| <= safety v_max and |a| <= safety a_max."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    path = dedupe(np.asarray(path, dtype=float))
    n = path.shape[1]
    if len(path) == 1:
        z = np.zeros((1, n))
        return TimedPath(path, z, z.copy(), np.zeros(1))
    if len(path) < MIN_GRID_POINTS:  # TOPP-RA needs a grid: split a lone segment into equal straight pieces
        path = np.linspace(path[0], path[-1], MIN_GRID_POINTS)
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    spline = ta.SplineInterpolator(ss, path)
    v = safety * np.asarray(v_max, float)
    a = safety * np.asarray(a_max, float)
    ta.setup_logging("WARNING")
    instance = algo.TOPPRA([constraint.JointVelocityConstraint(np.c_[-v, v]),
                            constraint.JointAccelerationConstraint(np.c_[-a, a])],
                           spline, gridpoints=ss, parametrizer="ParametrizeConstAccel")
    sdd, sd, _ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or sdd is None or not np.all(np.isfinite(sd)):
        raise TrajectoryError("time parameterisation failed (TOPP-RA found no feasible speed profile)")
    sd = np.maximum(sd, 0.0)
    ds = np.diff(ss)
    dt = 2.0 * ds / np.maximum(sd[:-1] + sd[1:], 1e-12)  # constant acceleration within a segment
    times = np.concatenate([[0.0], np.cumsum(dt)])
    d1 = spline(ss, 1)
    d2 = spline(ss, 2)
    sdd_full = np.concatenate([sdd, [sdd[-1] if len(sdd) else 0.0]])
    vel = d1 * sd[:, None]
    acc = d2 * (sd**2)[:, None] + d1 * sdd_full[:, None]
    vel[0] = 0.0
    vel[-1] = 0.0
    return TimedPath(path, vel, acc, times)
