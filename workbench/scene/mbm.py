"""MotionBenchMaker problems in the JSON layout of VAMP's conversion script (one file per family, many problems).

A problem is named ``PATH#FAMILY/INDEX`` where INDEX is the problem's 1-based ``index`` field, e.g.
``box.json#box/1``. Layout (world frame = ``panda_link0``, metres, radians, quaternions x, y, z, w)::

    {"robot": "panda", "joints": ["panda_joint1", ... "panda_joint7"],
     "problems": {FAMILY: [{"index": 1, "start": [7], "goals": [[7], ...],
                            "box": [{"name", "position", "orientation_quat_xyzw", "half_extents"}],
                            "cylinder": [{"name", "position", "orientation_quat_xyzw", "radius", "length"}],
                            "sphere": [{"name", "position", "radius"}], "valid_vamp": true}]}}

MotionBenchMaker held both Panda fingers at 0.065 m; the robot is loaded with the fingers locked there.
"""

from __future__ import annotations

import json
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable

from workbench.errors import SceneError
from workbench.scene._fields import MAX_SIZE_M, Fields, check_vector, normalized_quat, quat_from_rpy
from workbench.scene.model import Obstacle, Pose, RobotSpec, Scene, Shape, Target
from workbench.scene.toml_format import read_text_capped

PANDA_ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
MBM_GRIPPER_OPENING_M = 0.065  # MotionBenchMaker's finger position, beyond example-robot-data's 0.04 m limit
# Goals grasp objects closely (a few mm between fingers and object): a tighter influence/security distance
# than the defaults (0.10 m / 0.015 m) for these problems.
MBM_PARAMS: dict[str, float] = {"d_i_m": 0.05, "d_s_m": 0.005}
MAX_MBM_FILE_BYTES = 64 * 1024 * 1024  # the shared families are 0.2-0.4 MB; refuse a runaway file before parsing
MAX_OBSTACLES_PER_KIND = 2000
MAX_JOINT_ABS_RAD = 100.0
EULER_QUAT_TOLERANCE = 1e-6  # |q - q(euler)| allowed between the two orientations of one obstacle
SHAPE_KINDS = ("box", "cylinder", "sphere")


def unique_name(name: str, seen: set[str]) -> str:
    """``name``, or ``name_2``, ``name_3``... if already taken; records the result in ``seen``."""
    out, k = name, 2
    while out in seen:
        out = f"{name}_{k}"
        k += 1
    seen.add(out)
    return out


# ---------------------------------------------------------------------------------------------- file cache
@dataclass(frozen=True)
class _MbmFile:
    file: str  # as shown in errors
    data: dict[str, Any]
    joint_order: tuple[int, ...]  # position in the file's joint list of each of PANDA_ARM_JOINTS
    index: dict[str, dict[int, int]]  # family -> problem index -> position in the family's list


_CACHE: "OrderedDict[str, tuple[tuple[int, int], _MbmFile]]" = OrderedDict()
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 16  # files


def _read_file(path: Path) -> _MbmFile:
    """Parsed and indexed file, cached per (resolved path, mtime, size): listing or loading 100 problems of
    one file parses it once."""
    try:
        st = path.stat()
    except OSError as exc:
        raise SceneError(path, "", f"cannot read file: {exc.strerror or exc}") from None
    key = str(path.resolve())
    stamp = (st.st_mtime_ns, st.st_size)
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None and hit[0] == stamp:
            _CACHE.move_to_end(key)
            # same file under another spelling: errors name the file as this caller wrote it
            return hit[1] if hit[1].file == str(path) else replace(hit[1], file=str(path))
    parsed = _parse(path)
    with _CACHE_LOCK:
        _CACHE[key] = (stamp, parsed)
        _CACHE.move_to_end(key)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return parsed


