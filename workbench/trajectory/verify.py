"""Independent dense verification of a trajectory JSON: the motion the file describes, as a robot executes it.

Rebuilds robot, payload and obstacles from the file alone (its embedded URDF text and collision geometry,
pinocchio and coal; none of the planner's world or proximity code; a version-1 file without them falls back to
the URDF path it names). Then checks two curves, each at a resolution such that no point of the robot or
payload moves more than ``resolution_m`` between two checks, with coal's collision test:

- ``executed``: what a ROS ``joint_trajectory_controller`` executes from points with positions, velocities
  and accelerations, the quintic of each interval (``workbench.trajectory.quintic``), sampled in time; the
  clearance kept along it (coal's signed distance) and its largest deviation from the straight segments are
  measured;
- ``straight``: the straight joint-space segments between consecutive points (what the planner checked).

Also checks joint limits (at the points and along the executed curve), time stamps, and the velocity and
acceleration limits (the executed curve's exact peak speed per interval too).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import coal
import numpy as np
import pinocchio as pin

from workbench.model.reach import REACH_MARGIN_M, bounding_sphere, robot_reach

from workbench.errors import TrajectoryError

DEFAULT_RESOLUTION_M = 0.01
LIMIT_TOL_RAD = 1e-6
VEL_TOL = 0.05  # segment-average speed may exceed v_max by 5 %: the spline and the straight chord differ slightly
EXEC_VEL_TOL = 0.02  # the executed quintic's peak speed may exceed v_max by 2 % (points are timed at 98 %)
REACH_MARGIN = 1.05  # reach bounds are taken at an interval's start configuration: 5 % for the change within it
CURVES = ("executed", "straight")
CURVE_TEXT = {"executed": "executed quintic (ROS joint_trajectory_controller: positions, velocities, accelerations)",
              "straight": "straight segments between the points"}


CLOUD_CLEARANCE_CAP_M = 0.02  # a point cloud's clearance is measured exactly below this, m (see clearance)


@dataclass
class Verification:
    ok: bool
    checks: int  # configurations checked, every curve
    segments: int  # intervals between points
    collisions: list[str] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)
    resolution_m: float = DEFAULT_RESOLUTION_M
    curves: tuple[str, ...] = CURVES
    checks_per_curve: dict[str, int] = field(default_factory=dict)
    executed_clearance_m: float | None = None  # smallest signed distance along the executed curve
    executed_clearance_pair: str = ""
    executed_deviation_rad: float | None = None  # largest joint-space distance executed -> straight segment
    executed_deviation_m: float | None = None  # upper bound of any robot point's displacement for that gap
    models: tuple[str, ...] = ()  # the collision model of each obstacle that is not its own shape (a cloud)

    def curves_text(self) -> str:
        return " and ".join(f"{CURVE_TEXT[c]} ({self.checks_per_curve.get(c, 0)} configurations)"
                            for c in self.curves)

    def measures_text(self) -> str:
        if self.executed_clearance_m is None:
            return ""
        return (f"executed clearance {self.executed_clearance_m * 1e3:.1f} mm ({self.executed_clearance_pair}), "
                f"deviation from the straight segments {self.executed_deviation_rad * 1e3:.2f} mrad "
                f"(<= {self.executed_deviation_m * 1e3:.2f} mm of robot-point motion)")

    def summary(self) -> str:
        checked = f"checked {self.curves_text()} at {self.resolution_m * 100:g} cm"
        if self.models:
            checked += " against " + ", ".join(self.models)
        if self.ok:
            return (f"OK: {self.segments} intervals; {checked}; no collision, limits respected; "
                    + self.measures_text())
        problems = self.collisions[:5] + self.violations[:5]
        return (f"FAILED: {len(self.collisions)} collisions, {len(self.violations)} violations; "
                + "; ".join(problems) + f" ({checked})")

    def as_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "checks": self.checks, "checks_per_curve": dict(self.checks_per_curve),
                "curves": {c: CURVE_TEXT[c] for c in self.curves}, "resolution_m": self.resolution_m,
                "executed_clearance_m": self.executed_clearance_m,
                "executed_clearance_pair": self.executed_clearance_pair,
                "executed_deviation_rad": self.executed_deviation_rad,
                "executed_deviation_m": self.executed_deviation_m,
                "models": list(self.models), "collisions": self.collisions[:20], "violations": self.violations[:20]}


def _geometry(d: dict[str, Any]) -> coal.CollisionGeometry:
    kind = d["shape"]
    if kind == "box":
        return coal.Box(*map(float, d["size"]))
    if kind == "sphere":
        return coal.Sphere(float(d["radius"]))
    if kind == "cylinder":
        return coal.Cylinder(float(d["radius"]), float(d["length"]))
    if kind == "capsule":
        return coal.Capsule(float(d["radius"]), float(d["length"]))
    if kind == "convex":
        pts = np.asarray(d["vertices"], dtype=float)
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(0, len(pts))
        bvh.addVertices(pts)
        bvh.endModel()
        bvh.buildConvexHull(False, "Qt")
        return bvh.convex
    if kind == "pointcloud":  # the cubes of its voxels, as coal's octree holds them (the planner's model)
        try:
            res = float(d["resolution"])
            voxels = np.asarray(d["voxels"], dtype=np.int64).reshape(-1, 3)
        except (KeyError, TypeError, ValueError) as exc:
            raise TrajectoryError(f"obstacle {d.get('name')!r}: malformed point cloud model: {exc!r}") from None
        if not (math.isfinite(res) and res > 0) or len(voxels) == 0:
            raise TrajectoryError(f"obstacle {d.get('name')!r}: a point cloud model needs a positive resolution "
                                  f"and at least one voxel")
        return coal.makeOctree((voxels + 0.5) * res, res)
    raise TrajectoryError(f"unknown shape {kind!r}")


def _voxel_ball(o: dict[str, Any]) -> tuple[np.ndarray, float]:
    res = float(o["resolution"])
    centres = (np.asarray(o["voxels"], dtype=float).reshape(-1, 3) + 0.5) * res
    c = 0.5 * (centres.min(axis=0) + centres.max(axis=0))
    return c, float(np.linalg.norm(centres - c, axis=1).max()) + res * math.sqrt(3) / 2


def _se3(position, quat_xyzw) -> pin.SE3:
    x, y, z, w = map(float, quat_xyzw)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.asarray(position, dtype=float))


def _reduce(model: pin.Model, locked: dict[str, Any]) -> tuple[pin.Model, list[int], np.ndarray]:
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        if not model.existJointName(name):
            raise TrajectoryError(f"robot.locked_joints: no joint {name!r} in the URDF")
        jid = model.getJointId(name)
        if model.joints[jid].nq == 1:
            q_ref[model.joints[jid].idx_q] = float(value)
        ids.append(jid)
    return model, ids, q_ref


def _robot_from_embedded(r: dict[str, Any]) -> tuple[pin.Model, pin.GeometryModel]:
    """Kinematics from the embedded URDF text, collision geometry from the embedded hulls: no file needed."""
    model, ids, q_ref = _reduce(pin.buildModelFromXML(r["urdf_text"]), r["locked_joints"])
    if ids:
        model = pin.buildReducedModel(model, ids, q_ref)
    gm = pin.GeometryModel()
    for g in r["collision"]:
        if not model.existJointName(g["parent_joint"]):
            raise TrajectoryError(f"robot.collision: {g['name']!r} hangs on joint {g['parent_joint']!r}, "
                                  "which the URDF does not have")
        placement = _se3(g["placement"]["position"], g["placement"]["quat_xyzw"])
        gm.addGeometryObject(pin.GeometryObject(g["name"], int(model.getJointId(g["parent_joint"])), placement,
                                                _geometry(g)))
    return model, gm


def _robot_from_urdf_path(r: dict[str, Any]) -> tuple[pin.Model, pin.GeometryModel]:
    """Version-1 files: the URDF (and meshes) at the paths of the machine that wrote the file."""
    import re

    try:
        text = Path(r["urdf"]).read_text(encoding="utf-8")
    except OSError as exc:
        raise TrajectoryError(f"robot.urdf: cannot read {r['urdf']!r} ({exc.strerror}); the file embeds no "
                              "robot (written before version 2)") from None
    text = re.sub(r'<joint([^>]*)type="continuous"', r'<joint\1type="revolute"', text)  # same joint set as planned
    model = pin.buildModelFromXML(text)
    gm = pin.buildGeomFromUrdfString(model, text, pin.COLLISION, package_dirs=r["package_dirs"])
    model, ids, q_ref = _reduce(model, r["locked_joints"])
    if ids:
        model, gm = pin.buildReducedModel(model, gm, ids, q_ref)
    for g in gm.geometryObjects:  # convex hulls, as the file declares
        if hasattr(g.geometry, "buildConvexRepresentation") and not type(g.geometry).__name__.startswith("Convex"):
            g.geometry.buildConvexHull(True, "Qt")
            g.geometry = g.geometry.convex
    return model, gm


def _build(doc: dict[str, Any]):
    r = doc["robot"]
    if r.get("urdf_text") and r.get("collision"):
        model, gm = _robot_from_embedded(r)
    else:
        model, gm = _robot_from_urdf_path(r)
    names = [model.names[i] for i in range(1, model.njoints)]
    if names != r["joint_names"]:
        raise TrajectoryError(f"joint names in the file {r['joint_names']} do not match the URDF {names}")
    n_robot = len(gm.geometryObjects)
    ee = model.frames[model.getFrameId(r["ee_frame"])]
    payload_id = None
    if doc.get("payload"):
        p = doc["payload"]
        placement = ee.placement * _se3(p["pose_in_ee"]["position"], p["pose_in_ee"]["quat_xyzw"])
        payload_id = gm.addGeometryObject(pin.GeometryObject(p.get("name", "payload"), ee.parentJoint, placement,
                                                             _geometry(p)))
    # The obstacles stay out of pinocchio's model (no object and no pair per item): coal objects, queried
    # through coal's broad phase by ``_Obstacles``. An obstacle beyond the robot's reach plus REACH_MARGIN_M
    # can touch no configuration: left out (its bounding ball from the file's own numbers; a cloud's from its
    # voxels).
    reach = robot_reach(model, gm)
    obstacles, beyond = [], 0
    for o in doc["obstacles"]:
        placement = _se3(o["position"], o["quat_xyzw"])
        geometry = _geometry(o)
        if reach is not None:
            centre, radius_m = bounding_sphere(geometry) if o.get("shape") != "pointcloud" else _voxel_ball(o)
            if np.linalg.norm(placement.act(centre) - reach[0]) - radius_m > reach[1] + REACH_MARGIN_M:
                beyond += 1
                continue
        obstacles.append((str(o["name"]), geometry, placement, o.get("shape") == "pointcloud"))
    movers = [k for k in range(n_robot) if gm.geometryObjects[k].parentJoint != 0]
    if payload_id is not None:
        for k in range(n_robot):
            if gm.geometryObjects[k].parentJoint != ee.parentJoint:
                gm.addCollisionPair(pin.CollisionPair(payload_id, k))
    for a, b in r.get("self_collision_pairs", []):
        if not (gm.existGeometryName(a) and gm.existGeometryName(b)):
            raise TrajectoryError(f"robot.self_collision_pairs: no geometry {a!r} or {b!r} in the robot")
        gm.addCollisionPair(pin.CollisionPair(gm.getGeometryId(a), gm.getGeometryId(b)))
    return model, gm, movers, payload_id, obstacles, beyond


class _Obstacles:
    """The file's obstacles against the robot's geometries (every one, fixed or moving, and the payload), by
    coal: the solid ones in a dynamic AABB tree (collision and distance queries sublinear in their number), a
    point cloud's octree beside it (its distance measured only where it can be the nearest and within
    CLOUD_CLEARANCE_CAP_M: a collision test with that security margin says whether it is within it; the
    clearance is exact below the cap, the cap itself above it; the collision verdict is coal's test)."""

    def __init__(self, gm: pin.GeometryModel, obstacles: list) -> None:
        self.gm = gm
        self.robot = list(range(len(gm.geometryObjects)))
        self.robot_objects = [coal.CollisionObject(gm.geometryObjects[g].geometry) for g in self.robot]
        self.solid = [(name, geom, placement) for name, geom, placement, cloud in obstacles if not cloud]
        self.clouds = [(name, geom, _tf(placement)) for name, geom, placement, cloud in obstacles if cloud]
        self.manager = coal.DynamicAABBTreeCollisionManager()
        self._keep = [coal.CollisionObject(geom, _tf(placement)) for _, geom, placement in self.solid]
        for obj in self._keep:
            self.manager.registerObject(obj)
        self.manager.setup()
        self.margin = coal.CollisionRequest()

    def place(self, gd: pin.GeometryData) -> None:
        """The robot's objects at the geometry placements of ``gd``."""
        for g, obj in zip(self.robot, self.robot_objects):
            obj.setTransform(_tf(gd.oMg[g]))
            obj.computeAABB()

    def collision(self, gd: pin.GeometryData) -> str | None:
        """'robot geometry / obstacle' of a pair in collision at ``gd``'s placements, else None."""
        self.place(gd)
        for g, obj in zip(self.robot, self.robot_objects):
            if self.solid:
                cb = coal.CollisionCallBackDefault()
                self.manager.collide(obj, cb)
                if cb.data.result.isCollision():
                    return f"{self.gm.geometryObjects[g].name} / {self._nearest_solid(obj)}"
            for name, geom, tf in self.clouds:
                if coal.collide(obj.collisionGeometry(), obj.getTransform(), geom, tf, coal.CollisionRequest(),
                                coal.CollisionResult()):
                    return f"{self.gm.geometryObjects[g].name} / {name}"
        return None

    def clearance(self, gd: pin.GeometryData, d: float) -> tuple[float, Callable[[], str] | None]:
        """The smallest signed distance (m) from the robot to an obstacle if below ``d``, and a call that names
        the pair (None: no obstacle nearer than d). The name of a solid obstacle takes a scan of them all, so it
        is found only when asked (for the smallest clearance of a whole trajectory, once)."""
        self.place(gd)
        best, label = d, None
        for g, obj in zip(self.robot, self.robot_objects):
            if self.solid:
                cb = coal.DistanceCallBackDefault()
                self.manager.distance(obj, cb)
                if cb.data.result.min_distance < best:
                    best, label = float(cb.data.result.min_distance), (g, None)
            for name, geom, tf in self.clouds:
                self.margin.security_margin = max(0.0, min(best, CLOUD_CLEARANCE_CAP_M))  # not negative: octree
                if not coal.collide(obj.collisionGeometry(), obj.getTransform(), geom, tf, self.margin,
                                    coal.CollisionResult()):
                    if CLOUD_CLEARANCE_CAP_M < best:
                        best, label = CLOUD_CLEARANCE_CAP_M, (g, name)  # farther than the cap: the cap bounds it
                    continue
                dc = coal.distance(obj.collisionGeometry(), obj.getTransform(), geom, tf, coal.DistanceRequest(),
                                   coal.DistanceResult())
                if dc < best:
                    best, label = float(dc), (g, name)
        if label is None:
            return best, None
        g, name = label
        robot_name = self.gm.geometryObjects[g].name
        if name is not None:
            return best, lambda: f"{robot_name} / {name}"
        obj = self.robot_objects[self.robot.index(g)]
        placed = coal.CollisionObject(obj.collisionGeometry(), coal.Transform3s(obj.getTransform()))
        return best, lambda: f"{robot_name} / {self._nearest_solid(placed)}"

    def _nearest_solid(self, obj: coal.CollisionObject) -> str:
        """The solid obstacle nearest ``obj`` (a scan: only to name a pair)."""
        best, name = math.inf, "?"
        for (n, geom, placement) in self.solid:
            dd = coal.distance(obj.collisionGeometry(), obj.getTransform(), geom, _tf(placement),
                               coal.DistanceRequest(), coal.DistanceResult())
            if dd < best:
                best, name = dd, n
        return name


