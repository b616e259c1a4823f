"""A point cloud in the world: its voxel model, the compiled narrow phase against coal's octree and against the
cubes one by one, the planner and the verifier on it, and the reach bound that leaves far obstacles out."""

from __future__ import annotations

import json
import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from workbench.collision import proximity as P
from workbench.collision.world import CLEARANCE_FIRST_M, GRID_FROM_OBSTACLES, World
from workbench.errors import SceneError
from workbench.geometry.cloud import voxelize
from workbench.model.reach import REACH_MARGIN_M, robot_reach
from workbench.scene.model import Obstacle, Pose, Shape

U_TRAP_BOXES = [((0.40, 0.03, 0.50), (0.50, 0.0, 0.25)), ((0.03, 0.20, 0.45), (0.30, -0.10, 0.225)),
                ((0.03, 0.20, 0.50), (0.70, -0.10, 0.25))]
START = np.array([-0.1504, 0.2033, -0.4059, -2.0352, 0.1002, 2.2201, 0.176])


def _box_surface_points(n: int, seed: int = 0) -> np.ndarray:
    """``n`` points on the surfaces of u_trap's three boxes, area-weighted."""
    rng = np.random.default_rng(seed)
    faces = []
    for size, centre in U_TRAP_BOXES:
        s, c = np.array(size), np.array(centre)
        for axis in range(3):
            for sign in (-1, 1):
                u, v = [a for a in range(3) if a != axis]
                faces.append((axis, sign, u, v, s, c, s[u] * s[v]))
    areas = np.array([f[-1] for f in faces])
    pick = rng.choice(len(faces), size=n, p=areas / areas.sum())
    pts = np.empty((n, 3))
    for i, k in enumerate(pick):
        axis, sign, u, v, s, c, _ = faces[k]
        p = c.copy()
        p[axis] += sign * s[axis] / 2
        p[u] += (rng.random() - 0.5) * s[u]
        p[v] += (rng.random() - 0.5) * s[v]
        pts[i] = p
    return pts


@pytest.fixture(scope="module")
def cloud_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cloud") / "u_trap.npy"
    np.save(path, _box_surface_points(30_000))
    return path


@pytest.fixture(scope="module")
def cloud_world(panda, cloud_file):
    return World(panda, (Obstacle("cloud", Shape("pointcloud", cloud=str(cloud_file), resolution=0.01)),))


def test_the_voxel_model_holds_every_point_within_its_stated_bound():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.3, 0.3, (5000, 3))
    cloud = voxelize(pts, 0.02)
    lo = cloud.voxels * cloud.resolution
    keys = {tuple(v) for v in cloud.voxels.tolist()}
    # every point lies in an occupied cube, and every cube holds a point
    assert all(tuple(k) in keys for k in np.floor(pts / 0.02).astype(int).tolist())
    assert len(keys) == len(np.unique(np.floor(pts / 0.02).astype(int), axis=0))
    # each cube's farthest corner is within the error bound of its nearest point
    for v in rng.choice(len(lo), 50, replace=False):
        corners = lo[v] + 0.02 * np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        inside = pts[np.all(np.floor(pts / 0.02).astype(int) == cloud.voxels[v], axis=1)]
        far = max(np.linalg.norm(inside - c, axis=1).min() for c in corners)
        assert far <= cloud.error_bound_m + 1e-12
    # the tiles partition the voxels, in the cloud's grid
    got = np.concatenate([np.round((t.centres + t.origin) / 0.02 - 0.5).astype(int) for t in cloud.tiles])
    assert sorted(map(tuple, got.tolist())) == sorted(keys)
    for t in cloud.tiles:
        assert np.allclose(t.origin / 0.02, np.round(t.origin / 0.02))
        assert np.all(np.abs(t.centres) + 0.01 <= t.half + 1e-12)


