"""The workbench's own scene format (TOML), documented in docs/scene-format.md."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from workbench.errors import ParameterError, SceneError
from workbench.planner.params import PlannerParams
from workbench.scene._fields import (MAX_SIZE_M, Fields, in_user_names, normalized_quat, parameter_names_text,
                                     quat_from_rpy, resolve_parameter)
from workbench.scene.model import DEFAULT_CLOUD_RESOLUTION_M, SHAPES, Obstacle, Payload, Pose, RobotSpec, Scene, Shape, Target

MAX_FILE_BYTES = 5 * 1024 * 1024  # a hand-written scene is kilobytes; refuse before parsing a 100 MB file
MAX_OBSTACLES = 50_000  # the world gives the ones beyond reach no pairs; a file is capped at 5 MB anyway
FORMAT_VERSION = 1
MIN_CLOUD_RESOLUTION_M = 1e-3  # a finer voxel grid than a millimetre is beyond any depth sensor's noise
MAX_CLOUD_RESOLUTION_M = 1.0


def read_text_capped(path: Path, *, max_bytes: int = MAX_FILE_BYTES) -> str:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise SceneError(path, "", f"cannot read file: {exc.strerror or exc}") from None
    if size > max_bytes:
        raise SceneError(path, "", f"file too large ({size} bytes, at most {max_bytes})")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(path, "", f"not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise SceneError(path, "", f"cannot read file: {exc.strerror or exc}") from None


def load_scene_toml(path: str | Path, *, assets_root: Path | None = None) -> Scene:
    path = Path(path)
    text = read_text_capped(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(path, "", f"TOML syntax error: {exc}") from None
    return scene_from_dict(data, file=str(path), base_dir=path.parent, assets_root=assets_root)


def _pose(f: Fields) -> Pose:
    position = f.vector("position", 3, (0.0, 0.0, 0.0))
    if f.has("quat_xyzw") and f.has("rpy"):
        raise f.error("rpy", "give either rpy or quat_xyzw, not both")
    if f.has("quat_xyzw"):
        quat = normalized_quat(f.vector("quat_xyzw", 4), f.file, f.name("quat_xyzw"))
    else:
        quat = quat_from_rpy(f.vector("rpy", 3, (0.0, 0.0, 0.0), bound=100.0))  # type: ignore[arg-type]
    return Pose(position, quat)  # type: ignore[arg-type]


def _resolve_mesh(f: Fields, base_dir: Path, assets_root: Path | None) -> str:
    return _resolve_file(f, "mesh", base_dir, assets_root)


def _resolve_file(f: Fields, key: str, base_dir: Path, assets_root: Path | None) -> str:
    """A file path relative to the scene file, else to assets/. It must stay inside one of those two folders:
    a scene never reads files from elsewhere on the machine."""
    raw = f.string(key)
    roots = [base_dir.resolve()] + ([assets_root.resolve()] if assets_root is not None else [])
    for root in roots:
        candidate = (root / raw).resolve()
        if not candidate.is_relative_to(root):
            continue
        if candidate.is_file():
            return str(candidate)
    if all(not (root / raw).resolve().is_relative_to(root) for root in roots):
        raise f.error(key, "path leaves the scene's folder and assets/", raw)
    raise f.error(key, f"{key} file does not exist" if key == "mesh" else "file does not exist", raw)


def shape_from_fields(f: Fields, base_dir: Path, assets_root: Path | None, *, extra: tuple[str, ...] = ()) -> Shape:
    kind = f.string("shape")
    if kind not in SHAPES:
        raise f.error("shape", f"unknown shape (one of {', '.join(SHAPES)})", kind)
    common = ("name", "shape", "position", "rpy", "quat_xyzw") + extra
    if kind == "box":
        f.only(common + ("size",))
        size = f.vector("size", 3, positive=True, bound=MAX_SIZE_M)
        return Shape("box", size=size)  # type: ignore[arg-type]
    if kind == "sphere":
        f.only(common + ("radius",))
        return Shape("sphere", radius=f.number("radius", positive=True, hi=MAX_SIZE_M))
    if kind == "cylinder":
        f.only(common + ("radius", "length"))
        return Shape("cylinder", radius=f.number("radius", positive=True, hi=MAX_SIZE_M),
                     length=f.number("length", positive=True, hi=MAX_SIZE_M))
    if kind == "pointcloud":
        f.only(common + ("file", "resolution"))
        path = _resolve_file(f, "file", base_dir, assets_root)
        resolution = f.number("resolution", DEFAULT_CLOUD_RESOLUTION_M, positive=True, hi=MAX_CLOUD_RESOLUTION_M)
        if resolution < MIN_CLOUD_RESOLUTION_M:
            raise f.error("resolution", f"must be at least {MIN_CLOUD_RESOLUTION_M} m", resolution)
        from workbench.geometry.cloud_files import read_cloud

        read_cloud(path, field=f.name("file"))  # refused here, naming the file, rather than at planning
        return Shape("pointcloud", cloud=path, resolution=resolution)
    f.only(common + ("mesh", "scale"))
    scale = f.vector("scale", 3, (1.0, 1.0, 1.0), positive=True, bound=1e3)
    return Shape("mesh", mesh=_resolve_mesh(f, base_dir, assets_root), scale=scale)  # type: ignore[arg-type]


def _target(f: Fields | None, file: str, key: str) -> Target:
    if f is None:
        raise SceneError(file, key, "missing required table")
    f.only(("joints", "position", "rpy", "quat_xyzw"))
    if f.has("joints"):
        if f.has("position"):
            raise f.error("position", "give either joints or an end-effector position, not both")
        return Target(joints=f.vector("joints", None, bound=100.0))
    if not f.has("position"):
        raise SceneError(file, key, "needs joints = [...] or an end-effector position = [x, y, z]")
    quat = None
    if f.has("rpy") or f.has("quat_xyzw"):
        quat = _pose(f).quat_xyzw
    return Target(ee_position=f.vector("position", 3), ee_quat_xyzw=quat)  # type: ignore[arg-type]


def scene_from_dict(data: dict[str, Any], *, file: str, base_dir: Path, assets_root: Path | None = None) -> Scene:
    root = Fields(data, file=file)
    root.only(("format", "name", "description", "robot", "payload", "obstacles", "start", "goal", "params"))
    version = root.integer("format", FORMAT_VERSION, lo=1, hi=FORMAT_VERSION)
    del version
    name = root.string("name", Path(file).stem)
    description = root.string("description", "")

    rf = root.table("robot", {})
    assert rf is not None
    rf.only(("name", "urdf", "srdf", "ee_frame", "gripper_opening_m"))
    urdf = rf.string("urdf", None)
    srdf = rf.string("srdf", None)
    for key, value in (("urdf", urdf), ("srdf", srdf)):
        if value is not None:
            p = (base_dir / value).resolve()
            if not p.is_file():
                raise rf.error(key, "file does not exist", value)
            if key == "urdf":
                urdf = str(p)
            else:
                srdf = str(p)
    robot = RobotSpec(
        name=rf.string("name", "panda" if urdf is None else Path(urdf).stem),
        urdf=urdf, srdf=srdf, ee_frame=rf.string("ee_frame", None),
        gripper_opening_m=rf.number("gripper_opening_m", None, nonnegative=True, hi=1.0),
    )

    payload = None
    pf = root.table("payload", None)
    if pf is not None:
        if pf.has("shape") and pf.data.get("shape") == "pointcloud":
            raise pf.error("shape", "a payload is a solid the hand carries, not a point cloud", "pointcloud")
        payload = Payload(shape=shape_from_fields(pf, base_dir, assets_root), pose=_pose(pf),
                          name=pf.string("name", "payload"))

    obstacles = []
    seen: set[str] = set()
    for i, of in enumerate(root.tables("obstacles", max_count=MAX_OBSTACLES)):
        oname = of.string("name", f"obstacle{i}")
        if oname in seen:
            raise of.error("name", "duplicate obstacle name", oname)
        seen.add(oname)
        obstacles.append(Obstacle(oname, shape_from_fields(of, base_dir, assets_root), _pose(of)))

    start = _target(root.table("start", None), file, "start")
    goal = _target(root.table("goal", None), file, "goal")

    params: dict[str, Any] = {}
    pt = root.table("params", {})
    assert pt is not None
    for key, value in pt.data.items():
        try:
            resolve_parameter(str(key), "params")
        except ParameterError:
            raise SceneError(file, pt.name(str(key)), f"unknown parameter (known: {parameter_names_text()})",
                             show_value=False) from None
        try:
            PlannerParams().with_mapping({key: value})
        except ParameterError as exc:
            raise SceneError(file, pt.name(str(key)), in_user_names(str(exc).split(": ", 1)[-1], [key])) from None
        params[key] = value
    try:
        PlannerParams().with_mapping(params)
    except ParameterError as exc:
        raise SceneError(file, "params", in_user_names(str(exc), params)) from None
    return Scene(name=name, source=file, robot=robot, obstacles=tuple(obstacles), start=start, goal=goal,
                 payload=payload, params=params, description=description)


# ---------------------------------------------------------------------------------------------- writing
def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"cannot write non-finite number {v!r}")
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    raise TypeError(type(v))


def _mesh_reference(mesh: Path, base_dir: Path | None) -> str:
    """How a saved scene names its mesh: relative to the scene's folder when inside it, else to the project's
    assets/ (the loader's second root), else absolute (which the loader then refuses, naming the field)."""
    from workbench.paths import ASSETS_DIR

    mesh = mesh.resolve()
    for root in ([base_dir.resolve()] if base_dir is not None else []) + [ASSETS_DIR.resolve()]:
        if mesh.is_relative_to(root):
            return str(mesh.relative_to(root))
    return str(mesh)


def _shape_lines(shape: Shape, pose: Pose, base_dir: Path | None) -> list[str]:
    lines = [f"shape = {_fmt(shape.kind)}"]
    if shape.kind == "box":
        lines.append(f"size = {_fmt(shape.size)}")
    elif shape.kind == "sphere":
        lines.append(f"radius = {_fmt(shape.radius)}")
    elif shape.kind == "cylinder":
        lines += [f"radius = {_fmt(shape.radius)}", f"length = {_fmt(shape.length)}"]
    elif shape.kind == "pointcloud":
        lines += [f"file = {_fmt(_mesh_reference(Path(shape.cloud or ''), base_dir))}",
                  f"resolution = {_fmt(shape.resolution)}"]
    else:
        mesh = _mesh_reference(Path(shape.mesh or ""), base_dir)
        lines += [f"mesh = {_fmt(mesh)}", f"scale = {_fmt(shape.scale)}"]
    lines += [f"position = {_fmt(pose.position)}", f"quat_xyzw = {_fmt(pose.quat_xyzw)}"]
    return lines


def _target_lines(t: Target) -> list[str]:
    if t.joints is not None:
        return [f"joints = {_fmt(t.joints)}"]
    lines = [f"position = {_fmt(t.ee_position)}"]
    if t.ee_quat_xyzw is not None:
        lines.append(f"quat_xyzw = {_fmt(t.ee_quat_xyzw)}")
    return lines


def dump_scene_toml(scene: Scene, *, base_dir: Path | None = None) -> str:
    """Write a scene back as TOML; ``load_scene_toml`` of the result gives an equal scene."""
    out = [f"format = {FORMAT_VERSION}", f"name = {_fmt(scene.name)}"]
    if scene.description:
        out.append(f"description = {_fmt(scene.description)}")
    r = scene.robot
    out += ["", "[robot]", f"name = {_fmt(r.name)}"]
    for key in ("urdf", "srdf"):
        value = getattr(r, key)
        if value is not None:
            out.append(f"{key} = {_fmt(str(Path(value).resolve()))}")
    if r.ee_frame is not None:
        out.append(f"ee_frame = {_fmt(r.ee_frame)}")
    if r.gripper_opening_m is not None:
        out.append(f"gripper_opening_m = {_fmt(r.gripper_opening_m)}")
    if scene.payload is not None:
        out += ["", "[payload]", f"name = {_fmt(scene.payload.name)}"]
        out += _shape_lines(scene.payload.shape, scene.payload.pose, base_dir)
    for o in scene.obstacles:
        out += ["", "[[obstacles]]", f"name = {_fmt(o.name)}"] + _shape_lines(o.shape, o.pose, base_dir)
    out += ["", "[start]"] + _target_lines(scene.start)
    out += ["", "[goal]"] + _target_lines(scene.goal)
    if scene.params:
        out += ["", "[params]"] + [f"{k} = {_fmt(v)}" for k, v in scene.params.items()]
    return "\n".join(out) + "\n"
