"""The compiled facet-switch kernels (numba) give what the numpy forms give."""

import numpy as np

import workbench.planner.facet_switch as fs
from workbench.collision.proximity import active_pairs
from workbench.scene.model import Obstacle, Pose, Shape
from workbench.collision.world import World
from conftest import random_boxes


def _obstacle_pairs(world, rng, n: int = 150):
    """(pairs within 15 cm, rows of the obstacle pairs) at ``n`` random configurations that have any."""
    for _ in range(n):
        ps = active_pairs(world, rng.uniform(world.robot.q_lower, world.robot.q_upper), 0.15, features=False)
        rows = np.flatnonzero(ps.obstacle >= 0)
        if rows.size:
            yield ps, rows


def test_the_compiled_kernels_are_in_use():
    """numba is a dependency: the planner must run the compiled kernels, not silently the numpy fallback
    (which WORKBENCH_NO_NUMBA=1 selects on purpose)."""
    import os

    assert os.environ.get("WORKBENCH_NO_NUMBA") or fs._kernels is not None


def test_the_one_call_facet_displacement_matches_the_piecewise_one(panda, monkeypatch):
    """``facet_displacement`` on box obstacles (one compiled call: V_i, eq. 8, alpha, the eq. 7 blend) against
    its piecewise path (``facet_vectors``, ``facet_switch_steps``, ``blend``) in numpy."""
    rng = np.random.default_rng(6)
    world = World(panda, random_boxes(rng))
    checked = switched = 0
    for ps, rows in _obstacle_pairs(world, rng):
        d_s = np.full(len(ps), 0.01)
        dq_goal = rng.normal(scale=0.03, size=7)
        kw = dict(facet_step_m=0.03, damping=1e-4, step_rad=0.05, null_space_weight=float(rng.integers(0, 2)))
        fast = fs.facet_displacement(world, ps, rows, d_s, 0.15, dq_goal, **kw)
        with monkeypatch.context() as m:
            m.setattr(fs, "_kernels", None)
            ref = fs.facet_displacement(world, ps, rows, d_s, 0.15, dq_goal, **kw)
        assert np.array_equal(fast[0].pair, ref[0].pair) and np.array_equal(fast[0].chosen, ref[0].chosen)
        np.testing.assert_allclose(fast[0].v, ref[0].v, atol=1e-12)
        np.testing.assert_array_equal(fast[0].origin, ref[0].origin)  # x2, the witness point on the obstacle
        np.testing.assert_allclose(fast[1], ref[1], atol=1e-9)  # the blended step, rad
        assert np.array_equal(fast[2], ref[2])
        np.testing.assert_allclose(fast[3], ref[3], atol=1e-12)
        checked += 1
        switched += int(fast[2].sum())
    assert checked > 50 and switched > 50


def _one_call_against_piecewise(world, rng, monkeypatch, n: int = 300):
    """At ``n`` random configurations: ``facet_displacement`` (one compiled call when the kernel takes the rows)
    against its piecewise path, asserted equal; yields (pairs, rows, whether the kernel declined the rows; None
    without numba)."""
    declined = []
    real = fs._kernels.facet_step if fs._kernels is not None else None

    def spy(*args):
        out = real(*args)
        declined.append(not out[-1])
        return out

    if real is not None:
        monkeypatch.setattr(fs._kernels, "facet_step", spy)
    for ps, rows in _obstacle_pairs(world, rng, n=n):
        dq_goal = rng.normal(scale=0.03, size=7)
        kw = dict(facet_step_m=0.03, damping=1e-4, step_rad=0.05)
        fast = fs.facet_displacement(world, ps, rows, np.full(len(ps), 0.01), 0.15, dq_goal, **kw)
        with monkeypatch.context() as m:
            m.setattr(fs, "_kernels", None)
            ref = fs.facet_displacement(world, ps, rows, np.full(len(ps), 0.01), 0.15, dq_goal, **kw)
        assert np.array_equal(fast[0].pair, ref[0].pair)
        np.testing.assert_allclose(fast[1], ref[1], atol=1e-9)
        np.testing.assert_allclose(fast[3], ref[3], atol=1e-12)
        yield ps, rows, (declined[-1] if real is not None else None)


def test_a_pair_on_another_shape_takes_the_piecewise_path(panda, monkeypatch):
    """The one-call kernel handles boxes only and checks that itself: with a cylinder among the active
    obstacles it declines, and the result is the piecewise path's (the cylinder's pairs get no V_i)."""
    rng = np.random.default_rng(8)
    cylinder = Obstacle("pillar", Shape("cylinder", radius=0.05, length=0.6), Pose((0.45, 0.0, 0.3)))
    world = World(panda, random_boxes(rng)[:4] + (cylinder,))
    mixed = 0
    for ps, rows, declined in _one_call_against_piecewise(world, rng, monkeypatch):
        boxes = world.obs_is_box[ps.obstacle[rows]]
        if declined is not None:
            assert declined == (not boxes.all())
        mixed += int(not boxes.all())
    assert mixed > 5


def test_facet_displacement_without_active_obstacle_pairs_is_the_goal_step(panda):
    world = World(panda, (Obstacle("b", Shape("box", size=(0.1, 0.1, 0.1)), Pose((0.5, 0.0, 0.4))),))
    ps = active_pairs(world, panda.neutral(), 0.15, features=False)
    dq_goal = np.full(7, 0.01)
    vectors, dq, switched, weight = fs.facet_displacement(world, ps, np.zeros(0, int), np.zeros(len(ps)), 0.15,
                                                          dq_goal, facet_step_m=0.03, damping=1e-4, step_rad=0.05)
    assert len(vectors) == 0 and np.array_equal(dq, dq_goal) and switched.shape == (len(ps),) and not switched.any()


def test_smooth_obstacles_stay_in_the_one_call_path(panda, monkeypatch, tmp_path):
    """A sphere and a point cloud's tiles have no facets: the one-call kernel takes them (their pairs get no
    V_i, their share of eq. 7 is the goal step) and gives the piecewise path's answer."""
    rng = np.random.default_rng(9)
    pts = rng.uniform([0.35, -0.2, 0.2], [0.45, 0.2, 0.6], (3000, 3))
    np.save(tmp_path / "c.npy", pts)
    ball = Obstacle("ball", Shape("sphere", radius=0.06), Pose((0.45, 0.25, 0.4)))
    cloud = Obstacle("cloud", Shape("pointcloud", cloud=str(tmp_path / "c.npy"), resolution=0.02))
    world = World(panda, random_boxes(rng)[:3] + (ball, cloud))
    smooth = 0
    for ps, rows, declined in _one_call_against_piecewise(world, rng, monkeypatch):
        has_smooth = bool((world.obs_facets[ps.obstacle[rows]] == 0).any())
        smooth += int(has_smooth)
        if declined is not None and has_smooth:
            assert not declined
    assert smooth > 5
