"""Local runs: constraints-method runs (section 2.1 of the paper) from one configuration toward another.

A run is a sequence of ``LocalStep``s (``planner/local_step.py``, the stepper's own step: proximity, the velocity
dampers of eq. 4-5 and the joint-limit dampers stacked, the QP of eq. 3 toward the straight C-space line to its
target, eq. 2 and 6) without the snapshot and detector overhead, so that escape's tree (``escape/``) can afford
thousands of short runs, and the shortcut stage (``shortcut.py``) can bend a shortcut around an obstacle. The damper lets a run slide along an obstacle instead of stopping at the first contact; a run ends when it
reaches its target, when it stops progressing (a dead-lock), when its iteration budget is spent, or when a QP had
to be relaxed (a relaxed step may violate a damper: never kept).

With ``facet=True`` a run's displacement is the paper's two-displacement step (eq. 7-8), as ``full``'s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from workbench._numba import kernel_module
from workbench.collision import proximity as _prox
from workbench.errors import NoSolutionFound
from workbench.planner.displacement import FacetSwitchDisplacement, GoalDisplacement
from workbench.planner.joint_path import densify
from workbench.planner.local_step import LocalStep
from workbench.planner.segment_checker import SegmentChecker

RUNNING, REACHED, STALLED, BUDGET, BLOCKED = "running", "reached", "stalled", "budget", "blocked"
# A step that ends within this of a point cloud's tile is certified whole (conservative advancement, margin 0):
# over a voxel staircase the damper's linearisation can let a step graze a cube between two clear configurations
CLOUD_STEP_NEAR_M = 0.005
CLOUD_STEP_QUERIES = 64  # distance queries a certification may take; beyond, the step counts as blocked
RUN_TIMINGS = ("proximity", "facet", "qp", "displacement", "run")  # the parts a run's time is split into:
# StepOutput's for an iteration made in Python, "run" for iterations of the compiled run (all parts in one call)
_kernel = kernel_module("workbench.planner._local_run_kernel")  # None: every iteration in Python


def _distance_rad(a: np.ndarray, b: np.ndarray) -> float:
    """||a - b|| (rad), the squares summed in joint order, as the compiled run sums them (numpy's norm sums in
    another order, which can differ in the last bit and so decide a stall test otherwise)."""
    s = 0.0
    for v in (a - b).tolist():  # (not sum(): from Python 3.12 it adds floats with compensation)
        s += v * v
    return math.sqrt(s)


class Straight:
    """A straight joint segment the checker certified, in the place of a run (same attributes the stepper reads):
    reached at once, its path the segment resampled at ``step_rad`` per joint."""

    status = REACHED
    done = True
    iterations = 0
    relaxed = 0
    last_pairs = None
    last_dq = None
    straight = True

    def __init__(self, q_from: np.ndarray, q_to: np.ndarray, step_rad: float):
        self.q = np.array(q_to, float)
        self.target = self.q
        self.path = list(densify(np.array([q_from, q_to], float), step_rad))
        self.timings_ms = dict.fromkeys(RUN_TIMINGS, 0.0)

    def advance(self, calls: int) -> int:
        return 0


class Connector:
    """Everything a run needs that does not change during a plan (one per problem and parameter set)."""

    def __init__(self, world, q_start: np.ndarray, q_goal: np.ndarray, params, *, facet: bool = False,
                 stall_window: int = 8, stall_progress_ratio: float = 0.25, qp_solver: str = ""):
        self.world = world
        self.params = params.replace(qp_solver=qp_solver) if qp_solver and qp_solver != params.qp_solver else params
        self.facet = facet
        self.stall_window = int(stall_window)
        self.stall_progress_ratio = float(stall_progress_ratio)
        # The stepper's step, security distances included (one rule for the real start and goal, used by every
        # run of the plan). No sweep clamp: a run undoes a step whose next query finds a penetration, and checks
        # its last configuration (``Run._end_check``).
        displacement = FacetSwitchDisplacement() if facet else GoalDisplacement()
        self.local = LocalStep(world, q_start, q_goal, self.params, displacement=displacement, sweep_clamp=False)
        self.cloud_obstacles = np.array([info.shape is None for info in world.obstacle_info], dtype=bool)
        self.step_checker = (SegmentChecker(world, margin_m=0.0, max_queries=CLOUD_STEP_QUERIES)
                             if self.cloud_obstacles.any() else None)
        # The compiled run (``_local_run_kernel``) makes the iterations of the plain step (the goal displacement,
        # the compiled projection) on a chain robot; it hands back a step that ends near a point cloud's tile
        # (``cloud_pair``: the world pairs of a robot part and a tile). Another step runs in Python.
        self.compiled = (_kernel is not None and _prox._proximity_kernel is not None and world.chain is not None
                         and getattr(world, "packed", None) is not None and not facet
                         and self.params.qp_solver == "active_set")
        obstacle = world.pair_obstacle
        self.cloud_pair = (obstacle >= 0) & self.cloud_obstacles[np.maximum(obstacle, 0)] if len(
            self.cloud_obstacles) else np.zeros(len(obstacle), bool)

    def step_clear(self, a: np.ndarray, b: np.ndarray, pairs) -> bool:
        """Is the step a -> b clear, given the pairs at b? Certified when b is within CLOUD_STEP_NEAR_M of a
        point cloud's tile, else taken as the damper leaves it."""
        if self.step_checker is None or not len(pairs):
            return True
        if not np.any(self.cloud_pair[pairs.pair] & (pairs.d < CLOUD_STEP_NEAR_M)):
            return True
        return self.step_checker.segment_free(a, b)

    @property
    def d_s_pair(self) -> np.ndarray:
        return self.local.d_s_pair

    def run(self, q_from: np.ndarray, q_to: np.ndarray, max_iterations: int) -> "Run":
        return Run(self, np.array(q_from, float), np.array(q_to, float), int(max_iterations))


