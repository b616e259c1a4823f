"""The compiled narrow phase (``_gjk_kernel``) gives coal's distances, witness points and normals, and leaves to
coal exactly what it cannot answer: penetration, contact, shapes that are not polytopes."""

import os

import numpy as np
import pinocchio as pin
import pytest

import workbench.proximity as prox
from workbench.problem import load_problem
from workbench.scene.model import Obstacle, Pose, Shape
from workbench.world import World
from conftest import ROOT, random_boxes

pytestmark = pytest.mark.skipif(os.environ.get("WORKBENCH_NO_NUMBA") is not None,
                                reason="WORKBENCH_NO_NUMBA: there is no compiled narrow phase to compare")
D_ALL_M = 0.3  # every candidate closer than this is compared
# Witness points are ill-conditioned where two faces are nearly parallel (a 1e-12 m change of the distance
# slides them along the faces): they are compared to 10 µm, distances to 1 nm.
WITNESS_TOL_M = 1e-5


def _coal(world, cand):
    """Per candidate pair: coal's (distance, robot-side witness, other-side witness, normal)."""
    gm, gd = world.geometry_model, world.geometry_data
    out = {}
    for k in cand:
        r = pin.computeDistance(gm, gd, int(k))
        out[int(k)] = (r.min_distance, np.array(r.getNearestPoint1()), np.array(r.getNearestPoint2()),
                       np.array(r.normal))
    return out


def _compare(world, configurations):
    """Run the kernel and coal over the candidates of each configuration; returns (pairs compared, pairs left)."""
    from workbench import _gjk_kernel as GK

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
            np.testing.assert_allclose(p1[i], rp1, atol=WITNESS_TOL_M, err_msg=str(world.pair_names[k]))
            np.testing.assert_allclose(n[i], rn, atol=1e-6, err_msg=str(world.pair_names[k]))
            np.testing.assert_allclose(p1[i] + d[i] * n[i], rp2, atol=WITNESS_TOL_M)
        for k, (rd, *_rest) in ref.items():  # nothing closer than D_ALL_M is lost
            if rd < D_ALL_M - 1e-9 and k not in set(keep.tolist()):
                assert k in set(left.tolist()), (world.pair_names[k], rd)
        for k in left.tolist():  # what it leaves to coal: contact, penetration, or a shape that is no polytope
            other = GK.OTHER in (world.narrow.kind[world.pair_geoms[k, 0]], world.narrow.kind[world.pair_geoms[k, 1]])
            assert other or ref[k][0] < 1e-6, (world.pair_names[k], ref[k][0])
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
    np.testing.assert_allclose(n, ref[3], atol=1e-6)


def test_spheres_and_cylinders_go_to_coal(panda):
    from workbench import _gjk_kernel as GK

    obstacles = (Obstacle("ball", Shape("sphere", radius=0.08), Pose((0.45, 0.1, 0.5), (0.0, 0.0, 0.0, 1.0))),
                 Obstacle("post", Shape("cylinder", radius=0.05, length=0.6), Pose((0.4, -0.3, 0.3), (0.0, 0.0, 0.0, 1.0))),
                 Obstacle("crate", Shape("box", size=(0.2, 0.2, 0.2)), Pose((0.5, 0.3, 0.2), (0.0, 0.0, 0.0, 1.0))))
    w = World(panda, obstacles)
    kinds = {w.pair_names[k][1] for k in range(w.n_pairs)
             if w.narrow.kind[w.pair_geoms[k, 1]] == GK.OTHER}
    assert kinds == {"ball", "post"}
    for q in _configurations(w, 60, 5):
        if w.clearance(q)[0] < 0.002:  # coal's penetration depth is not repeatable to 1e-9 between calls
            continue
        H = w.update_placements(q, jacobians=True)
        keep, d, p1, n = prox.near_witnesses(w, D_ALL_M, H)
        ref = prox._coal_witnesses(w, prox.broad_phase(w, D_ALL_M, H).tolist(), D_ALL_M)
        assert keep == ref[0]
        np.testing.assert_allclose(d, ref[1], atol=1e-9)
        if len(keep):
            np.testing.assert_allclose(p1, ref[2], atol=WITNESS_TOL_M)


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
