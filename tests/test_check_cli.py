"""`workbench check`: exit status 0 / 1 / 2, the JSON keys, one-line errors without a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import READY, colliding_start_toml

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "mbm"
BOX1 = f"{DATA / 'box.json'}#box/1"
KEYS = {"problem", "robot", "dof", "joint_names", "ee_frame", "obstacles", "payload", "pairs", "beyond_reach", "self_pairs_source",
        "robot_origins", "locked_joints", "start", "goal"}
TARGET_KEYS = {"q", "valid", "reason", "in_limits", "in_collision", "clearance_m", "closest_pair"}

COLLIDING_TOML = colliding_start_toml()


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_check_valid_problem_json(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(["check", BOX1, "--json"], capsys)
    assert rc == 0, err
    s = json.loads(out)
    assert set(s) == KEYS
    assert s["problem"] == BOX1 and s["robot"] == "panda" and s["dof"] == 7
    assert s["joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert s["ee_frame"] == "panda_hand_tcp" and s["payload"] is None
    assert {o["name"] for o in s["obstacles"]} >= {"base", "Can1"} and len(s["obstacles"]) == 7
    can = next(o for o in s["obstacles"] if o["name"] == "Can1")
    assert (can["shape"], can["radius_m"], can["length_m"]) == ("cylinder", 0.03, 0.14)
    assert set(s["pairs"]) == {"robot-obstacle", "payload-obstacle", "payload-robot", "self", "static"}
    assert s["pairs"]["robot-obstacle"] > 0 and s["pairs"]["payload-obstacle"] == 0 and s["pairs"]["self"] > 0
    for label in ("start", "goal"):
        t = s[label]
        assert set(t) == TARGET_KEYS
        assert t["valid"] and t["reason"] == "valid" and t["in_limits"] and not t["in_collision"]
        assert t["clearance_m"] > 0 and " / " in t["closest_pair"] and len(t["q"]) == 7
    assert s["start"]["q"] == READY


def test_check_valid_problem_text(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(["check", str(DATA / "moveit" / "box_request0002.yaml")], capsys)
    assert rc == 0
    assert "robot      panda, 7 dof, ee frame panda_hand_tcp" in out
    assert "obstacles  7" in out and "Can1" in out and "cylinder" in out
    assert "pairs      robot-obstacle" in out and "static" in out
    assert "start      valid" in out and "goal       valid" in out
    assert " mm (" in out  # clearance in mm and the closest pair


def test_check_malformed_scene_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"problems": {"box": [{"index": 1, "start": [0, 0, 0, 0, 0, 0, "x"], "goals": []}]}}')
    rc, out, err = _run(["check", f"{bad}#box/1"], capsys)
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("workbench check: error: ")
    assert f"{bad}: problems.box[0].start[6]: expected a number (got 'x')" in lines[0]


def test_check_start_in_collision_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = tmp_path / "crate.toml"
    scene.write_text(COLLIDING_TOML)
    rc, out, _ = _run(["check", str(scene), "--json"], capsys)
    assert rc == 1
    s = json.loads(out)
    assert not s["start"]["valid"] and s["start"]["in_collision"] and s["start"]["in_limits"]
    assert s["start"]["reason"].startswith("in collision (") and "crate" in s["start"]["reason"]
    assert s["start"]["clearance_m"] < 0 and "crate" in s["start"]["closest_pair"]
    assert s["pairs"]["static"] > 0  # the fixed base link against the crate
    rc, out, _ = _run(["check", str(scene)], capsys)
    assert rc == 1
    assert "start      INVALID: in collision (" in out


def test_check_goal_outside_joint_limits_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    # A real MotionBenchMaker goal: joint 4 above example-robot-data's upper limit (-0.0698 rad).
    rc, out, _ = _run(["check", f"{DATA / 'table_pick.json'}#table_pick/49", "--json"], capsys)
    assert rc == 1
    goal = json.loads(out)["goal"]
    assert not goal["valid"] and not goal["in_limits"] and not goal["in_collision"]
    assert goal["reason"].startswith("outside joint limits: panda_joint4=")


def _subprocess(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "workbench.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.slow
def test_check_subprocess_valid_and_malformed(tmp_path: Path) -> None:
    ok = _subprocess(["check", BOX1, "--json"])
    assert ok.returncode == 0, ok.stderr
    assert set(json.loads(ok.stdout)) == KEYS
    bad = tmp_path / "box_scene0001.yaml"
    bad.write_text("world:\n  collision_objects: [\n")
    res = _subprocess(["check", str(bad)])
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert lines[0].startswith(f"workbench check: error: {bad}: YAML syntax error at line 3")


def test_moveit_field_path_names_the_object(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """0-based path as before, plus the object's id: which of the collision objects is wrong."""
    for name in ("box_scene0001.yaml", "box_request0001.yaml"):
        (tmp_path / name).write_text((DATA / "moveit" / name).read_text())
    scene = tmp_path / "box_scene0001.yaml"
    scene.write_text(scene.read_text().replace("dimensions: [0.7, 0.7, 0.04]", "dimensions: [0.7, -0.7, 0.04]"))
    rc, out, err = _run(["check", str(scene)], capsys)
    assert rc == 2 and out == ""
    line = err.strip()
    assert "world.collision_objects[1].primitives[0].dimensions[1]" in line
    assert line.endswith('; world.collision_objects[1] is "base"') and "\n" not in line


def test_parameter_errors_list_aliases_and_keep_one_naming(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    u_trap = str(ROOT / "scenes" / "u_trap.toml")
    rc, _, err = _run(["plan", u_trap, "--set", "d_s=0.2"], capsys)
    assert rc == 2
    line = _one_line(err)
    assert "d_s" in line and "d_i" in line and "d_s_m" not in line and "d_i_m" not in line
    rc, _, err = _run(["plan", u_trap, "--set", "d_s_m=0.2"], capsys)
    assert rc == 2 and "d_s_m" in err and "d_i_m" in err and "d_s=" not in err
    rc, _, err = _run(["plan", u_trap, "--set", "speed=1"], capsys)
    line = _one_line(err)
    assert rc == 2 and line.startswith("workbench plan: error: --set speed: unknown parameter 'speed' (known: ")
    assert "xi_m (xi)" in line and "d_s_m (d_s)" in line and "step_rad (step)" in line
    # The same rule in a scene file's [params] table.
    scene = tmp_path / "p.toml"
    scene.write_text(colliding_start_toml() + "\n[params]\nd_s = 0.2\n")
    rc, _, err = _run(["check", str(scene)], capsys)
    line = _one_line(err)
    assert rc == 2 and f"{scene}: params.d_s: the security distance must be below d_i (got d_s=0.2, d_i=0.1)" in line


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    return lines[0]
