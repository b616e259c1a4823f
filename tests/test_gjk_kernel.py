"""The compiled narrow phase (``_gjk_kernel``) gives coal's distances, witness points and normals, and leaves to
coal exactly what it cannot answer: penetration, contact, shapes that are not polytopes."""

import os

import coal
import numpy as np
import pinocchio as pin
import pytest

import workbench.collision.proximity as prox
from workbench.problem import load_problem
from workbench.scene.model import Obstacle, Pose, Shape
from workbench.collision.world import World
from conftest import ROOT, random_boxes

pytestmark = pytest.mark.skipif(os.environ.get("WORKBENCH_NO_NUMBA") is not None,
                                reason="WORKBENCH_NO_NUMBA: there is no compiled narrow phase to compare")
D_ALL_M = 0.3  # every candidate closer than this is compared
# Witness points are ill-conditioned where two faces are nearly parallel (a 1e-12 m change of the distance
# slides them along the faces): they are compared to 10 µm, distances to 1 nm.
WITNESS_TOL_M = 1e-5
# Where a side is curved, GJK (coal's and the kernel's) stops at a distance tolerance (1e-10 m), which leaves the
# direction of the closest points uncertain by about sqrt(2 tol / radius): 1e-4 and less seen on radii of 2-10 cm.
CURVED_TOL = 5e-4  # m for witness points, unit for normals


def _coal(world, cand):
    """Per candidate pair: coal's (distance, robot-side witness, other-side witness, normal)."""
    gm, gd = world.pinocchio_geometry()  # the whole world in pinocchio, at the world's joint placements
    pin.updateGeometryPlacements(world.model, world.data, gm, gd)
    out = {}
    for k in cand:
        r = pin.computeDistance(gm, gd, int(k))
        out[int(k)] = (r.min_distance, np.array(r.getNearestPoint1()), np.array(r.getNearestPoint2()),
                       np.array(r.normal))
    return out


def _compare(world, configurations):
    """Run the kernel and coal over the candidates of each configuration; returns (pairs compared, pairs left)."""
    from workbench.collision import _gjk_kernel as GK

    compared = left_total = 0
    for q in configurations:
        H = world.update_placements(q)
        cand = prox.broad_phase(world, D_ALL_M, H)
        keep, d, p1, n, left = GK.candidates_distances(H, cand, *world.narrow.kernel_args, D_ALL_M)
        ref = _coal(world, cand)
        assert set(keep.tolist()).isdisjoint(left.tolist())
        for i, k in enumerate(keep.tolist()):
            rd, rp1, rp2, rn = ref[k]
            assert abs(d[i] - rd) < 1e-9, (world.pair_names[k], d[i], rd)
            # on a curved side (a cylinder, a sphere) GJK converges to its tolerance, not exactly: directions
            # agree to what that tolerance leaves of a curved surface's normal
            curved = {int(world.narrow.kind[g]) for g in world.pair_geoms[k]} & {GK.CYLINDER, GK.SPHERE}
            tol_p, tol_n = (CURVED_TOL, CURVED_TOL) if curved else (WITNESS_TOL_M, 1e-6)
            np.testing.assert_allclose(p1[i], rp1, atol=tol_p, err_msg=str(world.pair_names[k]))
            np.testing.assert_allclose(n[i], rn, atol=tol_n, err_msg=str(world.pair_names[k]))
            np.testing.assert_allclose(p1[i] + d[i] * n[i], rp2, atol=tol_p)
        for k, (rd, *_rest) in ref.items():  # nothing closer than D_ALL_M is lost
            if rd < D_ALL_M - 1e-9 and k not in set(keep.tolist()):
                assert k in set(left.tolist()), (world.pair_names[k], rd)
        for k in left.tolist():  # what it leaves to coal: contact, penetration, a shape it does not know, or
            # (rarely, on a curved side) no convergence in MAX_ITERATIONS
            kinds = {int(world.narrow.kind[g]) for g in world.pair_geoms[k]}
            assert kinds & {GK.OTHER, GK.CYLINDER, GK.SPHERE} or ref[k][0] < 1e-6, (world.pair_names[k], ref[k][0])
        compared += len(keep)
        left_total += len(left)
    return compared, left_total


