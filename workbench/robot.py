"""Robots: example-robot-data arms by name, or any URDF (+ SRDF), reduced to the arm joints.

Grippers are locked, collision geometry is replaced by convex hulls (signed distance, about 1 µs a pair),
self-collision pairs come from the SRDF where there is one.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from workbench.errors import RobotError
from workbench.scene.model import RobotSpec

# name -> (example-robot-data loader, default tool frame, default finger opening m, accel limits rad/s^2)
KNOWN_ROBOTS: dict[str, tuple[str, str, float, tuple[float, ...] | None]] = {
    "panda": ("panda", "panda_hand_tcp", 0.04, (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)),
    "ur5": ("ur5", "tool0", 0.0, None),
    "ur10": ("ur10", "tool0", 0.0, None),
    "xarm7": ("xarm7", "link_eef", 0.0, None),
    "kinova": ("kinova", "j2s6s200_end_effector", 0.0, None),
}
HOME_POSTURES: dict[str, tuple[float, ...]] = {
    "panda": (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
    "ur5": (0.0, -1.57, 1.57, -1.57, -1.57, 0.0),
    "ur10": (0.0, -1.57, 1.57, -1.57, -1.57, 0.0),
}
GRIPPER_PATTERN = re.compile(r"finger|gripper|knuckle|jaw", re.IGNORECASE)
CONTINUOUS_LIMIT_RAD = math.pi  # a continuous joint becomes revolute within +-pi


@dataclass
class Robot:
    """An arm: a reduced pinocchio model (arm joints only) with convex collision geometry."""

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel
    ee_frame: str
    ee_frame_id: int
    joint_names: tuple[str, ...]
    q_lower: np.ndarray  # rad
    q_upper: np.ndarray  # rad
    v_max: np.ndarray  # rad/s
    a_max: np.ndarray  # rad/s^2
    self_pairs: tuple[tuple[str, str], ...]  # robot geometry-name pairs to check for self-collision
    urdf_path: str
    package_dirs: tuple[str, ...]
    locked: dict[str, float]  # joint name -> value (m or rad) of every locked joint

    @property
    def nq(self) -> int:
        return self.model.nq

    def neutral(self) -> np.ndarray:
        """The robot's home posture (rad): a ready pose for known arms, else zeros clipped to the limits."""
        home = HOME_POSTURES.get(self.name)
        if home is not None and len(home) == self.nq:
            return np.array(home, dtype=float)
        return np.clip(np.zeros(self.nq), self.q_lower, self.q_upper)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(q >= self.q_lower - tol) and np.all(q <= self.q_upper + tol))

    def limit_violations(self, q: np.ndarray, tol: float = 1e-9) -> list[str]:
        out = []
        for name, v, lo, hi in zip(self.joint_names, q, self.q_lower, self.q_upper):
            if not (lo - tol <= v <= hi + tol):
                out.append(f"{name}={v:.4f} outside [{lo:.4f}, {hi:.4f}]")
        return out


def _erd_paths(loader_name: str) -> tuple[str, str | None, str]:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError as exc:  # pragma: no cover - dependency missing
        raise RobotError(f"example-robot-data-loaders is not installed: {exc}") from None
    loader = ROBOTS[loader_name]()
    return loader.df_path, loader.srdf_path, loader.model_path


def _patched_urdf(urdf_path: str) -> str:
    """Read a URDF, turning continuous joints into revolute ones with +-pi limits (keeps nq == nv)."""
    text = Path(urdf_path).read_text(encoding="utf-8")

    def fix(match: re.Match[str]) -> str:
        block = match.group(0).replace('type="continuous"', 'type="revolute"')
        if "<limit" in block:
            block = re.sub(r"<limit([^>]*)/>", lambda m: _ensure_limits(m.group(1)), block)
        else:
            block = block.replace("</joint>", f'<limit lower="{-CONTINUOUS_LIMIT_RAD}" upper="{CONTINUOUS_LIMIT_RAD}" '
                                              'effort="100" velocity="2.0"/></joint>')
        return block

    return re.sub(r'<joint[^>]*type="continuous"[^>]*>.*?</joint>', fix, text, flags=re.DOTALL)


def _ensure_limits(attrs: str) -> str:
    if "lower=" not in attrs:
        attrs += f' lower="{-CONTINUOUS_LIMIT_RAD}"'
    if "upper=" not in attrs:
        attrs += f' upper="{CONTINUOUS_LIMIT_RAD}"'
    return f"<limit{attrs}/>"


def _convexify(gmodel: pin.GeometryModel) -> None:
    """Replace mesh geometry by its convex hull (signed distance, ~20x faster than BVH distance)."""
    for g in gmodel.geometryObjects:
        geom = g.geometry
        if hasattr(geom, "buildConvexRepresentation") and not type(geom).__name__.startswith("Convex"):
            geom.buildConvexHull(True, "Qt")  # a real hull: buildConvexRepresentation keeps the mesh as is
            g.geometry = geom.convex


def load_robot(spec: RobotSpec | str = "panda") -> Robot:
    if isinstance(spec, str):
        spec = RobotSpec(name=spec)
    return _load_robot_cached(spec)


