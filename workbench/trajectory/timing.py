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


# The executed motion (the controller's quintic through each point's position, velocity and acceleration) must
# stay this close to the straight segments the planner and the verifier check: joint-space distance, rad. About
# 1 mm of robot-point motion for the Panda (the verifier measures the metre figure); goals in MotionBenchMaker
# problems leave 3-5 mm of clearance.
EXECUTED_DEVIATION_BOUND_RAD = 5e-4
MAX_REFINEMENT_ROUNDS = 12
AT_LIMIT_RAD = 1e-6  # a waypoint this close to a joint limit is on it (the planner's paths touch limits exactly)
LIMIT_EXCESS_TOL_RAD = 1e-7  # the verifier allows 1e-6 rad beyond a joint limit; the export keeps 10x inside


def _rest_at_limits(timed: TimedPath, lower: np.ndarray, upper: np.ndarray) -> TimedPath:
    """A joint on (within ``AT_LIMIT_RAD`` of) its limit at a point is at rest there: velocity and acceleration
    0. The spline through waypoints that run along a limit overshoots it, and so does the quintic; a joint at
    rest on its limit does not (the verifier checks the executed curve's exact extremes either way)."""
    q = timed.positions
    at = (q <= lower + AT_LIMIT_RAD) | (q >= upper - AT_LIMIT_RAD)
    if not at.any():
        return timed
    vel, acc = timed.velocities.copy(), timed.accelerations.copy()
    vel[at] = 0.0
    acc[at] = 0.0
    return TimedPath(q, vel, acc, timed.times)


def executable_timing(path: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, *,
                      lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                      bound_rad: float = EXECUTED_DEVIATION_BOUND_RAD,
                      max_rounds: int = MAX_REFINEMENT_ROUNDS) -> tuple[TimedPath, np.ndarray]:
    """Time ``path`` so that the executed quintic stays within ``bound_rad`` of the straight segments (and,
    given ``lower``/``upper``, within the joint limits: a path that touches a limit would otherwise be executed
    slightly beyond it).

    Each round times the path with TOP-RA, measures per interval the largest distance between the quintic and
    its straight segment, and inserts the midpoint of every offending interval and of its two neighbours (a
    point *on* the checked segment, so the checked path is unchanged; the spline through denser points bends
    closer to it). Returns the timed path and its per-interval deviation (rad). Raises ``TrajectoryError``
    if the bound is still exceeded after ``max_rounds`` rounds.
    """
    from workbench.trajectory.quintic import deviation_per_interval, limit_excess_per_interval

    path = dedupe(np.asarray(path, dtype=float))
    for _ in range(max_rounds + 1):
        timed = time_parameterize(path, v_max, a_max)
        dev = deviation_per_interval(timed.positions, timed.velocities, timed.accelerations, timed.times)
        bad_mask = dev > bound_rad
        if lower is not None and upper is not None:
            excess = limit_excess_per_interval(timed.positions, timed.velocities, timed.accelerations,
                                               timed.times, lower, upper)
            if not bad_mask.any() and excess.max(initial=0.0) > LIMIT_EXCESS_TOL_RAD:
                rested = _rest_at_limits(timed, lower, upper)  # first try: joints on a limit at rest there
                r_dev = deviation_per_interval(rested.positions, rested.velocities, rested.accelerations,
                                               rested.times)
                r_exc = limit_excess_per_interval(rested.positions, rested.velocities, rested.accelerations,
                                                  rested.times, lower, upper)
                if r_dev.max(initial=0.0) <= bound_rad and r_exc.max(initial=0.0) <= LIMIT_EXCESS_TOL_RAD:
                    return rested, r_dev
            bad_mask |= excess > LIMIT_EXCESS_TOL_RAD
        bad = np.flatnonzero(bad_mask)
        if bad.size == 0:
            return timed, dev
        q = timed.positions
        split = np.zeros(len(q) - 1, dtype=bool)
        split[bad] = True
        split[np.maximum(bad - 1, 0)] = True
        split[np.minimum(bad + 1, len(split) - 1)] = True
        rows = [q[0]]
        for k in range(len(q) - 1):
            if split[k]:
                rows.append(0.5 * (q[k] + q[k + 1]))
            rows.append(q[k + 1])
        path = np.array(rows)
    raise TrajectoryError(f"after {max_rounds} refinements the executed motion still strays from the checked path "
                          f"(largest deviation {float(dev.max()) * 1e3:.2f} mrad, bound {bound_rad * 1e3:.2f} mrad) "
                          "or beyond a joint limit")
