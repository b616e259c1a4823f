"""The compiled kernels of the proximity layer, the sweep limit and the IK give what their numpy forms give, and
the IK's clamping and early stop do what they say."""

import os

import numpy as np
import pinocchio as pin
import pytest

import workbench.planner.limits as limits
import workbench.collision.proximity as prox
from workbench.model import _kinematics_kernel as kinematics_kernel
from workbench.model.ik import solve_ik
from workbench.collision.world import World
from conftest import random_boxes


@pytest.fixture(scope="module")
def world(panda):
    return World(panda, random_boxes(np.random.default_rng(11)))


def _free_configurations(world, n, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = rng.uniform(world.robot.q_lower, world.robot.q_upper)
        if world.clearance(q)[0] > 0.002:  # coal's penetration depth is not repeatable to 1e-9: stay outside
            out.append(q)
    return out


def test_the_compiled_kernels_are_in_use(world):
    """numba is a dependency: the planner must run the compiled kernels (the kinematics, the IK, the broad phase,
    the limits, the projection QP), not silently their fallbacks (which WORKBENCH_NO_NUMBA=1 selects)."""
    from workbench.model.ik import frame_ik
    from workbench.planner import qp

    if os.environ.get("WORKBENCH_NO_NUMBA"):
        assert world.chain is None and frame_ik(world.robot) is None  # pinocchio's calls instead
        return
    assert prox._broad_kernel is not None and prox._gjk_kernel is not None and prox._proximity_kernel is not None
    assert limits._kernel is not None and limits._limit_kernel is not None
    assert kinematics_kernel.COMPILED and world.chain is not None and frame_ik(world.robot) is not None
    sol = qp.StepQP(np.eye(7)[:1], np.array([0.01]), np.full(7, -0.05), np.full(7, 0.05),
                    solver="active_set").solve(np.full(7, 0.02))
    assert qp._project and sol.solver == "active_set"


@pytest.mark.parametrize("problem", ["boxes", "tests/data/mbm/box.json#box/1", "scenes/paper_insertion.toml"])
def test_one_call_proximity_is_the_four_kernel_form(world, monkeypatch, problem):
    """``_proximity_kernel.active_rows_packed`` (kinematics, broad phase, GJK and rows in one call, on the world's
    packed arrays) gives the pairs of the four separate kernel calls exactly; where GJK leaves pairs to coal
    (contact, penetration) the merge is the same too. Boxes, and MotionBenchMaker's cylinders and the paper's pillar."""
    from workbench.collision import _proximity_kernel
    from workbench.problem import load_problem

    if os.environ.get("WORKBENCH_NO_NUMBA"):
        assert prox._proximity_kernel is None
        return
    w = world if problem == "boxes" else load_problem(problem).world
    calls, left_to_coal = [], []
    real = _proximity_kernel.active_rows_packed

    def spy(*args):
        out = real(*args)
        calls.append(1)
        left_to_coal.append(out[5].shape[0] > 0)
        return out

    monkeypatch.setattr(_proximity_kernel, "active_rows_packed", spy)
    rng = np.random.default_rng(5)
    compared = 0
    for trial in range(120):
        q = rng.uniform(w.robot.q_lower, w.robot.q_upper)
        fast = prox.active_pairs(w, q, 0.15, features=True)
        with monkeypatch.context() as m:
            m.setattr(prox, "_proximity_kernel", None)
            ref = prox.active_pairs(w, q, 0.15, features=True)
        assert np.array_equal(fast.pair, ref.pair) and fast.names == ref.names, trial
        assert np.array_equal(fast.kind, ref.kind) and np.array_equal(fast.obstacle, ref.obstacle)
        np.testing.assert_array_equal(fast.placements, ref.placements)
        sep = fast.d > 0.002  # coal's penetration witnesses are not repeatable between calls
        np.testing.assert_allclose(fast.d, ref.d, atol=1e-6)
        for field in ("d", "p1", "p2", "n", "J1", "J2", "grad"):
            np.testing.assert_array_equal(getattr(fast, field)[sep], getattr(ref, field)[sep], err_msg=field)
        assert fast.features == ref.features or not sep.all()
        compared += int(sep.sum())
    assert len(calls) == 120 and compared > 100
    assert any(left_to_coal)  # random configurations penetrate: coal's branch ran too


def test_near_pairs_are_the_active_pairs_distances(world):
    for q in _free_configurations(world, 30, seed=2):
        ps = prox.active_pairs(world, q, 0.1, features=False)
        pair, d = prox.near_pairs(world, q, 0.1)
        assert np.array_equal(pair, ps.pair)
        np.testing.assert_allclose(d, ps.d, atol=1e-12)


def test_ik_compiled_attempt_matches_the_pinocchio_loop(panda, monkeypatch):
    """The one-call attempt (``kinematics.FrameIK``) and the per-iteration pinocchio loop of ``solve_ik`` give
    the same solutions and iteration counts, reachable targets and unreachable ones alike."""
    import workbench.model.ik as ik
    from workbench.model.kinematics import FrameIK

    attempt = FrameIK.from_model(panda.model, panda.ee_frame_id)  # compiled, or its source under WORKBENCH_NO_NUMBA
    data = panda.model.createData()
    rng = np.random.default_rng(5)
    for i in range(30):
        q0 = 0.5 * (panda.q_lower + panda.q_upper) + rng.uniform(-0.5, 0.5, panda.model.nv)
        q_t = np.clip(q0 + rng.uniform(-0.15, 0.15, panda.model.nv), panda.q_lower, panda.q_upper)
        pin.framesForwardKinematics(panda.model, data, q_t)
        target = data.oMf[panda.ee_frame_id].translation.copy() + (0.0 if i % 3 else 0.6)  # every third: far
        kw = dict(q_init=q0, restarts=0, max_iterations=30, position_tol_m=1e-4, posture_weight=0.3)
        with monkeypatch.context() as m:
            m.setattr(ik, "frame_ik", lambda robot: attempt)
            a = solve_ik(panda, target, None, **kw)
        with monkeypatch.context() as m:
            m.setattr(ik, "frame_ik", lambda robot: None)
            b = solve_ik(panda, target, None, data=data, **kw)
        assert a.success == b.success and a.iterations == b.iterations
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)
        assert a.position_error_m == pytest.approx(b.position_error_m, abs=1e-12)
        if i % 3:
            assert a.success and a.position_error_m < 1e-4
        assert np.all(a.q >= panda.q_lower) and np.all(a.q <= panda.q_upper)


