"""The trajectory JSON (``format`` = "planning-workbench/trajectory", ``version`` = 2), documented in
docs/trajectory-format.md. Self-contained and portable: the robot travels as its URDF text (kinematics), its
collision geometry (the convex hulls the planner used, in joint frames) and its self-collision pairs, so a
reader with pinocchio and coal alone rebuilds robot, obstacles and payload on any machine; the paths of this
machine's files are kept for information only.

The points are timed (TOPP-RA) and densified along the planner's path until the motion a ROS
``joint_trajectory_controller`` executes from them (a quintic per interval) stays within
``EXECUTED_DEVIATION_BOUND_RAD`` of the straight segments (see ``timing.executable_timing``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from workbench.atomic import write_atomic  # noqa: F401  (re-exported: the writers' entry point)
from workbench.errors import TrajectoryError, WorkbenchError
from workbench.geometry.shapes import _mesh_hull_points
from workbench.planner.params import PlannerParams
from workbench.scene.model import Shape
from workbench.trajectory.timing import EXECUTED_DEVIATION_BOUND_RAD, TimedPath, executable_timing
from workbench.collision.world import World

FORMAT = "planning-workbench/trajectory"
VERSION = 2
READABLE_VERSIONS = (1, 2)  # version 1 named the robot by this machine's URDF path only


def shape_dict(shape: Shape) -> dict[str, Any]:
    if shape.kind == "box":
        return {"shape": "box", "size": list(shape.size)}
    if shape.kind == "sphere":
        return {"shape": "sphere", "radius": shape.radius}
    if shape.kind == "cylinder":
        return {"shape": "cylinder", "radius": shape.radius, "length": shape.length}
    if shape.kind == "pointcloud":  # its collision model travels whole: the occupied voxels, integer indices
        from workbench.geometry.cloud import load_voxel_cloud

        cloud = load_voxel_cloud(str(shape.cloud), float(shape.resolution))
        return {"shape": "pointcloud", "model": "voxels", "resolution": cloud.resolution,
                "error_bound_m": cloud.error_bound_m, "points": cloud.n_points, "file": shape.cloud,
                "voxels": cloud.voxels.tolist()}
    # A mesh travels as the vertices of its convex hull (what collides), so no file is needed to replay.
    return {"shape": "convex", "vertices": _mesh_hull_points(shape.mesh, tuple(shape.scale)).tolist(),
            "mesh": shape.mesh}


def pose_dict(pose) -> dict[str, Any]:
    return {"position": list(pose.position), "quat_xyzw": list(pose.quat_xyzw)}


def _placement_dict(m) -> dict[str, Any]:
    import pinocchio as pin

    xyzw = pin.Quaternion(m.rotation).coeffs()
    return {"position": [float(x) for x in m.translation], "quat_xyzw": [float(x) for x in xyzw]}


def geometry_dict(geom) -> dict[str, Any]:
    """A coal collision geometry of the robot as the file stores it (what the planner collided, exactly)."""
    kind = type(geom).__name__
    if kind == "Box":
        return {"shape": "box", "size": [2.0 * float(h) for h in geom.halfSide]}
    if kind == "Sphere":
        return {"shape": "sphere", "radius": float(geom.radius)}
    if kind == "Cylinder":
        return {"shape": "cylinder", "radius": float(geom.radius), "length": 2.0 * float(geom.halfLength)}
    if kind == "Capsule":
        return {"shape": "capsule", "radius": float(geom.radius), "length": 2.0 * float(geom.halfLength)}
    if hasattr(geom, "points"):
        return {"shape": "convex", "vertices": np.asarray(geom.points(), dtype=float).tolist()}
    raise TrajectoryError(f"robot collision geometry of type {kind} cannot be exported")


def _example_robot_data(name: str) -> dict[str, Any] | None:
    """The example-robot-data package a known robot comes from: loader name and installed versions."""
    from importlib import metadata

    from workbench.model.robot import KNOWN_ROBOTS

    if name not in KNOWN_ROBOTS:
        return None
    out: dict[str, Any] = {"name": KNOWN_ROBOTS[name][0]}
    for package in ("example-robot-data", "example-robot-data-loaders"):
        try:
            out[package.replace("-", "_") + "_version"] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package.replace("-", "_") + "_version"] = None
    return out


def _srdf_text(name: str) -> str | None:
    from workbench.model.robot import KNOWN_ROBOTS, _erd_paths

    if name not in KNOWN_ROBOTS:
        return None
    try:
        srdf = _erd_paths(KNOWN_ROBOTS[name][0])[1]
        return Path(srdf).read_text(encoding="utf-8") if srdf else None
    except (OSError, WorkbenchError, KeyError):
        return None


def robot_dict(robot) -> dict[str, Any]:
    from workbench.model.robot import _patched_urdf

    model = robot.model
    collision = []
    for g in robot.collision_model.geometryObjects:
        collision.append({"name": g.name, "parent_joint": model.names[int(g.parentJoint)],
                          "placement": _placement_dict(g.placement), **geometry_dict(g.geometry)})
    return {
        "name": robot.name,
        "example_robot_data": _example_robot_data(robot.name),
        "urdf": robot.urdf_path, "package_dirs": list(robot.package_dirs),  # this machine's paths: information only
        "urdf_text": _patched_urdf(robot.urdf_path),  # continuous joints as revolute within +-pi, as planned
        "srdf_text": _srdf_text(robot.name),
        "ee_frame": robot.ee_frame, "locked_joints": dict(robot.locked), "joint_names": list(robot.joint_names),
        "position_lower_rad": robot.q_lower.tolist(), "position_upper_rad": robot.q_upper.tolist(),
        "velocity_max_rad_s": robot.v_max.tolist(), "acceleration_max_rad_s2": robot.a_max.tolist(),
        "self_collision_pairs": [list(p) for p in robot.self_pairs],
        "collision_geometry": "convex hulls of the URDF collision meshes (and its primitives), listed in collision",
        "collision": collision,
    }


def _duration(t: float) -> dict[str, int]:
    sec = int(math.floor(t))
    return {"sec": sec, "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def build_document(*, world: World, path: np.ndarray, method: str, params: PlannerParams, source: str,
                   q_start: np.ndarray, q_goal: np.ndarray, events: list, statistics: dict[str, Any],
                   timed: TimedPath | None = None) -> dict[str, Any]:
    robot = world.robot
    if timed is None:
        timed, deviation = executable_timing(path, robot.v_max, robot.a_max, lower=robot.q_lower,
                                             upper=robot.q_upper)
    else:
        from workbench.trajectory.quintic import deviation_per_interval

        deviation = deviation_per_interval(timed.positions, timed.velocities, timed.accelerations, timed.times)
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
        "robot": robot_dict(robot),
        "payload": payload,
        "obstacles": [{"name": o.name, **shape_dict(o.shape), **pose_dict(o.pose)} for o in world.obstacles],
        "method": method,
        "parameters": params.as_dict(),
        "start": [float(x) for x in q_start],
        "goal": [float(x) for x in q_goal],
        "joint_trajectory": {"joint_names": list(robot.joint_names), "points": points},
        "executed_motion": {
            "interpolation": "quintic per interval from positions, velocities and accelerations "
                             "(ROS joint_trajectory_controller)",
            "deviation_bound_rad": EXECUTED_DEVIATION_BOUND_RAD,
            "deviation_max_rad": float(deviation.max()) if deviation.size else 0.0,
            "planner_waypoints": int(len(path)), "points": int(len(timed.times)),
        },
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


def _compact(o: Any, indent: int) -> str:
    """JSON with one key per line but every list of numbers (a vector, a hull vertex) on one line."""
    pad, inner = " " * indent, " " * (indent + 1)
    if isinstance(o, dict):
        if not o:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {_compact(v, indent + 1)}" for k, v in o.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(o, list):
        if all(isinstance(v, (int, float)) or v is None for v in o) or all(
                isinstance(v, list) and all(isinstance(x, (int, float)) for x in v) for v in o) and o:
            return json.dumps(o, separators=(",", ":"), allow_nan=False)
        if not o:
            return "[]"
        return "[\n" + ",\n".join(inner + _compact(v, indent + 1) for v in o) + "\n" + pad + "]"
    return json.dumps(o, allow_nan=False)


def dumps(document: dict[str, Any]) -> str:
    return _compact(_finite(json.loads(json.dumps(document, default=_json_default))), 0) + "\n"
