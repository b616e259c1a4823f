"""The compiled local run (``planner/_local_run_kernel``) makes the iterations of the Python form to the last digit:
the same statuses, iteration counts, configurations and clearances, the same last proximity, on runs that reach,
stall, hit their budget or undo a step; an iteration it cannot decide (a pair left to coal) is handed back to the
Python form, and the run still comes out the same."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.planner import local_run
from workbench.planner.local_run import Connector
from workbench.problem import load_problem

from conftest import DATA, SCENES

pytestmark = pytest.mark.skipif(local_run._kernel is None, reason="compiled kernels switched off (WORKBENCH_NO_NUMBA)")


def _run(connector, a, b, *, compiled: bool, max_iterations: int = 150):
    connector.compiled = compiled
    run = connector.run(a, b, max_iterations)
    if compiled:
        while not run.done:
            run.advance(10_000)
    else:
        seen = float("inf")
        while not run.done:
            run._step_python()
            seen = min(seen, run.last_pairs.min_distance)
        run.last_seen_m = seen  # what one advance() over the whole run records: the smallest distance it saw
    return run


def _same(r1, r2) -> None:
    assert (r1.status, r1.iterations, r1.relaxed) == (r2.status, r2.iterations, r2.relaxed)
    assert len(r1.path) == len(r2.path) and np.array_equal(np.array(r1.path), np.array(r2.path))
    assert np.array_equal(r1.q, r2.q)
    assert r1.min_distance_m == r2.min_distance_m
    assert r1._dist == r2._dist and r1.last_seen_m == r2.last_seen_m
    assert (r1.last_pairs is None) == (r2.last_pairs is None)
    if r1.last_pairs is not None:
        assert np.array_equal(r1.last_pairs.pair, r2.last_pairs.pair)
        assert np.array_equal(r1.last_pairs.d, r2.last_pairs.d)
        assert np.array_equal(r1.last_pairs.grad, r2.last_pairs.grad)


def _pairs_of_runs(problem, rng, n: int):
    lo, hi = problem.world.robot.q_lower, problem.world.robot.q_upper
    out = []
    while len(out) < n:
        a = problem.q_start if len(out) % 3 == 0 else rng.uniform(lo, hi)
        if problem.world.in_collision(a):
            continue
        b = problem.q_goal if len(out) % 2 == 0 else rng.uniform(lo, hi)
        out.append((a, b))
    return out


def _hand_offs_in_same_runs(problem, connector, *, seed: int, monkeypatch) -> int:
    """Twelve runs made in both forms and compared (``_same``); returns how many iterations the compiled form
    handed back to Python."""
    handed = []
    real = local_run.Run._step_python
    for a, b in _pairs_of_runs(problem, np.random.default_rng(seed), 12):
        python = _run(connector, a, b, compiled=False)
        monkeypatch.setattr(local_run.Run, "_step_python", lambda self: (handed.append(1), real(self))[1])
        compiled = _run(connector, a, b, compiled=True)
        monkeypatch.setattr(local_run.Run, "_step_python", real)
        _same(compiled, python)
    return len(handed)


@pytest.mark.parametrize("spec", [str(SCENES / "u_trap.toml"), f"{DATA}/mbm/box.json#box/3"])
def test_the_compiled_run_is_the_python_run(spec):
    problem = load_problem(spec)
    connector = Connector(problem.world, problem.q_start, problem.q_goal, problem.params, stall_window=5)
    assert connector.compiled
    rng = np.random.default_rng(3)
    statuses = set()
    for a, b in _pairs_of_runs(problem, rng, 60):
        compiled = _run(connector, a, b, compiled=True)
        python = _run(connector, a, b, compiled=False)
        _same(compiled, python)
        statuses.add(compiled.status)
    assert {local_run.REACHED, local_run.STALLED} <= statuses  # both endings were compared


def test_undone_steps_end_both_forms_alike():
    """Steps of 0.4 rad with an influence distance of 2 cm: a step often goes through a pair the last query could
    not see, which the next query finds in penetration (the undo), or the projection hands to Python."""
    problem = load_problem(f"{DATA}/mbm/box.json#box/3")
    params = problem.params.replace(step_rad=0.4, d_i_m=0.02, d_s_m=0.005)
    connector = Connector(problem.world, problem.q_start, problem.q_goal, params, stall_window=5)
    rng = np.random.default_rng(8)
    statuses = []
    for a, b in _pairs_of_runs(problem, rng, 40):
        compiled = _run(connector, a, b, compiled=True)
        python = _run(connector, a, b, compiled=False)
        _same(compiled, python)
        statuses.append(compiled.status)
    assert statuses.count(local_run.BLOCKED) >= 3, statuses


def test_a_budget_ends_both_forms_at_the_same_iteration():
    problem = load_problem(SCENES / "u_trap.toml")
    connector = Connector(problem.world, problem.q_start, problem.q_goal, problem.params, stall_window=5)
    compiled = _run(connector, problem.q_start, problem.q_goal, compiled=True, max_iterations=7)
    python = _run(connector, problem.q_start, problem.q_goal, compiled=False, max_iterations=7)
    _same(compiled, python)
    assert compiled.status == local_run.BUDGET and compiled.iterations == 7


def test_step_is_one_iteration_of_the_compiled_run():
    """``Run.step`` (what the page's stepper calls) is ``advance(1)``: step after step gives the whole run."""
    problem = load_problem(SCENES / "u_trap.toml")
    connector = Connector(problem.world, problem.q_start, problem.q_goal, problem.params, stall_window=5)
    whole = _run(connector, problem.q_start, problem.q_goal, compiled=True)
    connector.compiled = True
    run = connector.run(problem.q_start, problem.q_goal, 150)
    calls = 0
    while not run.done:
        iterations = run.iterations
        run.step()
        calls += 1
        assert run.iterations - iterations <= 1
        assert run.last_pairs is not None and run.last_seen_m == run.last_pairs.min_distance
    _same(run, whole)
    assert calls >= run.iterations


def test_an_iteration_the_kernel_leaves_to_coal_is_made_in_python(monkeypatch):
    """An obstacle whose shape the compiled narrow phase leaves to coal: the kernel hands those iterations back,
    Python makes them, and the run is the Python form's."""
    from workbench.collision import _shape_kinds

    problem = load_problem(SCENES / "u_trap.toml")
    world = problem.world
    for info in world.obstacle_info:
        world.narrow.kind[info.geom_id] = _shape_kinds.OTHER  # a view into the packed buffers: the kernels see it
    connector = Connector(world, problem.q_start, problem.q_goal, problem.params, stall_window=5)
    assert _hand_offs_in_same_runs(problem, connector, seed=5, monkeypatch=monkeypatch)  # the hand-off ran


def test_a_step_ending_near_a_point_cloud_is_certified_in_python(tmp_path, monkeypatch):
    """On a point cloud the compiled run hands back each step that ends within CLOUD_STEP_NEAR_M of a tile (the
    Python form certifies it, ``Connector.step_clear``): the runs are the Python form's, and the hand-off ran."""
    from workbench.problem import load_scene
    from workbench.scene.cloud_form import cloud_scene

    spec = f"{DATA}/mbm/box.json#box/3"
    scene = cloud_scene(load_scene(spec), density_per_m2=10_000.0, resolution_m=0.02, cloud_path=tmp_path / "c.npy")
    problem = load_problem(spec, scene=scene)
    connector = Connector(problem.world, problem.q_start, problem.q_goal, problem.params, stall_window=5)
    assert connector.compiled and connector.step_checker is not None and connector.cloud_pair.any()
    assert _hand_offs_in_same_runs(problem, connector, seed=2, monkeypatch=monkeypatch)
