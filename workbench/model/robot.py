"""Robots: example-robot-data arms by name, or any URDF (+ SRDF), reduced to the arm joints.

Grippers are locked, collision geometry is replaced by convex hulls (signed distance, about 1 µs a pair; long
non-convex links by one hull per slab), self-collision pairs follow MoveIt setup assistant's rules on those hulls
with the SRDF winning pair by pair (workbench/model/self_collision.py, docs/scene-format.md "Robots").
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from workbench.errors import RobotError
from workbench.scene.model import RobotSpec
from workbench.model.self_collision import SelfCollisionModel, select_self_pairs
from workbench.model.srdf import read_urdf_tree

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
    # Upright, elbow bent, hand forward (joint 4 at zero: the xArm's own zero pose is a straight, vertical arm).
    "xarm7": (0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0),
    # A ready posture, hand 27 cm in front of the base (joints 2 and 3 have no zero inside their limits and their
    # lower limits fold the arm onto itself: link 3 / link 6 are in collision there, meshes too).
    "kinova": (-2.64, 2.9, 1.3, -2.07, 1.4, 0.0),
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
    home: np.ndarray | None = None  # rad, the default posture (see neutral())
    self_collision: SelfCollisionModel | None = None  # every pair's decision and where the pairs came from

    @property
    def nq(self) -> int:
        return self.model.nq

    def neutral(self) -> np.ndarray:
        """The robot's home posture (rad): a ready pose for known arms, else zeros clipped to the limits."""
        if self.home is not None:
            return np.array(self.home, dtype=float)
        return _home_posture(self.name, self.nq, self.q_lower, self.q_upper)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(q >= self.q_lower - tol) and np.all(q <= self.q_upper + tol))

    def limit_violations(self, q: np.ndarray, tol: float = 1e-9) -> list[str]:
        out = []
        for name, v, lo, hi in zip(self.joint_names, q, self.q_lower, self.q_upper):
            if not (lo - tol <= v <= hi + tol):
                out.append(f"{name}={v:.4f} outside [{lo:.4f}, {hi:.4f}]")
        return out


