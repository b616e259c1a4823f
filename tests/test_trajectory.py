"""Trajectory export and the independent verifier, through the command line too."""

import json
import subprocess
import sys

import numpy as np
import pytest

from workbench.cli import main
from workbench.trajectory.verify import verify_document, verify_file

from conftest import READY, SCENES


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
    assert proc.returncode == 3 and "FAILED" in proc.stdout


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
    assert main(["plan", str(SCENES / "u_trap.toml"), "--json", "--method", "constraints"]) == 3
    out = json.loads(capsys.readouterr().out)
    for key in ("success", "reason", "iterations", "deadlocks", "subgoals", "plan_time_s",
                "iteration_time_ms_median", "path_length_rad", "min_clearance_m"):
        assert key in out
    assert out["success"] is False and "dead-lock" in out["reason"]


def _bulging_document(exported, *, obstacle: bool = True) -> dict:
    """Two points 0.2 rad apart on joint 1 only, at rest, with equal accelerations on joint 2 at both ends:
    the straight segment turns the base, the quintic a controller executes also lifts the shoulder by
    a T^2 / 32 = 0.21 rad (T = 1 s). A sphere sits where the hand is at mid-interval on the quintic."""
    import pinocchio as pin
    from workbench.robot import load_robot

    doc = json.loads(exported.read_text())
    robot = load_robot("panda")
    q0 = np.array(doc["start"])
    q1 = q0.copy()
    q1[0] += 0.2
    acc = np.zeros(7)
    acc[1] = 0.9 * doc["robot"]["acceleration_max_rad_s2"][1]  # rad/s^2, within the limit
    zero = [0.0] * 7
    doc["joint_trajectory"]["points"] = [
        {"positions": q0.tolist(), "velocities": zero, "accelerations": acc.tolist(),
         "time_from_start": {"sec": 0, "nanosec": 0}},
        {"positions": q1.tolist(), "velocities": zero, "accelerations": acc.tolist(),
         "time_from_start": {"sec": 1, "nanosec": 0}}]
    from workbench.trajectory import quintic

    c = quintic.coefficients(q0, zero, acc, q1, zero, acc, 1.0)
    q_mid = quintic.evaluate(c, [0.5])[0]
    assert q_mid[1] - q0[1] == pytest.approx(acc[1] / 32)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q_mid)
    hand = data.oMf[robot.ee_frame_id].translation.copy()
    pin.framesForwardKinematics(robot.model, data, 0.5 * (q0 + q1))
    assert np.linalg.norm(hand - data.oMf[robot.ee_frame_id].translation) > 0.1  # m: the bulge is real
    doc["obstacles"] = [] if not obstacle else [
        {"name": "bulge", "shape": "sphere", "radius": 0.03, "position": hand.tolist(), "quat_xyzw": [0, 0, 0, 1]}]
    return doc


def test_straight_segments_free_but_executed_motion_colliding_is_refused(exported, tmp_path):
    doc = _bulging_document(exported)
    straight = verify_document(doc, curves=("straight",))
    assert straight.ok, straight.summary()  # what the verifier used to check: free
    result = verify_document(doc)
    assert not result.ok
    assert any(c.startswith("executed interval 0->1 at t = ") and "bulge" in c for c in result.collisions)
    assert not any(c.startswith("straight") for c in result.collisions)
    assert result.executed_deviation_rad > 0.2  # rad: the shoulder's excursion, measured
    bad = tmp_path / "bulge.json"
    bad.write_text(json.dumps(doc))
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "verify", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 3 and proc.stdout.startswith(f"{bad}: FAILED: 1 collisions")
    assert "executed quintic" in proc.stdout and "bulge" in proc.stdout
    # Without the sphere the same motion verifies, with its deviation published.
    free = verify_document(_bulging_document(exported, obstacle=False))
    assert free.ok and free.executed_deviation_rad == pytest.approx(0.9 * 7.5 / 32, rel=1e-3)


def test_plan_writes_no_file_when_the_executed_motion_collides(exported, tmp_path, monkeypatch, capsys):
    """The export's gate: finish() verifies what it built; an executed collision is a failure, nothing written."""
    import workbench.planner.run as run

    real = run.build_document

    def build_with_bulge(**kwargs):
        doc = real(**kwargs)
        bulge = _bulging_document(exported)
        doc["joint_trajectory"] = bulge["joint_trajectory"]
        doc["obstacles"] = bulge["obstacles"]
        return doc

    monkeypatch.setattr(run, "build_document", build_with_bulge)
    out = tmp_path / "never.json"
    assert main(["plan", str(SCENES / "u_trap.toml"), "--out", str(out)]) == 3
    text = capsys.readouterr().out
    assert "FAILURE (reached, but the dense verifier rejected the path: FAILED: 1 collisions" in text
    assert "no trajectory written" in text and not out.exists()


def test_a_path_touching_a_joint_limit_is_executed_within_it(panda):
    """Joint 5 runs into its lower limit, stays there for a few waypoints and leaves (as planner paths do): the
    spline (and the quintic) through them dips below the limit unless the export refines there."""
    from workbench.trajectory.quintic import limit_excess_per_interval
    from workbench.trajectory.timing import executable_timing

    lo, hi = panda.q_lower, panda.q_upper
    s = np.linspace(0.0, 1.0, 41)[:, None]
    path = np.array(READY) + s * np.array([0.6, 0.3, 0.0, 0.2, 0.0, 0.0, 0.4])
    path[:, 4] = lo[4] + 0.8 * np.maximum(np.abs(s[:, 0] - 0.5) - 0.05, 0.0)  # on the limit for s in [.45, .55]
    deviation_only, _ = executable_timing(path, panda.v_max, panda.a_max)
    t = deviation_only
    assert limit_excess_per_interval(t.positions, t.velocities, t.accelerations, t.times, lo, hi).max() > 1e-6
    timed, dev = executable_timing(path, panda.v_max, panda.a_max, lower=lo, upper=hi)
    excess = limit_excess_per_interval(timed.positions, timed.velocities, timed.accelerations, timed.times, lo, hi)
    assert excess.max() <= 1e-7 and dev.max() <= 5e-4