def test_compiled_cloud_distances_are_coals_octree_and_the_cubes_one_by_one(cloud_world):
    """At random configurations and the start, every pair the proximity layer keeps has coal's octree distance
    (to 1e-9 m where separated), every cloud pair closer than d_i by coal is kept, and a sample of pairs agrees
    with the minimum over the tile's cubes, each by coal."""
    w = cloud_world
    rng = np.random.default_rng(0)
    lo, hi = w.model.lowerPositionLimit, w.model.upperPositionLimit
    qs = [START] + [lo + (hi - lo) * rng.random(len(lo)) for _ in range(60)]
    d_i = 0.1
    compared = 0
    brute_checked = 0
    box = coal.Box(0.01, 0.01, 0.01)
    for q in qs:
        ps = P.active_pairs(w, q, d_i)
        w.update_pinocchio(q)
        gm, gd = w.pinocchio_geometry()  # the whole world in pinocchio: coal through pinocchio's own loop
        pin.updateGeometryPlacements(w.model, w.data, gm, gd)
        kept = dict(zip(ps.pair.tolist(), ps.d.tolist()))
        for k in w.cloud_pairs[w.cloud_pairs < w.n_pairs].tolist():
            coal_d = pin.computeDistance(gm, gd, k).min_distance
            if coal_d > 1e-6 and coal_d < d_i - 1e-6:
                assert k in kept, (k, coal_d)
                assert kept[k] == pytest.approx(coal_d, abs=1e-9)
                compared += 1
                if brute_checked < 12:  # the cubes one by one
                    g1, g2 = (int(x) for x in w.pair_geoms[k])
                    M2 = gm.geometryObjects[g2].placement
                    tf1 = coal.Transform3s(gd.oMg[g1].rotation, gd.oMg[g1].translation)
                    req = coal.DistanceRequest()
                    req.gjk_tolerance = 1e-10
                    cubes = min(coal.distance(gm.geometryObjects[g1].geometry, tf1, box,
                                              coal.Transform3s(M2.rotation, M2.act(c)), req, coal.DistanceResult())
                                for c in w.cloud_tiles[g2].centres)
                    assert kept[k] == pytest.approx(cubes, abs=1e-8)
                    brute_checked += 1
            elif coal_d >= d_i + 1e-6:
                assert k not in kept
    assert compared > 50 and brute_checked == 12


def test_world_distances_of_cloud_pairs_match_coal(cloud_world):
    w = cloud_world
    d = w.distances(START)
    w.update_pinocchio(START)
    gm, gd = w.pinocchio_geometry()
    pin.updateGeometryPlacements(w.model, w.data, gm, gd)
    coal_d = [pin.computeDistance(gm, gd, k).min_distance for k in w.cloud_pairs.tolist()]
    assert np.allclose(d[w.cloud_pairs], coal_d, atol=1e-8)


def test_plan_on_the_cloud_reaches_and_verifies_against_the_same_voxels(tmp_path, cloud_file):
    """u_trap with its boxes as a cloud: escape reaches, its export carries the voxels and the verifier checks
    against them (and says so); moving the cloud into the robot makes the same file fail."""
    from workbench.planner.run import plan
    from workbench.problem import load_problem
    from workbench.trajectory.verify import verify_document

    scene_text = open("scenes/u_trap.toml").read()
    head, rest = scene_text.split("[[obstacles]]", 1)
    rest = rest[rest.index("[start]"):]
    (tmp_path / "cloud.npy").write_bytes(cloud_file.read_bytes())
    (tmp_path / "u.toml").write_text(head + '[[obstacles]]\nname = "cloud"\nshape = "pointcloud"\n'
                                     'file = "cloud.npy"\nresolution = 0.01\n\n' + rest)
    problem = load_problem(tmp_path / "u.toml")
    result = plan(problem, method="escape")
    assert result.success and result.stats["executed_verified"]
    doc = result.document
    (cloud,) = [o for o in doc["obstacles"] if o["shape"] == "pointcloud"]
    model = voxelize(np.load(cloud_file), 0.01)
    assert np.array_equal(np.array(cloud["voxels"]), model.voxels)
    assert cloud["error_bound_m"] == pytest.approx(0.01 * math.sqrt(3))
    v = verify_document(doc)
    assert v.ok and any("voxel model" in m for m in v.models) and "voxel model" in v.summary()
    # the same motion with the cloud moved onto the arm's start collides
    hand = problem.world.ee_position(problem.q_start)
    centre = (np.array(cloud["voxels"]).mean(axis=0) + 0.5) * 0.01
    moved = json.loads(json.dumps(doc))
    (c2,) = [o for o in moved["obstacles"] if o["shape"] == "pointcloud"]
    c2["position"] = list(hand - centre)
    bad = verify_document(moved)
    assert not bad.ok and bad.collisions


