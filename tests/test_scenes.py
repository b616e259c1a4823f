"""Every scene loads; every malformed case gets one clear line naming file, field and value (exit 2)."""

import subprocess
import sys

import pytest

from workbench.cli import main
from workbench.errors import SceneError
from workbench.problem import load_problem, load_scene
from workbench.scene.toml_format import dump_scene_toml, load_scene_toml

from conftest import ROOT, SCENES

GOOD = """
name = "t"
[robot]
name = "panda"
[[obstacles]]
name = "box"
shape = "box"
size = [0.1, 0.1, 0.1]
position = [0.5, 0.0, 0.2]
[[obstacles]]
name = "cone"
shape = "mesh"
mesh = "cone.obj"
position = [0.4, 0.3, 0.2]
[start]
joints = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
[goal]
position = [0.4, -0.2, 0.4]
rpy = [3.14159265, 0.0, 0.0]
"""


@pytest.mark.parametrize("path", sorted(SCENES.glob("*.toml")), ids=lambda p: p.name)
def test_every_scene_loads_with_valid_start_and_goal(path):
    problem = load_problem(path)
    assert problem.start.valid, problem.start.reason()
    assert problem.goal.valid, problem.goal.reason()


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    (tmp_path / "cone.obj").write_bytes((ROOT / "assets" / "cone.obj").read_bytes())
    return p


def test_good_scene_with_mesh_and_ik_goal(tmp_path):
    problem = load_problem(_write(tmp_path, GOOD))
    assert problem.valid and len(problem.scene.obstacles) == 2


def test_scene_round_trips_through_toml(tmp_path):
    scene = load_scene(_write(tmp_path, GOOD))
    again = tmp_path / "again.toml"
    again.write_text(dump_scene_toml(scene, base_dir=tmp_path))
    back = load_scene_toml(again)
    assert back.obstacles == scene.obstacles and back.start == scene.start and back.robot == scene.robot
    assert back.goal.ee_position == scene.goal.ee_position
    assert back.goal.ee_quat_xyzw == pytest.approx(scene.goal.ee_quat_xyzw)


BAD = [
    ("syntax", GOOD.replace('name = "t"', 'name = "t'), "", "TOML syntax error"),
    ("missing start", GOOD.split("[start]")[0] + "[goal]\njoints = [0,0,0,-1,0,1,0]\n", "start", "missing"),
    ("wrong type", GOOD.replace("size = [0.1, 0.1, 0.1]", 'size = "big"'), "obstacles[0].size", "list"),
    ("negative size", GOOD.replace("size = [0.1, 0.1, 0.1]", "size = [0.1, -0.1, 0.1]"), "obstacles[0].size[1]",
     "positive"),
    ("nan", GOOD.replace("position = [0.5, 0.0, 0.2]", "position = [0.5, nan, 0.2]"), "obstacles[0].position[1]",
     "finite"),
    ("d_s >= d_i", GOOD + "[params]\nd_s = 0.2\nd_i = 0.1\n", "params", "d_s"),
    ("missing mesh", GOOD.replace('mesh = "cone.obj"', 'mesh = "nope.obj"'), "obstacles[1].mesh", "does not exist"),
    ("mesh outside", GOOD.replace('mesh = "cone.obj"', 'mesh = "../../../../etc/hostname"'), "obstacles[1].mesh",
     "leaves the scene's folder"),
    ("unknown field", GOOD.replace('name = "box"', 'name = "box"\ncolour = "red"'), "obstacles[0].colour",
     "unknown field"),
    ("unknown shape", GOOD.replace('shape = "box"', 'shape = "torus"'), "obstacles[0].shape", "unknown shape"),
    ("wrong joint count", GOOD.replace("joints = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]", "joints = [0.0]"),
     "start.joints", "expected 7"),
]


@pytest.mark.parametrize("label,text,field,words", BAD, ids=[b[0] for b in BAD])
def test_malformed_scene_names_file_field_and_value(tmp_path, label, text, field, words):
    path = _write(tmp_path, text)
    with pytest.raises(SceneError) as err:
        load_problem(path)
    message = str(err.value)
    assert str(path) in message and field in message and words in message
    assert "\n" not in message


def test_unknown_robot_is_a_clear_error(tmp_path):
    path = _write(tmp_path, GOOD.replace('name = "panda"', 'name = "r2d2"'))
    with pytest.raises(SceneError, match="unknown robot 'r2d2'") as err:
        load_problem(path)
    assert str(path) in str(err.value) and "robot.name" in str(err.value)


@pytest.mark.parametrize("label,text,field,words", BAD[:4], ids=[b[0] for b in BAD[:4]])
def test_malformed_scene_exit_status_2_without_traceback(tmp_path, label, text, field, words):
    path = _write(tmp_path, text)
    out = tmp_path / "out.json"
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "plan", str(path), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_start_outside_limits_is_reported(tmp_path, capsys):
    path = _write(tmp_path, GOOD.replace("joints = [0.0, -0.785", "joints = [9.0, -0.785"))
    assert main(["check", str(path)]) == 1
    assert "outside joint limits" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------------------------------
# The paper's story in the shipped scenes: constraints -> facet -> full, each module of the paper
# adding what the one before could not do. Each (scene, method) is planned once per session through
# ``workbench.planner.run.plan`` (the verifier included); the pair kinds of every snapshot are collected.
# Measured with the planner of commit 85a4687 (graph budget in cells, so outcomes do not depend on the load).
# paper_bar.toml (example 2, the bar/arm pair binding) was re-tuned and measured at commit 31b6892.

_RUNS: dict[tuple[str, str], dict] = {}