def _tf(m: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(np.asarray(m.rotation), np.asarray(m.translation))


class _Reach:
    """Per joint j, an upper bound (m) of |p - o_j| over every geometry point moved by joint j: each moving
    geometry's bounding sphere (coal's local AABB centre and radius, read once), its centre placed by its
    joint, its distance to the origin of every joint that moves it, plus its radius."""

    def __init__(self, model, gm):
        self.model = model
        geoms, centres, radii, joints, slots = [], [], [], [], []
        for k, g in enumerate(gm.geometryObjects):
            if g.parentJoint == 0:
                continue
            geom = g.geometry
            geom.computeLocalAABB()
            geoms.append(k)
            centres.append(g.placement.act(np.asarray(geom.aabb_center)))  # in its joint's frame
            radii.append(float(geom.aabb_radius))
            j = g.parentJoint
            while j > 0:  # every joint that moves it
                joints.append(j)
                slots.append(len(geoms) - 1)
                j = model.parents[j]
        self.parent = np.array([gm.geometryObjects[k].parentJoint for k in geoms], dtype=int)
        self.centre_local = np.array(centres, dtype=float).reshape(-1, 3)
        self.radius = np.array(radii, dtype=float)
        self.joint = np.array(joints, dtype=int)  # (geometry, supporting joint) rows
        self.slot = np.array(slots, dtype=int)
        self.idx_v = np.array([model.joints[j].idx_v for j in joints], dtype=int)

    def bounds(self, data, q) -> np.ndarray:
        model = self.model
        pin.forwardKinematics(model, data, q)
        R = np.array([data.oMi[j].rotation for j in range(model.njoints)])
        t = np.array([data.oMi[j].translation for j in range(model.njoints)])
        c = np.einsum("gij,gj->gi", R[self.parent], self.centre_local) + t[self.parent]  # world centres, m
        reach = np.linalg.norm(c[self.slot] - t[self.joint], axis=1) + self.radius[self.slot]
        bounds = np.zeros(model.nv)
        np.maximum.at(bounds, self.idx_v, reach)
        return bounds


def _read_points(doc: dict[str, Any]):
    try:
        points = doc["joint_trajectory"]["points"]
        q = np.array([p["positions"] for p in points], dtype=float)
        v = np.array([p["velocities"] for p in points], dtype=float)
        a = np.array([p["accelerations"] for p in points], dtype=float)
        t = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in points])
        r = doc["robot"]
        limits = tuple(np.array(r[k], dtype=float) for k in ("position_lower_rad", "position_upper_rad",
                                                               "velocity_max_rad_s", "acceleration_max_rad_s2"))
    except (KeyError, TypeError, ValueError) as exc:
        raise TrajectoryError(f"malformed trajectory file: {exc!r}") from None
    if q.ndim != 2 or len(q) == 0 or not np.all(np.isfinite(q)):
        raise TrajectoryError("trajectory has no points or non-finite positions")
    if v.shape != q.shape or a.shape != q.shape or t.shape != (len(q),) or not (
            np.all(np.isfinite(v)) and np.all(np.isfinite(a)) and np.all(np.isfinite(t))):
        raise TrajectoryError("joint_trajectory.points: every point needs finite positions, velocities, "
                              "accelerations and time_from_start")
    return q, v, a, t, limits


