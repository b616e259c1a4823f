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
    from workbench.model.robot import load_robot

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
    from workbench.model.robot import load_robot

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


# ------------------------------------------------------------------ the verifier's batched arithmetic
def _peak_velocity_reference(c, T):
    """The per-joint loop the verifier used before its batched form: numpy's polyroots of d2q/dt2 per joint."""
    out = np.zeros(c.shape[1])
    for j in range(c.shape[1]):
        d1 = np.array([c[1, j], 2 * c[2, j], 3 * c[3, j], 4 * c[4, j], 5 * c[5, j]])
        d2 = np.array([d1[1], 2 * d1[2], 3 * d1[3], 4 * d1[4]])
        taus = [0.0, T]
        if np.any(d2[1:] != 0):
            roots = np.polynomial.polynomial.polyroots(d2)
            taus += [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-9 and 0.0 < r.real < T]
        out[j] = float(np.max(np.abs(np.polynomial.polynomial.polyval(np.array(taus), d1))))
    return out


def _position_range_reference(c, T):
    lo, hi = np.zeros(c.shape[1]), np.zeros(c.shape[1])
    for j in range(c.shape[1]):
        d1 = np.array([c[1, j], 2 * c[2, j], 3 * c[3, j], 4 * c[4, j], 5 * c[5, j]])
        taus = [0.0, T]
        if np.any(d1[1:] != 0):
            roots = np.polynomial.polynomial.polyroots(d1)
            taus += [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-9 and 0.0 < r.real < T]
        vals = np.polynomial.polynomial.polyval(np.array(taus), c[:, j])
        lo[j], hi[j] = vals.min(), vals.max()
    return lo, hi


def test_batched_peaks_and_ranges_are_the_per_joint_roots():
    """The exact velocity peaks and position ranges of the executed quintics, all intervals in one batch, equal
    numpy's per-joint polyroots, degenerate intervals included (lower degree, constant, a zero quintic)."""
    from workbench.trajectory import quintic

    rng = np.random.default_rng(5)
    K, n = 400, 7
    q0, q1 = rng.normal(size=(K, n)), rng.normal(size=(K, n))
    v0, v1, a0, a1 = (rng.normal(size=(K, n)) for _ in range(4))
    T = rng.uniform(0.01, 2.0, K)
    c = np.stack([quintic.coefficients(q0[k], v0[k], a0[k], q1[k], v1[k], a1[k], T[k]) for k in range(K)], axis=1)
    # all intervals at once: the same numbers to the last bit
    np.testing.assert_array_equal(quintic.coefficients(q0, v0, a0, q1, v1, a1, T[:, None]), c)
    c[5, :40] = 0.0  # a quartic
    c[4:, 40:80] = 0.0  # a cubic
    c[3:, 80:120] = 0.0  # a parabola
    c[2:, 120:160] = 0.0  # a line
    c[1:, 160:200] = 0.0  # a constant
    c[:, 200:210] = 0.0  # nothing moves
    c[[2, 4], 210:250] = 0.0  # gaps among the coefficients
    peaks = quintic.max_abs_velocity_all(c, T)
    lo, hi = quintic.position_range_all(c, T)
    for k in range(K):
        np.testing.assert_allclose(peaks[k], _peak_velocity_reference(c[:, k], T[k]), rtol=1e-12, atol=1e-12)
        rlo, rhi = _position_range_reference(c[:, k], T[k])
        np.testing.assert_allclose(lo[k], rlo, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(hi[k], rhi, rtol=1e-12, atol=1e-12)
    assert np.all(peaks >= np.abs(c[1])) and np.all(lo <= c[0]) and np.all(hi >= c[0])


def test_reach_bounds_are_every_moved_sphere_read_per_geometry(panda):
    """The verifier's per-joint reach, computed from the bounding spheres read once, equals the loop over
    geometries that read coal's AABB at every point."""
    import pinocchio as pin

    from workbench.trajectory.verify import _Reach

    model, gm = panda.model, panda.collision_model
    data, gd = model.createData(), pin.GeometryData(gm)
    reach = _Reach(model, gm)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gd)
        ref = np.zeros(model.nv)
        for k, g in enumerate(gm.geometryObjects):
            j = g.parentJoint
            if j == 0:
                continue
            g.geometry.computeLocalAABB()
            c = gd.oMg[k].act(np.asarray(g.geometry.aabb_center))
            while j > 0:
                i = model.joints[j].idx_v
                ref[i] = max(ref[i], float(np.linalg.norm(c - data.oMi[j].translation)) + g.geometry.aabb_radius)
                j = model.parents[j]
        np.testing.assert_allclose(reach.bounds(data, q), ref, rtol=1e-12, atol=1e-12)
        assert np.all(ref[1:] > 0)


def test_the_verifiers_broad_phase_gives_the_plain_loops_collisions_and_clearance(exported):
    """coal's broad phase over the obstacles (the verifier's ``_Obstacles``) answers as the loop over every
    robot geometry and obstacle, on configurations spread over the joint range, many of them in collision:
    the same verdict, and the same clearance where the robot is clear."""
    import coal
    import pinocchio as pin

    from workbench.trajectory.verify import _build, _Obstacles, _tf

    doc = json.loads(exported.read_text())
    model, gm, _, _, obstacles, _ = _build(doc)
    data, gd = model.createData(), pin.GeometryData(gm)
    near = _Obstacles(gm, obstacles)
    lower = np.array(doc["robot"]["position_lower_rad"])
    upper = np.array(doc["robot"]["position_upper_rad"])
    rng = np.random.default_rng(4)
    hits = clear = 0
    labels = []  # (the clearance's naming call, the obstacle the loop finds nearest)
    for _ in range(300):
        q = rng.uniform(lower, upper)
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gd)
        plain = []
        for g, go in enumerate(gm.geometryObjects):
            for _, geom, placement, _ in obstacles:
                plain.append(coal.distance(go.geometry, _tf(gd.oMg[g]), geom, _tf(placement), coal.DistanceRequest(),
                                           coal.DistanceResult()))
        hit = near.collision(gd) is not None
        assert hit == (min(plain) <= 0.0)
        if not hit:
            d, name = near.clearance(gd, np.inf)
            assert d == pytest.approx(min(plain), abs=1e-6)
            nearest = obstacles[int(np.argmin(plain)) % len(obstacles)][0]
            if plain.count(min(plain)) == 1:
                labels.append((name, nearest))
            clear += 1
        hits += hit
    assert 20 < hits < 280 and clear > 20
    # each name is asked only after every later placement: it names the obstacle nearest at its own sample
    assert len({n for _, n in labels}) > 1
    for name, nearest in labels:
        assert name().endswith(f"/ {nearest}"), (name(), nearest)
