"""The trajectory JSON (``format`` = "planning-workbench/trajectory", ``version`` = 1), documented in
docs/trajectory-format.md. Self-contained: a reader with pinocchio and coal can rebuild the robot, the obstacles
and the payload from it and replay the path.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from workbench.atomic import write_atomic  # noqa: F401  (re-exported: the writers' entry point)
from workbench.geometry.shapes import _mesh_hull_points
from workbench.planner.params import PlannerParams
from workbench.scene.model import Shape
from workbench.trajectory.timing import TimedPath, time_parameterize
from workbench.world import World

FORMAT = "planning-workbench/trajectory"
VERSION = 1


def shape_dict(shape: Shape) -> dict[str, Any]:
    if shape.kind == "box":
        return {"shape": "box", "size": list(shape.size)}
    if shape.kind == "sphere":
        return {"shape": "sphere", "radius": shape.radius}
    if shape.kind == "cylinder":
        return {"shape": "cylinder", "radius": shape.radius, "length": shape.length}
    # A mesh travels as the vertices of its convex hull (what collides), so no file is needed to replay.
    return {"shape": "convex", "vertices": _mesh_hull_points(shape.mesh, tuple(shape.scale)).tolist(),
            "mesh": shape.mesh}


def pose_dict(pose) -> dict[str, Any]:
    return {"position": list(pose.position), "quat_xyzw": list(pose.quat_xyzw)}


def _duration(t: float) -> dict[str, int]:
    sec = int(math.floor(t))
    return {"sec": sec, "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def build_document(*, world: World, path: np.ndarray, method: str, params: PlannerParams, source: str,
                   q_start: np.ndarray, q_goal: np.ndarray, events: list, statistics: dict[str, Any],
                   timed: TimedPath | None = None) -> dict[str, Any]:
    robot = world.robot
    timed = timed or time_parameterize(path, robot.v_max, robot.a_max)
    points = [{"positions": timed.positions[i].tolist(), "velocities": timed.velocities[i].tolist(),
               "accelerations": timed.accelerations[i].tolist(), "time_from_start": _duration(float(timed.times[i]))}
              for i in range(len(timed.times))]
    payload = None
    if world.payload is not None:
        payload = {"name": world.payload.name, **shape_dict(world.payload.shape), "pose_in_ee": pose_dict(world.payload.pose)}
    return {
        "format": FORMAT,
        "version": VERSION,
        "source": source,
        "robot": {
            "name": robot.name, "urdf": robot.urdf_path, "package_dirs": list(robot.package_dirs),
            "ee_frame": robot.ee_frame, "locked_joints": dict(robot.locked), "joint_names": list(robot.joint_names),
            "position_lower_rad": robot.q_lower.tolist(), "position_upper_rad": robot.q_upper.tolist(),
            "velocity_max_rad_s": robot.v_max.tolist(), "acceleration_max_rad_s2": robot.a_max.tolist(),
            "self_collision_pairs": [list(p) for p in robot.self_pairs],
            "collision_geometry": "convex hulls of the URDF collision meshes",
        },
        "payload": payload,
        "obstacles": [{"name": o.name, **shape_dict(o.shape), **pose_dict(o.pose)} for o in world.obstacles],
        "method": method,
        "parameters": params.as_dict(),
        "start": [float(x) for x in q_start],
        "goal": [float(x) for x in q_goal],
        "joint_trajectory": {"joint_names": list(robot.joint_names), "points": points},
        "events": [{"iteration": e.iteration, "kind": e.kind, "message": e.message,
                    "position": None if e.position is None else list(e.position)} for e in events],
        "statistics": statistics,
    }


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _finite(o: Any) -> Any:
    if isinstance(o, float) and not math.isfinite(o):
        return None  # JSON has no inf/NaN; the statistics say "none" instead
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


def dumps(document: dict[str, Any]) -> str:
    return json.dumps(_finite(json.loads(json.dumps(document, default=_json_default))), indent=1, allow_nan=False)