def test_reach_ball_holds_the_robot_at_random_configurations(panda):
    w = World(panda)
    centre, radius = robot_reach(w.model, w.robot_geometry_model)
    rng = np.random.default_rng(3)
    lo, hi = w.model.lowerPositionLimit, w.model.upperPositionLimit
    far = 0.0
    for _ in range(200):
        q = lo + (hi - lo) * rng.random(len(lo))
        w.update_pinocchio(q)
        for g, go in enumerate(w.robot_geometry_model.geometryObjects):
            pts = np.asarray(go.geometry.points()) if hasattr(go.geometry, "points") else np.zeros((1, 3))
            M = w.robot_geometry_data.oMg[g]
            world_pts = pts @ np.asarray(M.rotation).T + np.asarray(M.translation)
            far = max(far, float(np.linalg.norm(world_pts - centre, axis=1).max()))
    assert far <= radius
    assert radius < 2.0 * far  # a bound, but not a vacuous one


def test_obstacles_beyond_reach_get_no_pairs_and_come_back_when_moved_near(panda):
    near = Obstacle("near", Shape("box", size=(0.1, 0.1, 0.1)), Pose((0.5, 0.0, 0.3)))
    far = tuple(Obstacle(f"far{i}", Shape("box", size=(0.05, 0.05, 0.05)), Pose((4.0 + 0.1 * i, 0.0, 0.0)))
                for i in range(50))
    w_near = World(panda, (near,))
    w = World(panda, (near,) + far)
    assert w.n_pairs == w_near.n_pairs and w.beyond_reach == list(range(1, 51))
    assert len(w.geometries) == len(w_near.geometries)
    # a far box moved onto the hand: rebuilt with its pairs, and in collision there
    w.update_pinocchio(START)
    elbow = np.asarray(w.robot_geometry_data.oMg[w.robot_geometry_model.getGeometryId("panda_link4_0")].translation)
    w.set_obstacle_pose("far7", Pose(tuple(elbow)))
    assert 8 not in w.beyond_reach and w.n_pairs > w_near.n_pairs
    assert w.in_collision(START)
    # an obstacle just inside the margin keeps its pairs
    centre, radius = w.reach
    edge = Obstacle("edge", Shape("sphere", radius=0.05), Pose(tuple(centre + [radius + REACH_MARGIN_M - 0.01, 0, 0])))
    assert World(panda, (edge,)).beyond_reach == []


def test_d_i_above_the_reach_margin_is_refused():
    from workbench.errors import ParameterError
    from workbench.planner.params import PlannerParams

    with pytest.raises(ParameterError, match="d_i_m: at most"):
        PlannerParams(d_i_m=REACH_MARGIN_M + 0.1)


