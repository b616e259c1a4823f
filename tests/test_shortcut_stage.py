"""The shortcut stage: every method's path is shortened before export (certified straight segments, budgets in
checks), the raw path stays available, ``shortcut=off`` exports the planner's own path, and what is exported is
what the dense verifier accepted."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.planner.run import plan
from workbench.planner.joint_path import path_length
from workbench.problem import load_problem

from conftest import DATA, SCENES


@pytest.fixture(scope="module")
def u_trap():
    return load_problem(SCENES / "u_trap.toml")


def _exported(result) -> np.ndarray:
    points = result.document["joint_trajectory"]["points"]
    return np.array([p["positions"] for p in points])


@pytest.mark.parametrize("method", ["full", "escape"])
def test_the_exported_path_is_shortened_and_verified(u_trap, method):
    result = plan(u_trap, method=method)
    assert result.success and result.verification.ok, result.reason
    raw, path = result.raw_path, result.path
    st = result.stats
    assert st["raw_path_length_rad"] == pytest.approx(path_length(raw))
    assert st["path_length_rad"] == pytest.approx(path_length(path)) and st["path_length_rad"] < st["raw_path_length_rad"]
    assert np.array_equal(path[0], u_trap.q_start) and np.array_equal(path[-1], u_trap.q_goal)
    assert float(np.max(np.abs(np.diff(path, axis=0)))) <= result.stepper.params.step_rad + 1e-9
    assert st["shortcut_queries"] > 0 and st["plan_time_s"] >= st["shortcut_time_s"] > 0.0
    exported = _exported(result)  # the file holds the shortened path (and the points the exporter adds)
    assert path_length(exported) <= st["path_length_rad"] + 1e-6
    assert np.allclose(exported[0], u_trap.q_start) and np.allclose(exported[-1], u_trap.q_goal)


def test_shortcut_off_exports_the_planners_own_path(u_trap):
    result = plan(u_trap, method="full", params=u_trap.params.replace(shortcut="off"))
    assert result.success
    assert np.array_equal(result.path, result.raw_path)
    assert "raw_path_length_rad" not in result.stats and "shortcut_time_s" not in result.stats
    assert result.stats["path_length_rad"] == pytest.approx(path_length(result.raw_path))


def test_the_stage_counts_checks_not_seconds(u_trap):
    """Bounded by distance queries (shortcut_queries), not by a clock: the same plan gives the same path."""
    params = u_trap.params.replace(shortcut_queries=150)
    a, b = (plan(u_trap, method="full", params=params, verify=False) for _ in range(2))
    assert a.stats["shortcut_queries"] <= 150 + 60  # the budget, plus the segment in progress when it ran out
    assert a.path.shape == b.path.shape and np.array_equal(a.path, b.path)
    more = plan(u_trap, method="full", params=u_trap.params.replace(shortcut_queries=0), verify=False)
    assert more.stats["path_length_rad"] <= a.stats["path_length_rad"] + 1e-9


def test_the_stages_budgets_keep_their_former_names(u_trap):
    p = u_trap.params.with_strings(["escape_shortcut_attempts=12", "escape_shortcut_queries=90"])
    assert (p.shortcut_attempts, p.shortcut_queries) == (12, 90)
    with pytest.raises(Exception, match="shortcut"):
        u_trap.params.with_strings(["shortcut=maybe"])


def test_the_bending_pass_shortens_around_an_obstacle_within_its_iterations():
    """A ``full`` path on a box problem detours around the lid; the bending pass (local runs between two points of
    the path, where the straight segment is not clear) makes it shorter than the straight shortcuts alone, within
    its iteration budget, and the result verifies."""
    problem = load_problem(f"{DATA}/mbm/box.json#box/3")
    straight_only = plan(problem, method="full", params=problem.params.replace(shortcut_run_iterations=0))
    bent = plan(problem, method="full", params=problem.params.replace(shortcut_run_iterations=300))
    assert straight_only.success and bent.success, (straight_only.reason, bent.reason)
    assert straight_only.stats["shortcut_run_iterations"] == 0
    assert 0 < bent.stats["shortcut_run_iterations"] <= 300
    assert bent.stats["path_length_rad"] < 0.5 * straight_only.stats["path_length_rad"]
    assert np.array_equal(bent.path[0], problem.q_start) and np.array_equal(bent.path[-1], problem.q_goal)
    assert float(np.max(np.abs(np.diff(bent.path, axis=0)))) <= problem.params.step_rad + 1e-9


def test_the_bending_budget_is_bounded_per_radian_of_excess(u_trap, monkeypatch):
    """The runs' budget is min(shortcut_run_iterations, shortcut_run_iterations_per_rad x the path's excess over
    the straight line start -> goal): a path 0.1 rad longer than that line gets 20 iterations at 200 per rad, a
    long detour the cap, and no excess none."""
    from workbench.planner import shortcut as S

    asked = []
    monkeypatch.setattr(S, "shortcut", lambda path, *a, **k: np.array(path, float))  # the straight pass: no change
    monkeypatch.setattr(S, "bend", lambda path, *a, iterations, **k: (asked.append(iterations), (path, 0))[1])
    q0 = u_trap.q_start
    q1 = q0.copy()
    q1[0] += 1.0

    def detour(excess_rad):  # q0 -> a corner -> q1, longer than |q1 - q0| = 1 rad by excess_rad
        h = np.sqrt(((1.0 + excess_rad) / 2) ** 2 - 0.25)
        mid = 0.5 * (q0 + q1)
        mid[1] += h
        return np.array([q0, mid, q1])

    params = u_trap.params.replace(shortcut_run_iterations=800, shortcut_run_iterations_per_rad=200.0)
    for excess, expected in ((0.1, 20), (10.0, 800)):
        S.shorten(u_trap.world, detour(excess), params, q_start=q0, q_goal=q1)
        assert asked[-1] == expected, (excess, asked)
    n = len(asked)
    S.shorten(u_trap.world, np.array([q0, 0.5 * (q0 + q1), q1]), params, q_start=q0, q_goal=q1)
    assert len(asked) == n  # no excess: the pass is not run
    S.shorten(u_trap.world, detour(10.0), params.replace(shortcut_run_iterations=0), q_start=q0, q_goal=q1)
    assert len(asked) == n  # turned off
