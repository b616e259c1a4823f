"""Proximity layer: Jacobians and distance gradients against finite differences, sign conventions, features."""

import numpy as np
import pinocchio as pin
import pytest

from workbench.geometry.polytope import box_polytope, hull_polytope, prism_polytope
from workbench.collision.proximity import active_pairs, point_jacobians
from workbench.scene.model import Obstacle, Payload, Pose, Shape
from workbench.collision.world import PAYLOAD_OBSTACLE, PAYLOAD_ROBOT, ROBOT_OBSTACLE, SELF, World


def _world(panda, payload=True):
    rng = np.random.default_rng(3)
    obstacles = tuple(
        Obstacle(f"b{i}", Shape("box", size=tuple(rng.uniform(0.05, 0.3, 3))),
                 Pose(tuple(rng.uniform([0.2, -0.5, 0.0], [0.7, 0.5, 0.8])),
                      tuple(pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs())))
        for i in range(6)) + (Obstacle("cyl", Shape("cylinder", radius=0.05, length=0.4), Pose((0.4, 0.3, 0.3))),
                              Obstacle("ball", Shape("sphere", radius=0.08), Pose((0.45, -0.2, 0.5))))
    pl = Payload(Shape("box", size=(0.25, 0.03, 0.03)), Pose((0.0, 0.0, 0.02))) if payload else None
    return World(panda, obstacles, pl)


def test_point_jacobian_matches_finite_differences(panda):
    world = _world(panda)
    rng = np.random.default_rng(0)
    eps = 1e-6
    worst = 0.0
    for _ in range(40):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        pin.computeJointJacobians(world.model, world.data, q)
        j = int(rng.integers(1, world.model.njoints))
        offset = rng.normal(size=3) * 0.1
        p = world.data.oMi[j].act(offset)
        J = point_jacobians(world, np.array([j]), p[None, :])[0]
        fd = np.zeros_like(J)
        for k in range(world.model.nv):
            dq = np.zeros(world.model.nv)
            dq[k] = eps
            d = world.model.createData()
            pin.forwardKinematics(world.model, d, q + dq)
            plus = d.oMi[j].act(offset)
            pin.forwardKinematics(world.model, d, q - dq)
            minus = d.oMi[j].act(offset)
            fd[:, k] = (plus - minus) / (2 * eps)
        worst = max(worst, float(np.abs(J - fd).max()))
    assert worst < 1e-7


def test_distance_gradient_matches_finite_differences(panda):
    """dd/dq = n^T (J2 - J1) for every kind of pair, over many random configurations."""
    world = _world(panda)
    rng = np.random.default_rng(1)
    eps = 1e-5  # GJK converges to ~1e-11 m: a smaller step would measure its noise
    checked = {ROBOT_OBSTACLE: 0, PAYLOAD_OBSTACLE: 0, PAYLOAD_ROBOT: 0, SELF: 0}
    errors = []
    for _ in range(150):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        ps = active_pairs(world, q, 0.3)
        if not len(ps):
            continue
        grad_fd = np.zeros((world.n_pairs, world.model.nv))  # every pair's central difference at once
        for j in range(world.model.nv):
            dq = np.zeros(world.model.nv)
            dq[j] = eps
            plus, minus = world.distances(q + dq), world.distances(q - dq)
            grad_fd[:, j] = (plus[:world.n_pairs] - minus[:world.n_pairs]) / (2 * eps)
        for i in range(len(ps)):
            if ps.d[i] < 0.005:  # near contact the closest features may switch inside the difference
                continue
            errors.append(float(np.abs(ps.grad[i] - grad_fd[int(ps.pair[i])]).max()))
            checked[int(ps.kind[i])] += 1
    assert all(v > 5 for v in checked.values()), checked
    errors = np.array(errors)
    # Central differences of a distance whose witness feature may switch inside +-eps (an edge between two
    # faces) are the only source of error: rare, and bounded.
    assert np.median(errors) < 1e-8, np.median(errors)
    assert np.quantile(errors, 0.99) < 1e-5, np.quantile(errors, 0.99)
    assert errors.max() < 1e-3, errors.max()


def test_sign_convention_separated_and_penetrating(panda):
    world = _world(panda, payload=False)
    rng = np.random.default_rng(2)
    seen_neg = seen_pos = 0
    for _ in range(200):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        ps = active_pairs(world, q, 0.2)
        for i in range(len(ps)):
            assert np.allclose(ps.p2[i] - ps.p1[i], ps.d[i] * ps.n[i], atol=1e-6)
            assert abs(np.linalg.norm(ps.n[i]) - 1) < 1e-9
            seen_neg += ps.d[i] < 0
            seen_pos += ps.d[i] > 0
    assert seen_neg > 0 and seen_pos > 0


