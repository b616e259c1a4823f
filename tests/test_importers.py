"""MotionBenchMaker JSON and MoveIt YAML importers: the shared problems, fragments, malformed input."""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from workbench.errors import SceneError
from workbench.problem import load_problem, load_scene
from workbench.scene import mbm
from workbench.scene.mbm import MBM_GRIPPER_OPENING_M, MBM_PARAMS, list_mbm_problems, load_mbm_problem
from workbench.scene.moveit import load_moveit_problem

DATA = Path(__file__).resolve().parent / "data" / "mbm"  # copies of the shared folder (CI has no ../shared)
FAMILIES = ("box", "bookshelf_small", "table_pick")
BOX_NAMES = {"base", "side_back", "side_cap", "side_front", "side_left", "side_right", "Can1"}


# ---------------------------------------------------------------------------------------------- MBM JSON
def test_mbm_box_1() -> None:
    scene = load_scene(f"{DATA / 'box.json'}#box/1")
    assert scene.name == "box#1"
    assert scene.source == f"{DATA / 'box.json'}#box/1"
    assert scene.robot.name == "panda" and scene.robot.gripper_opening_m == MBM_GRIPPER_OPENING_M == 0.065
    assert dict(scene.params) == MBM_PARAMS == {"d_i_m": 0.05, "d_s_m": 0.005}
    assert scene.start.joints == (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
    assert scene.goal.joints is not None and len(scene.goal.joints) == 7
    assert scene.goal.joints[0] == pytest.approx(0.4534448383669427, abs=1e-15)
    by_name = {o.name: o for o in scene.obstacles}
    assert set(by_name) == BOX_NAMES
    base = by_name["base"]
    assert base.shape.kind == "box" and base.shape.size == pytest.approx((0.7, 0.7, 0.04), abs=1e-15)
    assert base.pose.position == pytest.approx((0.5699634262116842, 0.1630262043531711, -0.4862264457751538))
    can = by_name["Can1"]
    assert (can.shape.kind, can.shape.radius, can.shape.length) == ("cylinder", 0.03, 0.14)
    assert math.isclose(sum(c * c for c in by_name["side_cap"].pose.quat_xyzw), 1.0, abs_tol=1e-12)


@pytest.mark.parametrize("family", FAMILIES)
def test_mbm_lists_100_problems_per_family(family: str) -> None:
    path = DATA / f"{family}.json"
    specs = list_mbm_problems(path)
    assert len(specs) == 100
    assert specs[0] == f"{path}#{family}/1" and specs[-1] == f"{path}#{family}/100"
    assert list_mbm_problems(path, families=[family]) == specs
    for spec in (specs[0], specs[57], specs[-1]):
        scene = load_scene(spec)
        assert scene.name == spec.rsplit("#", 1)[1].replace("/", "#")
        assert len({o.name for o in scene.obstacles}) == len(scene.obstacles) > 0


def test_mbm_unknown_family_in_listing() -> None:
    with pytest.raises(SceneError, match=r"no family 'shelf'.*box \(100 problems, index 1-100\)"):
        list_mbm_problems(DATA / "box.json", families=["shelf"])


@pytest.mark.parametrize("fragment, message", [
    ("", r"a #FAMILY/INDEX suffix is needed.*box \(100 problems, index 1-100\)"),
    ("box", r"expected #FAMILY/INDEX"),
    ("shelf/1", r"no problem family 'shelf' \(families: box \(100 problems"),
    ("box/x", r"INDEX must be a positive integer.*'x'"),
    ("box/-1", r"INDEX must be a positive integer"),
    ("box/1.5", r"INDEX must be a positive integer"),
    ("box/²", r"INDEX must be a positive integer"),
    ("box/0", r"no problem with index 0 \(100 problems, index 1-100\)"),
    ("box/101", r"no problem with index 101"),
])
def test_mbm_bad_fragments(fragment: str, message: str) -> None:
    with pytest.raises(SceneError, match=message) as info:
        load_mbm_problem(DATA / "box.json", fragment)
    assert str(DATA / "box.json") in str(info.value)
    assert "\n" not in str(info.value)


def test_toml_scene_rejects_a_fragment(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text("")
    with pytest.raises(SceneError, match="applies to MotionBenchMaker .json files and to folders"):
        load_scene(f"{tmp_path / 's.toml'}#box/1")


# A small MBM file written to tmp_path and broken one field at a time.
def _problem(index: int) -> dict:
    return {
        "index": index, "problem": "box",
        "start": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        "goals": [[0.1, -0.5, 0.0, -2.0, 0.0, 1.6, 0.7]],
        "box": [{"name": "table", "position": [0.6, 0.0, -0.1], "orientation_quat_xyzw": [0, 0, 0, 1],
                 "orientation_euler_xyz": [0, 0, 0], "half_extents": [0.3, 0.4, 0.02]}],
        "cylinder": [{"name": "can", "position": [0.6, 0.2, 0.05], "orientation_quat_xyzw": [0, 0, 0, 1],
                      "radius": 0.03, "length": 0.12}],
        "sphere": [{"name": "ball", "position": [0.6, -0.2, 0.05], "radius": 0.04}],
        "valid_vamp": True,
    }


def _mbm_doc(n: int = 4) -> dict:
    return {"robot": "panda", "joints": [f"panda_joint{i}" for i in range(1, 8)],
            "problems": {"box": [_problem(i) for i in range(1, n + 1)]}}


def _write_json(tmp_path: Path, doc: object, name: str = "mini.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))  # NaN is written as the (non-standard) NaN literal, which json reads back
    return path


def test_mbm_mini_file_and_shapes(tmp_path: Path) -> None:
    path = _write_json(tmp_path, _mbm_doc())
    scene = load_mbm_problem(path, "box/4")
    assert [o.name for o in scene.obstacles] == ["table", "can", "ball"]
    table, can, ball = scene.obstacles
    assert table.shape.size == pytest.approx((0.6, 0.8, 0.04))  # 2 x half_extents
    assert (can.shape.radius, can.shape.length) == (0.03, 0.12)
    assert ball.shape.kind == "sphere" and ball.pose.quat_xyzw == (0.0, 0.0, 0.0, 1.0)


def test_mbm_joint_order_follows_the_joints_field(tmp_path: Path) -> None:
    doc = _mbm_doc(1)
    doc["joints"] = list(reversed(doc["joints"]))
    scene = load_mbm_problem(_write_json(tmp_path, doc), "box/1")
    assert scene.start.joints == tuple(reversed(_problem(1)["start"]))


def test_mbm_duplicate_names_get_suffixes(tmp_path: Path) -> None:
    doc = _mbm_doc(1)
    p = doc["problems"]["box"][0]
    p["box"].append(copy.deepcopy(p["box"][0]))
    p["cylinder"][0]["name"] = "table"
    p["sphere"][0]["name"] = "table_2"
    scene = load_mbm_problem(_write_json(tmp_path, doc), "box/1")
    names = [o.name for o in scene.obstacles]
    assert names == ["table", "table_2", "table_3", "table_2_2"]


def test_mbm_euler_only_and_disagreeing_euler(tmp_path: Path) -> None:
    doc = _mbm_doc(2)
    b1 = doc["problems"]["box"][0]["box"][0]
    del b1["orientation_quat_xyzw"]
    b1["orientation_euler_xyz"] = [0.0, 0.0, math.pi / 2]
    doc["problems"]["box"][1]["box"][0]["orientation_euler_xyz"] = [0.0, 0.0, 0.1]
    path = _write_json(tmp_path, doc)
    q = load_mbm_problem(path, "box/1").obstacles[0].pose.quat_xyzw
    assert q == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)), abs=1e-12)
    with pytest.raises(SceneError, match="disagrees with orientation_quat_xyzw") as info:
        load_mbm_problem(path, "box/2")
    assert info.value.field == "problems.box[1].box[0].orientation_euler_xyz"


