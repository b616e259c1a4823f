"""The ``escape`` method (beyond the paper): a bidirectional tree whose edges are constraints-method runs.

Outcome tests: the scenes and MotionBenchMaker problems that ``full`` fails today are reached, and the dense
verifier agrees; an unsolvable problem fails within its time budget with a reason. Unit tests of the parts:
tree paths, the dead-lock memory, the segment checker (never calls a colliding segment free) and the shortcut.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from workbench.planner import snapshot as S
from workbench.planner.escape import EscapeParams, EscapeStepper
from workbench.planner.segment_checker import SegmentChecker
from workbench.planner.joint_path import densify, path_length
from workbench.planner.shortcut import shortcut
from workbench.planner.escape.tree import DeadlockMemory, Tree
from workbench.planner.drivers import make_stepper
from workbench.planner.methods import spec
from workbench.planner.run import plan
from workbench.problem import load_problem

from conftest import DATA, SCENES

MBM = DATA / "mbm"
BUDGET_S = 3.0
SLACK_S = 4.0  # as in test_faults: setup, the last step, a loaded machine


def _check_solution(problem, result):
    assert result.success, result.reason
    assert result.verification is not None and result.verification.ok, result.verification.summary()
    path = result.path  # the exported path: the stepper's, after the shortcut stage
    assert np.allclose(path[0], problem.q_start) and np.allclose(path[-1], problem.q_goal)
    step = float(np.max(np.abs(np.diff(path, axis=0))))
    assert step <= result.stepper.params.step_rad + 1e-9, step


@pytest.fixture(scope="module")
def u_trap():
    return load_problem(SCENES / "u_trap.toml")


def test_registry_builds_the_escape_stepper(u_trap):
    assert spec("escape").unblocking == "tree" and not spec("escape").paper
    s = make_stepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params, method="escape")
    assert isinstance(s, EscapeStepper) and s.method == "escape"
    assert isinstance(s.snapshot.escape, S.EscapeView) and not s.done


def test_u_trap_one_iteration_per_step_escalates_and_draws_the_tree(u_trap):
    s = EscapeStepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params)
    stages, max_nodes, n = set(), 0, 0
    while not s.done:
        snap = s.step()
        n += 1
        assert snap.iteration == n and snap.method == "escape"
        assert snap.escape is not None and snap.mode in S.MODES
        assert np.all(np.isfinite(snap.q)) and not snap.q.flags.writeable
        stages.add(snap.escape.stage)
        max_nodes = max(max_nodes, len(snap.escape.nodes))
        assert snap.escape.nodes.shape == (len(snap.escape.node_tree), 3)
        if len(snap.escape.edges):
            assert snap.escape.edges.max() < len(snap.escape.nodes)
    assert s.snapshot.mode == S.REACHED, s.snapshot.reason
    kinds = [e.kind for e in s.events]
    # the direct run dead-locks in the U: the escalation says why, the dead-lock is remembered
    assert "escalate" in kinds and "deadlock" in kinds and "connect" in kinds and kinds[-1] == "reached"
    assert any("direct run" in e.message for e in s.events if e.kind == "escalate")
    assert {"direct", "tree"} <= stages and max_nodes > 2
    assert len(s.snapshot.escape.deadlocks) >= 1 and s.deadlocks >= 1


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["u_trap", "paper_bar", "paper_insertion"])
def test_scenes_reached_and_verified(scene):
    problem = load_problem(SCENES / f"{scene}.toml")
    _check_solution(problem, plan(problem, method="escape"))


# box: full solves 1 of 100 (docs/benchmarks.md); these three all fail with full at the commit of this test.
@pytest.mark.slow
@pytest.mark.parametrize("ref", ["box.json#box/2", "box.json#box/3", "bookshelf_small.json#bookshelf_small/2"])
def test_motionbenchmaker_problems_full_fails_are_reached_and_verified(ref):
    problem = load_problem(f"{MBM / ref}")
    result = plan(problem, method="escape")
    _check_solution(problem, result)
    assert result.stepper.stage == "done" and result.stepper.plan_time_s < problem.params.time_budget_s


@pytest.mark.slow
def test_unsolvable_problem_fails_within_budget_with_a_reason(tmp_path):
    from test_faults import _sealed_problem, _u_trap_q  # the ship-in-a-bottle problem: no path exists

    problem = load_problem(_sealed_problem(tmp_path, _u_trap_q(), closed=False))
    assert problem.valid
    t0 = time.perf_counter()
    result = plan(problem, method="escape", params=problem.params.replace(time_budget_s=BUDGET_S))
    elapsed = time.perf_counter() - t0
    assert not result.success and result.stepper.snapshot.mode == S.FAILED
    assert "time budget" in result.reason and "dead-locks remembered" in result.reason, result.reason
    assert elapsed < BUDGET_S + SLACK_S, elapsed
    assert result.stepper.events[-1].kind == "failed"


def test_set_params_applies_at_the_next_step(u_trap):
    s = EscapeStepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params)
    s.step()
    s.set_params(u_trap.params.replace(step_rad=0.02))
    assert s.params.step_rad == u_trap.params.step_rad
    s.step()
    assert s.params.step_rad == 0.02


def test_iteration_budget_ends_the_plan_with_a_reason(u_trap):
    s = EscapeStepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params,
                      escape=EscapeParams(max_total_iterations=30))
    s.run()
    assert s.snapshot.mode == S.FAILED and "iteration budget" in s.snapshot.reason


# ---------------------------------------------------------------------------------------------- parts
def test_tree_path_to_root_is_dense_and_ordered():
    t = Tree(np.zeros(2), np.zeros(3), 0)
    a = t.add(np.array([1.0, 0.0]), 0, np.array([[0.5, 0.0], [1.0, 0.0]]), np.zeros(3))
    b = t.add(np.array([1.0, 1.0]), a, np.array([[1.0, 0.5], [1.0, 1.0]]), np.zeros(3))
    assert np.allclose(t.path_to_root(b), [[1, 1], [1, 0.5], [1, 0], [0.5, 0], [0, 0]])
    assert t.nearest(np.array([0.9, 0.1]))[0] == a


def test_deadlock_memory_merges_and_widens():
    m = DeadlockMemory(radius_rad=0.1, growth=2.0, merge_rad=0.05)
    assert m.add(np.zeros(3), (0, 0, 0)) == (0, True)
    assert m.add(np.full(3, 0.01), (0, 0, 0)) == (0, False) and m.hits[0] == 2
    rng = np.random.default_rng(0)
    lo, hi = np.full(3, -5.0), np.full(3, 5.0)
    radii = [m.sample(rng, lo, hi)[2] for _ in range(4)]
    assert radii == [0.1, 0.2, 0.4, 0.8]
    m.uses[0] = 5000  # a long plan: the radius stops at the joint span (2^5000 would overflow)
    q, _, radius = m.sample(rng, lo, hi)
    assert radius == 10.0 and np.all((q >= lo) & (q <= hi))


def test_checker_never_calls_a_colliding_segment_free():
    problem = load_problem(f"{MBM / 'box.json#box/3'}")
    w = problem.world
    c = SegmentChecker(w)
    rng = np.random.default_rng(3)
    seen_free = seen_blocked = 0
    for trial in range(24):
        a = problem.q_start if trial % 2 else problem.q_goal
        b = np.clip(a + rng.uniform(-0.5, 0.5, 7), w.robot.q_lower, w.robot.q_upper)
        if w.in_collision(b):
            continue
        if c.segment_free(a, b):
            seen_free += 1
            assert not any(w.in_collision(a + (b - a) * k / 300) for k in range(301))
        else:
            seen_blocked += 1
    assert seen_free and seen_blocked


def test_shortcut_keeps_the_ends_never_lengthens_and_densify_bounds_the_step():
    class Free:
        def segment_free(self, a, b):
            return abs(a[1] - b[1]) < 0.6 or max(a[0], b[0]) < 0.2  # a wall: only short vertical hops

    path = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [2.0, 0.0]])
    out = shortcut(path, Free(), np.random.default_rng(0), attempts=50, deadline=time.perf_counter() + 5)
    assert np.allclose(out[0], path[0]) and np.allclose(out[-1], path[-1])
    assert path_length(out) <= path_length(path) + 1e-12
    d = densify(out, 0.05)
    assert np.max(np.abs(np.diff(d, axis=0))) <= 0.05 + 1e-12 and np.allclose(d[-1], path[-1])


def test_driven_past_the_checks_never_succeeds(tmp_path):
    """test_faults' forced-stepper test builds ``Stepper`` directly (which refuses tree methods); the same for
    ``EscapeStepper``: from a colliding start, or to an out-of-limits goal, the plan ends and is no success."""
    from test_faults import _invalid_problems, _u_trap_q

    from workbench.planner.run import finish

    files = _invalid_problems(tmp_path, _u_trap_q())
    for name in ("start in collision", "goal outside joint limits"):
        problem = load_problem(files[name][0])
        t0 = time.perf_counter()
        s = EscapeStepper(problem.world, problem.start.q, problem.goal.q,
                          params=problem.params.replace(time_budget_s=BUDGET_S))
        s.run()
        result = finish(problem, s, method="escape")
        assert not result.success and s.snapshot.done and s.snapshot.reason, (name, result.reason)
        assert time.perf_counter() - t0 < BUDGET_S + SLACK_S + 3.0, name


def test_straight_segment_needs_both_ends_within_limits(u_trap):
    w = u_trap.world
    checker = SegmentChecker(w)
    q = u_trap.q_start.copy()
    out = q.copy()
    out[0] = w.robot.q_upper[0] + 0.1
    assert not checker.segment_free(q, out) and not checker.segment_free(out, q)


def test_a_run_steps_with_the_local_step_rows_and_the_steppers_d_s():
    """A run's step is the QP of the shared local step's rows (dampers and joint limits with the plan's security
    distances, the stepper's own): it matches an independent piqp solve of those rows, and the rows' d_s are
    the stepper's, per pair and per joint."""
    from workbench.planner.local_run import Connector
    from workbench.planner.limits import step_bounds
    from workbench.planner.qp import solve_step
    from workbench.planner.task import goal_step

    problem = load_problem(f"{MBM / 'box.json#box/41'}")
    w, p = problem.world, problem.params
    c = Connector(w, problem.q_start, problem.q_goal, p)
    ref_stepper = make_stepper(w, problem.q_start, problem.q_goal, params=p, method="constraints")
    assert np.array_equal(c.d_s_pair, ref_stepper.d_s_pair)
    assert np.array_equal(c.local.limit_damper._d_s, ref_stepper.limit_damper._d_s)
    run = c.run(problem.q_start, problem.q_goal, 150)
    constrained = 0
    while not run.done:
        q = run.q.copy()
        run.step()
        if run.last_dq is None or np.array_equal(run.q, q):
            continue
        G, h, _ = c.local.rows(q, run.last_pairs)
        lb, ub = step_bounds(q, w.robot.q_lower, w.robot.q_upper, p.step_rad)
        ref = solve_step(goal_step(q, run.target, p.step_rad), G, h, lb, ub, solver="piqp")
        assert np.allclose(run.last_dq, ref.dq, atol=2e-4)
        assert np.all(G @ run.last_dq <= h + 1e-6)
        constrained += int(G.shape[0] > 0)
    assert constrained > 0 and run.iterations > 0


def test_escape_parameters_in_planner_params_match_and_override_escape_defaults():
    import dataclasses

    from workbench.planner.escape.config import EscapeParams
    from workbench.planner.params import PlannerParams

    base = EscapeParams()
    assert EscapeParams.from_planner_params(PlannerParams()) == base  # same defaults on both sides
    names = [f.name for f in dataclasses.fields(PlannerParams) if f.name.startswith("escape_")]
    assert names
    for name in names:
        assert getattr(PlannerParams(), name) == getattr(base, name.removeprefix("escape_"))
    tuned = EscapeParams.from_planner_params(PlannerParams().with_strings(["escape_extend_iterations=12"]))
    assert tuned.extend_iterations == 12


@pytest.mark.parametrize("spec_", [str(SCENES / "u_trap.toml"), str(SCENES / "paper_bar.toml"),
                                   f"{MBM}/box.json#box/3"])
def test_run_without_a_callback_is_step_after_step(spec_):
    """``run()`` without a callback goes a whole local run per call and draws only the last snapshot: the same
    iterations, events, runs, clearance and path as ``step()`` after ``step()``."""
    problem = load_problem(spec_)
    params = problem.params.replace(time_budget_s=1e6)
    fast = make_stepper(problem.world, problem.q_start, problem.q_goal, params=params, method="escape")
    fast.run()
    stepped = make_stepper(problem.world, problem.q_start, problem.q_goal, params=params, method="escape")
    snaps = 0
    while not stepped.done:
        stepped.step()
        snaps += 1
    assert fast.snapshot.mode == stepped.snapshot.mode == S.REACHED
    assert fast.iteration == stepped.iteration == snaps == len(fast.iteration_times_ms)
    assert [(e.iteration, e.kind, e.message) for e in fast.events] == [
        (e.iteration, e.kind, e.message) for e in stepped.events]
    assert (fast.runs, fast.subgoals, fast.deadlocks) == (stepped.runs, stepped.subgoals, stepped.deadlocks)
    assert fast.min_clearance_m == stepped.min_clearance_m
    assert np.array_equal(np.array(fast.path), np.array(stepped.path))
    assert fast.snapshot.iteration == stepped.snapshot.iteration