def verify_document(doc: dict[str, Any], *, resolution_m: float = DEFAULT_RESOLUTION_M,
                    curves: tuple[str, ...] = CURVES) -> Verification:
    """Check ``curves`` (both by default: the executed quintic and the straight segments) densely."""
    from workbench.trajectory import quintic

    if not (isinstance(resolution_m, (int, float)) and math.isfinite(resolution_m) and resolution_m > 0):
        raise TrajectoryError(f"--resolution: must be a positive number of metres (got {resolution_m!r})")
    unknown = [c for c in curves if c not in CURVES]
    if unknown or not curves:
        raise TrajectoryError(f"curves: expected some of {CURVES} (got {curves!r})")
    q, v, a, t, (lower, upper, vmax, amax) = _read_points(doc)
    model, gm, _movers, _payload_id, obstacles, n_beyond_reach = _build(doc)
    data, gd = model.createData(), pin.GeometryData(gm)
    violations: list[str] = []
    collisions: list[str] = []
    for i in np.flatnonzero(np.any(q < lower - LIMIT_TOL_RAD, axis=1) | np.any(q > upper + LIMIT_TOL_RAD, axis=1)):
        violations.append(f"point {i}: outside joint limits")
    dt = np.diff(t)
    timed_ok = bool(np.all(dt > 0))
    if not timed_ok:
        violations.append("time stamps are not strictly increasing")
    if np.any(np.abs(v) > vmax * (1 + 1e-6)):
        violations.append(f"velocity above the limit at {int(np.sum(np.any(np.abs(v) > vmax * (1 + 1e-6), axis=1)))} points")
    if np.any(np.abs(a) > amax * (1 + 1e-3)):
        violations.append(f"acceleration above the limit at {int(np.sum(np.any(np.abs(a) > amax * (1 + 1e-3), axis=1)))} points")
    if len(dt) and timed_ok:
        seg_v = np.abs(np.diff(q, axis=0)) / dt[:, None]
        bad = np.flatnonzero(np.any(seg_v > vmax * (1 + VEL_TOL), axis=1))
        if bad.size:
            violations.append(f"segment speed above the limit on {bad.size} segments (first {int(bad[0])})")

    # the robot's own pairs by pinocchio, the obstacles by coal's broad phase (``_Obstacles``)
    near = _Obstacles(gm, obstacles)

    def collide(qc: np.ndarray) -> str | None:
        pin.forwardKinematics(model, data, qc)
        pin.updateGeometryPlacements(model, data, gm, gd)
        if gm.collisionPairs and pin.computeCollisions(gm, gd, True):
            for k, res in enumerate(gd.collisionResults):
                if res.isCollision():
                    return _pair_name(gm, k)
        return near.collision(gd)

    def clearance(qc: np.ndarray) -> tuple[float, Callable[[], str]]:
        """(the smallest signed distance m at qc, a call that names its pair)."""
        pin.forwardKinematics(model, data, qc)
        pin.updateGeometryPlacements(model, data, gm, gd)
        d, name = math.inf, (lambda: "")
        if gm.collisionPairs:
            k = int(pin.computeDistances(gm, gd))
            d, name = float(gd.distanceResults[k].min_distance), (lambda: _pair_name(gm, k))
        d2, name2 = near.clearance(gd, d)
        return (d2, name2) if name2 is not None else (d, name)

    checks = {c: 0 for c in curves}
    hit = collide(q[0])
    if hit:
        collisions.append(f"point 0: {hit}")
    reach = _Reach(model, gm)
    bounds = [reach.bounds(data, q[i]) for i in range(len(q) - 1)]

    if "straight" in curves:
        checks["straight"] += 1
        for i in range(1, len(q)):
            dq = q[i] - q[i - 1]
            travel = float(np.abs(dq) @ bounds[i - 1]) * REACH_MARGIN + 1e-12  # bound of any point's motion, m
            n = max(1, int(math.ceil(travel / resolution_m)))
            for s in range(1, n + 1):
                hit = collide(q[i - 1] + dq * (s / n))
                checks["straight"] += 1
                if hit:
                    collisions.append(f"straight segment {i - 1}->{i} at {s}/{n}: {hit}")
                    break

    exec_clear, exec_pair, dev_rad, dev_m = math.inf, (lambda: ""), 0.0, 0.0
    if "executed" in curves and timed_ok:
        checks["executed"] += 1
        exec_clear, exec_pair = clearance(q[0])
        peak_v = np.zeros(len(vmax))
        # (6, K, n): every interval's quintic at once, the same arithmetic as one interval's
        coeffs = quintic.coefficients(q[:-1], v[:-1], a[:-1], q[1:], v[1:], a[1:], dt[:, None])
        peaks = quintic.max_abs_velocity_all(coeffs, dt)  # rad/s, exact per joint and interval
        for i in range(1, len(q)):
            T = float(dt[i - 1])
            c = coeffs[:, i - 1, :]
            vpk = peaks[i - 1]
            peak_v = np.maximum(peak_v, vpk / vmax)
            # Any robot point moves at most sum_j bound_j * |dq_j/dt| m/s: samples dt_s apart are <= resolution.
            travel = float(vpk @ bounds[i - 1]) * REACH_MARGIN * T + 1e-12
            n = max(1, int(math.ceil(travel / resolution_m)))
            taus = T * np.arange(1, n + 1) / n
            qs = quintic.evaluate(c, taus)
            qs[-1] = q[i]  # the quintic ends on the point exactly; no rounding drift
            chord = q[i] - q[i - 1]
            L2 = float(chord @ chord)
            s_par = np.clip((qs - q[i - 1]) @ chord / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(qs))
            gap = np.abs(qs - (q[i - 1] + s_par[:, None] * chord))  # (n, nq) rad, to the closest chord point
            dev_rad = max(dev_rad, float(np.linalg.norm(gap, axis=1).max()))
            dev_m = max(dev_m, float((gap @ bounds[i - 1]).max()) * REACH_MARGIN)
            for s, qc in enumerate(qs):
                checks["executed"] += 1
                d, pair = clearance(qc)
                if d < exec_clear:
                    exec_clear, exec_pair = d, pair
                if d <= 0.0 or collide(qc):
                    hit = collide(qc) or pair()
                    collisions.append(f"executed interval {i - 1}->{i} at t = {t[i - 1] + taus[s]:.3f} s: {hit}")
                    break
        excess = quintic.limit_excess_per_interval(q, v, a, t, lower, upper)  # rad, exact where it matters
        beyond = np.flatnonzero(excess > LIMIT_TOL_RAD)
        if beyond.size:
            k = int(beyond[0])
            violations.append(f"executed interval {k}->{k + 1}: {excess[k] * 1e3:.3f} mrad outside the joint limits"
                              + (f" ({beyond.size} intervals)" if beyond.size > 1 else ""))
        if np.any(peak_v > 1 + EXEC_VEL_TOL):
            j = int(np.argmax(peak_v))
            violations.append(f"executed speed above the limit: {doc['robot']['joint_names'][j]} peaks at "
                              f"{peak_v[j] * 100:.0f} % of its limit")
    executed = "executed" in curves and timed_ok
    return Verification(
        not collisions and not violations, sum(checks.values()), max(len(q) - 1, 0), collisions, violations,
        float(resolution_m), tuple(curves), checks,
        executed_clearance_m=float(exec_clear) if executed and math.isfinite(exec_clear) else None,
        executed_clearance_pair=exec_pair() if executed else "",
        executed_deviation_rad=dev_rad if executed else None,
        executed_deviation_m=dev_m if executed else None, models=_models(doc, n_beyond_reach))


