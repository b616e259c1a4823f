"""The planner's pieces on their own, then the stepper on the scenes."""

import math
import threading

import numpy as np
import pytest

from workbench.errors import ParameterError
from workbench.planner import snapshot as S
from workbench.planner.damper import alpha
from workbench.planner.facet_switch import blend, damped_pinv_step
from workbench.planner.limits import JointLimitDamper, step_bounds
from workbench.planner.local_graph import cost
from workbench.planner.params import PlannerParams
from workbench.planner.qp import solve_step
from workbench.planner.stepper import Stepper
from workbench.planner.task import goal_step
from workbench.planner.zigzag import ZigZagDetector
from workbench.problem import load_problem

from conftest import SCENES


def test_goal_step_is_the_straight_line_scaled_to_the_step():
    q, qf = np.zeros(3), np.array([1.0, -0.5, 0.25])
    dq = goal_step(q, qf, 0.1)
    assert np.allclose(dq, qf * 0.1)  # eq. 6: largest joint moves step_rad, toward the goal
    assert np.allclose(goal_step(q, np.array([0.01, 0, 0]), 0.1), [0.01, 0, 0])  # never past the goal


def test_alpha_is_zero_at_security_and_one_at_influence_distance():
    assert np.allclose(alpha(np.array([0.01, 0.055, 0.1, 0.2]), 0.01, 0.1), [0, 0.5, 1, 1])


def test_params_refuse_bad_values():
    with pytest.raises(ParameterError, match="d_s_m"):
        PlannerParams(d_s_m=0.2, d_i_m=0.1)
    with pytest.raises(ParameterError):
        PlannerParams(xi_m=float("nan"))
    with pytest.raises(ParameterError, match="unknown parameter"):
        PlannerParams().with_strings(["bogus=1"])
    assert PlannerParams().with_strings(["xi=0.03", "d_i=0.2"]).d_i_m == 0.2


def test_qp_respects_rows_and_relaxes_infeasible_problems():
    dq_des = np.array([1.0, 0.0])
    G = np.array([[1.0, 0.0]])
    h = np.array([0.2])
    lb, ub = -np.ones(2), np.ones(2)
    sol = solve_step(dq_des, G, h, lb, ub)
    assert not sol.relaxed and sol.dq[0] == pytest.approx(0.2, abs=1e-6)
    # x <= -0.5 and -x <= -0.5 (x >= 0.5): infeasible; the relaxed step is finite and flagged.
    G2 = np.array([[1.0, 0.0], [-1.0, 0.0]])
    sol2 = solve_step(dq_des, G2, np.array([-0.5, -0.5]), lb, ub)
    assert sol2.relaxed and np.all(np.isfinite(sol2.dq)) and sol2.max_violation > 0


def test_joint_limit_damper_and_bounds():
    damper = JointLimitDamper(np.array([-1.0]), np.array([1.0]), 0.05, 0.1, 0.01)
    G, h = damper.rows(np.array([0.95]))  # 5 cm from the upper limit
    assert G.shape == (1, 1) and G[0, 0] == 1 and h[0] == pytest.approx(0.05 * (0.05 - 0.01) / 0.09)
    lb, ub = step_bounds(np.array([0.99]), np.array([-1.0]), np.array([1.0]), 0.1)
    assert ub[0] == pytest.approx(0.01) and lb[0] == -0.1


def test_damped_pseudo_inverse_is_finite_when_singular():
    J = np.zeros((3, 7))
    assert np.all(damped_pinv_step(J, np.ones(3), 1e-4) == 0)
    J = np.random.default_rng(0).normal(size=(3, 7))
    dx = np.array([0.01, 0.0, -0.02])
    assert np.allclose(J @ damped_pinv_step(J, dx, 1e-12), dx, atol=1e-9)  # eq. 8


def test_blend_follows_eq_7():
    g = np.array([1.0, 0.0])
    s = np.array([0.0, 1.0])
    assert np.allclose(blend(g, np.array([1.0]), [s]), g)  # at d_i: the goal step
    assert np.allclose(blend(g, np.array([0.0]), [s]), s)  # at d_s: the facet switch
    assert np.allclose(blend(g, np.array([0.5, 1.0]), [s, None]), (0.5 * g + 0.5 * s + g) / 2)


def test_cost_function_eq_9_to_11():
    g, h, F = cost(0, 0.5, 1.0)
    assert (g, h, F) == (0.0, 0.5, 0.5)  # g = 0 when no constraint is active
    g, h, F = cost(2, 1.7, 1.0)
    assert g == pytest.approx(math.exp(-0.5)) and h == 1.0 and F == pytest.approx(g + 1)  # h capped at 1


