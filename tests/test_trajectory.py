"""Trajectory export and the independent verifier, through the command line too."""

import json
import subprocess
import sys

import numpy as np
import pytest

from workbench.cli import main
from workbench.trajectory.verify import verify_document, verify_file

from conftest import SCENES


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("traj") / "u_trap.json"
    assert main(["plan", str(SCENES / "u_trap.toml"), "--out", str(out)]) == 0
    return out


def test_export_is_a_self_contained_joint_trajectory(exported):
    doc = json.loads(exported.read_text())
    assert doc["format"] == "planning-workbench/trajectory" and doc["version"] == 2
    jt = doc["joint_trajectory"]
    assert jt["joint_names"] == doc["robot"]["joint_names"]
    pts = jt["points"]
    t = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in pts]
    assert all(b > a for a, b in zip(t, t[1:]))
    vmax = np.array(doc["robot"]["velocity_max_rad_s"])
    assert np.all(np.abs(np.array([p["velocities"] for p in pts])) <= vmax * (1 + 1e-9))
    assert doc["obstacles"] and doc["method"] == "full" and "xi_m" in doc["parameters"]
    assert np.allclose(pts[0]["positions"], doc["start"]) and np.allclose(pts[-1]["positions"], doc["goal"])


def test_verify_accepts_the_export_and_rejects_a_collision(exported, tmp_path):
    assert verify_file(exported).ok
    doc = json.loads(exported.read_text())
    # Move an obstacle onto the middle of the path: the verifier must see the collision.
    mid = doc["joint_trajectory"]["points"][len(doc["joint_trajectory"]["points"]) // 2]["positions"]
    import pinocchio as pin
    from workbench.robot import load_robot

    robot = load_robot("panda")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.array(mid))
    doc["obstacles"].append({"name": "intruder", "shape": "sphere", "radius": 0.05,
                             "position": data.oMf[robot.ee_frame_id].translation.tolist(),
                             "quat_xyzw": [0, 0, 0, 1]})
    result = verify_document(doc)
    assert not result.ok and any("intruder" in c for c in result.collisions)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "verify", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 1 and "FAILED" in proc.stdout


def test_verify_rejects_limit_violation(exported):
    doc = json.loads(exported.read_text())
    doc["joint_trajectory"]["points"][3]["positions"][0] = 10.0
    result = verify_document(doc)
    assert not result.ok and any("limits" in v for v in result.violations)


def test_verify_of_a_non_trajectory_is_a_clear_error(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{\"format\": \"other\"}")
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "verify", str(p)], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "format" in proc.stderr


def test_plan_json_has_the_documented_keys(capsys):
    assert main(["plan", str(SCENES / "u_trap.toml"), "--json", "--method", "constraints"]) == 1
    out = json.loads(capsys.readouterr().out)
    for key in ("success", "reason", "iterations", "deadlocks", "subgoals", "plan_time_s",
                "iteration_time_ms_median", "path_length_rad", "min_clearance_m"):
        assert key in out
    assert out["success"] is False and "dead-lock" in out["reason"]