# Each story run is planned in a fresh interpreter, as `workbench plan` does: the knife-edge scenes (paper_bar's
# grasp) diverge on the last digits of a step, and in a long pytest session one run of paper_bar.toml took another
# path than the command line's (2301 iterations instead of 493) for a cause not found yet (process state left by
# earlier tests). The story is the command line's.
_STORY_SCRIPT = r"""
import json, sys
from workbench.planner.run import plan
from workbench.problem import load_problem
problem = load_problem(sys.argv[1])
seen, binding, min_d = set(), set(), {}
def collect(snap):
    for kind, d, b in zip(snap.pair_kind, snap.pair_d, snap.pair_binding):
        seen.add(kind)
        if b:
            binding.add(kind)
        min_d[kind] = min(min_d.get(kind, float("inf")), float(d))
result = plan(problem, method=sys.argv[2], callback=collect)
print(json.dumps({"stats": result.stats, "seen": sorted(seen), "binding": sorted(binding), "min_d": min_d,
                  "d_i": problem.params.d_i_m,
                  "verified": result.verification is not None and bool(result.verification.ok)}))
"""


def _story_run(scene: str, method: str) -> dict:
    key = (scene, method)
    if key not in _RUNS:
        proc = subprocess.run([sys.executable, "-c", _STORY_SCRIPT, str(SCENES / scene), method],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        import json

        run = json.loads(proc.stdout.strip().splitlines()[-1])
        run["seen"], run["binding"] = set(run["seen"]), set(run["binding"])  # pair kinds within d_i / binding
        _RUNS[key] = run
    return _RUNS[key]


PAPER_SCENES = ("paper_insertion.toml", "paper_bar.toml", "u_trap.toml")
LADDER_SCENES = PAPER_SCENES  # facet dead-locks where full needs the graph
MIN_SUBGOALS = {"paper_insertion.toml": 2, "paper_bar.toml": 1, "u_trap.toml": 1}  # example 1: "three more times"
FACET_REASONS = {"paper_insertion.toml": ("dead-lock (zigzag)", "dead-lock (stall)"),
                 "paper_bar.toml": ("dead-lock (zigzag)", "dead-lock (stall)"),
                 "u_trap.toml": ("dead-lock (zigzag)", "dead-lock (stall)")}


def _describe(run: dict) -> str:
    s = run["stats"]
    return (f"mode={s['mode']} iterations={s['iterations']} dead-locks={s['deadlocks']} sub-goals={s['subgoals']} "
            f"reason={s['reason']!r} kinds seen={sorted(run['seen'])} binding={sorted(run['binding'])}")


@pytest.mark.slow
@pytest.mark.parametrize("scene", PAPER_SCENES)
def test_constraints_method_dead_locks(scene):
    """Section 2.1 alone: the straight line stalls against the first obstacle in its way, and the plan ends."""
    run = _story_run(scene, "constraints")
    s = run["stats"]
    assert s["mode"] == "failed" and s["reason"].startswith("dead-lock"), _describe(run)
    assert s["deadlocks"] == 1 and s["subgoals"] == 0, _describe(run)
    assert "robot-obstacle" in run["binding"], _describe(run)


@pytest.mark.slow
@pytest.mark.parametrize("scene", sorted(FACET_REASONS))
def test_facet_switch_alone_dead_locks(scene):
    """Section 2.2 without the graph: a zig-zag or a stall (the paper's Fig. 3) ends the plan."""
    run = _story_run(scene, "facet")
    s = run["stats"]
    assert s["mode"] == "failed" and s["deadlocks"] == 1 and s["subgoals"] == 0, _describe(run)
    assert s["reason"] in FACET_REASONS[scene], _describe(run)


@pytest.mark.slow
@pytest.mark.parametrize("scene", PAPER_SCENES)
def test_full_method_reaches_verified(scene):
    """The paper's method reaches the goal, and the dense verifier accepts the trajectory; every dead-lock on
    the way was answered by a sub-goal."""
    run = _story_run(scene, "full")
    s = run["stats"]
    assert s["mode"] == "reached" and s["success"], _describe(run)
    assert run["verified"], _describe(run)
    assert s["deadlocks"] == s["subgoals"], _describe(run)
    assert {"robot-obstacle"} <= run["binding"], _describe(run)
    if scene != "u_trap.toml":
        assert {"robot-obstacle", "payload-obstacle"} <= run["seen"], _describe(run)


@pytest.mark.slow
@pytest.mark.parametrize("scene", sorted(MIN_SUBGOALS))
def test_full_method_needs_local_graph_sub_goals(scene):
    """Example 1: a dead-lock, a local graph, a sub-goal reached, the goal taken up again, and again."""
    run = _story_run(scene, "full")
    s = run["stats"]
    assert s["mode"] == "reached" and s["success"], _describe(run)
    assert s["subgoals"] >= MIN_SUBGOALS[scene], _describe(run)


@pytest.mark.slow
def test_bar_binds_against_the_arm():
    """Example 2: "the bar can at any moment get in collision with the manipulator". During full's run a bar/arm
    pair comes within d_i, its damper row binds the step, and it keeps the security distance."""
    run = _story_run("paper_bar.toml", "full")
    problem = load_problem(SCENES / "paper_bar.toml")
    assert "payload-robot" in run["seen"] and "payload-robot" in run["binding"], _describe(run)
    closest = run["min_d"]["payload-robot"]  # m; 1.17 cm measured (bar / link5), d_s = 1 cm, d_i = 10 cm
    assert problem.params.d_s_m <= closest < run["d_i"], (closest, _describe(run))