def _configurations(world, n, seed, spread_rad=0.4, q_a=None, q_b=None):
    rng = np.random.default_rng(seed)
    lo, hi = world.robot.q_lower, world.robot.q_upper
    if q_a is None:
        return [rng.uniform(lo, hi) for _ in range(n)]
    return [np.clip(q_a + (q_b - q_a) * rng.uniform() + rng.normal(0.0, spread_rad, lo.shape), lo, hi)
            for _ in range(n)]


@pytest.mark.parametrize("scene", ["paper_insertion", "paper_bar", "u_trap"])
def test_the_kernel_gives_coals_distances_on_the_scenes(scene):
    problem = load_problem(ROOT / "scenes" / f"{scene}.toml")
    w = problem.world
    compared, left = _compare(w, _configurations(w, 120, 0, q_a=problem.start.q, q_b=problem.goal.q))
    assert compared > 1000 and left < 0.1 * compared


def test_the_kernel_gives_coals_distances_among_random_boxes(panda):
    for seed in range(3):
        w = World(panda, random_boxes(np.random.default_rng(100 + seed), n=8))
        compared, _ = _compare(w, _configurations(w, 80, seed))
        assert compared > 300  # robot/obstacle and robot/robot (self) pairs alike


def test_penetration_is_left_to_coal_and_merged_in_pair_order(panda):
    """A box through the arm: the kernel leaves the penetrating pairs to coal, whose signed (negative) distance
    near_witnesses returns, in the same order as coal alone gives."""
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    w = World(panda, ())
    w.update_placements(q)
    pin.updateFramePlacements(w.model, w.data)
    elbow = np.array(w.data.oMi[4].translation)
    box = Obstacle("through", Shape("box", size=(0.1, 0.1, 0.1)), Pose(tuple(elbow), (0.0, 0.0, 0.0, 1.0)))
    far = Obstacle("far", Shape("box", size=(0.2, 0.2, 0.2)), Pose((0.6, 0.4, 0.3), (0.0, 0.0, 0.0, 1.0)))
    w = World(panda, (box, far))
    H = w.update_placements(q, jacobians=True)
    keep, d, p1, n = prox.near_witnesses(w, 0.5, H)
    ref = prox._coal_witnesses(w, prox.broad_phase(w, 0.5, H).tolist(), 0.5)
    assert keep == ref[0] and min(d) < 0.0
    np.testing.assert_allclose(d, ref[1], atol=1e-6)  # coal's penetration depth moves by ~1e-7 between calls
    np.testing.assert_allclose(p1, ref[2], atol=1e-3)
    np.testing.assert_allclose(n, ref[3], atol=1e-6)


def test_spheres_and_cylinders_agree_with_coal(panda):
    """Curved obstacles (every MotionBenchMaker problem has cylinders): GJK converges on them to its tolerance,
    not in finitely many steps, so the witness points and normals agree with coal's to what that tolerance
    leaves of a curved surface's direction (``CURVED_TOL``), the distances still to 1 nm; a pair that has not converged
    in ``MAX_ITERATIONS`` goes to coal (rare)."""
    from workbench.collision import _gjk_kernel as GK

    rng = np.random.default_rng(3)
    obstacles = []
    for i in range(8):
        pose = Pose((rng.uniform(0.2, 0.7), rng.uniform(-0.5, 0.5), rng.uniform(0.0, 0.8)),
                    tuple(pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs()))
        shape = (Shape("cylinder", radius=rng.uniform(0.02, 0.1), length=rng.uniform(0.1, 0.6)) if i % 2
                 else Shape("sphere", radius=rng.uniform(0.02, 0.1)))
        obstacles.append(Obstacle(f"o{i}", shape, pose))
    w = World(panda, tuple(obstacles))
    kinds = {int(w.narrow.kind[info.geom_id]) for info in w.obstacle_info}
    assert kinds == {GK.CYLINDER, GK.SPHERE}
    compared = unconverged = 0
    for q in _configurations(w, 150, 5):
        H = w.update_placements(q)
        cand = prox.broad_phase(w, D_ALL_M, H)
        keep, d, p1, n, left = GK.candidates_distances(H, cand, *w.narrow.kernel_args, D_ALL_M)
        ref = _coal(w, cand)
        for i, k in enumerate(keep.tolist()):
            rd, rp1, rp2, rn = ref[k]
            assert abs(d[i] - rd) < 1e-9, (w.pair_names[k], d[i], rd)
            np.testing.assert_allclose(p1[i], rp1, atol=CURVED_TOL, err_msg=str(w.pair_names[k]))
            np.testing.assert_allclose(n[i], rn, atol=CURVED_TOL, err_msg=str(w.pair_names[k]))
        for k in left.tolist():
            unconverged += ref[k][0] > 1e-6
        for k, (rd, *_rest) in ref.items():  # nothing closer than D_ALL_M is lost
            assert rd >= D_ALL_M - 1e-9 or k in set(keep.tolist()) | set(left.tolist())
        compared += len(keep)
    assert compared > 3000 and unconverged < 0.005 * compared