def test_normal_points_from_robot_to_obstacle(panda):
    """A box straight above the hand: the normal points up (from robot to obstacle) and moving the hand
    down (the gradient direction) increases the distance."""
    q = panda.neutral()
    w0 = World(panda, ())
    ee = w0.ee_pose(q).translation
    world = World(panda, (Obstacle("lid", Shape("box", size=(0.3, 0.3, 0.02)), Pose((ee[0], ee[1], ee[2] + 0.3))),))
    ps = active_pairs(world, q, 0.5)
    rows = [i for i in range(len(ps)) if ps.obstacle[i] == 0]
    assert rows
    i = min(rows, key=lambda r: ps.d[r])
    assert ps.n[i][2] > 0.9
    step = 1e-3 * ps.grad[i] / np.linalg.norm(ps.grad[i])
    assert world.distances(q + step)[int(ps.pair[i])] > ps.d[i]


@pytest.mark.parametrize("point,kind,faces,adjacent", [
    ((0.5, 0.0, 0.0), "face", (1,), (2, 3, 4, 5)),
    ((0.5, 1.0, 0.0), "edge", (1, 3), (0, 2, 4, 5)),
    ((0.5, 1.0, 1.5), "vertex", (1, 3, 5), (0, 2, 4)),
    ((-0.5, -1.0, -1.5), "vertex", (0, 2, 4), (1, 3, 5)),
])
def test_box_feature_and_adjacent_faces(point, kind, faces, adjacent):
    box = box_polytope((1.0, 2.0, 3.0))  # faces: -x, +x, -y, +y, -z, +z
    f = box.feature_at(np.array(point))
    assert (f.kind, f.faces, f.adjacent) == (kind, faces, adjacent)


def test_hull_and_prism_features():
    cube = hull_polytope(box_polytope((1.0, 1.0, 1.0)).vertices)
    f = cube.feature_at(np.array([0.5, 0.1, -0.2]))
    assert f.kind == "face" and len(f.adjacent) == 4
    prism = prism_polytope(0.1, 0.4)
    top = prism.feature_at(np.array([0.0, 0.0, 0.2]))
    assert top.kind == "face" and len(top.adjacent) == 16
    assert np.allclose(prism.closest_point_on_facet(top.faces[0], np.array([0.0, 0.0, 0.3])), [0, 0, 0.2])


def test_proximity_reports_features_of_the_obstacle_side(panda):
    world = _world(panda)
    rng = np.random.default_rng(5)
    kinds = set()
    for _ in range(100):
        ps = active_pairs(world, rng.uniform(panda.q_lower, panda.q_upper), 0.1)
        for i in range(len(ps)):
            if ps.obstacle[i] >= 0:
                assert ps.features[i] is not None
                kinds.add(ps.features[i].kind)
            else:
                assert ps.features[i] is None
    assert {"face", "smooth"} <= kinds


def test_broad_phase_never_drops_a_pair(panda):
    """Every pair within d_i found by the exhaustive computeDistances is also reported by active_pairs."""
    world = _world(panda)
    rng = np.random.default_rng(7)
    for _ in range(100):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        full = world.distances(q)[: world.n_pairs]
        expected = set(np.flatnonzero(full < 0.1))
        got = set(active_pairs(world, q, 0.1).pair.tolist())
        assert expected == got


def test_witness_points_and_jacobians_match_the_per_pair_bindings(panda):
    """The batched layer (p2 = p1 + d n, Jacobians from the joints' world Jacobians) equals coal's witness points (asked again here:
    the compiled narrow phase does not go through coal) and pinocchio's per-joint Jacobians
    (LOCAL_WORLD_ALIGNED, J_v - [p - o_j]x J_w) for every kind of pair."""
    world = _world(panda)
    rng = np.random.default_rng(11)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    kinds = set()
    for _ in range(60):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        ps = active_pairs(world, q, 0.2)
        world.update_pinocchio(q, jacobians=True)
        gm, gd = world.pinocchio_geometry()  # the whole world in pinocchio: the reference
        pin.updateGeometryPlacements(world.model, world.data, gm, gd)
        for i in range(len(ps)):
            res = pin.computeDistance(gm, gd, int(ps.pair[i]))
            if res.min_distance > 1e-6:  # coal's penetration witnesses move between calls: separated pairs only
                # 10 µm: witness points are ill-conditioned along nearly parallel faces (test_gjk_kernel)
                assert np.allclose(ps.p1[i], res.getNearestPoint1(), atol=1e-5)
                assert np.allclose(ps.p2[i], res.getNearestPoint2(), atol=1e-5)
            for side, J, p in ((0, ps.J1[i], ps.p1[i]), (1, ps.J2[i], ps.p2[i])):
                j = int(world.geom_parent[world.pair_geoms[int(ps.pair[i]), side]])
                if j == 0:
                    assert not J.any()
                    continue
                J6 = pin.getJointJacobian(world.model, world.data, j, lwa)
                ref = J6[:3] - pin.skew(p - world.data.oMi[j].translation) @ J6[3:]
                assert np.allclose(J, ref, atol=1e-12)
            kinds.add(int(ps.kind[i]))
    assert kinds == {ROBOT_OBSTACLE, PAYLOAD_OBSTACLE, PAYLOAD_ROBOT, SELF}


