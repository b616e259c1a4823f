"""MoveIt problems of an arm that is not a known one, given by its URDF and SRDF (--urdf, --srdf, --package-dir):
the request's group is the arm, every other joint (mimic joints too) is locked at the scene's robot_state, the
scene's allowed collision matrix wins pair by pair, and each bad input is one line naming the file and the name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.cli import main
from workbench.problem import load_problem
from workbench.scene.model import RobotFiles

FINGER_M = 0.02  # the scene's finger_joint value; finger_right_joint mimics it: 1.0 x + 0.005
URDF = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base_link"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="link1"><collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.04" length="0.3"/></geometry>
    </collision></link>
  <link name="link2"><collision><origin xyz="0 0 0.15"/><geometry><box size="0.06 0.06 0.3"/></geometry></collision>
    </link>
  <link name="link3"><collision><origin xyz="0 0 0.12"/>
    <geometry><mesh filename="package://arm3_meshes/link3.stl"/></geometry></collision></link>
  <link name="tool"/>
  <link name="finger_left"><collision><geometry><box size="0.01 0.02 0.04"/></geometry></collision></link>
  <link name="finger_right"><collision><geometry><box size="0.01 0.02 0.04"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="link1"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="10" velocity="2"/></joint>
  <joint name="tool_fixed" type="fixed"><parent link="link3"/><child link="tool"/><origin xyz="0 0 0.25"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="tool"/><child link="finger_left"/>
    <origin xyz="0 0 0.02"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>
  <joint name="finger_right_joint" type="prismatic"><parent link="tool"/><child link="finger_right"/>
    <origin xyz="0 0 0.02"/><axis xyz="-1 0 0"/><limit lower="0" upper="0.05" effort="10" velocity="0.1"/>
    <mimic joint="finger_joint" multiplier="1.0" offset="0.005"/></joint>
</robot>
"""
SRDF = """<?xml version="1.0"?>
<robot name="arm3">
  <group name="arm"><chain base_link="base_link" tip_link="tool"/></group>
  <group name="hand"><joint name="finger_joint"/><joint name="finger_right_joint"/></group>
  <group name="both"><group name="arm"/><group name="hand"/></group>
  <disable_collisions link1="base_link" link2="link1" reason="Adjacent"/>
  <disable_collisions link1="link1" link2="link2" reason="Adjacent"/>
  <disable_collisions link1="link2" link2="link3" reason="Adjacent"/>
  <disable_collisions link1="link3" link2="finger_left" reason="Adjacent"/>
  <disable_collisions link1="link3" link2="finger_right" reason="Adjacent"/>
  <disable_collisions link1="finger_left" link2="finger_right" reason="Never"/>
  <disable_collisions link1="base_link" link2="link3" reason="Never"/>
</robot>
"""
LINKS = ["base_link", "link1", "link2", "link3", "tool", "finger_left", "finger_right"]


def _scene_doc(*, state_names=("j1", "j2", "j3", "finger_joint"), acm=True) -> dict:
    doc = {
        "name": "", "robot_model_name": "arm3",
        "robot_state": {"joint_state": {"name": list(state_names),
                                        "position": [0.0, 0.3, 0.6, FINGER_M][:len(state_names)]}},
        "fixed_frame_transforms": [{"child_frame_id": "world", "transform": {"translation": [0, 0, 0],
                                                                               "rotation": [0, 0, 0, 1]}}],
        "world": {"collision_objects": [
            {"id": "wall", "header": {"frame_id": "world"},
             "primitives": [{"type": "box", "dimensions": [0.05, 0.6, 0.3]}],
             "primitive_poses": [{"position": [0.45, 0.0, 0.75], "orientation": [0, 0, 0, 1]}]}]},
    }
    if acm:
        # link1/link3: allowed (not checked); base_link/link3: checked although the SRDF disables it;
        # 'wall' is a world object, not a link of the robot: not a robot pair.
        names = ["base_link", "link1", "link3", "wall"]
        allowed = {("link1", "link3"), ("base_link", "link1")}
        values = [[(a, b) in allowed or (b, a) in allowed for b in names] for a in names]
        doc["allowed_collision_matrix"] = {"entry_names": names, "entry_values": values}
    return doc