def _home_posture(name: str, nq: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """A known arm's ready posture, else zeros clipped to the joint limits (rad)."""
    home = HOME_POSTURES.get(name)
    if home is not None and len(home) == nq:
        return np.array(home, dtype=float)
    return np.clip(np.zeros(nq), lower, upper)


def _erd_paths(loader_name: str) -> tuple[str, str | None, str]:
    """(URDF, SRDF or None, model folder) of an example-robot-data arm, from the loader's class attributes: making
    a loader builds the whole robot (1-3 s) only to be thrown away. Falls back to that if the layout differs."""
    try:
        from example_robot_data.robots_loader import ROBOTS
        from example_robot_data.utils import getModelPath
    except ImportError as exc:  # pragma: no cover - dependency missing
        raise RobotError(f"example-robot-data-loaders is not installed: {exc}") from None
    cls = ROBOTS[loader_name]
    if cls.urdf_filename and not cls.sdf_filename:
        sub = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        model_path = cls.model_path or getModelPath(sub)
        urdf = os.path.join(model_path, sub)
        srdf = (os.path.join(model_path, cls.path, cls.srdf_subpath, cls.srdf_filename) if cls.srdf_filename
                else None)
        if os.path.isfile(urdf) and (srdf is None or os.path.isfile(srdf)):
            return urdf, srdf, model_path
    loader = cls()
    return loader.df_path, loader.srdf_path, loader.model_path


def _patched_urdf(urdf_path: str) -> str:
    """Read a URDF, turning continuous joints into revolute ones with +-pi limits (keeps nq == nv), and mesh
    file names relative to the URDF's folder into absolute ones (the URDF is parsed from a string)."""
    text = Path(urdf_path).read_text(encoding="utf-8")
    folder = Path(urdf_path).resolve().parent

    def absolute(match: re.Match[str]) -> str:
        name = match.group(2)
        if "://" in name or os.path.isabs(name):
            return match.group(0)
        return f"{match.group(1)}{folder / name}{match.group(3)}"

    text = re.sub(r'(filename=")([^"]+)(")', absolute, text)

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


# A long link whose mesh is far from convex (a tube between two offset joint housings: the UR arms, Kinova's
# link 2) is hulled in slabs along its longest axis: one hull spans the whole elbow-to-elbow region and collides
# with links that never touch the mesh (measured in docs/scene-format.md, "Robots"). Compact or convex links (every
# Panda link, the xArm) keep one hull.
SPLIT_MIN_LENGTH_M = 0.35  # only links longer than this along their main axis
SPLIT_MIN_VOLUME_RATIO = 1.25  # ... whose single hull is this much larger than the mesh
SPLIT_SLAB_M = 0.25  # slab length along the main axis: ceil(length / 0.25 m) pieces


def _mesh_arrays(geom) -> tuple[np.ndarray, np.ndarray]:
    verts = np.asarray(geom.vertices(), dtype=float)
    tris = np.array([[t[0], t[1], t[2]] for t in (geom.tri_indices(i) for i in range(geom.num_tris))], dtype=int)
    return verts, tris.reshape(-1, 3)


def _hull(points: np.ndarray):
    import coal

    vec = coal.StdVec_Vec3s()
    for p in points:
        vec.append(np.asarray(p, dtype=float))
    return coal.Convex.convexHull(vec, True, "Qt")


def _slab_hulls(geom) -> list:
    """Convex hulls of the mesh cut in slabs along its main axis (each hull covers its slab of the mesh), or []
    when one hull fits well enough."""
    verts = np.asarray(geom.vertices(), dtype=float)
    if len(verts) < 8 or geom.num_tris == 0:
        return []
    centred = verts - verts.mean(axis=0)
    axis = np.linalg.eigh(centred.T @ centred)[1][:, -1]
    s = centred @ axis
    length = float(s.max() - s.min())
    if length <= SPLIT_MIN_LENGTH_M:
        return []
    geom.buildConvexHull(True, "Qt")
    try:
        ratio = geom.convex.computeVolume() / geom.computeVolume()
    except RuntimeError:  # an open mesh has no volume: keep one hull
        return []
    if not ratio > SPLIT_MIN_VOLUME_RATIO:
        return []
    n = int(math.ceil(length / SPLIT_SLAB_M))
    tris = _mesh_arrays(geom)[1]
    cuts = np.linspace(s.min(), s.max(), n + 1)
    edges = np.unique(np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1), axis=0)
    sa, sb = s[edges[:, 0]], s[edges[:, 1]]
    pieces = []
    for k in range(n):
        lo, hi = cuts[k], cuts[k + 1]
        pts = [verts[(s >= lo) & (s <= hi)]]
        for c in (lo, hi):  # where the mesh's edges cross the slab's faces
            cross = (np.minimum(sa, sb) < c) & (np.maximum(sa, sb) > c)
            t = (c - sa[cross]) / (sb[cross] - sa[cross])
            pts.append(verts[edges[cross, 0]] + t[:, None] * (verts[edges[cross, 1]] - verts[edges[cross, 0]]))
        points = np.concatenate(pts)
        if len(points) >= 4:
            pieces.append(_hull(points))
    return pieces


