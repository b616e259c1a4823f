"""The compiled cells of the local graph (``_cell_kernel``) are the reference's (``LocalGraph._cell``: Python,
pinocchio and coal): same status, configuration, constraint count and distance for every cell, the same chosen
cell and reason; what the kernel cannot decide goes to the reference; a stale disk cache is emptied."""

import math
import os

import numpy as np
import pytest

from workbench.planner import snapshot as S
from workbench.planner.local_graph import LocalGraph
from workbench.planner.stepper import Stepper
from workbench.problem import load_problem
from workbench.scene.model import Obstacle, Pose, Shape
from workbench.collision.world import World

from conftest import ROOT, SCENES

pytestmark = pytest.mark.skipif(os.environ.get("WORKBENCH_NO_NUMBA") is not None,
                                reason="WORKBENCH_NO_NUMBA: there is no compiled kernel to compare")


def _deadlock(spec):
    problem = load_problem(spec)
    st = Stepper(problem.world, problem.q_start, problem.q_goal, params=problem.params, method="constraints")
    st.run()
    assert st.snapshot.mode == S.FAILED, spec  # the constraints method stalls there: a graph search follows
    return problem, st


def _search(problem, st, params, *, reference: bool):
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair)
    if reference:
        graph._kernel_inputs = lambda params: None
    else:
        assert graph._kernel_inputs(params) is not None  # the compiled path is the one under test
        graph.warm_up(params)  # a cold disk cache compiles here, not inside the search's time budget
    return graph.search(st.q, params)


def _same(a, b):
    """Two searches found the same cells, chosen cell and reason."""
    assert a.reason == b.reason
    assert (a.chosen and a.chosen.offset) == (b.chosen and b.chosen.offset)
    assert [c.offset for c in a.cells] == [c.offset for c in b.cells]  # the same cells in the same order
    cells_a = {c.offset: c for c in a.cells}
    cells_b = {c.offset: c for c in b.cells}
    for off, x in cells_a.items():
        y = cells_b[off]
        assert (x.status, x.k, x.parent) == (y.status, y.k, y.parent), off
        assert (x.q is None) == (y.q is None), off
        if x.q is not None:
            np.testing.assert_allclose(x.q, y.q, atol=1e-12, err_msg=str(off))
        if math.isnan(y.min_distance_m):
            assert math.isnan(x.min_distance_m), off
        else:
            assert x.min_distance_m == y.min_distance_m or abs(x.min_distance_m - y.min_distance_m) < 1e-9, off
        assert x.F == y.F or abs(x.F - y.F) < 1e-9, off


PROBLEMS = [SCENES / "u_trap.toml", SCENES / "paper_bar.toml", SCENES / "paper_insertion.toml",
            f"{ROOT / 'tests/data/mbm/box.json'}#box/1",
            f"{ROOT / 'tests/data/mbm/bookshelf_small.json'}#bookshelf_small/1",
            f"{ROOT / 'tests/data/mbm/table_pick.json'}#table_pick/2"]


@pytest.mark.slow
@pytest.mark.parametrize("spec", PROBLEMS, ids=lambda s: str(s).rpartition("/")[2].replace(".toml", ""))
def test_compiled_cells_are_the_reference_cells(spec):
    """Level 1 (26 cells) and a grown graph (level 3, at most 90 cells) at the dead-lock of the scenes and of
    MotionBenchMaker problems (boxes and cylinders)."""
    problem, st = _deadlock(spec)
    for params in (problem.params.replace(graph_max_level=1, graph_max_cells=0),
                   problem.params.replace(graph_max_level=3, graph_max_cells=90, graph_time_budget_s=60.0)):
        compiled = _search(problem, st, params, reference=False)
        _same(compiled, _search(problem, st, params, reference=True))
        assert len(compiled.cells) >= 26


def test_the_cell_budget_stops_the_batch_where_the_reference_stops(trap_deadlock):
    problem, st = trap_deadlock
    params = problem.params.replace(graph_max_level=0, graph_max_cells=11, graph_time_budget_s=60.0)
    compiled = _search(problem, st, params, reference=False)
    assert len(compiled.cells) == 11 and "budget exhausted (11 cells" in compiled.reason
    _same(compiled, _search(problem, st, params, reference=True))


