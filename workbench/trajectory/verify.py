"""Independent dense verification of a trajectory JSON.

Rebuilds robot, payload and obstacles from the file alone (the URDF it names, pinocchio and coal; none of the
planner's world or proximity code), then checks every segment between consecutive points at a resolution such
that no point of the robot or payload moves more than ``resolution_m`` between two checks, with coal's
collision test (not the planner's distance queries). Also checks joint limits, time stamps and the velocity
and acceleration limits.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from workbench.errors import TrajectoryError

DEFAULT_RESOLUTION_M = 0.01
LIMIT_TOL_RAD = 1e-6
VEL_TOL = 0.05  # segment-average speed may exceed v_max by 5 %: the spline and the straight chord differ slightly


@dataclass
class Verification:
    ok: bool
    checks: int
    segments: int
    collisions: list[str] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)
    resolution_m: float = DEFAULT_RESOLUTION_M

    def summary(self) -> str:
        if self.ok:
            return (f"OK: {self.segments} segments, {self.checks} configurations checked at {self.resolution_m * 100:g} cm,"
                    " no collision, limits respected")
        problems = self.collisions[:5] + self.violations[:5]
        return f"FAILED: {len(self.collisions)} collisions, {len(self.violations)} violations; " + "; ".join(problems)


def _geometry(d: dict[str, Any]) -> coal.CollisionGeometry:
    kind = d["shape"]
    if kind == "box":
        return coal.Box(*map(float, d["size"]))
    if kind == "sphere":
        return coal.Sphere(float(d["radius"]))
    if kind == "cylinder":
        return coal.Cylinder(float(d["radius"]), float(d["length"]))
    if kind == "convex":
        pts = np.asarray(d["vertices"], dtype=float)
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(0, len(pts))
        bvh.addVertices(pts)
        bvh.endModel()
        bvh.buildConvexHull(False, "Qt")
        return bvh.convex
    raise TrajectoryError(f"unknown shape {kind!r}")


def _se3(position, quat_xyzw) -> pin.SE3:
    x, y, z, w = map(float, quat_xyzw)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.asarray(position, dtype=float))


def _build(doc: dict[str, Any]):
    import re

    r = doc["robot"]
    text = Path(r["urdf"]).read_text(encoding="utf-8")
    text = re.sub(r'<joint([^>]*)type="continuous"', r'<joint\1type="revolute"', text)  # same joint set as planned
    model = pin.buildModelFromXML(text)
    gm = pin.buildGeomFromUrdfString(model, text, pin.COLLISION, package_dirs=r["package_dirs"])
    locked = r["locked_joints"]
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        jid = model.getJointId(name)
        if model.joints[jid].nq == 1:
            q_ref[model.joints[jid].idx_q] = float(value)
        ids.append(jid)
    if ids:
        model, gm = pin.buildReducedModel(model, gm, ids, q_ref)
    names = [model.names[i] for i in range(1, model.njoints)]
    if names != r["joint_names"]:
        raise TrajectoryError(f"joint names in the file {r['joint_names']} do not match the URDF {names}")
    for g in gm.geometryObjects:  # convex hulls, as the file declares
        if hasattr(g.geometry, "buildConvexRepresentation") and not type(g.geometry).__name__.startswith("Convex"):
            g.geometry.buildConvexHull(True, "Qt")
            g.geometry = g.geometry.convex
    n_robot = len(gm.geometryObjects)
    ee = model.frames[model.getFrameId(r["ee_frame"])]
    payload_id = None
    if doc.get("payload"):
        p = doc["payload"]
        placement = ee.placement * _se3(p["pose_in_ee"]["position"], p["pose_in_ee"]["quat_xyzw"])
        payload_id = gm.addGeometryObject(pin.GeometryObject(p.get("name", "payload"), ee.parentJoint, placement,
                                                             _geometry(p)))
    obstacle_ids = [gm.addGeometryObject(pin.GeometryObject(o["name"], 0, _se3(o["position"], o["quat_xyzw"]),
                                                            _geometry(o))) for o in doc["obstacles"]]
    movers = [k for k in range(n_robot) if gm.geometryObjects[k].parentJoint != 0]
    for k in range(n_robot):
        for o in obstacle_ids:
            gm.addCollisionPair(pin.CollisionPair(k, o))
    if payload_id is not None:
        for o in obstacle_ids:
            gm.addCollisionPair(pin.CollisionPair(payload_id, o))
        for k in range(n_robot):
            if gm.geometryObjects[k].parentJoint != ee.parentJoint:
                gm.addCollisionPair(pin.CollisionPair(payload_id, k))
    for a, b in r.get("self_collision_pairs", []):
        gm.addCollisionPair(pin.CollisionPair(gm.getGeometryId(a), gm.getGeometryId(b)))
    return model, gm, movers, payload_id


def _reach_bounds(model, data, gm, gd, q) -> np.ndarray:
    """Per joint j, an upper bound (m) of |p - o_j| over every geometry point moved by joint j at q."""
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, gm, gd)
    bounds = np.zeros(model.nv)
    for k, g in enumerate(gm.geometryObjects):
        j = g.parentJoint
        if j == 0:
            continue
        geom = g.geometry
        geom.computeLocalAABB()
        r = float(geom.aabb_radius)
        c = gd.oMg[k].act(np.asarray(geom.aabb_center))
        while j > 0:
            idx = model.joints[j].idx_v
            bounds[idx] = max(bounds[idx], float(np.linalg.norm(c - data.oMi[j].translation)) + r)
            j = model.parents[j]
    return bounds


def verify_document(doc: dict[str, Any], *, resolution_m: float = DEFAULT_RESOLUTION_M) -> Verification:
    try:
        traj = doc["joint_trajectory"]
        points = traj["points"]
        q = np.array([p["positions"] for p in points], dtype=float)
        v = np.array([p["velocities"] for p in points], dtype=float)
        a = np.array([p["accelerations"] for p in points], dtype=float)
        t = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in points])
        r = doc["robot"]
        lower, upper = np.array(r["position_lower_rad"]), np.array(r["position_upper_rad"])
        vmax, amax = np.array(r["velocity_max_rad_s"]), np.array(r["acceleration_max_rad_s2"])
    except (KeyError, TypeError, ValueError) as exc:
        raise TrajectoryError(f"malformed trajectory file: {exc!r}") from None
    if q.ndim != 2 or len(q) == 0 or not np.all(np.isfinite(q)):
        raise TrajectoryError("trajectory has no points or non-finite positions")
    model, gm, movers, payload_id = _build(doc)
    data, gd = model.createData(), pin.GeometryData(gm)
    violations: list[str] = []
    collisions: list[str] = []
    names = r["joint_names"]
    for i in np.flatnonzero(np.any(q < lower - LIMIT_TOL_RAD, axis=1) | np.any(q > upper + LIMIT_TOL_RAD, axis=1)):
        violations.append(f"point {i}: outside joint limits")
    if np.any(np.diff(t) <= 0):
        violations.append("time stamps are not strictly increasing")
    if np.any(np.abs(v) > vmax * (1 + 1e-6)):
        violations.append(f"velocity above the limit at {int(np.sum(np.any(np.abs(v) > vmax * (1 + 1e-6), axis=1)))} points")
    if np.any(np.abs(a) > amax * (1 + 1e-3)):
        violations.append(f"acceleration above the limit at {int(np.sum(np.any(np.abs(a) > amax * (1 + 1e-3), axis=1)))} points")
    dt = np.diff(t)
    if len(dt) and np.all(dt > 0):
        seg_v = np.abs(np.diff(q, axis=0)) / dt[:, None]
        bad = np.flatnonzero(np.any(seg_v > vmax * (1 + VEL_TOL), axis=1))
        if bad.size:
            violations.append(f"segment speed above the limit on {bad.size} segments (first {int(bad[0])})")
    checks = 0
    req = coal.CollisionRequest()
    del req

    def collide(qc: np.ndarray) -> str | None:
        if pin.computeCollisions(model, data, gm, gd, qc, True):
            for k, res in enumerate(gd.collisionResults):
                if res.isCollision():
                    p = gm.collisionPairs[k]
                    return f"{gm.geometryObjects[p.first].name} / {gm.geometryObjects[p.second].name}"
            return "unknown pair"
        return None

    for i in range(len(q)):
        if i == 0:
            hit = collide(q[0])
            checks += 1
            if hit:
                collisions.append(f"point 0: {hit}")
            continue
        bounds = _reach_bounds(model, data, gm, gd, q[i - 1])
        dq = q[i] - q[i - 1]
        travel = float(np.abs(dq) @ bounds) * 1.05 + 1e-12  # upper bound of any point's displacement, m
        n = max(1, int(math.ceil(travel / resolution_m)))
        for s in range(1, n + 1):
            hit = collide(q[i - 1] + dq * (s / n))
            checks += 1
            if hit:
                collisions.append(f"segment {i - 1}->{i} at {s}/{n}: {hit}")
                break
    del names
    return Verification(not collisions and not violations, checks, max(len(q) - 1, 0), collisions, violations,
                        resolution_m)


def verify_file(path: str | Path, *, resolution_m: float = DEFAULT_RESOLUTION_M) -> Verification:
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise TrajectoryError(f"{path}: not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    if not isinstance(doc, dict) or doc.get("format") != "planning-workbench/trajectory":
        raise TrajectoryError(f"{path}: format: not a planning-workbench trajectory")
    return verify_document(doc, resolution_m=resolution_m)
