"""Every compiled kernel gives what its reference gives: one case per kernel module, one parametrised test.

The reference is the form that runs without numba (``WORKBENCH_NO_NUMBA``: numpy, or pinocchio, coal and
DAQP where the kernel replaces their calls); each case switches the kernel off in-process (``monkeypatch``)
and compares. ``test_every_kernel_has_a_case`` keeps the registry complete: a new ``_*_kernel.py`` or
``_*_kernels.py`` needs a case.
Behaviour beyond equivalence (edge cases, fallbacks, cache flushing) is tested beside each part.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import workbench.collision.proximity as prox
import workbench.planner.displacement as D
import workbench.planner.facet_switch as fs
import workbench.planner.limits as limits
import workbench.planner.local_step as local_step
import workbench.planner.task as task
from workbench.collision.world import World
from workbench.problem import load_problem
from workbench.scene.model import Obstacle, Pose, Shape

from conftest import ROOT, SCENES, random_boxes

pytestmark = pytest.mark.skipif(bool(os.environ.get("WORKBENCH_NO_NUMBA")),
                                reason="WORKBENCH_NO_NUMBA: only the references run, there is nothing to compare")


@pytest.fixture(scope="module")
def world(panda):
    rng = np.random.default_rng(11)
    return World(panda, random_boxes(rng) + (
        Obstacle("cyl", Shape("cylinder", radius=0.05, length=0.4), Pose((0.4, 0.3, 0.3))),
        Obstacle("ball", Shape("sphere", radius=0.06), Pose((0.3, -0.3, 0.5)))))


def _free_configurations(world, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = rng.uniform(world.robot.q_lower, world.robot.q_upper)
        if world.clearance(q)[0] > 0.002:  # coal's penetration depth is not repeatable to 1e-9: stay outside
            out.append(q)
    return out


# ---------------------------------------------------------------------------------------------- the cases
def _cholesky(world, monkeypatch):
    from workbench import _cholesky_kernel as ck

    rng = np.random.default_rng(1)
    for n in range(1, 8):
        A = rng.normal(size=(n, n))
        M = A @ A.T + 1e-3 * np.eye(n)
        b = rng.normal(size=n)
        L, x = np.zeros((n, n)), np.zeros(n)
        ck.cholesky_into(M, L, n)
        ck.cholesky_solve_into(L, b, x, n)
        np.testing.assert_allclose(np.tril(L) @ np.tril(L).T, M, atol=1e-10)
        np.testing.assert_allclose(x, np.linalg.solve(M, b), rtol=1e-8, atol=1e-10)
        L2, x2 = np.zeros((n, n)), np.zeros(n)
        ck.cholesky_into.py_func(M, L2, n)
        ck.cholesky_solve_into.py_func(L2, b, x2, n)
        assert np.array_equal(L, L2) and np.array_equal(x, x2)  # the interpreter's run of the same source
    return 7


def _kinematics(world, monkeypatch):
    from workbench.model import _kinematics_kernel as kk

    model, data = world.model, world.model.createData()
    rng = np.random.default_rng(2)
    for q in _free_configurations(world, 20, seed=2):
        H = world.chain.placements(q)
        pin.forwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        for j in range(1, model.njoints):
            np.testing.assert_allclose(H[j], data.oMi[j].homogeneous, atol=1e-12)
        np.testing.assert_allclose(world.chain.world_jacobian(H), data.J, atol=1e-12)
        J = rng.normal(size=(3, 7))
        args = (J, rng.normal(scale=0.05, size=3), q, rng.uniform(-1, 1, 7), world.robot.q_lower,
                world.robot.q_upper, 1e-3, 0.3, 0.5)
        np.testing.assert_allclose(kk.dls_step(*args), kk.dls_step.py_func(*args), atol=1e-12)
    return 20


def _broad(world, monkeypatch):
    sweep = limits.SweepLimit(world)
    rng = np.random.default_rng(3)
    for q in _free_configurations(world, 40, seed=3):
        H = world.update_placements(q)
        for d_i in (0.0, 0.05, 0.2):
            assert np.array_equal(prox.broad_phase(world, d_i, H),
                                  np.flatnonzero(prox.lower_bounds_numpy(world, H) < d_i))
        np.testing.assert_allclose(prox.pair_lower_bounds(world, H), prox.lower_bounds_numpy(world, H), atol=1e-12)
        dq = rng.normal(scale=0.05, size=world.model.nv)
        dq[rng.integers(0, world.model.nv)] = 0.0
        assert sweep.sweep_m(dq, H) == pytest.approx(float(np.abs(dq) @ sweep.reach_m(H)), rel=1e-12)
    return 40


def _gjk(world, monkeypatch):
    seen = 0
    for q in _free_configurations(world, 40, seed=4):
        H = world.update_placements(q)
        keep, d, p1, _ = prox.near_witnesses(world, 0.15, H)
        with monkeypatch.context() as m:
            m.setattr(prox, "_gjk_kernel", None)
            keep_ref, d_ref, p1_ref, _ = prox.near_witnesses(world, 0.15, H)
        assert keep == keep_ref
        np.testing.assert_allclose(d, d_ref, atol=1e-8)
        np.testing.assert_allclose(p1, p1_ref, atol=1e-6)
        seen += len(keep)
    return seen


def _proximity(world, monkeypatch):
    seen = 0
    for q in _free_configurations(world, 40, seed=5):
        fast = prox.active_pairs(world, q, 0.15, features=True)
        with monkeypatch.context() as m:
            m.setattr(prox, "_broad_kernel", None)
            m.setattr(prox, "_proximity_kernel", None)  # it embeds the broad phase: off too
            ref = prox.active_pairs(world, q, 0.15, features=True)
        assert np.array_equal(fast.pair, ref.pair) and fast.names == ref.names and fast.features == ref.features
        for name in ("d", "p1", "p2", "n", "J1", "J2", "grad"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), atol=1e-12, err_msg=name)
        seen += len(fast)
    return seen


def _limits(world, monkeypatch):
    lo, hi = np.full(7, -2.0), np.full(7, 2.0)
    rng = np.random.default_rng(6)
    rows = 0
    for d_s in (0.01, rng.uniform(0.0, 0.02, 7)):
        damper = limits.JointLimitDamper(lo, hi, 0.02, 0.1, d_s)
        for _ in range(200):
            q = rng.uniform(-2.1, 2.1, 7)  # inside, near the limits and past them
            step = float(rng.uniform(0.001, 0.2))
            target = q if rows % 7 == 0 else rng.uniform(-2.0, 2.0, 7)  # at the target too (no step)
            G, h = damper.rows(q)
            lb, ub = limits.step_bounds(q, lo, hi, step)
            goal, lb2, ub2 = local_step.goal_and_bounds(q, target, lo, hi, step)
            with monkeypatch.context() as m:
                m.setattr(limits, "_limit_kernel", None)
                G_ref, h_ref = damper.rows(q)
                lb_ref, ub_ref = limits.step_bounds(q, lo, hi, step)
                goal_ref, lb2_ref, ub2_ref = local_step.goal_and_bounds(q, target, lo, hi, step)
            assert np.array_equal(G, G_ref) and np.array_equal(h, h_ref)
            assert np.array_equal(lb, lb_ref) and np.array_equal(ub, ub_ref)
            assert np.array_equal(goal, goal_ref) and np.array_equal(goal, task.goal_step(q, target, step))
            assert np.array_equal(lb2, lb_ref) and np.array_equal(ub2, ub_ref)
            rows += h.shape[0]
    return rows


def _damper(world, monkeypatch):
    import workbench.planner.damper as damper

    seen = 0
    for q in _free_configurations(world, 40, seed=8):
        pairs = prox.active_pairs(world, q, 0.15, features=False)
        d_s = np.minimum(0.01, np.maximum(0.5 * pairs.d, 0.0))  # per pair, some below the default
        source = damper.VelocityDamper(pairs, 0.02, 0.15, d_s)
        G, h = source.rows(q)
        with monkeypatch.context() as m:
            m.setattr(damper, "_damper_kernel", None)
            G_ref, h_ref = source.rows(q)
        assert np.array_equal(G, G_ref) and np.array_equal(h, h_ref)
        seen += len(h)
    return seen


def _projection(world, monkeypatch):
    from workbench.planner.qp import StepQP

    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(400):
        m = int(rng.integers(1, 8))
        G = rng.normal(size=(m, 7))
        x0 = rng.uniform(-0.02, 0.02, 7)  # a feasible point: every problem has a solution
        h = G @ x0 + rng.uniform(0.0, 0.02, m)
        lb, ub = np.full(7, -0.05), np.full(7, 0.05)
        d = rng.normal(scale=0.05, size=7)
        fast = StepQP(G, h, lb, ub, solver="active_set").solve(d)
        ref = StepQP(G, h, lb, ub, solver="daqp").solve(d)
        assert not fast.relaxed and not ref.relaxed
        np.testing.assert_allclose(fast.dq, ref.dq, atol=1e-7)
        solved += fast.solver == "active_set"
    return solved


def _facet(world, monkeypatch):
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(150):
        ps = prox.active_pairs(world, rng.uniform(world.robot.q_lower, world.robot.q_upper), 0.15, features=False)
        rows = np.flatnonzero(ps.obstacle >= 0)
        if not rows.size:
            continue
        dq_goal = rng.normal(scale=0.03, size=7)
        fast = fs.facet_vectors(world, ps, rows)
        steps = fs.facet_switch_steps(fast, ps, rows, 0.03, 1e-4, step_rad=0.05, dq_goal=dq_goal,
                                      null_space_weight=1.0)
        with monkeypatch.context() as m:
            m.setattr(fs, "_kernels", None)
            ref = fs.facet_vectors(world, ps, rows)
            ref_steps = fs.facet_switch_steps(ref, ps, rows, 0.03, 1e-4, step_rad=0.05, dq_goal=dq_goal,
                                              null_space_weight=1.0)
        assert np.array_equal(fast.pair, ref.pair) and np.array_equal(fast.facet, ref.facet)
        assert np.array_equal(fast.chosen, ref.chosen)
        for a, b in ((fast.v, ref.v), (fast.v_robot, ref.v_robot), (fast.score, ref.score)):
            np.testing.assert_allclose(a, b, atol=1e-12)
        for a, b in zip(steps, ref_steps):
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_allclose(a, b, atol=1e-9)
        checked += len(fast)
    return checked


def _displacement(world, monkeypatch):
    from workbench.planner.drivers import make_stepper

    problem = load_problem(SCENES / "u_trap.toml")

    def plan(one_call: bool):
        with monkeypatch.context() as m:
            if not one_call:
                m.setattr(D, "_two", None)
            st = make_stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="full")
            return [st.step() for _ in range(150) if not st.done]

    fast, ref = plan(True), plan(False)
    assert len(fast) == len(ref)
    for a, b in zip(fast, ref):
        assert a.mode == b.mode, a.iteration
        for name in ("q", "pair_binding", "pair_switched", "vec_v", "vec_chosen", "vec_weight"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{name} at {a.iteration}")
    return sum("displacement" in s.timings_ms for s in fast)


def _cells(world, monkeypatch):
    from workbench.planner import snapshot as S
    from workbench.planner.local_graph import LocalGraph
    from workbench.planner.stepper import Stepper

    problem = load_problem(SCENES / "u_trap.toml")
    st = Stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="constraints")
    st.run()
    assert st.snapshot.mode == S.FAILED  # the constraints method stalls in the U: the dead-lock to search from
    params = problem.params.replace(graph_max_level=1, graph_max_cells=0)

    def search(reference: bool):
        graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair)
        if reference:
            graph._kernel_inputs = lambda params: None
        else:
            assert graph._kernel_inputs(params) is not None
            graph.warm_up(params)
        return graph.search(st.q, params)

    fast, ref = search(False), search(True)
    assert fast.reason == ref.reason and (fast.chosen and fast.chosen.offset) == (ref.chosen and ref.chosen.offset)
    cells_ref = {c.offset: c for c in ref.cells}
    for c in fast.cells:
        r = cells_ref[c.offset]
        assert (c.status, c.k) == (r.status, r.k), c.offset
        if c.q is not None:
            np.testing.assert_allclose(c.q, r.q, atol=1e-12)
        assert c.F == pytest.approx(r.F, abs=1e-9)
    return len(fast.cells)


def _local_run(world, monkeypatch):
    from workbench.planner.local_run import Connector
    from workbench.planner.params import PlannerParams

    configurations = _free_configurations(world, 16, 23)
    connector = Connector(world, configurations[0], configurations[1], PlannerParams(), stall_window=5)
    assert connector.compiled
    compared = 0
    for a, b in zip(configurations[::2], configurations[1::2]):
        runs = []
        for compiled in (True, False):
            connector.compiled = compiled
            run = connector.run(a, b, 120)
            while not run.done:
                run.advance(1000) if compiled else run._step_python()
            runs.append(run)
        fast, ref = runs
        assert (fast.status, fast.iterations) == (ref.status, ref.iterations)
        np.testing.assert_array_equal(np.array(fast.path), np.array(ref.path))
        assert fast.min_distance_m == ref.min_distance_m
        compared += fast.iterations
    return compared


CASES = {
    "workbench._cholesky_kernel": _cholesky,
    "workbench.model._kinematics_kernel": _kinematics,
    "workbench.collision._broad_kernel": _broad,
    "workbench.collision._gjk_kernel": _gjk,
    "workbench.collision._proximity_kernel": _proximity,
    "workbench.planner._limit_kernel": _limits,
    "workbench.planner._damper_kernel": _damper,
    "workbench.planner._projection_kernel": _projection,
    "workbench.planner._facet_kernels": _facet,
    "workbench.planner._displacement_kernel": _displacement,
    "workbench.planner._cell_kernel": _cells,
    "workbench.planner._local_run_kernel": _local_run,
}


@pytest.mark.parametrize("kernel", list(CASES), ids=lambda k: k.rpartition(".")[2])
def test_kernel_matches_its_reference(kernel, world, monkeypatch):
    compared = CASES[kernel](world, monkeypatch)
    assert compared > 0, f"{kernel}: the case compared nothing"


def test_every_kernel_has_a_case():
    package = ROOT / "workbench"
    files = [*package.rglob("_*_kernel.py"), *package.rglob("_*_kernels.py")]
    found = {".".join(p.relative_to(ROOT).with_suffix("").parts) for p in files}
    assert found == set(CASES), found ^ set(CASES)
    assert all(Path(ROOT, *k.split(".")).with_suffix(".py").is_file() for k in CASES)