def test_a_moved_obstacle_moves_in_the_narrow_phase(panda):
    w = World(panda, random_boxes(np.random.default_rng(7), n=3))
    w.set_obstacle_pose("b0", Pose((0.35, 0.0, 0.45), (0.0, 0.0, 0.0, 1.0)))
    compared, _ = _compare(w, _configurations(w, 40, 9))
    assert compared > 50


def test_the_kernel_answers_from_the_configuration_alone(panda):
    """No state carried between calls: the same configuration gives bit-identical results whatever came before
    (a plan must not depend on earlier plans in the process)."""
    w = World(panda, random_boxes(np.random.default_rng(3), n=6))
    qs = [q for q in _configurations(w, 40, 4) if w.clearance(q)[0] > 0.002]  # the kernel's pairs only
    first = [prox.near_witnesses(w, D_ALL_M, w.update_placements(q)) for q in qs]
    again = [prox.near_witnesses(w, D_ALL_M, w.update_placements(q)) for q in reversed(qs)][::-1]
    assert sum(len(a[0]) for a in first) > 20
    for a, b in zip(first, again):
        assert a[0] == b[0]
        for x, y in zip(a[1:], b[1:]):
            assert np.array_equal(x, y)


class _Shapes:
    """Shapes laid out for ``candidates_distances`` directly, each placed in the world (joint 0), and coal's
    distance between two of them: the kernel without a robot model around it."""

    def __init__(self, geoms):
        from workbench.collision import _gjk_kernel as GK

        kinds, halves, offs, cnts, verts, nbl, self.coal = [], [], [], [], [], [], []
        n = 0
        for kind, g in geoms:
            if kind == "box":  # g: half extents
                kinds.append(GK.BOX), halves.append(np.asarray(g, float)), offs.append(0), cnts.append(0)
                self.coal.append(coal.Box(*(2.0 * np.asarray(g, float))))
            else:  # g: a coal.Convex
                pts = np.asarray(g.points())
                kinds.append(GK.POINTS), halves.append(np.zeros(3)), offs.append(n), cnts.append(len(pts))
                verts.append(pts)
                nbl += [[n + int(j) for j in g.neighbors(i)] for i in range(len(pts))]
                n += len(pts)
                self.coal.append(g)
        self.args = (np.array(kinds, np.int64), np.array(halves).reshape(-1, 3), np.concatenate(verts),
                     np.cumsum([0] + [len(x) for x in nbl]).astype(np.int64),
                     np.array([j for x in nbl for j in x], np.int64), np.array(offs, np.int64), np.array(cnts, np.int64),
                     np.zeros((len(kinds), 26)), np.zeros((0, 6)), np.zeros((0, 4)), np.zeros(1, np.int64))  # no cloud

    def kernel(self, M, a, b):
        from workbench.collision import _gjk_kernel as GK

        one = np.zeros(1, np.int64)
        return GK.candidates_distances(np.eye(4)[None].copy(), one, one + a, one + b, np.zeros(len(M), np.int64),
                                       np.ascontiguousarray(M), *self.args, np.inf)

    def coal_distance(self, M, a, b):
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        req.gjk_tolerance, req.gjk_max_iterations = 1e-10, 1000
        coal.distance(self.coal[a], coal.Transform3s(M[a][:3, :3], M[a][:3, 3]),
                      self.coal[b], coal.Transform3s(M[b][:3, :3], M[b][:3, 3]), req, res)
        return res.min_distance, np.array(res.normal)


