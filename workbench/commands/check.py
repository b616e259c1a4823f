"""`workbench check PROBLEM [--json]`: load a problem and summarise robot, obstacles, collision pairs, start, goal.

Exit status (the same meanings as every command, see workbench.errors): 0 when start and goal are both valid,
1 when the problem loads but the start or goal is invalid (in collision, outside joint limits, unreachable by
IK; ``plan`` exits 1 for the same problem), 2 when the file is malformed (one line on stderr).
"""

from __future__ import annotations

import argparse

from workbench.commands import _robot_files
import json
import math
from typing import TYPE_CHECKING, Any

from workbench.errors import EXIT_INVALID_PROBLEM, EXIT_OK

if TYPE_CHECKING:  # the command line imports what a command runs only when it runs (workbench --help stays light)
    from workbench.problem import Problem, TargetCheck
    from workbench.scene.model import Obstacle, Payload, Pose, Shape


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", metavar="PROBLEM",
                        help="a scene file (.toml, MoveIt scene .yaml) or PATH#FAMILY/INDEX of a MotionBenchMaker "
                             ".json file")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    _robot_files.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from workbench.problem import load_problem

    problem = load_problem(args.problem, robot_files=_robot_files.from_args(args))
    summary = summarize(problem, str(args.problem))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    return EXIT_OK if problem.valid else EXIT_INVALID_PROBLEM


# ---------------------------------------------------------------------------------------------- summary
def _finite(x: float) -> float | None:
    """JSON has no infinity: a clearance with no pairs at all is reported as null."""
    return float(x) if math.isfinite(x) else None


def _shape_dict(shape: Shape) -> dict[str, Any]:
    if shape.kind == "box":
        return {"shape": "box", "size_m": list(shape.size or ())}
    if shape.kind == "sphere":
        return {"shape": "sphere", "radius_m": shape.radius}
    if shape.kind == "cylinder":
        return {"shape": "cylinder", "radius_m": shape.radius, "length_m": shape.length}
    if shape.kind == "pointcloud":
        from workbench.geometry.cloud import load_voxel_cloud

        cloud = load_voxel_cloud(str(shape.cloud), float(shape.resolution))
        return {"shape": "pointcloud", "file": shape.cloud, "resolution_m": shape.resolution, "points": cloud.n_points,
                "voxels": int(len(cloud.voxels)), "tiles": len(cloud.tiles), "error_bound_m": cloud.error_bound_m}
    return {"shape": "mesh", "mesh": shape.mesh, "scale": list(shape.scale)}


def _pose_dict(pose: Pose) -> dict[str, Any]:
    return {"position_m": list(pose.position), "quat_xyzw": list(pose.quat_xyzw)}


def _obstacle_dict(o: Obstacle | Payload) -> dict[str, Any]:
    return {"name": o.name, **_shape_dict(o.shape), **_pose_dict(o.pose)}


def _target_dict(check: TargetCheck) -> dict[str, Any]:
    import numpy as np

    return {
        "q": None if check.q is None else [float(v) for v in np.asarray(check.q)],
        "valid": check.valid,
        "reason": check.reason(),
        "in_limits": check.in_limits,
        "in_collision": check.in_collision,
        "clearance_m": _finite(check.clearance_m),
        "closest_pair": check.closest_pair,
    }


