"""VAMP's RRT-Connect (SIMD-vectorised C++, KavrakiLab/vamp) as an optional benchmark peer, on its own model.

VAMP checks collisions on its own robot model, spheres on the Panda's links, against its own obstacle
primitives: our boxes become its cuboids (the same box), our spheres its spheres, and our cylinders its
capsules (its usual over-approximation of a cylinder, as in its MotionBenchMaker evaluation). Its joint limits
are its own too (wider than the URDF's on some joints). So its own success is reported as is (``vamp_solved``),
and its path then goes through our densify / TOPP-RA / dense-verifier path like every peer's: a success here
is a path our model and our limits accept. The time is its planning plus its simplification, both as VAMP
measures them (``nanoseconds``).

VAMP has no time limit: its planner stops at its own iteration cap (``max_iterations`` of its settings). It
runs only where ``import vamp`` works; CI does not build it (docs/benchmarks.md, "VAMP", says how).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from workbench.bench.rrtconnect import RRTResult, finish_path
from workbench.errors import WorkbenchError
from workbench.planner.params import PlannerParams
from workbench.problem import Problem

ROBOTS = {"panda": "panda"}  # our robot name -> VAMP's robot module
SETTINGS = {
    "library": "VAMP (vamp-planner, built from source: docs/benchmarks.md)",
    "planner": "vamp.configure_robot_and_planner_with_kwargs(robot, 'rrtc'): RRT-Connect at its default "
               "settings, Halton sampler (skipped by the task seed)",
    "collision_model": "VAMP's own: spheres on the robot's links; our boxes as its cuboids, our spheres as its "
                       "spheres, our cylinders as its capsules; its own joint limits",
    "post_processing": "VAMP's simplify() at its default settings, then densified to 0.05 rad steps and verified "
                       "under our model",
    "time": "VAMP's planning + simplification nanoseconds",
    "time_limit": "none: VAMP stops at its own iteration cap",
}


def available() -> bool:
    try:
        import vamp  # noqa: F401
    except Exception:  # noqa: BLE001  (ImportError, or a build for another CPU)
        return False
    return True


def require() -> None:
    """A clear error (exit 2) when the peer is asked for and VAMP is not installed."""
    if not available():
        raise WorkbenchError("--methods vamp: VAMP is not installed (`import vamp` fails); it is built from source, "
                             "see docs/benchmarks.md, 'VAMP'")


def _euler_xyz(quat_xyzw) -> list[float]:
    """Fixed-axis x, y, z angles (R = Rz Ry Rx), as VAMP's Cuboid takes them."""
    import pinocchio as pin

    x, y, z, w = quat_xyzw
    rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return [float(v) for v in pin.rpy.matrixToRpy(rotation)]


def environment(problem: Problem):
    import pinocchio as pin
    import vamp

    env = vamp.Environment()
    for o in problem.scene.obstacles:
        centre = [float(v) for v in o.pose.position]
        if o.shape.kind == "box":
            env.add_cuboid(vamp.Cuboid(centre, _euler_xyz(o.pose.quat_xyzw),
                                       [0.5 * float(v) for v in o.shape.size]))
        elif o.shape.kind == "sphere":
            env.add_sphere(vamp.Sphere(centre, float(o.shape.radius)))
        elif o.shape.kind == "cylinder":
            x, y, z, w = o.pose.quat_xyzw
            axis = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()[:, 2] * (0.5 * float(o.shape.length))
            c = np.array(centre)
            env.add_capsule(vamp.Cylinder([float(v) for v in c - axis], [float(v) for v in c + axis],
                                          float(o.shape.radius)))
        else:
            raise RuntimeError(f"the VAMP peer has no model for a {o.shape.kind} obstacle ({o.name!r})")
    return env


def plan_vamp(problem: Problem, *, time_limit_s: float, params: PlannerParams | None = None, verify: bool = True,
              seed: int | None = None) -> RRTResult:
    import vamp

    problem.require_valid()
    robot = ROBOTS.get(problem.world.robot.name)
    if robot is None:
        raise RuntimeError(f"the VAMP peer runs the Panda only (robot {problem.world.robot.name!r})")
    t_setup = time.perf_counter()
    module, planner, plan_settings, simplify_settings = vamp.configure_robot_and_planner_with_kwargs(robot, "rrtc")
    env = environment(problem)
    sampler = module.halton()
    sampler.reset()
    sampler.skip(int(seed or 0) % 100_000)
    setup_s = time.perf_counter() - t_setup
    start = [float(v) for v in problem.q_start]
    goal = [float(v) for v in problem.q_goal]
    result = planner(start, [goal], env, plan_settings, sampler)
    solve_s = 1e-9 * float(result.nanoseconds)
    stats: dict[str, Any] = {"iterations": int(getattr(result, "iterations", 0)), "deadlocks": 0, "subgoals": 0,
                             "setup_time_s": setup_s, "solve_time_s": solve_s, "vamp_solved": bool(result.solved)}
    if not result.solved:
        reason = "VAMP: no path within its iteration cap"
        stats.update(path_length_rad=None, waypoints=0, min_clearance_m=None, success=False, plan_time_s=solve_s,
                     simplify_time_s=0.0, reason=reason, mode="failed")
        return RRTResult(False, reason, stats, None, None, None)
    simple = module.simplify(result.path, env, simplify_settings, sampler)
    stats["simplify_time_s"] = 1e-9 * float(simple.nanoseconds)
    stats["plan_time_s"] = solve_s + stats["simplify_time_s"]
    stats["mode"] = "reached"
    path = np.asarray(simple.path.numpy(), dtype=float).reshape(-1, problem.world.robot.nq)
    return finish_path(problem, path, stats, params=params, method="vamp", verify=verify)
