"""Every advertised robot has a sound self-collision model, and the pair selection behaves as documented.

Bounds on the fraction of uniformly random configurations (within the joint limits) in self-collision: the
reference is the robot's own collision *meshes* over every non-adjacent pair (triangle-level checks, 1,000
samples, measured with the investigation in docs/scene-format.md, "Robots"): panda 13.7 %, ur5 26.1 %,
ur10 15.3 %, xarm7 7.7 %, kinova 7.7 %. Our hulls contain the meshes, so they can only add collisions; the bound
is the mesh fraction plus 8 percentage points of hull excess (the largest measured excess, UR10's forearm end
against wrist 2, is 5.7 points), so a model whose hulls or pairs regress toward the unrefined model's figures
(kinova 100 %, ur10 44 %) fails. Panda, UR5 and xArm7 keep the pairs their SRDF leaves on, fewer than the mesh
reference: their measured fractions sit far below the bound.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from workbench.errors import RobotError
from workbench.model.robot import load_robot
from workbench.model.self_collision import (ALWAYS_FRACTION, DEFAULT_MARGIN_M, SAMPLES, compute_decisions,
                                      select_self_pairs)
from workbench.collision.world import World

from conftest import ROOT

ROBOTS = ("panda", "ur5", "ur10", "xarm7", "kinova")
MESH_FRACTION = {"panda": 0.137, "ur5": 0.261, "ur10": 0.153, "xarm7": 0.077, "kinova": 0.077}
HULL_EXCESS = 0.08  # allowed fraction of configurations in collision between hulls but not between meshes
RANDOM_SAMPLES = 300  # configurations per robot in the fraction test


def _adjacent(robot, a: str, b: str) -> bool:
    cm = robot.collision_model
    ja = cm.geometryObjects[cm.getGeometryId(a)].parentJoint
    jb = cm.geometryObjects[cm.getGeometryId(b)].parentJoint
    return ja == jb or robot.model.parents[ja] == jb or robot.model.parents[jb] == ja


@pytest.mark.parametrize("name", ROBOTS)
def test_no_adjacent_pair_is_checked(name):
    robot = load_robot(name)
    assert robot.self_pairs, f"{name}: no self-collision pair at all"
    adjacent = [(a, b) for a, b in robot.self_pairs if _adjacent(robot, a, b)]
    assert adjacent == [], f"{name}: adjacent pairs checked: {adjacent}"


@pytest.mark.parametrize("name", ROBOTS)
def test_default_posture_is_free(name):
    robot = load_robot(name)
    d_m, pair = World(robot).clearance(robot.neutral())
    assert d_m > DEFAULT_MARGIN_M, f"{name}: home posture at {d_m * 1000:.1f} mm ({pair})"


@pytest.mark.parametrize("name", ROBOTS)
def test_random_self_collision_fraction_is_bounded(name, record_property):
    robot = load_robot(name)
    world = World(robot)
    rng = np.random.default_rng(300)
    hits = sum(world.clearance(rng.uniform(robot.q_lower, robot.q_upper))[0] <= 0.0 for _ in range(RANDOM_SAMPLES))
    fraction = hits / RANDOM_SAMPLES
    bound = MESH_FRACTION[name] + HULL_EXCESS
    record_property("self_collision_fraction", fraction)
    print(f"{name}: {hits}/{RANDOM_SAMPLES} = {fraction:.3f} of random configurations in self-collision "
          f"(bound {bound:.3f})")
    assert 0.0 < fraction <= bound  # 0 would mean no pair can ever collide: as wrong as 100 %


def test_kinova_adjacent_links_from_the_issue_are_off():
    robot = load_robot("kinova")
    link = {g.name: g.name.split(".")[0] for g in robot.collision_model.geometryObjects}  # slab pieces -> mesh
    decisions = robot.self_collision.decisions

    def of(a, b):
        return [d for d in decisions if {link[d.a], link[d.b]} == {a, b}]

    for a, b in (("j2s6s200_link_1_0", "j2s6s200_link_2_0"), ("j2s6s200_link_4_0", "j2s6s200_link_5_0")):
        assert of(a, b) and all(d.reason == "adjacent" and not d.checked for d in of(a, b))
    # A real pair of the folded arm stays checked (the meshes collide there too).
    assert all(d.checked for d in of("j2s6s200_link_3_0", "j2s6s200_link_6_0"))


def test_ur_long_links_are_hulled_in_slabs():
    """One hull of the UR10 upper arm overlapped the base in 14 % of samples where the meshes never touch."""
    robot = load_robot("ur10")
    names = [g.name for g in robot.collision_model.geometryObjects]
    assert {"upper_arm_link_0.0", "upper_arm_link_0.1", "upper_arm_link_0.2"} <= set(names)
    assert "upper_arm_link_0" not in names
    panda = [g.name for g in load_robot("panda").collision_model.geometryObjects]
    assert not any("." in n for n in panda)  # convex Panda links keep one hull each


# ---------------------------------------------------------------------------------------------- rules, cache, SRDF
def _two_boxes():
    """A 2-joint toy: a fixed post, an arm on joint 1 and a hand on joint 2 that can fold onto the post."""
    import coal

    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])), "j1")
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.0])), "j2")
    model.lowerPositionLimit[:] = -3.0
    model.upperPositionLimit[:] = 3.0
    cm = pin.GeometryModel()
    cm.addGeometryObject(pin.GeometryObject("post", 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])),
                                            coal.Box(0.05, 0.05, 0.1)))
    cm.addGeometryObject(pin.GeometryObject("arm", j1, pin.SE3(np.eye(3), np.array([0.15, 0.0, 0.0])),
                                            coal.Box(0.3, 0.04, 0.04)))
    cm.addGeometryObject(pin.GeometryObject("hand", j2, pin.SE3(np.eye(3), np.array([0.15, 0.0, 0.0])),
                                            coal.Box(0.3, 0.04, 0.04)))
    links = {"post": "base", "arm": "arm_link", "hand": "hand_link"}
    return model, cm, links


def _select(tmp_path, srdf=None, urdf_text="<robot/>", cache=True, samples=300, name="toy"):
    model, cm, links = _two_boxes()
    return select_self_pairs(model, cm, robot_name=name, urdf_text=urdf_text, link_of_geom=links,
                             link_names=set(links.values()), q_home=np.zeros(2), q_lower=model.lowerPositionLimit,
                             q_upper=model.upperPositionLimit, srdf_path=srdf,
                             cache=tmp_path / "cache" if cache else False, samples=samples)


def test_rules_on_a_toy_arm():
    model, cm, _ = _two_boxes()
    decisions = {frozenset((d.a, d.b)): d for d in compute_decisions(model, cm, np.zeros(2), model.lowerPositionLimit,
                                                                     model.upperPositionLimit, samples=300)}
    assert decisions[frozenset(("post", "arm"))].reason == "adjacent"  # arm's joint 1 hangs from the world
    assert decisions[frozenset(("arm", "hand"))].reason == "adjacent"
    hand_post = decisions[frozenset(("post", "hand"))]
    assert hand_post.reason == "checked" and 0.0 < hand_post.collision_fraction < ALWAYS_FRACTION


def test_cache_is_written_reused_and_recomputed_when_corrupt(tmp_path):
    first = _select(tmp_path)
    assert first.source.split(",")[1].strip().startswith("computed") and first.cache_file
    doc = json.loads(open(first.cache_file).read())
    assert doc["samples"] == 300 and len(doc["pairs"]) == 3
    again = _select(tmp_path)
    assert "cached" in again.source and again.decisions == first.decisions
    for corrupt in ("{not json", json.dumps({**doc, "pairs": doc["pairs"][:1]}),
                    json.dumps({**doc, "pairs": [{**doc["pairs"][0], "reason": "srdf-enabled"}] + doc["pairs"][1:]})):
        open(first.cache_file, "w").write(corrupt)
        redone = _select(tmp_path)
        assert "computed" in redone.source and redone.decisions == first.decisions
        assert json.loads(open(first.cache_file).read())["pairs"] == doc["pairs"]  # rewritten whole
    other = _select(tmp_path, urdf_text="<robot name='changed'/>")
    assert other.cache_file != first.cache_file and "computed" in other.source


def test_cache_file_name_is_safe_for_any_robot_label(tmp_path):
    model = _select(tmp_path, name="../my arm/v2")
    assert model.cache_file is not None
    written = (tmp_path / "cache" / "self-collision").resolve() / Path(model.cache_file).name
    assert Path(model.cache_file).resolve() == written and written.is_file()


def test_unwritable_cache_still_gives_pairs(tmp_path, capsys):
    (tmp_path / "cache").write_text("a file where the folder should be")
    model = _select(tmp_path)
    assert model.pairs == (("post", "hand"),) and model.cache_file is None
    assert "cannot write the self-collision cache" in capsys.readouterr().err


def test_srdf_wins_pair_by_pair(tmp_path):
    srdf = tmp_path / "toy.srdf"
    srdf.write_text('<robot name="toy"><disable_collisions link1="hand_link" link2="base" reason="User"/>'
                    '<enable_collisions link1="arm_link" link2="hand_link"/></robot>')
    model = _select(tmp_path, srdf=str(srdf), cache=False)
    reasons = {frozenset((d.a, d.b)): d.reason for d in model.decisions}
    assert reasons[frozenset(("post", "hand"))] == "srdf-disabled"
    assert reasons[frozenset(("arm", "hand"))] == "srdf-enabled"
    assert reasons[frozenset(("post", "arm"))] == "adjacent"  # no entry: the rules decide
    assert model.pairs == (("arm", "hand"),)
    assert "turns 1 off and 1 on" in model.source


@pytest.mark.parametrize("text, message", [
    ("<robot><disable_collisions link1='hand_link'/></robot>", "missing attribute link2"),
    ("<robot><disable_collisions link1='hand_link' link2='wing'/></robot>", "link2: no link 'wing'"),
    ("<robot><disable_collisions", "cannot read SRDF"),
])
def test_bad_srdf_is_one_clear_line(tmp_path, text, message):
    srdf = tmp_path / "bad.srdf"
    srdf.write_text(text)
    with pytest.raises(RobotError) as err:
        _select(tmp_path, srdf=str(srdf), cache=False)
    assert message in str(err.value) and str(srdf) in str(err.value) and "\n" not in str(err.value)


def test_own_urdf_and_srdf_example_from_the_readme():
    from workbench.problem import load_problem

    problem = load_problem(ROOT / "assets" / "robots" / "demo_arm" / "scene.toml")
    robot = problem.world.robot
    assert problem.valid and robot.nq == 4 and robot.ee_frame == "tool"
    reasons = {frozenset((d.a, d.b)): d.reason for d in robot.self_collision.decisions}
    assert reasons[frozenset(("hand_0", "upper_arm_0"))] == "srdf-disabled"
    assert "user SRDF" in robot.self_collision.source


def test_documented_constants():
    assert SAMPLES == 10_000 and ALWAYS_FRACTION == 0.95  # docs/scene-format.md states these values