def _set(doc: dict, keys: tuple, value: object) -> None:
    target = doc
    for k in keys[:-1]:
        target = target[k]
    if value is _DELETE:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value


_DELETE = object()


def _field_path(keys: tuple) -> str:
    return "".join(f"[{k}]" if isinstance(k, int) else (f".{k}" if i else k) for i, k in enumerate(keys))

P4 = ("problems", "box", 3)  # the fourth problem (index 4)


@pytest.mark.parametrize("keys, value, field, message", [
    (P4 + ("box", 0, "half_extents"), "wide", "problems.box[3].box[0].half_extents", "expected a list of numbers"),
    (P4 + ("box", 0, "half_extents"), [0.3, float("nan"), 0.02], "problems.box[3].box[0].half_extents[1]",
     "must be finite"),
    (P4 + ("box", 0, "half_extents"), [0.3, 0.0, 0.02], "problems.box[3].box[0].half_extents[1]", "must be positive"),
    (P4 + ("box", 0, "half_extents"), [0.3, 0.4], "problems.box[3].box[0].half_extents", "expected 3 numbers"),
    (P4 + ("box", 0, "name"), _DELETE, "problems.box[3].box[0].name", "missing required field"),
    (P4 + ("box", 0, "name"), 7, "problems.box[3].box[0].name", "expected a string"),
    (P4 + ("box", 0, "position"), [0, 0, True], "problems.box[3].box[0].position[2]", "expected a number"),
    (P4 + ("box", 0, "orientation_quat_xyzw"), [0, 0, 0, 0], "problems.box[3].box[0].orientation_quat_xyzw",
     "zero length"),
    (P4 + ("box", 0, "orientation_quat_xyzw"), [0, 0, 0, 2], "problems.box[3].box[0].orientation_quat_xyzw",
     "not unit length"),
    (P4 + ("box", 0), "a box", "problems.box[3].box[0]", "expected a table"),
    (P4 + ("box",), {"name": "x"}, "problems.box[3].box", "expected a list of tables"),
    (P4 + ("cylinder", 0, "radius"), -0.03, "problems.box[3].cylinder[0].radius", "must be positive"),
    (P4 + ("cylinder", 0, "length"), _DELETE, "problems.box[3].cylinder[0].length", "missing required field"),
    (P4 + ("cylinder", 0, "orientation_quat_xyzw"), _DELETE, "problems.box[3].cylinder[0].orientation_quat_xyzw",
     "missing required field"),
    (P4 + ("sphere", 0, "radius"), float("inf"), "problems.box[3].sphere[0].radius", "must be finite"),
    (P4 + ("start",), _DELETE, "problems.box[3].start", "missing required field"),
    (P4 + ("start",), [0.0] * 6, "problems.box[3].start", "expected 7 numbers"),
    (P4 + ("start",), [0.0] * 6 + ["0"], "problems.box[3].start[6]", "expected a number"),
    (P4 + ("goals",), [], "problems.box[3].goals", "needs at least one goal"),
    (P4 + ("goals",), [0.0] * 7, "problems.box[3].goals[0]", "expected a list of numbers"),
    (P4 + ("goals",), [[0.0] * 7, [0.0] * 8], "problems.box[3].goals[1]", "expected 7 numbers"),
    (P4 + ("valid_vamp",), "yes", "problems.box[3].valid_vamp", "expected true or false"),
    (("problems", "box", 1, "index"), 4, "problems.box[3].index", "duplicate problem index"),
    (P4 + ("index",), "4", "problems.box[3].index", "expected an integer"),
    (P4 + ("index",), 0, "problems.box[3].index", "must be between 1"),
    (("robot",), "ur5", "robot", "only the Panda"),
    (("joints",), ["panda_joint1"] * 7, "joints", "seven Panda arm joints"),
    (("problems",), _DELETE, "problems", "missing required field"),
    (("problems",), None, "problems", "expected a table"),
    (("problems",), {}, "problems", "no problem families"),
    (("problems", "box"), None, "problems.box", "expected a list of tables"),
])
def test_mbm_malformed_fields(tmp_path: Path, keys: tuple, value: object, field: str, message: str) -> None:
    doc = _mbm_doc()
    _set(doc, keys, value)
    path = _write_json(tmp_path, doc)
    with pytest.raises(SceneError) as info:
        load_mbm_problem(path, "box/4")
    err = info.value
    assert (err.file, err.field) == (str(path), field)
    assert message in str(err)
    assert str(err).startswith(f"{path}: {field}: ") and "\n" not in str(err)
    if value is not _DELETE and value is not None and value != {} and field == _field_path(keys):
        assert "(got " in str(err)  # the offending value is shown


