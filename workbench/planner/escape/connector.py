"""The local connector: constraints-method runs (section 2.1 of the paper) from one configuration toward another.

A run is the QP of eq. 3 toward the straight C-space line to its target (eq. 2, 6) under the velocity dampers of
eq. 4-5, the joint-limit dampers and the velocity limits: the same parts as ``Stepper`` (``active_pairs``,
``VelocityDamper``, ``JointLimitDamper``, ``solve_step``), without the snapshot and detector overhead, so that a
tree can afford thousands of short runs. The damper lets a run slide along an obstacle instead of stopping at the
first contact; a run ends when it reaches its target, when it stops progressing (a dead-lock), when its
iteration budget is spent, or when a QP had to be relaxed (a relaxed step may violate a damper: never kept).

With ``facet=True`` a run also applies the paper's two-displacement step (eq. 7-8) on the binding rows, as
``full`` does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from workbench.errors import NoSolutionFound
from workbench.planner.constraints import stack
from workbench.planner.damper import VelocityDamper
from workbench.planner.escape.proximity import PairQuery
from workbench.planner.limits import JointLimitDamper, step_bounds
from workbench.planner.qp import StepQP
from workbench.planner.task import goal_step
from workbench.proximity import active_pairs

RUNNING, REACHED, STALLED, BUDGET, BLOCKED = "running", "reached", "stalled", "budget", "blocked"
BINDING_TOL_M = 1e-5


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
        from workbench.planner.escape.shortcut import densify

        self.q = np.array(q_to, float)
        self.target = self.q
        self.path = list(densify(np.array([q_from, q_to], float), step_rad))
        self.timings_ms = {"proximity": 0.0, "facet": 0.0, "qp": 0.0}

    def step(self) -> str:
        return self.status


class _Free:
    """A step that needed no QP (the unconstrained minimiser is feasible)."""

    __slots__ = ("dq",)
    relaxed = False

    def __init__(self, dq: np.ndarray):
        self.dq = dq


class Connector:
    """Everything a run needs that does not change during a plan (one per problem and parameter set)."""

    def __init__(self, world, q_start: np.ndarray, q_goal: np.ndarray, params, *, facet: bool = False,
                 stall_window: int = 8, stall_progress_ratio: float = 0.25, qp_solver: str = ""):
        self.world = world
        self.params = params
        self.facet = facet
        self.stall_window = int(stall_window)
        self.stall_progress_ratio = float(stall_progress_ratio)
        # The same per-pair security distance as Stepper: a pair already closer than d_s at the start or the
        # goal gets half that clearance, so both ends are feasible (docs/planner.md). Computed once for the real
        # start and goal, and used by every run of the plan.
        n = world.n_pairs
        tight = np.minimum(world.distances(q_start)[:n], world.distances(q_goal)[:n])
        self.d_s_pair = np.minimum(params.d_s_m, np.maximum(0.5 * tight, 0.0))
        self.limit_damper = JointLimitDamper(world.robot.q_lower, world.robot.q_upper, params.joint_xi_rad,
                                             params.joint_d_i_rad, params.joint_d_s_rad)
        self.lower, self.upper = world.robot.q_lower, world.robot.q_upper
        self.query = PairQuery(world, params.d_i_m)
        self._eye = np.eye(world.model.nv)
        self.qp_solver = qp_solver or params.qp_solver
        self.qp_skipped = 0  # steps whose goal step already satisfied every row (the QP's minimiser: no solve)
        self.qp_solved = 0

    def solve(self, dq0, dq_goal, G, h, lb, ub):
        """The step QP (``qp.StepQP``, the stepper's: its relaxation and error handling included)."""
        return StepQP(G, h, lb, ub, solver=self.qp_solver).solve(dq_goal)

    def limit_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``JointLimitDamper.rows`` (scalar d_s), vectorised: rows only for joints within d_i of a limit."""
        ld = self.limit_damper
        to_low, to_high = q - self.lower, self.upper - q
        lo, hi = np.flatnonzero(to_low < ld.d_i_rad), np.flatnonzero(to_high < ld.d_i_rad)
        if not (lo.size or hi.size):
            return self._eye[:0], np.zeros(0)
        d_s = float(ld.d_s_rad)
        k = ld.xi_rad / (ld.d_i_rad - d_s)
        G = np.vstack([-self._eye[lo], self._eye[hi]])
        h = np.concatenate([k * (to_low[lo] - d_s), k * (to_high[hi] - d_s)])
        return G, h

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
    min_distance_m: float = float("inf")
    last_pairs: object = None  # escape.proximity.Pairs (PairSet with facet=True)
    last_dq: np.ndarray | None = None
    timings_ms: dict = field(default_factory=lambda: {"proximity": 0.0, "facet": 0.0, "qp": 0.0})

    def __post_init__(self):
        self.path = [self.q.copy()]
        self._dist = [float(np.linalg.norm(self.q - self.target))]
        if np.max(np.abs(self.q - self.target)) < self.connector.params.goal_tolerance_rad:
            self.status = REACHED

    @property
    def done(self) -> bool:
        return self.status != RUNNING

    def step(self) -> str:
        """One iteration; returns the status afterwards."""
        if self.done:
            return self.status
        c = self.connector
        p = c.params
        world = c.world
        tp = time.perf_counter()
        pairs = active_pairs(world, self.q, p.d_i_m, features=True) if c.facet else c.query(self.q)
        self.timings_ms["proximity"] += (time.perf_counter() - tp) * 1e3
        self.last_pairs = pairs
        if self.iterations and len(pairs) and pairs.min_distance < 0.0:
            # The last step went further than the pairs in influence could see (a pair beyond d_i at the previous
            # configuration, with a step that moves a link more than d_i): undo it, the run ends there.
            self._undo()
            return self.status
        if len(pairs):
            self.min_distance_m = min(self.min_distance_m, pairs.min_distance)
        dq_goal = goal_step(self.q, self.target, p.step_rad)
        tq = time.perf_counter()
        lb, ub = step_bounds(self.q, c.lower, c.upper, p.step_rad)
        if c.facet:
            d_s = c.d_s_pair[pairs.pair] if len(pairs) else np.zeros(0)
            damper = VelocityDamper(pairs, p.xi_m, p.d_i_m, d_s)
            G, h, _ = stack([damper, c.limit_damper], self.q, world.model.nv)
        else:
            # The rows of VelocityDamper (eq. 5) and JointLimitDamper, stacked the same way.
            Gl, hl = c.limit_rows(self.q)
            if len(pairs):
                d_s = c.d_s_pair[pairs.pair]
                G = np.vstack([-pairs.grad, Gl])
                h = np.concatenate([p.xi_m * (pairs.d - d_s) / (p.d_i_m - d_s), hl])
            else:
                G, h = Gl, hl
        try:
            dq0 = np.clip(dq_goal, lb, ub)
            if not c.facet and (not h.size or (np.isfinite(h).all() and np.isfinite(G).all()
                                               and bool(np.all(G @ dq0 <= h)))):
                # The clipped goal step satisfies every row: it is the QP's minimiser (the minimiser over the
                # box alone), no solver call. solve_step returns the same step up to its tolerance.
                sol = _Free(dq0)
                c.qp_skipped += 1
            else:
                sol = c.solve(dq0, dq_goal, G, h, lb, ub)
                c.qp_solved += 1
            if c.facet and len(pairs) and not sol.relaxed:
                sol = self._facet(sol, pairs, d_s, dq_goal, G, h, lb, ub)
        except NoSolutionFound:
            self.status = BLOCKED
            return self.status
        self.timings_ms["qp"] += (time.perf_counter() - tq) * 1e3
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
        self._dist.append(float(np.linalg.norm(self.q - self.target)))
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
        if len(self.path) > 1 and self.connector.world.in_collision(self.q):
            self._undo()

    def _facet(self, sol, pairs, d_s, dq_goal, G, h, lb, ub):
        from workbench.planner.facet_switch import facet_displacement

        p = self.connector.params
        tf = time.perf_counter()
        slack = G[: len(pairs)] @ sol.dq - h[: len(pairs)]
        rows = np.flatnonzero((pairs.obstacle >= 0) & (slack > -BINDING_TOL_M))
        if not rows.size:
            return sol
        _, dq_des, _, _ = facet_displacement(  # eq. 7 and 8, as the stepper's facet displacement
            self.connector.world, pairs, rows, d_s, p.d_i_m, dq_goal, facet_step_m=p.facet_step_m,
            damping=p.jacobian_damping, step_rad=p.step_rad, null_space_weight=p.facet_null_space_goal)
        self.timings_ms["facet"] += (time.perf_counter() - tf) * 1e3
        sol2 = StepQP(G, h, lb, ub, solver=self.connector.qp_solver).solve(dq_des)
        return sol if sol2.relaxed else sol2