@pytest.fixture(scope="module")
def trap_deadlock():
    return _deadlock(SCENES / "u_trap.toml")


def test_a_moved_obstacle_is_seen_by_the_next_search_of_the_same_graph(trap_deadlock):
    """The graph keeps the world's kernel arguments between searches; moving an obstacle replaces them, and
    the next search of the same LocalGraph is the reference's on the moved world."""
    problem, st = trap_deadlock
    world = problem.world
    params = problem.params.replace(graph_max_level=1)
    graph = LocalGraph(world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair)
    graph.warm_up(params)
    before = graph.search(st.q, params)
    ee = world.ee_position(st.q)
    info = max(world.obstacle_info, key=lambda o: float(np.linalg.norm(o.translation - ee)))  # far from the arm
    saved = Pose(tuple(info.translation.tolist()), (0.0, 0.0, 0.0, 1.0))
    assert np.allclose(info.rotation, np.eye(3))  # u_trap's walls are axis-aligned: the saved pose restores it
    try:
        # onto the cells above the dead-lock: a search on the old arrays would miss it
        world.set_obstacle_pose(info.name, Pose(tuple((ee + [0.0, 0.0, 0.06 + info.half[2]]).tolist()),
                                                (0.0, 0.0, 0.0, 1.0)))
        after = graph.search(st.q, params)
        reference = LocalGraph(world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair)
        reference._kernel_inputs = lambda params: None
        _same(after, reference.search(st.q, params))
        assert [c.status for c in after.cells] != [c.status for c in before.cells] or \
            [c.k for c in after.cells] != [c.k for c in before.cells]  # the move changed the search
    finally:
        world.set_obstacle_pose(info.name, saved)
    _same(graph.search(st.q, params), before)


def test_a_cell_with_more_contacts_than_the_kernel_reports_is_evaluated_whole(monkeypatch):
    """A collision cell with more pairs in contact than ``MAX_CONTACTS`` is evaluated the reference way (coal
    over the whole cell). The compiled kernel's own limit is fixed at compile time; lowering the limit the
    caller reads to 0 sends every contact cell there, and the search is still the reference's."""
    from workbench.planner import _cell_kernel as CK

    problem, st = _deadlock(SCENES / "paper_insertion.toml")  # its level-1 graph has a cell in contact
    params = problem.params.replace(graph_max_level=1)
    whole = []
    original = LocalGraph.evaluate
    monkeypatch.setattr(CK, "MAX_CONTACTS", 0)
    monkeypatch.setattr(LocalGraph, "evaluate",
                        lambda self, q, params, zeta=None, **kw: whole.append(kw.get("inputs") is None)
                        or original(self, q, params, zeta, **kw))
    compiled = _search(problem, st, params, reference=False)
    assert whole.count(True) >= 1  # a contact cell went to the whole evaluation (the centre's has inputs)
    monkeypatch.setattr(LocalGraph, "evaluate", original)
    _same(compiled, _search(problem, st, params, reference=True))


def test_what_gjk_cannot_decide_goes_to_the_reference(trap_deadlock):
    """Every obstacle marked a shape the kernel does not know: every cell whose test meets one is evaluated by
    the reference, and the search is the reference's."""
    from workbench.collision import _gjk_kernel as GK

    problem, st = trap_deadlock
    params = problem.params.replace(graph_max_level=1)
    ref = _search(problem, st, params, reference=True)
    kind = problem.world.narrow.kind  # the array the kernel reads
    saved = kind.copy()
    calls = []
    original = LocalGraph._cell
    try:
        kind[[info.geom_id for info in problem.world.obstacle_info]] = GK.OTHER
        LocalGraph._cell = lambda self, *a, **k: calls.append(a[0]) or original(self, *a, **k)
        compiled = _search(problem, st, params, reference=False)
    finally:
        LocalGraph._cell = original
        kind[:] = saved
    assert len(calls) >= 20  # nearly every cell meets an obstacle in its tests
    _same(compiled, ref)


