"""MoveIt problems: a PlanningScene YAML (``box_scene0001.yaml``) and its MotionPlanRequest (``box_request0001.yaml``).

Either file may be given; the other is found by swapping ``_scene`` and ``_request`` in the file name. This is the
format MotionBenchMaker writes; the shared ``moveit/`` problems are the same as problems of ``box.json``, and this
importer names and places obstacles exactly as ``workbench.scene.mbm`` does for them.

Supported: collision objects made of box (dimensions = full sizes x, y, z), cylinder ([height, radius], axis local
z) and sphere ([radius]) primitives, each placed at ``object pose * primitive pose`` in the object's header frame;
the start from the request's ``start_state`` (over the scene's ``robot_state``), the goal from the first
``goal_constraints`` entry's joint constraints. Finger joints become the locked gripper opening (m).
Poses are lists ([x, y, z], [x, y, z, w]) or ROS mappings ({x:, y:, z:, w:}); metres, quaternions x, y, z, w.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import yaml

from workbench.errors import SceneError
from workbench.scene._fields import MAX_ABS_COORD_M, MAX_SIZE_M, Fields, check_number, check_vector, normalized_quat
from workbench.scene.mbm import (MBM_PARAMS, PANDA_ARM_JOINTS, PANDA_FINGER_JOINTS, MAX_JOINT_ABS_RAD,
                                 unique_name)
from workbench.scene.model import Obstacle, Pose, RobotFiles, RobotSpec, Scene, Shape, Target
from workbench.scene.toml_format import MAX_FILE_BYTES, read_text_capped

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # x, y, z, w
Frame = tuple[Vec3, Quat]  # translation (m), rotation
IDENTITY: Frame = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))

MAX_OBJECTS = 2000
MAX_PRIMITIVES = 2000
FINGER_MISMATCH_TOL_M = 1e-9  # both Panda fingers are locked at one value
PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}  # shape_msgs/SolidPrimitive constants
PRIMITIVE_DIMENSIONS = {"box": 3, "sphere": 1, "cylinder": 2}
ROBOT_ROOT_LINK = "panda_link0"  # the workbench's world frame
DEFAULT_PLANNING_FRAME = "world"  # parent of MoveIt's virtual joint in the Panda's MoveIt configuration


class _Loader(yaml.CSafeLoader if hasattr(yaml, "CSafeLoader") else yaml.SafeLoader):  # type: ignore[misc]
    """Safe loader that also reads ``1e-05`` (exponent, no dot) as a float, as YAML 1.2 and yaml-cpp do;
    PyYAML's YAML 1.1 rules would make it a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _load_yaml(path: Path) -> Any:
    text = read_text_capped(path, max_bytes=MAX_FILE_BYTES)
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = exc.problem or exc.context or "malformed YAML"
        raise SceneError(path, "", f"YAML syntax error{where}: {what}") from None
    except yaml.YAMLError as exc:
        raise SceneError(path, "", f"YAML error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") \
            from None
    except RecursionError:
        raise SceneError(path, "", "YAML nested too deeply") from None


def _is_request(data: Any) -> bool:
    return isinstance(data, dict) and any(k in data for k in ("goal_constraints", "start_state", "group_name"))


def _is_scene(data: Any) -> bool:
    return isinstance(data, dict) and any(k in data for k in ("world", "robot_state", "robot_model_name"))


def _counterpart(path: Path, what: str) -> Path:
    from workbench.scene.mbm_layout import counterpart

    candidate = counterpart(path)
    if candidate is None:
        raise SceneError(path, "", f"cannot find the matching {what}: the file name is neither sceneNNNN.yaml / "
                         "requestNNNN.yaml nor has '_scene' / '_request' in it")
    if not candidate.is_file():
        raise SceneError(candidate, "", f"the {what} matching {path.name} does not exist")
    return candidate