def test_in_collision_agrees_with_compute_collisions(panda):
    """World.in_collision (the broad-phase bounds, then coal on the pairs they leave) against every pair of the
    whole world checked by pinocchio's computeCollisions, also after an obstacle moved in place."""
    world = _world(panda)
    rng = np.random.default_rng(13)
    hits = 0
    for trial in range(400):
        if trial == 200:
            world.set_obstacle_pose("b0", Pose((0.35, 0.0, 0.45)))
        q = rng.uniform(panda.q_lower, panda.q_upper)
        gm, _ = world.pinocchio_geometry()
        ref = bool(pin.computeCollisions(world.model, world.model.createData(), gm, pin.GeometryData(gm), q, True))
        assert world.in_collision(q) == ref, trial
        assert (world.static_collision() or world.coal_in_collision(q)) == ref, trial  # the fallback, alone
        hits += ref
    assert 20 < hits < 380, hits


def test_in_collision_sends_only_the_pairs_gjk_cannot_decide_to_coal(panda, monkeypatch):
    """With an obstacle whose shape the compiled narrow phase leaves to coal (its kind set to OTHER), in_collision
    still gives the answer of pinocchio's loop over the whole world, and coal's test sees only that obstacle's
    pairs (the other candidates are decided by GJK)."""
    from workbench.collision import _shape_kinds
    from workbench.collision.coal_pairs import CoalPairs

    world = _world(panda)
    g = next(info.geom_id for info in world.obstacle_info if info.name == "cyl")
    if world.packed is not None:
        world.narrow.kind[g] = _shape_kinds.OTHER  # a view into the packed buffers: the kernels see it
    world.static_collision()  # (the base's pairs, measured once, before the spy)
    seen = []
    real = CoalPairs.collide
    monkeypatch.setattr(CoalPairs, "collide", lambda self, k, gd: (seen.append(int(k)), real(self, k, gd))[1])
    gm, _ = world.pinocchio_geometry()
    rng = np.random.default_rng(19)
    hits = 0
    for _ in range(300):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        ref = bool(pin.computeCollisions(world.model, world.model.createData(), gm, pin.GeometryData(gm), q, True))
        assert world.in_collision(q) == ref
        hits += ref
    assert 10 < hits < 290 and seen
    if world.packed is not None:
        assert {int(world.pair_geoms[k, 1]) for k in seen} == {g}


def test_pairs_do_not_depend_on_the_state_of_pinocchios_data(panda, monkeypatch):
    """The pairs at q are the same whether pinocchio's data was last updated at q or at another configuration:
    the compiled layer skips pinocchio's geometry placements, and updates them itself before it hands pairs to
    coal (random configurations penetrate: that branch is checked to run)."""
    world = _world(panda)
    rng = np.random.default_rng(17)
    asked = []
    real = world.update_geometry_placements
    monkeypatch.setattr(world, "update_geometry_placements", lambda: (asked.append(1), real())[1])
    compared = 0
    for _ in range(40):
        q, q_other = rng.uniform(panda.q_lower, panda.q_upper, (2, panda.model.nq))
        world.update_pinocchio(q_other, jacobians=True)
        stale = active_pairs(world, q, 0.2)
        world.update_pinocchio(q, jacobians=True)
        fresh = active_pairs(world, q, 0.2)
        assert np.array_equal(stale.pair, fresh.pair)
        sep = fresh.d > 1e-6  # coal's penetration witnesses move between calls: separated pairs exactly
        assert stale.features == fresh.features or not sep.all()
        np.testing.assert_allclose(stale.d, fresh.d, atol=1e-6)  # EPA inside a penetration: not repeatable
        for field in ("d", "p1", "p2", "n", "J1", "J2", "grad", "placements"):
            a, b = getattr(stale, field), getattr(fresh, field)
            np.testing.assert_array_equal(a if field == "placements" else a[sep], b if field == "placements" else b[sep],
                                          err_msg=field)
        compared += len(fresh)
    assert compared > 40
    if prox_compiled():
        assert asked  # coal was asked, after the placements were brought to q


def prox_compiled() -> bool:
    from workbench.collision import proximity

    return proximity._proximity_kernel is not None
