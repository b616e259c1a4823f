"""The local graph of section 3.2-3.4: growth in extent, reuse, the stepper's collision rule, the A* path driven
cell by cell, the time budget; and the paper's options (same-constraints detection, zeta near the goal,
eq. 7 over every active pair, the paper preset)."""

import math
import time

import numpy as np
import pytest

from workbench.planner import snapshot as S
from workbench.planner.local_graph import COLLISION, FREE, LocalGraph, effective_zeta
from workbench.planner.drivers import make_stepper
from workbench.planner.params import PRESETS, PlannerParams
from workbench.planner.stepper import Stepper
from workbench.planner.zigzag import ZigZagDetector
from workbench.problem import load_problem

from conftest import SCENES


@pytest.fixture(scope="module")
def trap():
    problem = load_problem(SCENES / "u_trap.toml")
    st = Stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="constraints")
    st.run()  # stalls against the U
    assert st.snapshot.mode == S.FAILED
    # the compiled cells compiled (or loaded) here, not inside a search's time budget: after an edit of a kernel
    # the disk cache is cold, and compiling takes tens of seconds (the stepper of ``full`` does the same)
    LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair).warm_up(problem.params)
    return problem, st


def test_graph_grows_in_extent_until_its_level_cap_reusing_cells(trap):
    problem, st = trap
    # Veto every candidate: the search must grow beyond level 1 and stop at the cap with that reason.
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair,
                       accept=lambda cell: False, max_accept_checks=1)
    params = problem.params.replace(graph_max_level=2, graph_time_budget_s=30.0, graph_max_cells=0)
    res = graph.search(st.q, params)
    assert res.chosen is None and "up to level 2" in res.reason and res.level == 2
    offsets = [c.offset for c in res.cells]
    assert len(offsets) == len(set(offsets))  # every cell evaluated once, level 1 reused by level 2
    assert max(c.level for c in res.cells) == 2  # bigger in extent: +-2 cells of the same spacing
    assert len(res.level1) == 26
    spacing = params.graph_cell_m
    for c in res.cells:
        assert np.allclose(c.position, res.centre.position + spacing * np.array(c.offset))


def test_graph_search_stops_on_its_time_budget(trap):
    problem, st = trap
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair,
                       accept=lambda cell: False, max_accept_checks=1)
    budget_s = 0.3
    t0 = time.perf_counter()
    res = graph.search(st.q, problem.params.replace(graph_max_level=0, graph_time_budget_s=budget_s,
                                                    graph_max_cells=0))
    elapsed = time.perf_counter() - t0
    assert res.chosen is None and "time budget" in res.reason
    assert elapsed < budget_s + 0.5  # one cell evaluation past the deadline at most (generous on a loaded machine)


def test_graph_search_stops_on_its_cell_budget(trap):
    """The default budget is counted in cells, so the outcome does not depend on the machine's load."""
    problem, st = trap
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair,
                       accept=lambda cell: False, max_accept_checks=1)
    res = graph.search(st.q, problem.params.replace(graph_max_level=0, graph_max_cells=60, graph_time_budget_s=60))
    assert res.chosen is None and "60 cells" in res.reason and len(res.cells) == 60


def test_cells_collide_by_the_steppers_per_pair_security_distance(trap):
    problem, st = trap
    params = problem.params
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair)
    res = graph.search(st.q, params.replace(graph_time_budget_s=5.0))
    from workbench.collision.proximity import active_pairs

    checked = 0
    for c in res.cells:
        if c.status not in (FREE, COLLISION):
            continue
        pairs = active_pairs(problem.world, c.q, params.d_i_m, features=False)
        margin = pairs.d - st.d_s_pair[pairs.pair]
        assert (c.status == COLLISION) == bool(len(pairs) and margin.min() < 0)
        checked += 1
    assert checked > 0
    # With a per-pair d_s of zero, a cell is in collision only if it penetrates.
    loose = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=np.zeros_like(st.d_s_pair))
    k, dmin, colliding, *_ = loose.evaluate(st.q, params)
    assert colliding == (dmin < 0)


def test_the_a_star_path_is_a_chain_of_checked_cells(trap):
    problem, st = trap
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair)
    res = graph.search(st.q, problem.params.replace(graph_time_budget_s=5.0))
    assert res.chosen is not None and res.path[-1] is res.chosen
    assert res.path[0].parent == (0, 0, 0)
    for a, b in zip(res.path[:-1], res.path[1:]):
        assert b.parent == a.offset and max(abs(x - y) for x, y in zip(a.offset, b.offset)) == 1
    assert all(c.usable for c in res.path)


@pytest.fixture(scope="module")
def wide_influence_run(trap):
    """Every snapshot of full on u_trap with d_i = 0.2 m: the wide influence distance makes it dead-lock, so
    full searches graphs (snapshots are immutable: the tests below share one run)."""
    problem, _ = trap
    st = make_stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params.replace(d_i_m=0.2),
                      method="full")
    snaps = []
    st.run(callback=snaps.append)
    return snaps