# ---------------------------------------------------------------------------------------------- poses
def _qmul(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def _rotate(q: Quat, v: Vec3) -> Vec3:
    x, y, z, w = q
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    return (v[0] + 2 * (w * cx + dx), v[1] + 2 * (w * cy + dy), v[2] + 2 * (w * cz + dz))


def _compose(a: Frame, b: Frame) -> Frame:
    r = _rotate(a[1], b[0])
    return ((a[0][0] + r[0], a[0][1] + r[1], a[0][2] + r[2]), _qmul(a[1], b[1]))


def _inverse(a: Frame) -> Frame:
    x, y, z, w = a[1]
    qi = (-x, -y, -z, w)
    t = _rotate(qi, a[0])
    return ((-t[0], -t[1], -t[2]), qi)


def _xyz(f: Fields, key: str, default: Any = None) -> Vec3:
    """A position or translation: [x, y, z] or {x:, y:, z:} (m)."""
    if not f.has(key):
        if default is None:
            raise f.error(key, "missing required field")
        return default
    return _components(f, key, "xyz")  # type: ignore[return-value]


def _quat(f: Fields, key: str) -> Quat:
    """An orientation: [x, y, z, w] or {x:, y:, z:, w:}; missing means identity."""
    if not f.has(key):
        return (0.0, 0.0, 0.0, 1.0)
    return normalized_quat(_components(f, key, "xyzw"), f.file, f.name(key))


def _components(f: Fields, key: str, names: str) -> tuple[float, ...]:
    """A list of len(names) numbers, or a mapping with one number per name (a ROS message in YAML)."""
    value = f.raw(key)
    if isinstance(value, dict):
        sub = Fields(value, file=f.file, path=f.name(key))
        sub.only(names)
        return tuple(_bounded(sub, c) for c in names)
    return check_vector(value, f.file, f.name(key), len(names))


def _bounded(sub: Fields, c: str) -> float:
    x = sub.number(c)
    if abs(x) > MAX_ABS_COORD_M:
        raise sub.error(c, f"magnitude above {MAX_ABS_COORD_M:g}", x)
    return x


def _pose(f: Fields, *, position_key: str = "position", orientation_key: str = "orientation",
          position_required: bool = True) -> Frame:
    return (_xyz(f, position_key, None if position_required else (0.0, 0.0, 0.0)), _quat(f, orientation_key))


def _frame_id(f: Fields) -> str:
    header = f.table("header", None)
    if header is None:
        return ""
    return header.string("frame_id", "").lstrip("/")


# ---------------------------------------------------------------------------------------------- robot state
class _State:
    """Joint values (rad, m for fingers) and the virtual-joint (robot base) frame from a RobotState."""

    def __init__(self) -> None:
        self.joints: dict[str, tuple[float, str, str]] = {}  # name -> (value, file, field)
        self.base: Frame | None = None

    def read(self, f: Fields | None) -> None:
        if f is None:
            return
        js = f.table("joint_state", None)
        if js is not None:
            names = js.raw("name", [])
            positions = js.raw("position", [])
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                raise js.error("name", "expected a list of joint names", names)
            if not isinstance(positions, list):
                raise js.error("position", "expected a list of numbers", positions)
            if len(positions) != len(names):
                raise js.error("position", f"has {len(positions)} values for {len(names)} joint names", positions)
            if len(set(names)) != len(names):
                raise js.error("name", "duplicate joint name", names)
            for i, (n, v) in enumerate(zip(names, positions)):
                field = f"{js.name('position')}[{i}]"
                self.joints[n] = (check_number(v, f.file, field), f.file, field)
        md = f.table("multi_dof_joint_state", None)
        if md is not None:
            names = md.raw("joint_names", [])
            transforms = md.tables("transforms")
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                raise md.error("joint_names", "expected a list of joint names", names)
            if len(transforms) != len(names):
                raise md.error("transforms", f"has {len(transforms)} transforms for {len(names)} joint names",
                               len(transforms))
            if names:
                if "virtual_joint" in names:
                    k = names.index("virtual_joint")
                elif len(names) == 1:
                    k = 0
                else:
                    raise md.error("joint_names", "cannot tell which joint places the robot base (expected "
                                   "'virtual_joint')", names)
                self.base = _pose(transforms[k], position_key="translation", orientation_key="rotation",
                                  position_required=False)
        attached = f.raw("attached_collision_objects", [])
        if attached:
            raise f.error("attached_collision_objects", "attached collision objects are not supported (describe "
                          "a carried object as a payload in a workbench TOML scene)", len(attached)
                          if isinstance(attached, list) else attached)


# ---------------------------------------------------------------------------------------------- the scene
def _primitive(pf: Fields, posef: Fields, frame: Frame) -> tuple[Shape, Pose]:
    raw_type = pf.raw("type")
    if isinstance(raw_type, int) and not isinstance(raw_type, bool):
        kind = PRIMITIVE_TYPES.get(raw_type)
    elif isinstance(raw_type, str):
        kind = raw_type.strip().lower()
    else:
        kind = None
    if kind not in PRIMITIVE_DIMENSIONS:
        raise pf.error("type", "unsupported primitive (box, cylinder or sphere)", raw_type)
    dims = pf.vector("dimensions", PRIMITIVE_DIMENSIONS[kind], positive=True, bound=MAX_SIZE_M)
    if kind == "box":
        shape = Shape("box", size=dims)  # type: ignore[arg-type]  # full extents, m
    elif kind == "cylinder":
        shape = Shape("cylinder", radius=dims[1], length=dims[0])  # [height, radius]; axis local z
    else:
        shape = Shape("sphere", radius=dims[0])
    (x, y, z), q = _compose(frame, _pose(posef))
    norm = math.sqrt(sum(c * c for c in q))
    return shape, Pose((x, y, z), tuple(c / norm for c in q))  # type: ignore[arg-type]


def _obstacles(world: Fields | None, planning_to_frame: dict[str, Frame], root_from_planning: Frame,
               planning_frame: str) -> list[Obstacle]:
    if world is None:
        return []
    octo = world.table("octomap", None)
    if octo is not None:
        inner = octo.table("octomap", None)
        if inner is not None and inner.raw("data", []):
            raise inner.error("data", "octomaps are not supported: give the sensor's points as a pointcloud obstacle "
                              "of a .toml scene (docs/scene-format.md)")
    out: list[Obstacle] = []
    seen: set[str] = set()
    for of in world.tables("collision_objects", max_count=MAX_OBJECTS):
        oid = of.string("id")
        if not oid.strip():
            raise of.error("id", "must not be empty", oid)
        for key, what in (("meshes", "mesh"), ("planes", "plane")):
            value = of.raw(key, [])
            if value:
                raise of.error(key, f"{what} collision objects are not supported (box, cylinder, sphere only)",
                               len(value) if isinstance(value, list) else value)
        frame_id = _frame_id(of)
        if frame_id in ("", planning_frame):
            in_planning = IDENTITY
        elif frame_id in planning_to_frame:
            in_planning = planning_to_frame[frame_id]
        else:
            known = sorted({planning_frame, *planning_to_frame})
            raise SceneError(of.file, f"{of.name('header')}.frame_id", f"unknown frame (known: {', '.join(known)})",
                             frame_id)
        object_pose = IDENTITY
        if of.has("pose"):
            posef = of.table("pose")
            if posef is not None:
                object_pose = _pose(posef, position_required=False)
        frame = _compose(_compose(root_from_planning, in_planning), object_pose)
        prims = of.tables("primitives", max_count=MAX_PRIMITIVES)
        poses = of.tables("primitive_poses", max_count=MAX_PRIMITIVES)
        if not prims:
            raise of.error("primitives", "a collision object needs at least one primitive")
        if len(poses) != len(prims):
            raise of.error("primitive_poses", f"has {len(poses)} poses for {len(prims)} primitives", len(poses))
        for pf, posef in zip(prims, poses):
            shape, pose = _primitive(pf, posef, frame)
            out.append(Obstacle(unique_name(oid, seen), shape, pose))
    return out


def _fixed_frames(root: Fields) -> tuple[str, dict[str, Frame]]:
    """Planning frame and the scene's fixed frames, each as the transform planning frame -> frame."""
    frames: dict[str, Frame] = {}
    planning = ""
    for tf in root.tables("fixed_frame_transforms", max_count=MAX_OBJECTS):
        child = tf.string("child_frame_id").lstrip("/")
        parent = _frame_id(tf)
        if parent:
            if planning and parent != planning:
                raise SceneError(tf.file, f"{tf.name('header')}.frame_id", f"fixed frames must be given in the "
                                 f"planning frame {planning!r}", parent)
            planning = parent
        t = tf.table("transform", None)
        frames[child] = IDENTITY if t is None else _pose(t, position_key="translation", orientation_key="rotation",
                                                         position_required=False)
    planning = planning or DEFAULT_PLANNING_FRAME
    frames.pop(planning, None)
    return planning, frames


def _panda(rf: Fields, state: _State, g0: Fields) -> tuple[RobotSpec, list[float], tuple[float, ...]]:
    """The Panda of example-robot-data: its 7 arm joints, both fingers locked at the state's opening."""
    start = []
    for j in PANDA_ARM_JOINTS:
        if j not in state.joints:
            raise SceneError(rf.file, "start_state.joint_state.name", f"no value for arm joint {j} (in the request "
                             f"or the scene's robot_state)")
        value, file, field = state.joints[j]
        start.append(check_number(value, file, field, lo=-MAX_JOINT_ABS_RAD, hi=MAX_JOINT_ABS_RAD))
    fingers = [state.joints[j] for j in PANDA_FINGER_JOINTS if j in state.joints]
    opening = None
    if fingers:
        value, file, field = fingers[0]
        opening = check_number(value, file, field, nonnegative=True, hi=1.0)
        for v, file2, field2 in fingers[1:]:
            if abs(v - opening) > FINGER_MISMATCH_TOL_M:
                raise SceneError(file2, field2, f"both fingers must have the same opening ({opening!r} m for "
                                 f"{PANDA_FINGER_JOINTS[0]})", v)

    constraints = g0.tables("joint_constraints", max_count=1000)
    if not constraints:
        others = [k for k in ("position_constraints", "orientation_constraints", "visibility_constraints")
                  if g0.raw(k, [])]
        raise g0.error("joint_constraints", "only joint-space goals are supported" +
                       (f" (found {', '.join(others)})" if others else ""))
    goal_values: dict[str, float] = {}
    for cf in constraints:
        name = cf.string("joint_name")
        if name not in PANDA_ARM_JOINTS and name not in PANDA_FINGER_JOINTS:
            raise cf.error("joint_name", "not a Panda joint", name)
        if name in goal_values:
            raise cf.error("joint_name", "duplicate joint constraint", name)
        goal_values[name] = cf.number("position", lo=-MAX_JOINT_ABS_RAD, hi=MAX_JOINT_ABS_RAD)
    missing = [j for j in PANDA_ARM_JOINTS if j not in goal_values]
    if missing:
        raise g0.error("joint_constraints", f"no constraint for arm joint(s) {', '.join(missing)}")
    goal = tuple(goal_values[j] for j in PANDA_ARM_JOINTS)  # finger constraints: the fingers stay locked
    return RobotSpec(name="panda", gripper_opening_m=opening), start, goal


def _any_arm(sf: Fields, rf: Fields, robot_name: str, files: RobotFiles, state: _State,
             g0: Fields) -> tuple[RobotSpec, list[float], tuple[float, ...], str]:
    """Any arm from its URDF and SRDF: the request's group_name is the arm (an SRDF group); every other joint,
    mimic joints included, is locked at the scene's robot_state; the scene's allowed collision matrix wins
    pair by pair over the SRDF."""
    from workbench.errors import RobotError
    from workbench.model.srdf import read_group, read_urdf_tree

    urdf = str(Path(files.urdf).resolve())
    if not Path(urdf).is_file():
        raise SceneError(files.urdf, "", "URDF file does not exist")
    if files.srdf is None:
        raise SceneError(rf.file, "group_name", "an SRDF is needed to read the arm's group (--srdf FILE)")
    srdf = str(Path(files.srdf).resolve())
    if not Path(srdf).is_file():
        raise SceneError(files.srdf, "", "SRDF file does not exist")
    tree = read_urdf_tree(urdf)
    group_name = rf.string("group_name", "")
    if not group_name:
        raise rf.error("group_name", "needed: the SRDF group that is the arm")
    try:
        group = read_group(srdf, group_name, tree, urdf)
    except RobotError as exc:
        raise SceneError(srdf, "", str(exc).removeprefix(f"{srdf}: ")) from None
    for joint, (_, file, field) in state.joints.items():
        if joint not in tree.joints:
            raise SceneError(file, field, f"joint {joint!r} is not a joint of {urdf}")
    start = []
    for j in group.joints:
        if j not in state.joints:
            raise SceneError(rf.file, "start_state.joint_state.name", f"no value for arm joint {j} (in the request "
                             "or the scene's robot_state)")
        value, file, field = state.joints[j]
        start.append(check_number(value, file, field, lo=-MAX_JOINT_ABS_RAD, hi=MAX_JOINT_ABS_RAD))
    constraints = g0.tables("joint_constraints", max_count=1000)
    if not constraints:
        raise g0.error("joint_constraints", "only joint-space goals are supported")
    goal_values: dict[str, float] = {}
    for cf in constraints:
        joint = cf.string("joint_name")
        if joint not in tree.joints:
            raise cf.error("joint_name", f"not a joint of {urdf}", joint)
        if joint in goal_values:
            raise cf.error("joint_name", "duplicate joint constraint", joint)
        goal_values[joint] = cf.number("position", lo=-MAX_JOINT_ABS_RAD, hi=MAX_JOINT_ABS_RAD)
    missing = [j for j in group.joints if j not in goal_values]
    if missing:
        raise g0.error("joint_constraints", f"no constraint for arm joint(s) {', '.join(missing)}")
    goal = tuple(goal_values[j] for j in group.joints)  # constraints on other joints: those joints stay locked
    locked = tuple((j, float(v)) for j, (v, _, _) in state.joints.items()
                   if j not in group.joints and tree.joints[j][0] != "fixed")
    fixed = [j for j in state.joints if tree.joints[j][0] == "fixed"]
    matrix = _collision_matrix(sf)
    mimics = [j for j in tree.joints if j in tree.mimic and j not in group.joints and j not in state.joints
              and tree.mimic[j][0] in state.joints and tree.mimic[j][0] not in group.joints]
    origins = [("arm", f"{group.description}: {', '.join(group.joints)}; tool frame {group.tip_link}"),
               ("locked joints", f"{len(locked)} at the scene's robot_state / the request's start_state"
                + (f", {len(mimics)} mimic joints from their master" if mimics else "")
                + (f"; {len(fixed)} state values name joints fixed in the URDF (ignored)" if fixed else "")),
               ("URDF", urdf), ("SRDF", srdf)]
    if matrix:
        links = set(tree.links)
        robot_pairs = sum(1 for a, b, _ in matrix if a in links and b in links)
        others = len(matrix) - robot_pairs
        origins.append(("collision matrix", f"{robot_pairs} link pairs from {sf.file} allowed_collision_matrix"
                        + (f" ({others} entries with world objects not used: every robot/obstacle pair is checked)"
                           if others else "")))
    spec = RobotSpec(name=robot_name, urdf=urdf, srdf=srdf, ee_frame=group.tip_link, arm_joints=group.joints,
                     joint_values=locked, collision_matrix=matrix,
                     package_dirs=tuple(str(Path(d).resolve()) for d in files.package_dirs), origins=tuple(origins))
    return spec, start, goal, tree.root


def _collision_matrix(sf: Fields) -> tuple[tuple[str, str, bool], ...]:
    """(link1, link2, checked) from a scene's allowed_collision_matrix: entry_values[i][j] true allows the
    collision (the pair is not checked)."""
    acm = sf.table("allowed_collision_matrix", None)
    if acm is None:
        return ()
    names = acm.raw("entry_names", [])
    values = acm.raw("entry_values", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise acm.error("entry_names", "expected a list of names", names)
    if not isinstance(values, list) or len(values) != len(names):
        raise acm.error("entry_values", f"expected {len(names)} rows, one per entry name",
                        len(values) if isinstance(values, list) else values)
    out = []
    for i, row in enumerate(values):
        if isinstance(row, dict) and "enabled" in row:  # moveit_msgs/AllowedCollisionEntry as a mapping
            row = row["enabled"]
        if not isinstance(row, list) or len(row) != len(names) or not all(isinstance(v, bool) for v in row):
            raise SceneError(acm.file, f"{acm.name('entry_values')}[{i}]",
                             f"expected {len(names)} true/false values", row)
        for j in range(i + 1, len(names)):
            out.append((names[i], names[j], not row[j]))
    return tuple(out)


# ---------------------------------------------------------------------------------------------- public API
def load_moveit_problem(path: str | Path, fragment: str = "", *, request: str | Path | None = None,
                        source: str | None = None, name: str | None = None,
                        robot_files: RobotFiles | None = None) -> Scene:
    """A MoveIt PlanningScene + MotionPlanRequest pair as a workbench scene: either file (the other is found by
    its name), or the scene with ``request`` given."""
    path = Path(path)
    scene_name = name
    if fragment:
        raise SceneError(f"{path}#{fragment}", "", "a #FAMILY/INDEX suffix applies to MotionBenchMaker .json files "
                         "and to folders or archives of MoveIt problems, not to one .yaml file")
    data = _load_yaml(path)
    if request is not None:
        scene_path, scene_data = path, data
        request_path = Path(request)
        request_data = _load_yaml(request_path)
    elif _is_request(data):
        request_path, request_data = path, data
        scene_path = _counterpart(path, "PlanningScene")
        scene_data = _load_yaml(scene_path)
    elif _is_scene(data):
        scene_path, scene_data = path, data
        request_path = _counterpart(path, "MotionPlanRequest")
        request_data = _load_yaml(request_path)
    else:
        found = sorted(map(str, data))[:6] if isinstance(data, dict) else type(data).__name__
        raise SceneError(path, "", "neither a MoveIt PlanningScene (world, robot_state) nor a MotionPlanRequest "
                         "(start_state, goal_constraints)", found)
    if not _is_scene(scene_data):
        raise SceneError(scene_path, "", "not a MoveIt PlanningScene (no world or robot_state)")
    if not _is_request(request_data):
        raise SceneError(request_path, "", "not a MoveIt MotionPlanRequest (no start_state or goal_constraints)")
    sf = Fields(scene_data, file=str(scene_path))
    rf = Fields(request_data, file=str(request_path))

    robot_name = sf.string("robot_model_name", "panda") or "panda"
    state = _State()
    state.read(sf.table("robot_state", None))
    scene_base = state.base
    request_state = _State()
    request_state.read(rf.table("start_state", None))
    state.joints.update(request_state.joints)  # the request's start state overrides the scene's robot state
    base = request_state.base or scene_base or IDENTITY
    goals = rf.tables("goal_constraints", max_count=10_000)
    if not goals:
        raise rf.error("goal_constraints", "needs at least one goal")
    if robot_files is not None and robot_files.urdf is not None:
        robot, start, goal, root_link = _any_arm(sf, rf, robot_name, robot_files, state, goals[0])
    elif robot_files is not None and robot_files.srdf is not None:
        raise SceneError(robot_files.srdf, "", "an SRDF was given without its URDF (--urdf FILE)")
    elif robot_name == "panda":
        robot, start, goal = _panda(rf, state, goals[0])
        root_link = ROBOT_ROOT_LINK
    else:
        raise sf.error("robot_model_name", "not a known arm: give its URDF and SRDF (--urdf FILE --srdf FILE; "
                       "the known arm of MoveIt problems is 'panda')", robot_name)

    planning_frame, fixed = _fixed_frames(sf)
    if planning_frame != root_link:
        fixed.setdefault(root_link, base)
    root_from_planning = IDENTITY if planning_frame == root_link else _inverse(base)
    obstacles = _obstacles(sf.table("world", None), fixed, root_from_planning, planning_frame)

    description = f"MoveIt PlanningScene {scene_path.name} with MotionPlanRequest {request_path.name}"
    if len(goals) > 1:
        description += f" (goal 1 of {len(goals)})"
    return Scene(
        name=scene_name or scene_path.stem, source=source or str(path),
        robot=robot, obstacles=tuple(obstacles),
        start=Target(joints=tuple(start)), goal=Target(joints=goal), params=dict(MBM_PARAMS),
        description=description,
    )