def test_a_scene_refuses_bad_cloud_fields(tmp_path, cloud_file):
    from workbench.scene.toml_format import load_scene_toml

    (tmp_path / "c.npy").write_bytes(cloud_file.read_bytes())
    base = ('format = 1\n[robot]\nname = "panda"\n[start]\njoints = [0, 0, 0, -1.5, 0, 1.5, 0]\n'
            '[goal]\njoints = [0.1, 0, 0, -1.5, 0, 1.5, 0]\n')
    cases = {
        'shape = "pointcloud"\nfile = "missing.npy"': "obstacles[0].file: file does not exist",
        'shape = "pointcloud"\nfile = "c.npy"\nresolution = 0.0001': "obstacles[0].resolution: must be at least",
        'shape = "pointcloud"\nfile = "c.npy"\nresolution = -1': "obstacles[0].resolution",
        'shape = "pointcloud"\nfile = "c.npy"\nsize = [1, 1, 1]': "obstacles[0].size",
        'shape = "pointcloud"\nfile = "../../etc/passwd"': "path leaves the scene's folder",
    }
    for fields, message in cases.items():
        (tmp_path / "s.toml").write_text(base + "[[obstacles]]\nname = \"c\"\n" + fields + "\n")
        with pytest.raises(SceneError, match=message.replace("[", r"\[").replace("]", r"\]")):
            load_scene_toml(tmp_path / "s.toml")
    (tmp_path / "s.toml").write_text(base + '[payload]\nshape = "pointcloud"\nfile = "c.npy"\n')
    with pytest.raises(SceneError, match="payload.shape: a payload is a solid"):
        load_scene_toml(tmp_path / "s.toml")
    bad = tmp_path / "nan.npy"
    np.save(bad, np.array([[0.0, 0.0, np.nan]]))
    (tmp_path / "s.toml").write_text(base + '[[obstacles]]\nname = "c"\nshape = "pointcloud"\nfile = "nan.npy"\n')
    with pytest.raises(SceneError, match=r"nan.npy: obstacles\[0\].file"):
        load_scene_toml(tmp_path / "s.toml")


def _off_the_base(rng) -> np.ndarray:
    while True:
        p = rng.uniform([-0.7, -0.7, 0.0], [0.7, 0.7, 0.9])
        if np.hypot(p[0], p[1]) > 0.3:
            return p