def test_near_contact_is_never_reported_as_a_separation(panda):
    """Two of the Panda's hulls (or a hull and a box) slid together along their normal until they are within
    1 nm to 0.1 mm of touching, either side: where the kernel answers, coal's distance is not negative and
    equal to 1 nm; a pair coal finds penetrating is always left to coal. (A stop test with an absolute tolerance in
    m^2 once certified penetrations of up to 0.4 µm as separations, about 1 in 1,400 such pairs.)"""
    hulls = [g.geometry for g in panda.collision_model.geometryObjects if type(g.geometry).__name__ == "Convex"]
    shapes = _Shapes([("hull", h) for h in hulls[:6]] + [("box", (0.1, 0.05, 0.2)), ("box", (0.2, 0.2, 0.0005))])
    rng = np.random.default_rng(41)
    answered = penetrating = 0
    for _ in range(3000):
        a, b = int(rng.integers(0, 6)), int(rng.integers(0, 8))
        if a == b:
            continue
        M = np.array([np.eye(4)] * 8)
        for g, scale in ((a, 0.1), (b, 0.5)):
            M[g][:3, :3] = pin.exp3(rng.normal(size=3))
            M[g][:3, 3] = rng.normal(size=3) * scale
        d0, n0 = shapes.coal_distance(M, a, b)
        if d0 <= 0.0:
            continue
        M[b][:3, 3] -= n0 * (d0 + rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-9, -4))
        coal_d = shapes.coal_distance(M, a, b)[0]
        keep, d, _, _, left = shapes.kernel(M, a, b)
        if keep.size:
            answered += 1
            # coal answers 0.0 for a pair within its tolerance of touching: the kernel's certified nanometres
            assert coal_d >= 0.0 and abs(d[0] - coal_d) < (1e-8 if coal_d == 0.0 else 1e-9), (a, b, d[0], coal_d)
        else:
            assert left.size == 1
            penetrating += coal_d < 0.0
    assert answered > 500 and penetrating > 500

    # the case the review found: hull 4 against hull 1, coal -3.95e-7 m, once answered +4.9e-8 m
    M = np.array([np.eye(4)] * 8)
    M[4] = [[0.9671966841653378, 0.14726048601975847, -0.20699015289815237, 0.017000001388096046],
            [-0.24225309624140925, 0.7799042677868212, -0.5771159072919, -0.04728724061145488],
            [0.07644613463757664, 0.6083285973428562, 0.7899951304621103, -0.09212857596626614], [0, 0, 0, 1]]
    M[1] = [[0.37900901581238083, 0.47437318055157107, -0.7945578968875189, 0.0028459451693145094],
            [-0.029480227138194454, 0.8643703252554038, 0.5019908933693398, 0.17159712945663547],
            [0.9249232844624526, -0.16683532716800117, 0.34158877538340615, -0.14377864216179215], [0, 0, 0, 1]]
    assert shapes.coal_distance(M, 4, 1)[0] < 0.0 and shapes.kernel(M, 4, 1)[0].size == 0


def test_small_hulls_are_scanned_and_agree_with_coal(panda, tmp_path):
    """Mesh obstacles of a few vertices (the kernel scans them whole instead of climbing) among the arm."""
    import trimesh

    from workbench.collision import _gjk_kernel as GK

    rng = np.random.default_rng(31)
    obstacles = []
    for i in range(4):
        path = tmp_path / f"rock{i}.stl"
        trimesh.Trimesh(vertices=rng.normal(0.0, 0.08, (int(rng.integers(5, 14)), 3))).convex_hull.export(path)
        obstacles.append(Obstacle(f"rock{i}", Shape("mesh", mesh=str(path)),
                                  Pose(tuple(rng.uniform([0.25, -0.4, 0.1], [0.6, 0.4, 0.7])), (0.0, 0.0, 0.0, 1.0))))
    w = World(panda, tuple(obstacles))
    for o in w.obstacle_info:
        assert w.narrow.kind[o.geom_id] == GK.POINTS and 0 < w.narrow.vert_cnt[o.geom_id] <= GK.SCAN_VERTICES
    compared, _ = _compare(w, _configurations(w, 120, 32))
    assert compared > 200