def _models(doc: dict[str, Any], beyond: int) -> tuple[str, ...]:
    return ((f"{beyond} obstacles left out beyond the robot's reach",) if beyond else ()) + tuple(f"{o['name']}'s voxel model ({len(o['voxels'])} cubes of {float(o['resolution']) * 100:g} cm, within "
                 f"{float(o['resolution']) * math.sqrt(3) * 1e3:.0f} mm of its {o.get('points', '?')} points)"
                 for o in doc.get("obstacles", []) if o.get("shape") == "pointcloud")


def _pair_name(gm: pin.GeometryModel, k: int) -> str:
    p = gm.collisionPairs[k]
    return f"{gm.geometryObjects[p.first].name} / {gm.geometryObjects[p.second].name}"


def verify_file(path: str | Path, *, resolution_m: float = DEFAULT_RESOLUTION_M) -> Verification:
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise TrajectoryError(f"{path}: not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    if not isinstance(doc, dict) or doc.get("format") != "planning-workbench/trajectory":
        raise TrajectoryError(f"{path}: format: not a planning-workbench trajectory (got {doc.get('format')!r})"
                              if isinstance(doc, dict) else f"{path}: format: not a planning-workbench trajectory")
    if doc.get("version") not in (1, 2):
        raise TrajectoryError(f"{path}: version: expected 1 or 2 (got {doc.get('version')!r})")
    try:
        return verify_document(doc, resolution_m=resolution_m)
    except TrajectoryError as exc:
        raise TrajectoryError(f"{path}: {exc}") from None