def test_ik_clamps_a_joint_at_its_limit_instead_of_settling_off_target(panda):
    """A joint at its limit that the step (or the posture pull) pushes outward is frozen and the others take the
    task: the error goes to the tolerance instead of settling millimetres off (what the clip alone did)."""
    data = panda.model.createData()
    q0 = 0.5 * (panda.q_lower + panda.q_upper)
    q0[5] = panda.q_upper[5]  # joint 6 on its upper limit
    pin.framesForwardKinematics(panda.model, data, q0)
    p0 = data.oMf[panda.ee_frame_id].translation.copy()
    pull = q0.copy()
    pull[5] += 0.5  # a posture beyond the limit: the pull pushes the joint outward at every iteration
    reached = 0
    for offset in ([0.06, 0, 0], [0, 0.06, 0], [0, 0, 0.06], [-0.06, 0, 0], [0, -0.06, 0], [0, 0, -0.06]):
        res = solve_ik(panda, p0 + np.array(offset), None, q_init=q0, data=data, restarts=0, max_iterations=25,
                       position_tol_m=1e-3, posture_weight=0.3, q_posture=pull)
        assert np.all(res.q <= panda.q_upper + 1e-12)
        reached += res.success
    assert reached == 6


def test_ik_stops_early_on_a_target_out_of_reach(panda):
    data = panda.model.createData()
    q0 = 0.5 * (panda.q_lower + panda.q_upper)
    res = solve_ik(panda, np.array([3.0, 0.0, 0.5]), None, q_init=q0, data=data, restarts=0, max_iterations=200,
                   position_tol_m=1e-3)
    assert not res.success and res.position_error_m > 1.0
    assert res.iterations < 60  # the error stopped falling: no need to spend the 200 iterations


def test_joint_limit_rows_appear_only_within_d_i_of_a_limit():
    """Exactly at d_i from a limit (0.125 and -1.875 are exact in binary) there is no row, as the kernel's test
    says, and one ulp closer there is (the rows' equivalence with numpy: test_kernel_equivalence.py)."""
    lo, hi = np.full(7, -2.0), np.full(7, 2.0)
    damper = limits.JointLimitDamper(lo, hi, 0.02, 0.125, 0.01)
    for q_edge in (np.full(7, -1.875), np.full(7, 1.875), np.array([-1.875, 0, 0, 0, 0, 0, 1.875])):
        G, h = damper.rows(q_edge)
        assert G.shape == (0, 7) and h.shape == (0,)
        G, h = damper.rows(np.nextafter(q_edge, np.copysign(np.inf, q_edge)))  # one ulp toward the limits
        assert G.shape[0] >= 1


def test_step_bounds_let_a_configuration_outside_its_limits_come_back():
    """Inside the limits, near them and past them: |dq_j| <= step, and 0 stays allowed so a configuration
    outside a limit can come back."""
    lo, hi = np.full(7, -2.0), np.full(7, 2.0)
    rng = np.random.default_rng(10)
    outside = 0
    for _ in range(300):
        q = rng.uniform(-2.1, 2.1, 7)
        step = float(rng.uniform(0.001, 0.2))
        lb, ub = limits.step_bounds(q, lo, hi, step)
        assert np.all(lb <= 0.0) and np.all(ub >= 0.0) and np.all(lb >= -step) and np.all(ub <= step)
        inside = (q >= lo) & (q <= hi)
        assert np.all(q[inside] + ub[inside] <= hi[inside] + 1e-12)
        assert np.all(q[inside] + lb[inside] >= lo[inside] - 1e-12)
        outside += int(np.any(~inside))
    assert outside > 50