@lru_cache(maxsize=8)
def _load_robot_cached(spec: RobotSpec) -> Robot:
    accel: tuple[float, ...] | None = None
    if spec.urdf is None:
        if spec.name not in KNOWN_ROBOTS:
            raise RobotError(f"unknown robot {spec.name!r} (known: {', '.join(KNOWN_ROBOTS)}; "
                             "or give robot.urdf = PATH)")
        loader_name, default_ee, default_opening, accel = KNOWN_ROBOTS[spec.name]
        urdf_path, srdf_path, package_dir = _erd_paths(loader_name)
        package_dirs = [package_dir, str(Path(package_dir).resolve().parent.parent)]
    else:
        urdf_path, srdf_path = spec.urdf, spec.srdf
        package_dirs = [str(Path(urdf_path).parent), str(Path(urdf_path).parent.parent)]
        default_ee, default_opening = "", 0.0
    try:
        xml = _patched_urdf(urdf_path)
        model = pin.buildModelFromXML(xml)
        cmodel = pin.buildGeomFromUrdfString(model, xml, pin.COLLISION, package_dirs=package_dirs)
        vmodel = pin.buildGeomFromUrdfString(model, xml, pin.VISUAL, package_dirs=package_dirs)
    except (OSError, ValueError, RuntimeError) as exc:
        raise RobotError(f"cannot load URDF {urdf_path}: {exc}") from None

    ee_frame = spec.ee_frame or default_ee
    if not ee_frame:
        # Last frame of the model: for a serial arm, the tool.
        ee_frame = model.frames[model.nframes - 1].name
    if not model.existFrame(ee_frame):
        raise RobotError(f"robot {spec.name!r} has no frame {ee_frame!r}")
    ee_joint = model.frames[model.getFrameId(ee_frame)].parentJoint

    # The arm: joints on the chain from the root to the end-effector; everything else (fingers) is locked.
    chain = set()
    j = ee_joint
    while j > 0:
        chain.add(j)
        j = model.parents[j]
    opening = default_opening if spec.gripper_opening_m is None else spec.gripper_opening_m
    q_ref = pin.neutral(model)
    locked_ids, locked = [], {}
    for jid in range(1, model.njoints):
        if jid in chain:
            continue
        name = model.names[jid]
        idx = model.joints[jid].idx_q
        value = opening if GRIPPER_PATTERN.search(name) else float(q_ref[idx])
        if model.joints[jid].nq == 1:
            q_ref[idx] = value
        locked_ids.append(jid)
        locked[name] = value

    # Self-collision pairs: SRDF where there is one, else every non-adjacent pair not touching at q_ref.
    cmodel.addAllCollisionPairs()
    if srdf_path:
        try:
            pin.removeCollisionPairs(model, cmodel, srdf_path)
        except (OSError, ValueError, RuntimeError) as exc:
            raise RobotError(f"cannot read SRDF {srdf_path}: {exc}") from None
    full_pairs = [(cmodel.geometryObjects[p.first].name, cmodel.geometryObjects[p.second].name)
                  for p in cmodel.collisionPairs]

    if locked_ids:
        rmodel, (rcmodel, rvmodel) = pin.buildReducedModel(model, [cmodel, vmodel], locked_ids, q_ref)
    else:
        rmodel, rcmodel, rvmodel = model, cmodel, vmodel
    _convexify(rcmodel)

    names = {g.name for g in rcmodel.geometryObjects}
    pairs = [(a, b) for a, b in full_pairs if a in names and b in names]
    if not srdf_path:
        pairs = _default_self_pairs(rmodel, rcmodel, pairs)
    # Drop pairs on the same joint (rigidly attached after reduction) and pairs touching at the reference.
    parent = {g.name: g.parentJoint for g in rcmodel.geometryObjects}
    pairs = [(a, b) for a, b in pairs if parent[a] != parent[b]]

    nq = rmodel.nq
    lower = np.array(rmodel.lowerPositionLimit, dtype=float)
    upper = np.array(rmodel.upperPositionLimit, dtype=float)
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        lower = np.where(np.isfinite(lower), lower, -2 * math.pi)
        upper = np.where(np.isfinite(upper), upper, 2 * math.pi)
    vmax = np.array(rmodel.velocityLimit, dtype=float)
    vmax = np.where((vmax > 0) & np.isfinite(vmax), vmax, 2.0)
    amax = np.array(accel, dtype=float) if accel is not None and len(accel) == nq else 3.0 * vmax
    joint_names = tuple(rmodel.names[i] for i in range(1, rmodel.njoints))
    return Robot(
        name=spec.name, model=rmodel, collision_model=rcmodel, visual_model=rvmodel, ee_frame=ee_frame,
        ee_frame_id=int(rmodel.getFrameId(ee_frame)), joint_names=joint_names, q_lower=lower, q_upper=upper,
        v_max=vmax, a_max=amax, self_pairs=tuple(pairs), urdf_path=str(urdf_path),
        package_dirs=tuple(package_dirs), locked=locked,
    )


def _default_self_pairs(model: pin.Model, cmodel: pin.GeometryModel,
                        pairs: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """Without an SRDF: skip adjacent links and pairs already in contact at the neutral configuration."""
    parent = {g.name: g.parentJoint for g in cmodel.geometryObjects}
    keep = []
    data = model.createData()
    q0 = np.clip(np.zeros(model.nq), model.lowerPositionLimit, model.upperPositionLimit)
    gm = pin.GeometryModel()
    for g in cmodel.geometryObjects:
        gm.addGeometryObject(g.copy())
    candidates = []
    for a, b in pairs:
        ja, jb = parent[a], parent[b]
        if ja == jb or model.parents[ja] == jb or model.parents[jb] == ja:
            continue
        candidates.append((a, b))
        gm.addCollisionPair(pin.CollisionPair(gm.getGeometryId(a), gm.getGeometryId(b)))
    gd = pin.GeometryData(gm)
    pin.computeDistances(model, data, gm, gd, q0)
    for k, (a, b) in enumerate(candidates):
        if gd.distanceResults[k].min_distance > 0.005:
            keep.append((a, b))
    return keep


def ee_pose(robot: Robot, data: pin.Data, q: np.ndarray) -> pin.SE3:
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.ee_frame_id]
