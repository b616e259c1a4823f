"""pyroboplan's RRT-Connect as a second sampling-based peer, on our collision model.

pyroboplan (https://github.com/sea-bass/pyroboplan) plans on a pinocchio ``Model`` and ``GeometryModel``: it is
given the world's own (the convex-hull robot, the obstacles, the SRDF self-collision pairs: the model
``World.in_collision`` and our planner use), so it sees exactly our collision model. Its checks along an edge
are spaced by ``max_step_size`` in joint space (L2), set to the dense verifier's 1 cm as for OMPL
(``rrtconnect.verifier_check_step_rad``). The path is then densified, time-parameterised and verified exactly
as the OMPL peer's (``rrtconnect.finish_path``).

The path is *not* shortcut (``SHORTCUT = False``): pyroboplan 1.3.1's ``shortcut_path`` splices a shortcut as
``q[idx_low] = q_low; q[idx_high - 1] = q_high; q = q[:idx_low] + q[idx_high - 1:]``, which drops ``q_low`` and
joins ``q[idx_low - 1]`` straight to ``q_high``, a segment it never checked: on ``u_trap.toml`` a
collision-free 3-waypoint RRT-Connect path came back with 267 of 2,677 densely sampled points in collision,
and the dense verifier rejected every shortcut path. Unshortened paths are its honest figure (longer than
OMPL's simplified ones).

pyroboplan 1.3.1's wheel pins ``pin==4.0.0`` (and drake, used only by its trajectory optimisation), so it does
not resolve beside our pinocchio 4.1; its planners import only numpy, pinocchio and meshcat. Install it
without its pins (the ``pyroboplan`` extra brings meshcat):

    pip install -e '.[pyroboplan]' && pip install --no-deps pyroboplan==1.3.1

Its random numbers come from ``numpy.random.seed`` (global), set from the task seed before each plan.
"""

from __future__ import annotations

import contextlib
import io
import time
from typing import Any

import numpy as np

from workbench.bench.rrtconnect import RRTResult, finish_path, verifier_check_step_rad
from workbench.planner.params import PlannerParams
from workbench.problem import Problem

SHORTCUT = False  # see the module docstring: pyroboplan 1.3.1's shortcut_path returns unchecked segments
SHORTCUT_ITERATIONS = 100  # pyroboplan's default max_iters of shortcut_path, when SHORTCUT is set
SETTINGS = {
    "library": "pyroboplan 1.3.1 (installed with --no-deps beside pinocchio 4.1)",
    "planner": "RRTPlanner with RRTPlannerOptions(rrt_connect=True, bidirectional_rrt=True), other options "
               "at their defaults (max_connection_dist inf, goal_biasing_probability 0, no RRT*)",
    "collision_model": "the world as one pinocchio GeometryModel (World.pinocchio_geometry: convex hulls, obstacles, "
                       "SRDF self-collision pairs); "
                       "pyroboplan's own check: pinocchio.computeCollisions per state",
    "max_step_size": "1 cm / ||r|| rad (L2 in joint space), as the OMPL peer: at most 1 cm of any robot point "
                     "between checks",
    "post_processing": "none (pyroboplan 1.3.1's shortcut_path joins unchecked segments: see "
                       "workbench/bench/pyroboplan_peer.py), then densified to 0.05 rad steps",
    "shortcut": SHORTCUT,
    "time_limit": "--time-limit seconds as max_planning_time (shortcutting not included in it)",
    "seed": "numpy.random.seed(task seed) and RRTPlannerOptions(rng_seed=task seed)",
}


def available() -> bool:
    try:
        import pyroboplan.planning.rrt  # noqa: F401
    except Exception:  # noqa: BLE001  (ImportError, or meshcat missing underneath)
        return False
    return True


def plan_pyroboplan_rrtconnect(problem: Problem, *, time_limit_s: float, params: PlannerParams | None = None,
                               verify: bool = True, seed: int | None = None) -> RRTResult:
    try:
        from pyroboplan.planning.path_shortcutting import shortcut_path
        from pyroboplan.planning.rrt import RRTPlanner, RRTPlannerOptions
    except Exception as exc:  # noqa: BLE001
        raise RuntimeError(f"pyroboplan is not installed ({type(exc).__name__}: {exc}); see "
                           "workbench/bench/pyroboplan_peer.py for how to install it") from None
    problem.require_valid()
    world = problem.world
    step = verifier_check_step_rad(world)
    if seed is not None:
        np.random.seed(int(seed) % (2 ** 32))
    options = RRTPlannerOptions(max_step_size=step, rrt_connect=True, bidirectional_rrt=True,
                                max_planning_time=float(time_limit_s), rng_seed=seed, fast_return=True)
    gm, _ = world.pinocchio_geometry()
    planner = RRTPlanner(world.model, gm, options=options)
    q_start = np.array(problem.q_start, dtype=float)
    q_goal = np.array(problem.q_goal, dtype=float)
    quiet = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(quiet):
        path = planner.plan(q_start, q_goal)
    solve_s = time.perf_counter() - t0
    stats: dict[str, Any] = {"mode": "reached" if path else "failed", "solve_time_s": solve_s, "iterations": 0,
                             "deadlocks": 0, "subgoals": 0, "motion_check_step_rad": step,
                             "pyroboplan_output": quiet.getvalue().strip()[-200:]}
    try:
        stats["iterations"] = int(len(planner.start_tree.nodes) + len(planner.goal_tree.nodes))
    except Exception:  # noqa: BLE001
        pass
    if not path:
        stats.update(path_length_rad=None, waypoints=0, min_clearance_m=None, success=False,
                     plan_time_s=solve_s, simplify_time_s=0.0)
        reason = f"no solution within the time limit ({time_limit_s:g} s)"
        stats["reason"] = reason
        return RRTResult(False, reason, stats, None, None, None)
    t1 = time.perf_counter()
    short = [np.asarray(q) for q in path]
    if SHORTCUT:
        with contextlib.redirect_stdout(quiet):
            short = shortcut_path(world.model, gm, short, max_iters=SHORTCUT_ITERATIONS,
                                  max_step_size=step)
    stats["simplify_time_s"] = time.perf_counter() - t1
    stats["plan_time_s"] = solve_s + stats["simplify_time_s"]
    path_arr = np.array([np.asarray(q, dtype=float) for q in short])
    return finish_path(problem, path_arr, stats, params=params, method="pyroboplan_rrtconnect", verify=verify)