def _convexify(gmodel: pin.GeometryModel) -> pin.GeometryModel:
    """Mesh geometry replaced by convex hulls (signed distance, ~20x faster than BVH distance); long non-convex
    links by one hull per slab, named ``<geometry>.<k>``."""
    out = pin.GeometryModel()
    for g in gmodel.geometryObjects:
        geom = g.geometry
        if hasattr(geom, "buildConvexRepresentation") and not type(geom).__name__.startswith("Convex"):
            pieces = _slab_hulls(geom)
            if pieces:
                for k, piece in enumerate(pieces):
                    part = g.copy()
                    part.name = f"{g.name}.{k}"
                    part.geometry = piece
                    out.addGeometryObject(part)
                continue
            geom.buildConvexHull(True, "Qt")  # a real hull: buildConvexRepresentation keeps the mesh as is
            g.geometry = geom.convex
        out.addGeometryObject(g.copy())
    return out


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
        srdf_path = spec.srdf or (str(Path(srdf_path).resolve()) if srdf_path else None)  # the user's SRDF replaces the shipped one
        package_dirs = [package_dir, str(Path(package_dir).resolve().parent.parent)]
    else:
        urdf_path, srdf_path = spec.urdf, spec.srdf
        package_dirs = [str(Path(urdf_path).parent), str(Path(urdf_path).parent.parent)]
        default_ee, default_opening = "", 0.0
    package_dirs = [*spec.package_dirs, *package_dirs]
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

    # The arm: the given joints (a MoveIt group), else the chain from the root to the end-effector. Every other
    # joint is locked: at its given value, else as the joint it mimics, else fingers at the opening, else zero.
    chain = set()
    if spec.arm_joints is not None:
        for name in spec.arm_joints:
            if not model.existJointName(name):
                raise RobotError(f"{urdf_path}: no joint {name!r} (the arm's joints: {', '.join(spec.arm_joints)})")
            chain.add(int(model.getJointId(name)))
    else:
        j = ee_joint
        while j > 0:
            chain.add(j)
            j = model.parents[j]
    opening = default_opening if spec.gripper_opening_m is None else spec.gripper_opening_m
    given = dict(spec.joint_values)
    mimic = read_urdf_tree(urdf_path, xml).mimic if spec.arm_joints is not None else {}
    q_ref = pin.neutral(model)
    locked_ids, locked = [], {}
    for jid in range(1, model.njoints):
        if jid in chain:
            continue
        name = model.names[jid]
        idx = model.joints[jid].idx_q
        if name in given:
            value = float(given[name])
        elif name in mimic and mimic[name][0] in given:
            master, multiplier, offset = mimic[name]
            value = multiplier * float(given[master]) + offset
        else:
            value = opening if GRIPPER_PATTERN.search(name) else float(q_ref[idx])
        if model.joints[jid].nq == 1:
            q_ref[idx] = value
        locked_ids.append(jid)
        locked[name] = value

    # Geometry name -> link name (the SRDF speaks of links), taken before the reduction merges bodies.
    link_of_geom = {g.name: model.frames[g.parentFrame].name for g in cmodel.geometryObjects}
    link_names = {f.name for f in model.frames if f.type == pin.FrameType.BODY}

    if locked_ids:
        rmodel, (rcmodel, rvmodel) = pin.buildReducedModel(model, [cmodel, vmodel], locked_ids, q_ref)
    else:
        rmodel, rcmodel, rvmodel = model, cmodel, vmodel
    rcmodel = _convexify(rcmodel)
    for g in rcmodel.geometryObjects:  # slab pieces belong to their mesh's link
        if g.name not in link_of_geom:
            link_of_geom[g.name] = link_of_geom[g.name.rsplit(".", 1)[0]]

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
    if spec.arm_joints is not None and joint_names != tuple(spec.arm_joints):  # start and goal follow this order
        raise RobotError(f"{urdf_path}: the model's joints are ({', '.join(joint_names)}), not the arm's "
                         f"({', '.join(spec.arm_joints)})")
    home = _home_posture(spec.name if spec.urdf is None else "", nq, lower, upper)
    # Self-collision pairs: MoveIt setup assistant's rules on our hulls (cached), then the SRDF pair by pair.
    srdf_label = "user SRDF" if spec.srdf is not None else "example-robot-data SRDF"
    matrix = {frozenset((a, b)): checked for a, b, checked in spec.collision_matrix
              if a in link_names and b in link_names}  # entries for world objects are not robot pairs
    selfc = select_self_pairs(rmodel, rcmodel, robot_name=spec.name, urdf_text=xml, link_of_geom=link_of_geom,
                              link_names=link_names, q_home=home, q_lower=lower, q_upper=upper,
                              srdf_path=srdf_path, srdf_label=srdf_label, matrix=matrix,
                              matrix_label="scene's allowed collision matrix")
    pairs = selfc.pairs
    return Robot(
        name=spec.name, model=rmodel, collision_model=rcmodel, visual_model=rvmodel, ee_frame=ee_frame,
        ee_frame_id=int(rmodel.getFrameId(ee_frame)), joint_names=joint_names, q_lower=lower, q_upper=upper,
        v_max=vmax, a_max=amax, self_pairs=tuple(pairs), urdf_path=str(urdf_path),
        package_dirs=tuple(package_dirs), locked=locked, home=home, self_collision=selfc,
    )


def ee_pose(robot: Robot, data: pin.Data, q: np.ndarray) -> pin.SE3:
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.ee_frame_id]
