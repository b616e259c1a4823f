"""The step QP called directly (piqp DenseSolver reused, daqp, the compiled projection): same answers as qpsolvers, status checked."""

import os

import numpy as np
import pytest
import qpsolvers

from workbench.planner.qp import SOLVERS, solve_step


def _random_qp(rng, m):
    G = rng.normal(size=(m, 7))
    h = rng.uniform(0.0, 0.05, m)  # dq = 0 is feasible
    return rng.normal(scale=0.05, size=7), G, h, np.full(7, -0.05), np.full(7, 0.05)


@pytest.mark.parametrize("solver", SOLVERS)
def test_direct_solvers_match_qpsolvers(solver):
    rng = np.random.default_rng(0)
    for trial in range(60):
        dq_des, G, h, lb, ub = _random_qp(rng, int(rng.integers(1, 25)))
        sol = solve_step(dq_des, G, h, lb, ub, solver=solver)
        ref = qpsolvers.solve_qp(np.eye(7), -np.clip(dq_des, lb, ub), G, h, lb=lb, ub=ub, solver="daqp")
        assert not sol.relaxed
        assert np.allclose(sol.dq, ref, atol=1e-4 if solver == "piqp" else 1e-9), trial
        assert np.all(G @ sol.dq - h <= 1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_reused_workspace_survives_an_infeasible_problem(solver):
    """The same shape solved feasible, infeasible (relaxed), then feasible again: the cache holds no stale state."""
    lb, ub = np.full(7, -0.05), np.full(7, 0.05)
    G = np.zeros((2, 7))
    G[0, 0], G[1, 0] = 1.0, -1.0
    a = solve_step(np.full(7, 0.01), G, np.array([0.1, 0.1]), lb, ub, solver=solver)
    b = solve_step(np.full(7, 0.01), G, np.array([-1.0, -1.0]), lb, ub, solver=solver)
    c = solve_step(np.full(7, 0.01), G, np.array([0.1, 0.1]), lb, ub, solver=solver)
    assert not a.relaxed and b.relaxed and not c.relaxed
    assert b.max_violation > 0.9 and np.all(np.isfinite(b.dq))
    assert np.allclose(a.dq, c.dq, atol=1e-6) and np.allclose(a.dq, 0.01, atol=1e-5)


def test_no_rows_and_non_finite_inputs():
    lb, ub = np.full(3, -0.1), np.full(3, 0.1)
    sol = solve_step(np.array([0.5, -0.05, np.nan]), np.zeros((0, 3)), np.zeros(0), lb, ub)
    assert sol.solver == "none" and np.allclose(sol.dq, [0.1, -0.05, 0.0]) and sol.residual.shape == (0,)


@pytest.mark.parametrize("solver", SOLVERS)
def test_non_finite_desired_step_is_zeroed_and_clipped_with_rows(solver):
    """A desired step with a NaN or an infinity: those entries count as 0, the rest is clipped to the bounds, then
    projected (the compiled solver does the same as the Python path of the others)."""
    lb, ub = np.full(3, -0.1), np.full(3, 0.1)
    G = np.array([[0.0, 1.0, 0.0]])
    sol = solve_step(np.array([0.5, np.inf, np.nan]), G, np.array([0.02]), lb, ub, solver=solver)
    assert not sol.relaxed and np.allclose(sol.dq, [0.1, 0.0, 0.0], atol=1e-4 if solver == "piqp" else 1e-9)
    assert np.allclose(sol.residual, G @ sol.dq - 0.02, rtol=0, atol=1e-12)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("where", ["G", "h"])
def test_a_non_finite_row_raises_for_every_solver(solver, where):
    """A NaN row must never be dropped silently: every solver refuses it with ``NoSolutionFound``."""
    from workbench.errors import NoSolutionFound

    lb, ub = np.full(3, -0.1), np.full(3, 0.1)
    G, h = np.eye(3)[:2].copy(), np.array([0.05, 0.05])
    (G if where == "G" else h)[(1, 2) if where == "G" else 1] = np.nan
    with pytest.raises(NoSolutionFound, match="non-finite constraint row"):
        solve_step(np.full(3, 0.01), G, h, lb, ub, solver=solver)


def test_projection_kernel_matches_daqp_and_reports_infeasibility():
    """``_projection_kernel.project`` (the default ``active_set`` solver) against DAQP on 6,000 random step
    QPs: feasible, degenerate (repeated rows, a bound at zero, rows that only involve the first 1-3 joints as
    the rows of pairs on the first links do: rank-deficient, nearly parallel) and infeasible ones. It never
    claims a solution DAQP calls infeasible, every solution it claims meets every row and bound, it agrees with
    DAQP to 1e-7 rad, and it decides nearly every feasible problem itself (the rest go to DAQP)."""
    import daqp

    from workbench.planner._projection_kernel import project

    rng = np.random.default_rng(1)
    solved = undecided = infeasible = 0
    for trial in range(6000):
        m = int(rng.integers(0, 12))
        G = rng.normal(size=(m, 7))
        if trial % 2:  # rows of pairs on links 1-3: only their first k joints move them
            for i in range(m):
                G[i, int(rng.integers(1, 4)):] = 0.0
        if m > 2 and trial % 7 == 0:
            G[1] = G[0]  # a repeated row: linearly dependent normals
        h = G @ rng.uniform(-0.05, 0.05, 7) + rng.uniform(-0.02, 0.03, m)  # sometimes infeasible
        lb, ub = np.full(7, -0.05), np.full(7, 0.05)
        if trial % 5 == 0:
            lb[rng.integers(0, 7)] = 0.0
        d = np.clip(rng.normal(scale=0.08, size=7), lb, ub)
        x, status = project(G, h, lb, ub, d, 200)
        ref, _, flag, _ = daqp.solve(np.eye(7), -d, G, np.concatenate((ub, h)), np.concatenate((lb, np.full(m, -1e30))))
        if status == 1:
            assert np.all(x >= lb) and np.all(x <= ub) and (m == 0 or float((G @ x - h).max()) <= 1e-9), trial
        if flag > 0:
            if status == 1:
                np.testing.assert_allclose(x, ref, atol=1e-7)
                solved += 1
            else:
                undecided += 1
        else:
            assert status != 1, trial
            infeasible += 1
    assert solved > 2000 and infeasible > 500 and undecided <= 0.01 * solved


def test_step_qp_meets_its_rows_or_says_it_relaxed():
    """Whatever the rows (nearly parallel, rank-deficient, infeasible), ``StepQP`` with the default solver
    raises nothing and returns a step inside the bounds that meets every row, or one flagged ``relaxed`` with
    its true largest violation."""
    from workbench.planner.qp import StepQP

    rng = np.random.default_rng(2)
    relaxed = 0
    for trial in range(1500):
        m = int(rng.integers(3, 10))
        G = np.zeros((m, 7))
        for i in range(m):
            G[i, : int(rng.integers(1, 4))] = rng.normal(size=1) * 0.5 if trial % 3 == 0 else 0.5 * rng.normal()
        G += 1e-9 * rng.normal(size=G.shape) * (trial % 2)  # nearly, not exactly, parallel rows
        h = rng.uniform(-0.01, 0.02, m)
        lb, ub = np.full(7, -0.05), np.full(7, 0.05)
        sol = StepQP(G, h, lb, ub, solver="active_set").solve(rng.normal(scale=0.05, size=7))
        assert np.all(sol.dq >= lb - 1e-12) and np.all(sol.dq <= ub + 1e-12)
        worst = float((G @ sol.dq - h).max())
        if sol.relaxed:
            relaxed += 1
            assert sol.max_violation == pytest.approx(max(0.0, worst), abs=1e-12)
        else:
            assert worst <= 1e-6, trial
        assert np.allclose(sol.residual, G @ sol.dq - h, rtol=0, atol=1e-12), trial  # what binds, from the QP
    assert relaxed > 50


def test_active_set_hands_an_infeasible_problem_to_daqp_and_its_relaxation():
    from workbench.planner.qp import StepQP

    lb, ub = np.full(7, -0.05), np.full(7, 0.05)
    G = np.zeros((2, 7))
    G[0, 0], G[1, 0] = 1.0, -1.0  # dq_0 <= -1 and -dq_0 <= -1: no step meets both
    sol = StepQP(G, np.array([-1.0, -1.0]), lb, ub, solver="active_set").solve(np.full(7, 0.01))
    assert sol.relaxed and sol.solver == "daqp" and sol.max_violation > 0.9
    ok = StepQP(G, np.array([0.1, 0.1]), lb, ub, solver="active_set").solve(np.full(7, 0.01))
    compiled = not os.environ.get("WORKBENCH_NO_NUMBA")  # without the compiled projection DAQP solves it all
    assert not ok.relaxed and ok.solver == ("active_set" if compiled else "daqp") and np.allclose(ok.dq, 0.01)
