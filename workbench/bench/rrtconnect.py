"""OMPL RRTConnect in joint space, the sampling-based baseline of the benchmark.

The validity checker is the world's own collision model (``World.in_collision``: the same convex-hull robot,
obstacles and self-collision pairs as our planner). Motions are checked by OMPL's discrete motion validator.
Its resolution is, by default, the dense verifier's: no robot point moves more than ``VERIFIER_RESOLUTION_M``
(1 cm) between two checks. OMPL spaces its checks by a joint-space (L2) distance, so the check step is
``1 cm / ||r||`` with r_j a configuration-independent bound of the distance from joint j to any point it moves
(``motion_reach``): a joint step dq moves any point by at most sum_j r_j |dq_j| <= ||r|| ||dq||. The earlier,
coarser setting (``COARSE_RESOLUTION_FRACTION`` of the space's extent) is the method ``rrtconnect_coarse``,
so both can be reported. After ``solve`` the path is shortcut with ``simplifySolution``; it is then
time-parameterised and checked by the same ``build_document`` + ``verify_document`` pair as our methods: only
a path the dense verifier accepts counts.

Every OMPL object lives inside ``plan_rrtconnect`` so that none is alive at interpreter exit (nanobind prints
"leaked" warnings for objects still referenced by module globals then).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.planner.params import PlannerParams
from workbench.problem import Problem
from workbench.trajectory.export import build_document
from workbench.trajectory.verify import Verification, verify_document

# The coarse setting, a fraction of the space extent (the Panda's 7-D joint box: about 13 rad). At 0.005
# (0.065 rad, up to 6 cm of finger travel between checks) the dense verifier rejected 7-13 of 45 MBM paths
# (thin contacts at the fingers missed between checks); at 0.001 (0.013 rad) 0-2 of 45, for 2-3x the time.
COARSE_RESOLUTION_FRACTION = 0.001
RESOLUTION_FRACTION = COARSE_RESOLUTION_FRACTION  # the older name
VERIFIER_RESOLUTION_M = 0.01  # the dense verifier's default: at most 1 cm of any robot point between checks
DENSE_STEP_RAD = 0.05  # path sampling for min_clearance_m and the trajectory: the largest joint step of our planner
SETTINGS = {
    "rrtconnect": {
        "library": "OMPL", "planner": "geometric::RRTConnect (default range: 0.2 x the space's maximum extent)",
        "space": "RealVectorStateSpace over the joint limits",
        "validity_checker": "World.in_collision (the planner's collision model: convex hulls, obstacles, SRDF "
                            "self-collision pairs)",
        "motion_validator": "DiscreteMotionValidator, check step = 1 cm / ||r|| rad (L2 in joint space), "
                            "r_j a bound of the distance from joint j to any point it moves: at most 1 cm of any "
                            "robot point between checks, as the dense verifier",
        "motion_resolution_m": VERIFIER_RESOLUTION_M,
        "post_processing": "SimpleSetup.simplifySolution() (shortcutting), then densified to 0.05 rad steps",
        "time_limit": "--time-limit seconds of solve()",
        "seed": "ompl.util.RNG.setSeed(task seed), task seed = crc32(base seed, family, index)",
    },
    "rrtconnect_coarse": {
        "library": "OMPL", "planner": "geometric::RRTConnect (default range)",
        "validity_checker": "World.in_collision",
        "motion_validator": f"DiscreteMotionValidator, resolution {COARSE_RESOLUTION_FRACTION:g} x the space's "
                            "maximum extent (about 0.013 rad for the Panda: up to about 2.5 cm of a finger)",
        "motion_resolution_fraction": COARSE_RESOLUTION_FRACTION,
        "post_processing": "SimpleSetup.simplifySolution(), then densified to 0.05 rad steps",
        "time_limit": "--time-limit seconds of solve()", "seed": "as rrtconnect",
    },
}


def motion_reach(world) -> np.ndarray:
    """Per joint velocity index, a bound (m) of the distance from the joint to any point it moves, over every
    configuration: the bounding sphere of each moving geometry (centre in its joint frame plus radius), then
    the fixed joint-to-parent-joint offsets up the chain (triangle inequality)."""
    model = world.model
    r = np.zeros(model.nv)
    for g in range(len(world.geom_parent)):
        j = int(world.geom_parent[g])
        dist = float(np.linalg.norm(world.geom_centre_local[g])) + float(world.geom_radius[g])
        while j > 0:
            i0, n = model.idx_vs[j], model.nvs[j]
            r[i0:i0 + n] = np.maximum(r[i0:i0 + n], dist)
            dist += float(np.linalg.norm(model.jointPlacements[j].translation))
            j = int(model.parents[j])
    return r


def verifier_check_step_rad(world, resolution_m: float = VERIFIER_RESOLUTION_M) -> float:
    """The joint-space (L2) distance between two motion checks that keeps every robot point within
    ``resolution_m`` of the previous check."""
    return float(resolution_m / max(float(np.linalg.norm(motion_reach(world))), 1e-9))


@dataclass
class RRTResult:
    success: bool
    reason: str
    stats: dict[str, Any]
    path: np.ndarray | None
    document: dict[str, Any] | None
    verification: Verification | None


def _quiet_ompl() -> None:
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)


def densify(path: np.ndarray, max_step_rad: float) -> np.ndarray:
    """The path with extra points so that no joint moves more than ``max_step_rad`` between two points."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step_rad)))
        for s in range(1, n + 1):
            out.append(a + (b - a) * (s / n))
    return np.array(out)


