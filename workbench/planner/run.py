"""Run a stepper to the end and package the result: statistics, trajectory document, verification.

A plan counts as a success only when the stepper reached the goal *and* the independent dense verifier
(``workbench.trajectory.verify``) accepts the time-parameterised trajectory: the motion a ROS
joint_trajectory_controller executes from it (the quintic of each interval) and the straight segments.
``finish`` is the single path from a reached stepper to a document: the shortcut stage (``shortcut.py``, unless
``shortcut = "off"``), the time parameterisation, the verifier. The stage's time counts as planning time, as a
sampling planner's simplification does. The benchmark's RRTConnect peer uses the same ``build_document`` +
``verify_document`` pair.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from workbench.errors import TrajectoryError
from workbench.planner.params import PlannerParams
from workbench.planner.snapshot import REACHED, Snapshot
from workbench.planner.drivers import make_stepper
from workbench.planner.shortcut import shorten
from workbench.planner._surface import PlanStepper
from workbench.problem import Problem
from workbench.trajectory.export import build_document
from workbench.trajectory.verify import Verification, verify_document


@dataclass
class PlanResult:
    success: bool
    reason: str
    stats: dict[str, Any]
    document: dict[str, Any] | None
    verification: Verification | None
    stepper: PlanStepper
    path: np.ndarray | None = None  # the exported path (rad): the stepper's, shortened unless shortcut = "off"

    @property
    def raw_path(self) -> np.ndarray:
        """The planner's own path (rad), before the shortcut stage."""
        return np.array(self.stepper.path)


def statistics(stepper: PlanStepper) -> dict[str, Any]:
    path = np.array(stepper.path)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
    its = stepper.iteration_times_ms
    n = max(stepper.iteration, 1)
    return {
        "mode": stepper.snapshot.mode,
        "iterations": stepper.iteration,
        "deadlocks": stepper.deadlocks,
        "subgoals": stepper.subgoals,
        "relaxed_qps": stepper.relaxed_steps,
        "plan_time_s": stepper.plan_time_s,
        "iteration_time_ms_median": float(np.median(its)) if its else 0.0,
        "graph_search_ms_median": float(np.median(stepper.graph_searches_ms)) if stepper.graph_searches_ms else None,
        "time_per_iteration_ms": {k: v / n for k, v in stepper.timing_totals_ms.items()},
        "path_length_rad": length,
        "waypoints": len(path),
        "min_clearance_m": stepper.min_clearance_m,
    }


def executed_motion_stats(verification: Verification) -> dict[str, Any]:
    """The executed-motion figures the CLI prints and the benchmark summarises (m, rad)."""
    return {"executed_clearance_m": verification.executed_clearance_m,
            "executed_deviation_rad": verification.executed_deviation_rad,
            "executed_deviation_m": verification.executed_deviation_m,
            "executed_verified": verification.ok}


def run_stepper(stepper: PlanStepper, *, callback: Callable[[Snapshot], None] | None = None) -> None:
    stepper.run(callback=callback)


def plan(problem: Problem, *, method: str = "full", params: PlannerParams | None = None,
         callback: Callable[[Snapshot], None] | None = None, verify: bool = True) -> PlanResult:
    problem.require_valid()
    params = params or problem.params
    stepper = make_stepper(problem.world, problem.q_start, problem.q_goal, params=params, method=method)
    run_stepper(stepper, callback=callback)
    return finish(problem, stepper, method=method, verify=verify)


def finish(problem: Problem, stepper: PlanStepper, *, method: str, verify: bool = True) -> PlanResult:
    stats = statistics(stepper)
    snap = stepper.snapshot
    reached = snap.mode == REACHED
    document = None
    verification = None
    reason = snap.reason
    path = np.array(stepper.path)
    if reached and stepper.params.shortcut == "on":
        short = shorten(problem.world, path, stepper.params, q_start=problem.q_start, q_goal=problem.q_goal)
        path = short.path
        stats.update(raw_path_length_rad=short.raw_length_rad, path_length_rad=short.length_rad,
                     waypoints=len(path), shortcut_time_s=short.time_s, shortcut_queries=short.queries,
                     shortcut_run_iterations=short.run_iterations,
                     plan_time_s=stats["plan_time_s"] + short.time_s)
        stats["min_clearance_m"] = min(problem.world.clearance(q)[0] for q in path)  # of the exported path, m
    if reached:
        t0 = time.perf_counter()
        try:
            document = build_document(world=problem.world, path=path, method=method,
                                      params=stepper.params, source=problem.scene.source, q_start=problem.q_start,
                                      q_goal=problem.q_goal, events=stepper.events, statistics=stats)
        except TrajectoryError as exc:  # no timing whose executed motion follows the path: not a success
            reason = f"reached, but no executable trajectory: {exc}"
            stats.update(success=False, reason=reason)
            return PlanResult(False, reason, stats, None, None, stepper, path)
        stats["time_parameterization_s"] = time.perf_counter() - t0
        traj_points = document["joint_trajectory"]["points"]
        last = traj_points[-1]["time_from_start"]
        stats["duration_s"] = last["sec"] + 1e-9 * last["nanosec"]
        stats["points"] = len(traj_points)  # timed points: the planner's waypoints densified for the controller
        if verify:
            t0 = time.perf_counter()
            verification = verify_document(document)
            stats["verify_time_s"] = time.perf_counter() - t0
            document["verification"] = verification.as_dict()
            stats.update(executed_motion_stats(verification))
            if not verification.ok:
                reason = "reached, but the dense verifier rejected the path: " + verification.summary()
    success = reached and (verification.ok if verification is not None else not verify)
    stats["success"] = success
    stats["reason"] = reason
    return PlanResult(success, reason, stats, document, verification, stepper, path)