@pytest.mark.parametrize("n_boxes", [3, 60])
def test_distances_below_a_cap_and_the_security_rule_they_serve(panda, n_boxes, cloud_file):
    """``distances_below(q, cap)`` is ``distances`` on every pair nearer than the cap and no smaller than the
    cap elsewhere (never above the distance); the security rule built on it gives the d_s of every pair that
    every pair's distance gives, for a small d_s and after d_s grows."""
    from workbench.planner.local_step import SecurityRule
    from workbench.planner.params import PlannerParams

    rng = np.random.default_rng(10 + n_boxes)
    boxes = tuple(Obstacle(f"b{i}", Shape("box", size=tuple(rng.uniform(0.02, 0.2, 3))),
                           Pose(tuple(_off_the_base(rng)))) for i in range(n_boxes))
    cloud = Obstacle("cloud", Shape("pointcloud", cloud=str(cloud_file), resolution=0.02))
    w = World(panda, boxes + (Obstacle("ball", Shape("sphere", radius=0.08), Pose((0.4, 0.4, 0.4))), cloud))
    n = w.n_pairs
    lo, hi = w.model.lowerPositionLimit, w.model.upperPositionLimit
    qs = [lo + (hi - lo) * rng.random(len(lo)) for _ in range(30)]
    measured = 0
    for q, cap in zip(qs, np.tile([0.02, 0.1, 0.5], 10)):
        d_all = w.distances(q)[:n]
        below = w.distances_below(q, cap)
        near = d_all < cap
        np.testing.assert_allclose(below[near], d_all[near], rtol=0, atol=1e-12)
        assert np.all(below[~near] >= cap) and np.all(below[d_all > 0] <= d_all[d_all > 0] + 1e-12)
        measured += int(near.sum())
    assert measured > 30
    free = [q for q in qs if not w.in_collision(q)][:2]
    rule = SecurityRule(w, free[0], free[1])
    tight = np.minimum(w.distances(free[0])[:n], w.distances(free[1])[:n])
    for d_s in (0.01, 0.2, 0.05):  # grows, then shrinks: the second measurement serves the third
        params = PlannerParams(d_s_m=d_s, d_i_m=max(0.3, 2 * d_s))
        got = rule(params).pair_m
        np.testing.assert_allclose(got, np.minimum(d_s, np.maximum(0.5 * tight, 0.0)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_boxes", [3, 60])
def test_clearance_by_bounds_is_the_minimum_over_every_pair(panda, n_boxes, cloud_file):
    """``World.clearance`` measures pairs in the order of their bounds and stops early: the same minimum as
    every pair's distance, at random configurations (many in collision), with boxes, a sphere and a cloud;
    ``in_collision`` (its broad phase through the obstacle grid above GRID_FROM_OBSTACLES) gives the answer of
    pinocchio's plain loop over the whole world."""
    rng = np.random.default_rng(n_boxes)
    boxes = tuple(Obstacle(f"b{i}", Shape("box", size=tuple(rng.uniform(0.02, 0.2 if n_boxes < 10 else 0.06, 3))),
                           Pose(tuple(_off_the_base(rng)))) for i in range(n_boxes))
    cloud = Obstacle("cloud", Shape("pointcloud", cloud=str(cloud_file), resolution=0.02))
    w = World(panda, boxes + (Obstacle("ball", Shape("sphere", radius=0.08), Pose((0.4, 0.4, 0.4))), cloud))
    assert (w.broad.grid_dims.sum() > 0) == (len(w.obstacle_info) >= GRID_FROM_OBSTACLES)
    gm, _ = w.pinocchio_geometry()
    beyond_first = 0
    lo, hi = w.model.lowerPositionLimit, w.model.upperPositionLimit
    hits = 0
    for _ in range(60):
        q = lo + (hi - lo) * rng.random(len(lo))
        d_all = w.distances(q)
        got, name = w.clearance(q)
        k = int(np.argmin(d_all))
        assert got == pytest.approx(float(d_all[k]), abs=1e-9)
        assert name == w.pair_label(k) or np.sum(np.abs(d_all - got) < 1e-9) > 1  # (unless a tie)
        beyond_first += got >= CLEARANCE_FIRST_M  # found after the first prefix of bounds
        plain = bool(pin.computeCollisions(w.model, w.model.createData(), gm, pin.GeometryData(gm), q, True))
        assert w.in_collision(q) == plain
        hits += plain
    assert 0 < hits < 60
    assert beyond_first > 0


def test_the_obstacle_grid_gives_the_loops_candidates(panda):
    """With many obstacles the broad phase takes each moving sphere's obstacles from a grid: the same
    candidate pairs, in the same order, as the loop over every pair, at random configurations."""
    from workbench.collision import _broad_kernel as BK

    if BK is None:
        pytest.skip("numba not installed: the grid is the compiled broad phase's")
    rng = np.random.default_rng(5)
    boxes = tuple(Obstacle(f"b{i}", Shape("box", size=tuple(rng.uniform(0.02, 0.1, 3))),
                           Pose(tuple(_off_the_base(rng)), tuple(_random_quat(rng)))) for i in range(300))
    w = World(panda, boxes)
    bp = w.broad
    assert len(w.obstacle_info) >= GRID_FROM_OBSTACLES and bp.grid_dims.prod() > 1
    no_grid = list(bp.kernel_args)
    no_grid[16] = np.zeros(3, np.int64)  # grid_dims: zero cells, the loop
    lo, hi = w.model.lowerPositionLimit, w.model.upperPositionLimit
    found = 0
    for _ in range(100):
        q = lo + (hi - lo) * rng.random(len(lo))
        H = w.update_placements(q)
        for d_i in (0.0, 0.05, 0.3):
            got = BK.candidates(H, *bp.kernel_args, d_i)
            ref = BK.candidates(H, *no_grid, d_i)
            assert np.array_equal(got, ref)
            ref_np = np.flatnonzero(P.lower_bounds_numpy(w, H) < d_i)
            assert np.array_equal(got, ref_np)
            found += len(got)
    assert found > 100


def _random_quat(rng) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)