def _request_doc(*, group="arm", goal_names=("j1", "j2", "j3")) -> dict:
    return {"group_name": group, "start_state": {"joint_state": {"name": ["j1", "j2", "j3"],
                                                                 "position": [-1.2, 0.3, 0.6]}},
            "goal_constraints": [{"joint_constraints": [{"joint_name": n, "position": v}
                                                        for n, v in zip(goal_names, (1.2, 0.3, 0.6))]}]}


@pytest.fixture
def arm(tmp_path: Path) -> dict[str, Path]:
    import trimesh

    desc = tmp_path / "arm3_description"
    desc.mkdir()
    (desc / "arm3.urdf").write_text(URDF)
    (desc / "arm3.srdf").write_text(SRDF)
    meshes = tmp_path / "shared" / "arm3_meshes"  # found only through --package-dir
    meshes.mkdir(parents=True)
    trimesh.creation.box(extents=(0.05, 0.05, 0.24)).export(meshes / "link3.stl")
    family = tmp_path / "problems" / "wall_arm3"
    family.mkdir(parents=True)
    (family / "scene0001.yaml").write_text(yaml.safe_dump(_scene_doc()))
    (family / "request0001.yaml").write_text(yaml.safe_dump(_request_doc()))
    return {"urdf": desc / "arm3.urdf", "srdf": desc / "arm3.srdf", "packages": tmp_path / "shared",
            "family": family, "scene": family / "scene0001.yaml", "request": family / "request0001.yaml"}


def _files(arm) -> RobotFiles:
    return RobotFiles(urdf=str(arm["urdf"]), srdf=str(arm["srdf"]), package_dirs=(str(arm["packages"]),))


def _options(arm) -> list[str]:
    return ["--urdf", str(arm["urdf"]), "--srdf", str(arm["srdf"]), "--package-dir", str(arm["packages"])]


def test_the_group_is_the_arm_and_the_rest_is_locked(arm) -> None:
    problem = load_problem(f"{arm['family']}#1", robot_files=_files(arm))
    robot = problem.world.robot
    assert robot.joint_names == ("j1", "j2", "j3")
    assert robot.ee_frame == "tool"
    assert robot.locked["finger_joint"] == pytest.approx(FINGER_M)
    assert robot.locked["finger_right_joint"] == pytest.approx(FINGER_M + 0.005)  # the mimic rule
    assert np.allclose(problem.q_start, [-1.2, 0.3, 0.6]) and np.allclose(problem.q_goal, [1.2, 0.3, 0.6])
    assert problem.valid
    origins = dict(problem.scene.robot.origins)
    assert "chain base_link -> tool" in origins["arm"] and str(arm["srdf"]) in origins["arm"]
    assert "1 mimic joints" in origins["locked joints"]


def test_the_collision_matrix_wins_pair_by_pair(arm) -> None:
    robot = load_problem(f"{arm['family']}#1", robot_files=_files(arm)).world.robot
    reasons = {frozenset((d.a.rsplit("_", 1)[0], d.b.rsplit("_", 1)[0])): d.reason
               for d in robot.self_collision.decisions}
    assert reasons[frozenset(("link1", "link3"))] == "matrix-disabled"
    assert reasons[frozenset(("base_link", "link3"))] == "matrix-enabled"  # the SRDF disabled it
    assert not reasons[frozenset(("base_link", "link2"))].startswith("matrix")  # no entry: the rules decide
    pairs = {frozenset((a.rsplit("_", 1)[0], b.rsplit("_", 1)[0])) for a, b in robot.self_pairs}
    assert frozenset(("base_link", "link3")) in pairs and frozenset(("link1", "link3")) not in pairs