@pytest.mark.parametrize("spec", [SCENES / "u_trap.toml", f"{ROOT / 'tests/data/mbm/box.json'}#box/1"],
                         ids=["u_trap", "box_1"])
def test_the_segment_contact_test_is_coals_collision_test(spec):
    """``contact`` (the segment test and ``world.in_collision``: its GJK stopping at the first pair in contact)
    says BLOCKED exactly where coal's test reports a collision (``world.coal_in_collision``), over
    configurations around the dead-lock, many of them in contact. Among boxes and the Panda's hulls GJK decides
    every pair: nothing is UNKNOWN."""
    from workbench.collision import _proximity_kernel as PK
    from workbench.planner import _cell_kernel as CK

    problem, st = _deadlock(spec)
    graph = LocalGraph(problem.world, problem.q_start, problem.q_goal, d_s_pair=st.d_s_pair)
    chain, _, _, _, _, broad, narrow = graph._kernel_inputs(problem.params)
    rng = np.random.default_rng(7)
    robot = problem.world.robot
    outcomes = {CK._CLEAR: 0, CK._BLOCKED: 0, CK._UNKNOWN: 0}
    for _ in range(300):
        q = np.clip(st.q + rng.normal(0.0, 0.25, st.q.shape), robot.q_lower, robot.q_upper)
        got = PK.contact(np.ascontiguousarray(q), chain, broad, narrow)
        outcomes[got] += 1
        assert got != CK._UNKNOWN and (got == CK._BLOCKED) == problem.world.coal_in_collision(q), q
        assert problem.world.in_collision(q) == (got == CK._BLOCKED)  # the world's check runs this test
    assert outcomes[CK._BLOCKED] >= 30 and outcomes[CK._CLEAR] >= 30, outcomes


def test_a_base_touching_an_obstacle_keeps_the_reference_path(panda):
    """The fixed base in contact with an obstacle is a collision at every configuration (``world.in_collision``);
    the kernel checks moving pairs only, so the graph then keeps the reference cells."""
    base = Obstacle("plinth", Shape("box", size=(0.3, 0.3, 0.1)), Pose((0.0, 0.0, 0.02), (0.0, 0.0, 0.0, 1.0)))
    far = Obstacle("far", Shape("box", size=(0.2, 0.2, 0.2)), Pose((0.6, 0.4, 0.3), (0.0, 0.0, 0.0, 1.0)))
    touching, clear = World(panda, (base, far)), World(panda, (far,))
    assert touching.static_collision() and not clear.static_collision()
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    assert touching.in_collision(q) and not clear.in_collision(q)
    from workbench.planner.params import PlannerParams

    params = PlannerParams()
    assert LocalGraph(touching, q, q + 0.5)._kernel_inputs(params) is None
    assert LocalGraph(clear, q, q + 0.5)._kernel_inputs(params) is not None


@pytest.mark.parametrize("module", ["workbench.planner._cell_kernel", "workbench.collision._proximity_kernel",
                                    "workbench.planner._displacement_kernel"])
def test_a_changed_dependency_empties_the_kernels_disk_cache(monkeypatch, tmp_path, module):
    """numba keys a function's disk cache on its own file: the digest of the kernels it calls is kept beside
    it, and a different digest empties the cache before first use (else an updated GJK would not run)."""
    import importlib

    mod = importlib.import_module(module)
    flushed = []
    for fn in mod.CACHED:
        monkeypatch.setattr(fn._cache, "flush", lambda fn=fn: flushed.append(fn))
        monkeypatch.setattr(fn._cache, "_cache_path", str(tmp_path))
    stamp = tmp_path / f"{module.rsplit('.', 1)[1]}.dependencies"
    stamp.write_text("an older digest")
    mod._flush_if_dependencies_changed()
    assert len(flushed) == len(mod.CACHED) >= 1 and stamp.read_text() != "an older digest"
    mod._flush_if_dependencies_changed()  # the same sources: nothing to empty
    assert len(flushed) == len(mod.CACHED)