def test_full_drives_every_cell_of_the_path_then_the_goal(trap, wide_influence_run):
    problem, _ = trap
    snaps = wide_influence_run
    at = next((i for i, s in enumerate(snaps) if s.graph is not None and s.graph.reason == "found"), None)
    assert at is not None, "expected a successful graph search with d_i = 0.2 m"
    g = snaps[at].graph
    assert g.iteration == snaps[at].iteration and len(g.level1) == 26 and g.path[0] == 0
    assert sum(c.chosen for c in g.cells) == 1 and g.cells[g.path[-1]].chosen
    cell_qs = [np.asarray(g.cells[i].q) for i in g.path[1:]]
    # The targets after the search: the path's cells in order, each until it is reached, then the goal.
    targets = []
    for s in snaps[at:]:
        if s.graph is not None and s is not snaps[at]:
            break
        if not targets or not np.array_equal(targets[-1], s.target):
            targets.append(np.asarray(s.target))
    assert np.allclose(targets[0], cell_qs[0])
    driven = [t for t in targets if not np.allclose(t, problem.q_goal)]
    assert len(driven) <= len(cell_qs)
    for t, cq in zip(driven, cell_qs):
        assert np.allclose(t, cq)


def test_same_constraints_detector_follows_section_3_1():
    det = ZigZagDetector(window=50, net_ratio=0.0, stall_step_ratio=0.0, step_rad=0.05, same_constraints_window=5)
    key = frozenset({(7, 1)})
    verdicts = [det.update(np.full(3, 0.01 * i), 1.0, key) for i in range(10)]
    assert verdicts[:5] == [None] * 5 and "same constraints" in verdicts
    det.reset()  # the set changes every step: never
    assert all(det.update(np.full(3, 0.01 * i), 1.0, frozenset({(i, 1)})) is None for i in range(20))
    det.reset()  # the same set, but the distance to the target falls: progress, not a dead-lock
    assert all(det.update(np.full(3, 0.05 * i), 2.0 - 0.05 * i, key) is None for i in range(20))
    det.reset()  # no active constraint: never
    assert all(det.update(np.zeros(3), 1.0, frozenset()) is None for i in range(20))
    assert det.view().same_constraints_iterations == 0


def test_zeta_grows_near_the_goal_only_when_asked():
    p = PlannerParams()
    assert effective_zeta(p, 0.0) == p.zeta  # off by default
    q = p.replace(zeta_goal_boost=2.0, zeta_goal_h=0.4)
    assert effective_zeta(q, 0.5) == q.zeta
    assert effective_zeta(q, 0.2) == pytest.approx(q.zeta * 2.0)
    assert effective_zeta(q, 0.0) == pytest.approx(q.zeta * 3.0)


def test_paper_preset_switches_off_every_addition():
    p = PlannerParams().with_strings(["preset=paper", "xi=0.03"])
    assert p.facet_reading == "active" and p.facet_null_space_goal == 0.0
    assert p.progress_window == 0 and p.graph_tabu_radius_m == 0 and p.subgoal_max_iterations == 0
    assert p.max_deadlocks == 0 and p.graph_max_level == 0 and p.same_constraints_window > 0
    assert p.xi_m == 0.03  # explicit values on top of the preset
    assert set(PRESETS["paper"]) <= set(PlannerParams.names())
    from workbench.errors import ParameterError

    with pytest.raises(ParameterError, match="preset"):
        PlannerParams().with_strings(["preset=nonsense"])


def test_active_reading_blends_every_pair_within_d_i(trap):
    """Section 2.2: eq. 7 over d < d_i anticipates: pairs are switched before they bind."""
    problem, _ = trap
    seen = {"binding": [], "active": []}
    for reading in seen:
        st = make_stepper(problem.world, problem.q_start, problem.q_goal,
                          params=problem.params.replace(facet_reading=reading, max_iterations=60), method="facet")
        st.run(callback=lambda s, r=reading: seen[r].append(s))
    obstacle_pairs = lambda s: np.array([k in ("robot-obstacle", "payload-obstacle") for k in s.pair_kind], bool)
    active = [s for s in seen["active"] if s.n_active]
    assert active and all(np.array_equal(s.pair_switched, obstacle_pairs(s) & s.pair_switched) for s in active)
    assert any(np.any(s.pair_switched & ~s.pair_binding) for s in active)  # switched before binding
    for s in seen["binding"]:
        assert not np.any(s.pair_switched & ~obstacle_pairs(s))
    for s in seen["active"] + seen["binding"]:
        if len(s.vec_pair):
            assert np.all(s.vec_weight >= 0) and np.all(s.vec_weight <= 1)
            assert math.isfinite(float(s.vec_weight.sum()))


def test_the_command_line_takes_the_paper_preset():
    from workbench.commands.plan import apply_assignments

    p = apply_assignments(PlannerParams(), ["preset=paper", "d_i=0.2"])
    assert p.facet_reading == "active" and p.d_i_m == 0.2 and p.max_deadlocks == 0


def test_the_dead_lock_snapshot_carries_the_detector_figures_that_fired(wide_influence_run):
    fired = [s for s in wide_influence_run if any(e.kind == "deadlock" for e in s.events)]
    assert fired
    for s in fired:
        assert s.detector is not None and s.detector.verdict is not None
        assert s.detector.verdict in next(e.message for e in s.events if e.kind == "deadlock")