def test_check_says_where_the_robot_came_from(arm, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(arm["scene"]), *_options(arm), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["joint_names"] == ["j1", "j2", "j3"]
    assert set(summary["robot_origins"]) == {"arm", "locked joints", "URDF", "SRDF", "collision matrix"}
    assert summary["locked_joints"]["finger_right_joint"] == pytest.approx(FINGER_M + 0.005)
    assert main(["check", str(arm["scene"]), *_options(arm)]) == 0
    text = capsys.readouterr().out
    assert "arm: SRDF group 'arm' (chain base_link -> tool)" in text and "locked at: finger_joint 0.02" in text


@pytest.mark.slow
def test_escape_plans_the_arm_and_the_path_verifies(arm, tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    assert main(["plan", f"{arm['family']}#1", *_options(arm), "--method", "escape", "--out", str(out)]) == 0
    assert main(["verify", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["joint_trajectory"]["joint_names"] == ["j1", "j2", "j3"]


@pytest.mark.slow
def test_bench_runs_the_family_with_the_arm(arm, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    assert main(["bench", str(arm["family"]), *_options(arm), "--methods", "escape", "--out", str(out),
                 "--no-progress"]) == 0
    (row,) = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert row["family"] == "wall_arm3" and row["success"] is True, row["reason"]


def _write(arm, *, scene=None, request=None) -> None:
    if scene is not None:
        arm["scene"].write_text(yaml.safe_dump(scene))
    if request is not None:
        arm["request"].write_text(yaml.safe_dump(request))


@pytest.mark.parametrize("case, needle", [
    ("unknown_arm", "robot_model_name: not a known arm: give its URDF and SRDF"),
    ("no_group", "no group 'gripper' (groups: arm, hand, both)"),
    ("urdf_lacks_joint", "joint_constraints[2].joint_name: not a joint of"),
    ("scene_disagrees", "robot_state.joint_state.position[1]: joint 'elbow' is not a joint of"),
    ("no_srdf", "an SRDF is needed to read the arm's group"),
    ("no_mesh_folder", "cannot load URDF"),
])
def test_bad_robot_input_is_one_line_naming_file_and_name(arm, capsys: pytest.CaptureFixture[str], case: str,
                                                          needle: str) -> None:
    options = _options(arm)
    expect_file = str(arm["scene"])
    if case == "unknown_arm":
        options = []
    elif case == "no_group":
        _write(arm, request=_request_doc(group="gripper"))
        expect_file = str(arm["srdf"])
    elif case == "urdf_lacks_joint":
        _write(arm, request=_request_doc(goal_names=("j1", "j2", "j4")))
        expect_file = str(arm["request"])
    elif case == "scene_disagrees":
        _write(arm, scene=_scene_doc(state_names=("j1", "elbow", "j3", "finger_joint")))
    elif case == "no_srdf":
        options = ["--urdf", str(arm["urdf"])]
        expect_file = str(arm["request"])
    elif case == "no_mesh_folder":
        options = ["--urdf", str(arm["urdf"]), "--srdf", str(arm["srdf"])]
        expect_file = str(arm["urdf"])
    assert main(["check", str(arm["scene"]), *options]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and expect_file in err, err
    assert len(err.splitlines()) == 1, err


def test_the_arm_follows_the_model_order_whatever_the_srdf_order(arm) -> None:
    """A group listing its joints tip first: start and goal still go to the right joints, the tool frame is the
    child link of the deepest joint."""
    arm["srdf"].write_text(SRDF.replace('<group name="arm"><chain base_link="base_link" tip_link="tool"/></group>',
                                        '<group name="arm"><joint name="j3"/><joint name="j2"/><joint name="j1"/>'
                                        '</group>'))
    problem = load_problem(f"{arm['family']}#1", robot_files=_files(arm))
    assert problem.world.robot.joint_names == ("j1", "j2", "j3")
    assert np.allclose(problem.q_start, [-1.2, 0.3, 0.6]) and np.allclose(problem.q_goal, [1.2, 0.3, 0.6])
    assert problem.world.robot.ee_frame == "link3"


def test_robot_files_leave_a_toml_scene_its_own_robot(arm) -> None:
    problem = load_problem(Path(__file__).resolve().parents[1] / "scenes" / "u_trap.toml", robot_files=_files(arm))
    assert problem.world.robot.name == "panda" and problem.valid