@dataclass
class Run:
    connector: Connector
    q: np.ndarray
    target: np.ndarray
    max_iterations: int
    path: list = field(default_factory=list)  # configurations visited, the first one included
    status: str = RUNNING
    iterations: int = 0
    relaxed: int = 0
    min_distance_m: float = float("inf")  # the smallest pair distance at the configurations kept, m
    last_pairs: object = None  # the PairSet of the last step's proximity
    last_seen_m: float = float("inf")  # the smallest pair distance the last ``advance`` saw (an undone step's too), m
    last_dq: np.ndarray | None = None
    timings_ms: dict = field(default_factory=lambda: dict.fromkeys(RUN_TIMINGS, 0.0))  # ms

    def __post_init__(self):
        self.path = [self.q.copy()]
        self._dist = [_distance_rad(self.q, self.target)]
        if np.max(np.abs(self.q - self.target)) < self.connector.params.goal_tolerance_rad:
            self.status = REACHED

    @property
    def done(self) -> bool:
        return self.status != RUNNING

    @property
    def reached(self) -> bool:
        return self.status == REACHED

    def step(self) -> str:
        """One iteration; returns the status afterwards."""
        self.advance(1)
        return self.status

    def advance(self, calls: int) -> int:
        """At most ``calls`` iterations (each one ``step``: an iteration, or the check that ends the run), in one
        compiled call when the connector allows it (``_local_run_kernel``, the same arithmetic), an iteration it
        hands back made here; returns the calls made (0 when the run was already done)."""
        made = 0
        seen = float("inf")
        while made < calls and not self.done:
            if self.connector.compiled:
                k, seen_k = self._advance_compiled(calls - made)
                made += k
                seen = min(seen, seen_k)
                if self.done or made >= calls:
                    break
            self._step_python()  # one iteration the compiled run handed back, or every one without it
            made += 1
            if self.last_pairs is not None:
                seen = min(seen, self.last_pairs.min_distance)
        self.last_seen_m = seen
        return made

    def _advance_compiled(self, calls: int) -> tuple[int, float]:
        """(calls made, the smallest pair distance seen) by the compiled run; the run's state follows it, as if
        ``_step_python`` had made those iterations."""
        c = self.connector
        p, local, world = c.params, c.local, c.world
        calls = min(calls, self.max_iterations - self.iterations + 1)  # (the budget's end, and its check)
        tail = self._dist[-(c.stall_window + 1):]  # what the stall test reads of the distances so far
        n0 = len(tail)
        dists = np.empty(n0 + calls)
        dists[:n0] = tail
        tk = time.perf_counter()
        (outcome, made, iterations, Q, n_dists, min_kept, min_seen, dq, H, keep, d, p1, n_u, p2, J1, J2,
         grad) = _kernel.advance(self.q, self.target, world.packed.F, world.packed.I, float(p.d_i_m),
                                 float(p.xi_m), local.security.pair_m, world.robot.q_lower, world.robot.q_upper,
                                 float(p.joint_xi_rad), float(p.joint_d_i_rad), local.limit_damper.d_s_joint_rad,
                                 float(p.step_rad), float(p.goal_tolerance_rad), c.stall_window,
                                 c.stall_progress_ratio, self.max_iterations, self.iterations, dists, n0, calls,
                                 c.cloud_pair, CLOUD_STEP_NEAR_M)
        self.timings_ms["run"] += (time.perf_counter() - tk) * 1e3
        if outcome == _kernel.HAND_OFF and made == 0:
            return 0, float("inf")
        self.path.extend(Q)
        self._dist.extend(dists[n0:n_dists].tolist())
        self.iterations += iterations
        self.min_distance_m = min(self.min_distance_m, min_kept)
        if iterations:
            self.last_dq = dq
        if Q.shape[0]:
            self.q = Q[-1].copy()
        if outcome != _kernel.HAND_OFF:  # the last query's rows are sound (a hand-off's: this iteration redoes it)
            self.last_pairs = _prox.rows_pair_set(world, keep, d, p1, p2, n_u, J1, J2, grad, H, features=False)
        if outcome == _kernel.REACHED:
            self.status = REACHED
        elif outcome == _kernel.STALLED:
            self.status = STALLED
        elif outcome == _kernel.BUDGET:
            self.status = BUDGET
        elif outcome == _kernel.UNDO:
            self._undo()
        elif outcome == _kernel.BLOCKED:
            self.status = BLOCKED
        if self.status in (REACHED, STALLED, BUDGET):
            self._end_check()
        return made, min_seen

    def _step_python(self) -> str:
        """One iteration in Python (the reference form of the compiled run)."""
        c = self.connector
        p = c.params
        tp = time.perf_counter()
        pairs = c.local.pairs(self.q)
        self.timings_ms["proximity"] += (time.perf_counter() - tp) * 1e3
        self.last_pairs = pairs
        if self.iterations and len(pairs) and (pairs.min_distance < 0.0
                                               or not c.step_clear(self.path[-2], self.q, pairs)):
            # The last step went further than the pairs in influence could see (a pair beyond d_i at the previous
            # configuration, with a step that moves a link more than d_i), or grazed a cloud between two clear
            # configurations: undo it, the run ends there.
            self._undo()
            return self.status
        if len(pairs):
            self.min_distance_m = min(self.min_distance_m, pairs.min_distance)
        try:
            sol = c.local(self.q, pairs, self.target)
        except NoSolutionFound:
            self.status = BLOCKED
            return self.status
        for k, v in sol.timings_ms.items():
            self.timings_ms[k] += v
        self.iterations += 1
        if sol.relaxed or not np.all(np.isfinite(sol.dq)):
            self.relaxed += int(sol.relaxed)
            self.status = BLOCKED  # a relaxed step may break a damper: the run ends where it stood
            return self.status
        self.last_dq = sol.dq
        self.q = self.q + sol.dq
        if np.max(np.abs(self.q - self.target)) < p.goal_tolerance_rad:
            self.q = self.target.copy()
            self.path.append(self.q.copy())
            self.status = REACHED
            self._end_check()
            return self.status
        self.path.append(self.q.copy())
        self._dist.append(_distance_rad(self.q, self.target))
        w = c.stall_window
        # Stalled: over the window, less progress than ratio x window x step, or (close to the target, where
        # that much progress is not even possible) less than ratio x the distance left at the window's start.
        if len(self._dist) > w and (self._dist[-1 - w] - self._dist[-1]
                                    < c.stall_progress_ratio * min(w * p.step_rad, self._dist[-1 - w])):
            self.status = STALLED
        elif self.iterations >= self.max_iterations:
            self.status = BUDGET
        if self.done:
            self._end_check()
        return self.status

    def _undo(self) -> None:
        self.path.pop()
        self.q = self.path[-1].copy()
        self.status = BLOCKED

    def _end_check(self) -> None:
        """The last configuration was not seen by a proximity query: check it before it becomes a node."""
        c = self.connector
        if len(self.path) > 1 and (c.world.in_collision(self.q)
                                   or (c.step_checker is not None
                                       and not c.step_clear(self.path[-2], self.q, c.local.pairs(self.q)))):
            self._undo()