def _parse(path: Path) -> _MbmFile:
    file = str(path)
    text = read_text_capped(path, max_bytes=MAX_MBM_FILE_BYTES)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError(file, "", f"JSON syntax error at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise SceneError(file, "", "JSON nested too deeply") from None
    root = Fields(data, file=file)
    robot = root.string("robot", "panda")
    if robot != "panda":
        raise root.error("robot", "only the Panda is supported for MotionBenchMaker problems", robot)
    joint_order = tuple(range(len(PANDA_ARM_JOINTS)))
    if root.has("joints"):
        joints = root.raw("joints")
        if (not isinstance(joints, list) or len(joints) != len(PANDA_ARM_JOINTS)
                or not all(isinstance(j, str) for j in joints) or sorted(joints) != sorted(PANDA_ARM_JOINTS)):
            raise root.error("joints", f"expected the seven Panda arm joints {list(PANDA_ARM_JOINTS)}", joints)
        joint_order = tuple(joints.index(j) for j in PANDA_ARM_JOINTS)
    problems = root.table("problems")
    if problems is None:
        raise root.error("problems", "expected a table of problem families, got null")
    if not problems.data:
        raise root.error("problems", "no problem families in the file")
    index: dict[str, dict[int, int]] = {}
    for family in problems.data:
        if not isinstance(family, str) or not family or "/" in family or "#" in family:
            raise problems.error(str(family), "a family name must be a non-empty string without '/' or '#'", family)
        positions: dict[int, int] = {}
        for pos, pf in enumerate(problems.tables(family, max_count=1_000_000)):
            i = pf.integer("index", lo=1)
            if i in positions:
                raise pf.error("index", f"duplicate problem index (also problems.{family}[{positions[i]}])", i)
            positions[i] = pos
        index[family] = positions
    return _MbmFile(file=file, data=data, joint_order=joint_order, index=index)


def _families_summary(f: _MbmFile) -> str:
    parts = []
    for family, positions in f.index.items():
        if positions:
            parts.append(f"{family} ({len(positions)} problems, index {min(positions)}-{max(positions)})")
        else:
            parts.append(f"{family} (no problems)")
    return ", ".join(parts)


# ---------------------------------------------------------------------------------------------- public API
def list_mbm_problems(path: str | Path, families: Iterable[str] | None = None) -> list[str]:
    """Every problem of a MotionBenchMaker JSON file as a ``PATH#FAMILY/INDEX`` spec, by family then index."""
    f = _read_file(Path(path))
    wanted = list(f.index) if families is None else list(families)
    for family in wanted:
        if family not in f.index:
            raise SceneError(f.file, "problems", f"no family {family!r} (families: {_families_summary(f)})")
    return [f"{path}#{family}/{i}" for family in wanted for i in sorted(f.index[family])]


def load_mbm_problem(path: str | Path, fragment: str) -> Scene:
    """One problem of a MotionBenchMaker JSON file; ``fragment`` is ``FAMILY/INDEX`` (INDEX 1-based)."""
    path = Path(path)
    f = _read_file(path)
    if not fragment:
        raise SceneError(f.file, "", "a #FAMILY/INDEX suffix is needed to pick one problem, e.g. "
                         f"{path.name}#{next(iter(f.index))}/1 (families: {_families_summary(f)})")
    family, sep, index_text = fragment.rpartition("/")
    if not sep or not family:
        raise SceneError(f"{f.file}#{fragment}", "", "expected #FAMILY/INDEX after the file name, e.g. "
                         f"#{next(iter(f.index))}/1", fragment)
    if family not in f.index:
        raise SceneError(f"{f.file}#{fragment}", "", f"no problem family {family!r} "
                         f"(families: {_families_summary(f)})")
    text = index_text.strip()
    if not (text.isascii() and text.isdigit()):
        raise SceneError(f"{f.file}#{fragment}", "", "INDEX must be a positive integer (the problem's 1-based "
                         "index field)", index_text)
    index = int(text)
    positions = f.index[family]
    if index not in positions:
        span = f"{min(positions)}-{max(positions)}" if positions else "none"
        raise SceneError(f"{f.file}#{fragment}", "", f"family {family!r} has no problem with index {index} "
                         f"({len(positions)} problems, index {span})")
    pos = positions[index]
    pf = Fields(f.data["problems"][family][pos], file=f.file, path=f"problems.{family}[{pos}]")
    return _scene_from_problem(pf, f, family, index)


# ---------------------------------------------------------------------------------------------- one problem
def _joints(pf: Fields, key: str, value: Any, order: tuple[int, ...]) -> tuple[float, ...]:
    q = check_vector(value, pf.file, key, len(PANDA_ARM_JOINTS), bound=MAX_JOINT_ABS_RAD)
    return tuple(q[i] for i in order)


def _orientation(of: Fields, *, required: bool) -> tuple[float, float, float, float]:
    quat = None
    if of.has("orientation_quat_xyzw"):
        quat = normalized_quat(of.vector("orientation_quat_xyzw", 4), of.file, of.name("orientation_quat_xyzw"))
    if of.has("orientation_euler_xyz"):
        euler = of.vector("orientation_euler_xyz", 3, bound=MAX_JOINT_ABS_RAD)
        from_euler = quat_from_rpy(euler)  # type: ignore[arg-type]  # fixed axes x, y, z: as VAMP writes it
        if quat is None:
            return from_euler
        gap = min(math.dist(quat, from_euler), math.dist(quat, tuple(-c for c in from_euler)))
        if gap > EULER_QUAT_TOLERANCE:
            raise of.error("orientation_euler_xyz", f"disagrees with orientation_quat_xyzw {list(quat)} "
                           f"(quaternion difference {gap:.3g})", list(euler))
    if quat is None:
        if required:
            raise of.error("orientation_quat_xyzw", "missing required field")
        return (0.0, 0.0, 0.0, 1.0)
    return quat


def _obstacle(of: Fields, kind: str, seen: set[str]) -> Obstacle:
    name = of.string("name")
    if not name.strip():
        raise of.error("name", "must not be empty", name)
    position = of.vector("position", 3)
    if kind == "box":
        half = of.vector("half_extents", 3, positive=True, bound=MAX_SIZE_M / 2)
        shape = Shape("box", size=tuple(2.0 * h for h in half))  # type: ignore[arg-type]  # full extents, m
        quat = _orientation(of, required=True)
    elif kind == "cylinder":
        shape = Shape("cylinder", radius=of.number("radius", positive=True, hi=MAX_SIZE_M),
                      length=of.number("length", positive=True, hi=MAX_SIZE_M))  # full length along local z
        quat = _orientation(of, required=True)
    else:
        shape = Shape("sphere", radius=of.number("radius", positive=True, hi=MAX_SIZE_M))
        quat = _orientation(of, required=False)
    return Obstacle(unique_name(name, seen), shape, Pose(position, quat))  # type: ignore[arg-type]


def _scene_from_problem(pf: Fields, f: _MbmFile, family: str, index: int) -> Scene:
    if pf.has("problem"):
        pf.string("problem")
    valid_vamp = pf.boolean("valid_vamp", None)
    start = _joints(pf, pf.name("start"), pf.raw("start"), f.joint_order)
    goals = pf.raw("goals")
    if not isinstance(goals, list):
        raise pf.error("goals", "expected a list of joint vectors", goals)
    if not goals:
        raise pf.error("goals", "needs at least one goal", goals)
    goal_list = [_joints(pf, f"{pf.name('goals')}[{k}]", g, f.joint_order) for k, g in enumerate(goals)]
    obstacles: list[Obstacle] = []
    seen: set[str] = set()
    for kind in SHAPE_KINDS:
        for of in pf.tables(kind, max_count=MAX_OBSTACLES_PER_KIND):
            obstacles.append(_obstacle(of, kind, seen))
    description = f"MotionBenchMaker {family} problem {index}"
    if len(goal_list) > 1:
        description += f" (goal 1 of {len(goal_list)})"
    if valid_vamp is not None:
        description += f"; VAMP: {'valid' if valid_vamp else 'invalid'} start and goal"
    return Scene(
        name=f"{family}#{index}", source=f"{f.file}#{family}/{index}",
        robot=RobotSpec(name="panda", gripper_opening_m=MBM_GRIPPER_OPENING_M), obstacles=tuple(obstacles),
        start=Target(joints=start), goal=Target(joints=goal_list[0]), params=dict(MBM_PARAMS),
        description=description,
    )