def test_zigzag_detector_sees_oscillation_and_stall_but_not_progress():
    det = ZigZagDetector(window=6, net_ratio=0.15, stall_step_ratio=0.05, step_rad=0.05)
    a, b = np.zeros(3), np.array([0.05, 0, 0])
    verdicts = [det.update(a if i % 2 else b, 1.0) for i in range(10)]
    assert "zigzag" in verdicts
    det.reset()
    assert "stall" in [det.update(np.full(3, 1e-5 * i), 1.0) for i in range(10)]
    det.reset()
    assert all(det.update(np.full(3, 0.04 * i), 1.0) is None for i in range(20))


@pytest.fixture(scope="module")
def u_trap():
    return load_problem(SCENES / "u_trap.toml")


def test_snapshot_is_immutable(u_trap):
    st = Stepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params, method="full")
    snap = st.step()
    with pytest.raises(ValueError):
        snap.q[0] = 1.0
    with pytest.raises(Exception):
        snap.mode = "reached"  # type: ignore[misc]
    assert snap.mode in S.MODES and snap.iteration == 1


def test_params_replaced_between_steps_apply_at_next_step(u_trap):
    st = Stepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params, method="full")
    st.step()
    new = u_trap.params.replace(d_i_m=0.2)
    t = threading.Thread(target=st.set_params, args=(new,))
    t.start()
    t.join()
    assert st.params.d_i_m == u_trap.params.d_i_m  # not yet: between steps only
    st.step()
    assert st.params.d_i_m == 0.2


def test_a_plan_does_not_depend_on_what_ran_before_it_in_the_process(u_trap):
    """The same problem planned twice in one process, another problem planned in between, gives the same path to
    the last bit (no solver workspace or cache carries state from one plan into the next)."""
    def path(problem):
        st = Stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="full")
        st.run()
        return np.array(st.path)

    first = path(u_trap)
    path(load_problem(SCENES / "paper_insertion.toml"))
    again = path(u_trap)
    assert first.shape == again.shape and np.array_equal(first, again)


@pytest.mark.parametrize("scene", ["u_trap.toml", "paper_insertion.toml", "paper_bar.toml"])
def test_constraints_deadlocks_and_full_reaches(scene):
    from workbench.planner.run import plan

    problem = load_problem(SCENES / scene)
    baseline = plan(problem, method="constraints")
    assert not baseline.success and "dead-lock" in baseline.reason
    full = plan(problem, method="full")
    assert full.success, full.reason
    assert full.verification is not None and full.verification.ok
    assert full.stats["min_clearance_m"] > 0.0


def test_apf_fails_on_the_trap(u_trap):
    from workbench.planner.run import plan

    res = plan(u_trap, method="apf")
    assert not res.success and res.reason


def test_local_graph_has_27_cells_and_picks_a_better_one(u_trap):
    """Force a graph search at the constraints method's dead-lock position."""
    from workbench.planner.local_graph import LocalGraph

    st = Stepper(u_trap.world, u_trap.q_start, u_trap.q_goal, params=u_trap.params, method="constraints")
    st.run()
    graph = LocalGraph(u_trap.world, u_trap.q_start, u_trap.q_goal, d_s_pair=st.d_s_pair)
    res = graph.search(st.q, u_trap.params.replace(graph_time_budget_s=5.0))
    assert len(res.level1) == 26 and res.centre.offset == (0, 0, 0)
    assert {c.offset for c in res.level1} | {(0, 0, 0)} == {(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1)
                                                           for c in (-1, 0, 1)}
    assert res.chosen is not None and res.chosen.F < res.centre.F
    assert res.path and res.path[-1] is res.chosen
    if res.level == 1:  # the choice is the minimum F, ties to the smaller h
        free = [c for c in res.level1 if c.usable]
        assert (res.chosen.F, res.chosen.h) == min((c.F, c.h) for c in free)


def test_invalid_start_is_reported_not_crashed(tmp_path):
    from conftest import colliding_start_toml
    from workbench.errors import InvalidProblem
    from workbench.planner.run import plan

    path = tmp_path / "bad_start.toml"
    path.write_text(colliding_start_toml())
    problem = load_problem(path)
    assert not problem.start.valid and "collision" in problem.start.reason()
    with pytest.raises(InvalidProblem, match="start"):
        plan(problem, method="full")


def test_zigzag_detector_sees_slow_cycles_as_no_progress():
    det = ZigZagDetector(window=4, net_ratio=0.0, stall_step_ratio=0.0, step_rad=0.05, progress_window=20,
                         progress_min_rad=0.05)
    # A cycle of period 30 in the distance to the goal: moving all the time, never getting closer.
    verdicts = [det.update(np.array([0.05 * i, 0, 0]), 1.0 + 0.2 * math.sin(2 * math.pi * i / 30))
                for i in range(120)]
    assert "no progress" in verdicts