def test_mbm_json_syntax_error_has_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text('{"robot": "panda",\n  "problems": {"box": [\n    {"index": 1,, }]}}\n')
    with pytest.raises(SceneError, match=r"JSON syntax error at line 3, column 17") as info:
        load_mbm_problem(path, "box/1")
    assert info.value.file == str(path)


@pytest.mark.parametrize("text, message", [
    ("[1, 2, 3]", "expected a table"),
    ("", "JSON syntax error at line 1, column 1"),
    ("[" * 100_000, "nested too deeply"),
])
def test_mbm_not_a_document(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "odd.json"
    path.write_text(text)
    with pytest.raises(SceneError, match=message):
        load_mbm_problem(path, "box/1")


def test_mbm_size_cap_and_encoding(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = _write_json(tmp_path, _mbm_doc())
    monkeypatch.setattr(mbm, "MAX_MBM_FILE_BYTES", 100)
    with pytest.raises(SceneError, match="file too large"):
        load_mbm_problem(path, "box/1")
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{"robot": "\xe9"}')
    monkeypatch.undo()
    with pytest.raises(SceneError, match="not UTF-8"):
        load_mbm_problem(bad, "box/1")


def test_mbm_file_is_parsed_once_per_mtime(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = _write_json(tmp_path, _mbm_doc())
    calls = []
    real = mbm._parse
    monkeypatch.setattr(mbm, "_parse", lambda p: calls.append(p) or real(p))
    specs = list_mbm_problems(path)
    for spec in specs:
        load_scene(spec)
    list_mbm_problems(path)
    assert len(calls) == 1
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # edited: parsed again
    assert len(list_mbm_problems(path)) == 4
    assert len(calls) == 2


# ---------------------------------------------------------------------------------------------- MoveIt YAML
def _quat_gap(a: tuple, b: tuple) -> float:
    return min(max(abs(x - y) for x, y in zip(a, b)), max(abs(x + y) for x, y in zip(a, b)))


@pytest.mark.parametrize("index", [1, 2])
@pytest.mark.parametrize("given", ["scene", "request"])
def test_moveit_matches_mbm(index: int, given: str) -> None:
    ref = load_scene(f"{DATA / 'box.json'}#box/{index}")
    scene = load_moveit_problem(DATA / "moveit" / f"box_{given}{index:04d}.yaml", "")
    assert scene.name == f"box_scene{index:04d}"
    assert scene.start.joints == pytest.approx(ref.start.joints, abs=1e-12)
    assert scene.goal.joints == pytest.approx(ref.goal.joints, abs=1e-12)
    assert scene.robot == ref.robot  # panda, fingers at 0.065 m
    assert dict(scene.params) == dict(ref.params)
    ours, theirs = {o.name: o for o in scene.obstacles}, {o.name: o for o in ref.obstacles}
    assert set(ours) == set(theirs) == BOX_NAMES
    for name, o in ours.items():
        r = theirs[name]
        assert o.shape.kind == r.shape.kind, name
        for attr in ("size", "radius", "length"):
            a, b = getattr(o.shape, attr), getattr(r.shape, attr)
            assert (a is None) == (b is None), (name, attr)
            if a is not None:
                assert np.max(np.abs(np.subtract(a, b))) <= 1e-9, (name, attr, a, b)
        assert np.max(np.abs(np.subtract(o.pose.position, r.pose.position))) <= 1e-9, name
        assert _quat_gap(o.pose.quat_xyzw, r.pose.quat_xyzw) <= 1e-9, name


def test_moveit_and_mbm_give_the_same_problem() -> None:
    a = load_problem(f"{DATA / 'box.json'}#box/2")
    b = load_problem(DATA / "moveit" / "box_scene0002.yaml")
    for ca, cb in ((a.start, b.start), (a.goal, b.goal)):
        assert ca.valid and cb.valid
        assert cb.clearance_m == pytest.approx(ca.clearance_m, abs=1e-9)
        assert cb.closest_pair == ca.closest_pair
    assert a.params == b.params


# MoveIt files written to tmp_path, built from the shared problem 1 and broken one field at a time.
def _moveit_docs() -> tuple[dict, dict]:
    scene = yaml.safe_load((DATA / "moveit" / "box_scene0001.yaml").read_text())
    request = yaml.safe_load((DATA / "moveit" / "box_request0001.yaml").read_text())
    return scene, request


def _write_moveit(tmp_path: Path, scene: object, request: object, stem: str = "t") -> tuple[Path, Path]:
    sp, rp = tmp_path / f"{stem}_scene0001.yaml", tmp_path / f"{stem}_request0001.yaml"
    sp.write_text(yaml.safe_dump(scene))
    rp.write_text(yaml.safe_dump(request))
    return sp, rp


def _one_object(scene: dict, obj: dict) -> None:
    scene["world"]["collision_objects"] = [obj]


def test_moveit_object_pose_composes_with_primitive_pose(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    obj_q = (0.1, -0.2, 0.3, 0.9)
    obj_q = tuple(c / math.sqrt(sum(x * x for x in obj_q)) for c in obj_q)
    prim_q = (0.0, 0.0, math.sin(0.4), math.cos(0.4))
    _one_object(scene, {
        "id": "shelf", "header": {"frame_id": "world"},
        "pose": {"position": {"x": 0.5, "y": -0.1, "z": 0.2},
                 "orientation": {"x": obj_q[0], "y": obj_q[1], "z": obj_q[2], "w": obj_q[3]}},
        "primitives": [{"type": 1, "dimensions": [0.2, 0.3, 0.4]}, {"type": "sphere", "dimensions": [0.05]}],
        "primitive_poses": [{"position": [0.1, 0.2, 0.3], "orientation": list(prim_q)},
                            {"position": [0.0, 0.0, 0.1]}],
    })
    sp, _ = _write_moveit(tmp_path, scene, request)
    box, ball = load_moveit_problem(sp, "").obstacles
    assert (box.name, ball.name) == ("shelf", "shelf_2")
    assert box.shape.size == (0.2, 0.3, 0.4) and ball.shape.radius == 0.05

    def se3(p: tuple, q: tuple) -> pin.SE3:
        return pin.SE3(pin.Quaternion(q[3], q[0], q[1], q[2]).matrix(), np.array(p, dtype=float))

    expect = se3((0.5, -0.1, 0.2), obj_q) * se3((0.1, 0.2, 0.3), prim_q)
    got = se3(box.pose.position, box.pose.quat_xyzw)
    assert np.allclose(got.translation, expect.translation, atol=1e-12)
    assert np.allclose(got.rotation, expect.rotation, atol=1e-12)
    assert np.allclose(ball.pose.position, se3((0.5, -0.1, 0.2), obj_q).act(np.array([0.0, 0.0, 0.1])), atol=1e-12)


def test_moveit_robot_base_offset_moves_obstacles_into_the_base_frame(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    request["start_state"]["multi_dof_joint_state"]["transforms"] = [
        {"translation": [1.0, 0.0, 0.5], "rotation": [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]}]
    _one_object(scene, {"id": "post", "primitives": [{"type": "cylinder", "dimensions": [1.0, 0.05]}],
                        "primitive_poses": [{"position": [1.0, 1.0, 0.5], "orientation": [0, 0, 0, 1]}]})
    sp, _ = _write_moveit(tmp_path, scene, request)
    (post,) = load_moveit_problem(sp, "").obstacles
    # world (1, 1, 0.5) is 1 m along the base's x axis (the world's y axis, base yawed by 90 degrees)
    assert post.pose.position == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)
    assert (post.shape.length, post.shape.radius) == (1.0, 0.05)


def test_moveit_reads_exponent_floats_without_a_dot(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    scene["world"]["collision_objects"][0]["primitives"][0]["dimensions"] = [0.14, 0.0123]
    sp, _ = _write_moveit(tmp_path, scene, request)
    sp.write_text(sp.read_text().replace("0.0123", "123e-4"))  # PyYAML alone would read a string here
    assert "123e-4" in sp.read_text()
    can = next(o for o in load_moveit_problem(sp, "").obstacles if o.name == "Can1")
    assert can.shape.radius == pytest.approx(0.0123, abs=1e-15)


W0 = ("world", "collision_objects", 0)


@pytest.mark.parametrize("which, keys, value, field, message", [
    ("scene", W0 + ("primitives", 0, "dimensions"), [0.14], "world.collision_objects[0].primitives[0].dimensions",
     "expected 2 numbers"),
    ("scene", W0 + ("primitives", 0, "dimensions"), [0.14, float("nan")],
     "world.collision_objects[0].primitives[0].dimensions[1]", "must be finite"),
    ("scene", W0 + ("primitives", 0, "dimensions"), [0.14, -0.03],
     "world.collision_objects[0].primitives[0].dimensions[1]", "must be positive"),
    ("scene", W0 + ("primitives", 0, "type"), "cone", "world.collision_objects[0].primitives[0].type",
     "unsupported primitive"),
    ("scene", W0 + ("primitives", 0, "type"), _DELETE, "world.collision_objects[0].primitives[0].type",
     "missing required field"),
    ("scene", W0 + ("primitives",), [], "world.collision_objects[0].primitives", "at least one primitive"),
    ("scene", W0 + ("primitive_poses",), [], "world.collision_objects[0].primitive_poses", "0 poses for 1"),
    ("scene", W0 + ("primitive_poses", 0, "position"), [0.5, "x", 0.1],
     "world.collision_objects[0].primitive_poses[0].position[1]", "expected a number"),
    ("scene", W0 + ("primitive_poses", 0, "position"), _DELETE,
     "world.collision_objects[0].primitive_poses[0].position", "missing required field"),
    ("scene", W0 + ("primitive_poses", 0, "orientation"), [0, 0, 0, 0],
     "world.collision_objects[0].primitive_poses[0].orientation", "zero length"),
    ("scene", W0 + ("primitive_poses", 0, "orientation"), {"x": 0, "y": 0, "z": 0},
     "world.collision_objects[0].primitive_poses[0].orientation.w", "missing required field"),
    ("scene", W0 + ("id",), _DELETE, "world.collision_objects[0].id", "missing required field"),
    ("scene", W0 + ("meshes",), [{"vertices": []}], "world.collision_objects[0].meshes", "not supported"),
    ("scene", W0 + ("header",), {"frame_id": "panda_hand"}, "world.collision_objects[0].header.frame_id",
     "unknown frame"),
    ("scene", W0 + ("pose",), {"position": [0, 0, 0], "orientation": [0, 0, 0, 3]},
     "world.collision_objects[0].pose.orientation", "not unit length"),
    ("scene", ("world", "collision_objects"), {"id": "x"}, "world.collision_objects", "expected a list of tables"),
    ("scene", ("robot_model_name",), "ur5", "robot_model_name", "not a known arm: give its URDF and SRDF"),
    ("request", ("goal_constraints",), [], "goal_constraints", "at least one goal"),
    ("request", ("goal_constraints", 0, "joint_constraints", 3), _DELETE, "goal_constraints[0].joint_constraints",
     "panda_joint4"),
    ("request", ("goal_constraints", 0, "joint_constraints", 0, "position"), "0.45",
     "goal_constraints[0].joint_constraints[0].position", "expected a number"),
    ("request", ("goal_constraints", 0, "joint_constraints", 0, "joint_name"), "elbow",
     "goal_constraints[0].joint_constraints[0].joint_name", "not a Panda joint"),
    ("request", ("goal_constraints", 0, "joint_constraints", 1, "joint_name"), "panda_joint1",
     "goal_constraints[0].joint_constraints[1].joint_name", "duplicate joint constraint"),
    ("request", ("goal_constraints", 0, "joint_constraints"), [],
     "goal_constraints[0].joint_constraints", "only joint-space goals"),
    ("request", ("start_state", "joint_state", "position", 8), 0.03, "start_state.joint_state.position[8]",
     "both fingers must have the same opening"),
    ("request", ("start_state", "joint_state", "position", 2), None, "start_state.joint_state.position[2]",
     "expected a number"),
    ("request", ("start_state", "joint_state", "position"), [0.0] * 8, "start_state.joint_state.position",
     "8 values for 9 joint names"),
    ("request", ("start_state", "multi_dof_joint_state", "transforms", 0, "rotation"), [0, 0, 0, 0],
     "start_state.multi_dof_joint_state.transforms[0].rotation", "zero length"),
    ("request", ("start_state", "attached_collision_objects"), [{"link_name": "panda_hand"}],
     "start_state.attached_collision_objects", "not supported"),
])
def test_moveit_malformed_fields(tmp_path: Path, which: str, keys: tuple, value: object, field: str,
                                 message: str) -> None:
    scene, request = _moveit_docs()
    _set(scene if which == "scene" else request, keys, value)
    sp, rp = _write_moveit(tmp_path, scene, request)
    with pytest.raises(SceneError) as info:
        load_moveit_problem(sp, "")
    err = info.value
    assert (err.file, err.field) == (str(sp if which == "scene" else rp), field)
    assert message in str(err)
    assert "\n" not in str(err)


def test_moveit_start_joint_missing_everywhere(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    for state in (scene["robot_state"], request["start_state"]):
        js = state["joint_state"]
        k = js["name"].index("panda_joint3")
        del js["name"][k], js["position"][k]
    sp, rp = _write_moveit(tmp_path, scene, request)
    with pytest.raises(SceneError, match="no value for arm joint panda_joint3") as info:
        load_moveit_problem(rp, "")
    assert info.value.file == str(rp)


def test_moveit_start_falls_back_to_the_scene_robot_state(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    del request["start_state"]["joint_state"]
    sp, _ = _write_moveit(tmp_path, scene, request)
    loaded = load_moveit_problem(sp, "")
    assert loaded.start.joints == (0.0,) * 7  # the scene's robot_state
    assert loaded.robot.gripper_opening_m == 0.0


def test_moveit_yaml_syntax_error(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    sp, rp = _write_moveit(tmp_path, scene, request)
    rp.write_text("start_state:\n  joint_state: {name: [a, b}\n")
    with pytest.raises(SceneError, match=r"YAML syntax error at line 2, column \d+") as info:
        load_moveit_problem(sp, "")
    assert info.value.file == str(rp)


def test_moveit_yaml_unsafe_tag_is_refused(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    sp, _ = _write_moveit(tmp_path, scene, request)
    sp.write_text("world: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(SceneError, match="YAML syntax error at line 1"):
        load_moveit_problem(sp, "")


def test_moveit_missing_counterpart_and_odd_names(tmp_path: Path) -> None:
    scene, request = _moveit_docs()
    sp, rp = _write_moveit(tmp_path, scene, request)
    rp.unlink()
    with pytest.raises(SceneError, match="MotionPlanRequest matching t_scene0001.yaml does not exist") as info:
        load_moveit_problem(sp, "")
    assert info.value.file == str(rp)
    other = tmp_path / "plain.yaml"
    other.write_text(yaml.safe_dump(scene))
    with pytest.raises(SceneError, match="neither sceneNNNN.yaml / requestNNNN.yaml nor has '_scene'"):
        load_moveit_problem(other, "")
    neither = tmp_path / "x_scene0001.yaml"
    neither.write_text("foo: 1\n")
    with pytest.raises(SceneError, match="neither a MoveIt PlanningScene"):
        load_moveit_problem(neither, "")
    with pytest.raises(SceneError, match="applies to MotionBenchMaker .json files and to folders"):
        load_moveit_problem(sp, "box/1")