def summarize(problem: Problem, spec: str) -> dict[str, Any]:
    import numpy as np

    from workbench.collision.world import PAIR_KINDS

    """Everything ``check`` reports, as plain JSON-able values (lengths in metres, angles in radians)."""
    world = problem.world
    robot = world.robot
    kinds = np.asarray(world.pair_kind, dtype=int)
    pairs = {name: int(np.count_nonzero(kinds == k)) for k, name in enumerate(PAIR_KINDS)}
    pairs["static"] = len(world.static_pairs)  # fixed robot geometry vs obstacles: only checked for validity
    payload = problem.scene.payload
    return {
        "problem": spec,
        "robot": robot.name,
        "dof": int(robot.nq),
        "joint_names": list(robot.joint_names),
        "ee_frame": robot.ee_frame,
        "obstacles": [_obstacle_dict(o) for o in problem.scene.obstacles],
        "payload": None if payload is None else _obstacle_dict(payload),
        "pairs": pairs,
        # obstacles farther than the robot's reach plus REACH_MARGIN_M: no pairs (collision/world.py)
        "beyond_reach": [problem.scene.obstacles[i].name for i in world.beyond_reach],
        "self_pairs_source": robot.self_collision.source if robot.self_collision is not None else "",
        "robot_origins": {what: where for what, where in problem.scene.robot.origins},
        "locked_joints": {name: float(v) for name, v in robot.locked.items()},
        "start": _target_dict(problem.start),
        "goal": _target_dict(problem.goal),
    }


def _mm(x: float | None) -> str:
    return "n/a" if x is None else f"{x * 1000:.1f} mm"


def _size_text(d: dict[str, Any]) -> str:
    if d["shape"] == "box":
        return " x ".join(f"{s:.3f}" for s in d["size_m"]) + " m"
    if d["shape"] == "sphere":
        return f"radius {d['radius_m']:.3f} m"
    if d["shape"] == "cylinder":
        return f"radius {d['radius_m']:.3f} m, length {d['length_m']:.3f} m"
    if d["shape"] == "pointcloud":
        return (f"{d['file']}: {d['points']} points, {d['voxels']} voxels of {d['resolution_m']:g} m in {d['tiles']} "
                f"tiles, the model within {d['error_bound_m'] * 1e3:.0f} mm of the points")
    return f"{d['mesh']} scale {' x '.join(f'{s:g}' for s in d['scale'])}"


def _position_text(d: dict[str, Any]) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in d["position_m"]) + ") m"


def format_summary(s: dict[str, Any]) -> str:
    lines = [
        f"problem    {s['problem']}",
        f"robot      {s['robot']}, {s['dof']} dof, ee frame {s['ee_frame']}",
        f"joints     {', '.join(s['joint_names'])}",
    ]
    for what, where in s["robot_origins"].items():  # a MoveIt problem of any arm: where each part came from
        lines.append(f"  {what}: {where}")
    if s["robot_origins"] and s["locked_joints"]:
        lines.append("  locked at: " + ", ".join(f"{k} {v:.4g}" for k, v in s["locked_joints"].items()))
    lines.append(f"obstacles  {len(s['obstacles'])}")
    width = max((len(o["name"]) for o in s["obstacles"]), default=0)
    for o in s["obstacles"]:
        lines.append(f"  {o['name']:<{width}}  {o['shape']:<8}  {_size_text(o)}  at {_position_text(o)}")
    p = s["payload"]
    lines.append("payload    none" if p is None else
                 f"payload    {p['name']}: {p['shape']} {_size_text(p)} at {_position_text(p)} from the ee frame")
    lines.append("pairs      " + ", ".join(f"{k} {v}" for k, v in s["pairs"].items()))
    if s["beyond_reach"]:
        lines.append(f"           {len(s['beyond_reach'])} obstacles beyond the robot's reach plus 1 m have no pairs "
                     f"(first: {s['beyond_reach'][0]})")
    lines.append(f"self pairs {s['self_pairs_source']}")
    for label in ("start", "goal"):
        t = s[label]
        verdict = "valid" if t["valid"] else f"INVALID: {t['reason']}"
        lines.append(f"{label:<10} {verdict}")
        lines.append(f"  in limits {'yes' if t['in_limits'] else 'no'}, in collision "
                     f"{'yes' if t['in_collision'] else 'no'}, clearance {_mm(t['clearance_m'])}"
                     + (f" ({t['closest_pair']})" if t["closest_pair"] else ""))
        if t["q"] is not None:
            lines.append("  q = [" + ", ".join(f"{v:.4f}" for v in t["q"]) + "] rad")
    return "\n".join(lines)
