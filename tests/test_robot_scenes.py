"""One shipped scene per advertised arm besides the Panda: a small cluttered cell where the constraints
method dead-locks and the full method reaches the goal, with a verified trajectory."""

from __future__ import annotations

import pytest

from workbench.problem import load_problem

from conftest import SCENES

ROBOT_SCENES = {"ur5": "ur5_shelf.toml", "ur10": "ur10_bay.toml", "xarm7": "xarm7_window.toml",
                "kinova": "kinova_box.toml"}


@pytest.mark.parametrize("robot, scene", sorted(ROBOT_SCENES.items()))
def test_scene_is_valid_for_its_robot_and_in_the_picker(robot, scene):
    from workbench.gui._app import scene_files

    problem = load_problem(SCENES / scene)
    assert problem.world.robot.name == robot
    assert problem.start.valid and problem.goal.valid, (problem.start.reason(), problem.goal.reason())
    # Start and goal clear of everything by more than the security distance: the cell is tight, not broken.
    assert min(problem.start.clearance_m, problem.goal.clearance_m) > problem.params.d_s_m
    assert scene in scene_files()


@pytest.mark.slow
@pytest.mark.parametrize("robot, scene", sorted(ROBOT_SCENES.items()))
def test_constraints_deadlocks_and_full_reaches(robot, scene):
    from workbench.planner.run import plan

    problem = load_problem(SCENES / scene)
    baseline = plan(problem, method="constraints", verify=False)
    assert not baseline.success and "dead-lock" in baseline.reason, baseline.reason
    full = plan(problem, method="full")
    print(f"{scene}: constraints {baseline.reason} after {baseline.stats['iterations']} iterations; full "
          f"{full.reason} after {full.stats['iterations']} iterations, {full.stats['deadlocks']} dead-locks")
    assert full.success, full.reason
    assert full.verification is not None and full.verification.ok
    assert full.stats["min_clearance_m"] > 0.0