def settings(method: str) -> dict[str, Any]:
    """What ``method`` (rrtconnect or rrtconnect_coarse) runs with, for summary.json."""
    try:
        from importlib.metadata import version
        ompl_version = version("ompl")
    except Exception:  # noqa: BLE001
        ompl_version = None
    return dict(SETTINGS[method], ompl_version=ompl_version)


def plan_rrtconnect_coarse(problem: Problem, **kwargs) -> RRTResult:
    """RRTConnect at the coarse motion-check resolution (``COARSE_RESOLUTION_FRACTION`` of the extent)."""
    return plan_rrtconnect(problem, resolution=COARSE_RESOLUTION_FRACTION, method="rrtconnect_coarse", **kwargs)


def plan_rrtconnect(problem: Problem, *, time_limit_s: float, params: PlannerParams | None = None,
                    verify: bool = True, seed: int | None = None,
                    resolution: float | None = None, method: str = "rrtconnect") -> RRTResult:
    """Plan ``problem`` with RRTConnect within ``time_limit_s`` seconds of ``solve``.

    ``resolution``: OMPL's motion-check resolution as a fraction of the space's extent; None: the dense
    verifier's 1 cm (see the module docstring)."""
    from ompl import base as ob
    from ompl import geometric as og

    problem.require_valid()
    _quiet_ompl()
    if seed is not None:
        # Re-seeding OMPL's seed generator makes the next planner's samples (and the simplifier's) a function of
        # the seed, also after other plans in this process; OMPL logs an error saying otherwise, muted here.
        from ompl import util as ou
        ou.setLogLevel(ou.LogLevel.LOG_NONE)
        try:
            ou.RNG.setSeed(max(1, int(seed)))
        finally:
            ou.setLogLevel(ou.LogLevel.LOG_WARN)
    world = problem.world
    robot = world.robot
    n = int(world.model.nq)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(robot.q_lower[i]))
        bounds.setHigh(i, float(robot.q_upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    checks = [0]
    q_buf = np.zeros(n)

    def is_valid(state) -> bool:
        checks[0] += 1
        for i in range(n):
            q_buf[i] = state[i]
        return not bool(world.in_collision(q_buf))  # a Python bool: numpy.bool_ raises bad_cast in solve

    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    extent = float(space.getMaximumExtent())
    if resolution is None:
        check_step = verifier_check_step_rad(world)
        resolution = check_step / extent
    check_step = float(resolution) * extent
    si.setStateValidityCheckingResolution(float(resolution))
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i] = float(problem.q_start[i])
        goal[i] = float(problem.q_goal[i])
    ss.setStartAndGoalStates(start, goal)
    planner = og.RRTConnect(si)
    ss.setPlanner(planner)

    t0 = time.perf_counter()
    status = ss.solve(float(time_limit_s))
    solve_s = time.perf_counter() - t0
    status_text = str(status)
    exact = bool(status) and bool(ss.haveExactSolutionPath())
    stats: dict[str, Any] = {"mode": "reached" if exact else "failed", "solve_time_s": solve_s,
                             "ompl_status": status_text, "iterations": 0, "deadlocks": 0, "subgoals": 0}
    try:
        pd = ob.PlannerData(si)
        ss.getPlannerData(pd)
        stats["iterations"] = int(pd.numVertices())  # tree vertices of both trees
    except Exception:  # noqa: BLE001  (not bound in every version)
        pass
    path_arr = None
    simplify_s = 0.0
    if exact:
        t1 = time.perf_counter()
        ss.simplifySolution()
        simplify_s = time.perf_counter() - t1
        path = ss.getSolutionPath()
        path_arr = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
    stats["validity_checks"] = checks[0]
    stats["motion_resolution_fraction"] = float(resolution)
    stats["motion_check_step_rad"] = check_step
    stats["motion_bound_m"] = check_step * float(np.linalg.norm(motion_reach(world)))
    stats["simplify_time_s"] = simplify_s
    stats["plan_time_s"] = solve_s + simplify_s
    # Drop every OMPL object before returning (see the module docstring).
    del planner, ss, si, space, bounds, start, goal, status

    if path_arr is None:
        stats.update(path_length_rad=None, waypoints=0, min_clearance_m=None, success=False)
        if "Approximate" in status_text:
            reason = f"only an approximate solution within the time limit ({time_limit_s:g} s)"
        elif "Timeout" in status_text or "Exact" in status_text:
            reason = f"no solution within the time limit ({time_limit_s:g} s)"
        else:
            reason = f"OMPL: {status_text}"
        stats["reason"] = reason
        return RRTResult(False, reason, stats, None, None, None)
    return finish_path(problem, path_arr, stats, params=params, method=method, verify=verify)


def finish_path(problem: Problem, path_arr: np.ndarray, stats: dict[str, Any], *, params: PlannerParams | None,
                method: str, verify: bool = True) -> RRTResult:
    """A peer's joint-space path: length, clearance, the time-parameterised document and the dense verifier,
    the same for every sampling-based peer."""
    world = problem.world
    stats["path_length_rad"] = float(np.linalg.norm(np.diff(path_arr, axis=0), axis=1).sum())
    stats["waypoints"] = len(path_arr)
    dense = densify(path_arr, DENSE_STEP_RAD)
    stats["min_clearance_m"] = float(min(world.clearance(q)[0] for q in dense))
    params = params or problem.params
    t2 = time.perf_counter()
    # The trajectory goes through the densified path: TOPP-RA's grid is the waypoints (two waypoints give it no
    # room to accelerate), and the spline through sparse corners would stray from the segments the peer checked.
    document = build_document(world=world, path=dense, method=method, params=params,
                              source=problem.scene.source, q_start=problem.q_start, q_goal=problem.q_goal,
                              events=[], statistics=stats)
    stats["time_parameterization_s"] = time.perf_counter() - t2
    last = document["joint_trajectory"]["points"][-1]["time_from_start"]
    stats["duration_s"] = last["sec"] + 1e-9 * last["nanosec"]
    reason = "goal reached"
    verification = None
    success = True
    if verify:
        t3 = time.perf_counter()
        verification = verify_document(document)
        stats["verify_time_s"] = time.perf_counter() - t3
        from workbench.planner.run import executed_motion_stats

        stats.update(executed_motion_stats(verification))  # the same figures as our methods report
        if not verification.ok:
            success = False
            reason = "reached, but the dense verifier rejected the path: " + verification.summary()
    stats["success"] = success
    stats["reason"] = reason
    return RRTResult(success, reason, stats, path_arr, document, verification)