def test_zigzag_detector_no_progress_test_is_the_one_with_min_over_the_window():
    """The detector keeps the window's smallest distance as it slides; its verdicts are those of the test
    written with min() over the remembered distances, on random walks with ties, resets and plateaus."""

    class Reference(ZigZagDetector):  # the "no progress" test as written before the sliding minimum
        def _update(self, q, dist, active):
            if len(self._dist) == self._dist.maxlen:
                self._best_before = min(self._best_before, self._dist[0])
            self._dist.append(dist)
            if (len(self._dist) == self._dist.maxlen and math.isfinite(self._best_before)
                    and min(self._dist) > self._best_before - self.progress_min_rad):
                return "no progress"
            return None

    rng = np.random.default_rng(4)
    fired = 0
    for trial in range(30):
        kw = dict(window=1000, net_ratio=0.0, stall_step_ratio=0.0, step_rad=0.05,
                  progress_window=int(rng.integers(1, 40)), progress_min_rad=float(rng.choice([0.0, 0.01])))
        det, ref = ZigZagDetector(**kw), Reference(**kw)
        dist = 1.0
        for i in range(300):
            dist = round(dist + float(rng.normal(0.0, 0.02)), 2)  # rounded: equal distances come back often
            q = np.array([0.05 * i, 0.0, 0.0])  # moving, never stalled, no zig-zag
            got, want = det.update(q, dist + 1.0), ref.update(q, dist + 1.0)
            assert got == want
            fired += want == "no progress"
            if rng.random() < 0.02:
                det.reset()
                ref.reset()
    assert fired >= 100


def test_constraints_are_counted_per_body_not_per_geometry(u_trap):
    from workbench.planner.local_graph import count_constraints
    from workbench.collision.proximity import active_pairs

    world = u_trap.world
    st = Stepper(world, u_trap.q_start, u_trap.q_goal, params=u_trap.params, method="constraints")
    st.run()  # stalls against the U: the hand and its fingers near the back wall
    pairs = active_pairs(world, st.q, u_trap.params.d_i_m)
    k = count_constraints(world, pairs.pair)
    bodies = {(int(world.geom_parent[world.pair_geoms[r, 0]]), int(world.pair_geoms[r, 1])) for r in pairs.pair}
    assert 0 < k == len(bodies) < len(pairs)


def test_lookahead_method_reaches_the_trap_goal(u_trap):
    from workbench.planner.run import plan

    res = plan(u_trap, method="lookahead")
    assert res.success, res.reason


def test_qp_refuses_non_finite_rows():
    from workbench.errors import NoSolutionFound

    with pytest.raises(NoSolutionFound, match="non-finite"):
        solve_step(np.ones(2), np.array([[np.nan, 0.0]]), np.array([0.1]), -np.ones(2), np.ones(2))


def test_sweep_limit_bounds_the_motion_of_every_robot_point(u_trap):
    """SweepLimit: sum_j |dq_j| r_j bounds how far any collision geometry moves in one step (first order; the
    test allows 10 % for the second-order terms of a 0.05 rad step), and scale() keeps it below the limit."""
    from workbench.planner.limits import SweepLimit

    world = u_trap.world
    sweep = SweepLimit(world)
    rng = np.random.default_rng(3)
    lo, hi = world.robot.q_lower, world.robot.q_upper
    gm = world.robot_geometry_model
    moving = np.flatnonzero(world.geom_parent > 0)
    for _ in range(20):
        q = rng.uniform(lo, hi)
        dq = rng.uniform(-0.05, 0.05, size=q.shape)
        world.update_placements(q)
        bound = float(np.abs(dq) @ sweep.reach_m())
        before = [world.robot_geometry_data.oMg[int(g)].copy() for g in moving]
        world.update_placements(q + dq)
        worst = 0.0
        for g, M0 in zip(moving, before):
            obj = gm.geometryObjects[int(g)]
            pts = np.asarray(obj.geometry.points()) if hasattr(obj.geometry, "points") else np.zeros((1, 3))
            M1 = world.robot_geometry_data.oMg[int(g)]
            worst = max(worst, float(np.max(np.linalg.norm((pts @ M1.rotation.T + M1.translation)
                                                         - (pts @ M0.rotation.T + M0.translation), axis=1))))
        assert worst <= 1.1 * bound + 1e-9
        world.update_placements(q)
        s = sweep.scale(dq, 0.01)
        assert 0 < s <= 1 and float(np.abs(s * dq) @ sweep.reach_m()) <= 0.01 + 1e-12


def test_an_oscillation_next_to_the_goal_is_still_a_zigzag():
    """Within one step of the target small steps are expected (no stall), but going back and forth is a
    dead-lock (the literal eq. 7 keeps switching near goals that touch an obstacle)."""
    det = ZigZagDetector(window=6, net_ratio=0.15, stall_step_ratio=0.05, step_rad=0.05)
    a, b = np.zeros(3), np.array([0.015, 0, 0])
    assert "zigzag" in [det.update(a if i % 2 else b, 0.01) for i in range(10)]
    det.reset()  # a slow, steady final approach is fine
    assert all(det.update(np.full(3, 1e-3 * i), 0.02 - 1e-3 * i) is None for i in range(15))
