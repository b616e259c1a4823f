"""The stepper: one ``step()`` is one planner iteration and returns an immutable ``Snapshot``.

The command line, the benchmark and the GUI all drive this class; nothing else plans. Parameters are one
``PlannerParams`` object; ``set_params`` may be called from another thread and applies at the next step.

Methods:
  constraints  Faverjon's constraints method (section 2.1): the QP of eq. 3 toward the straight line (eq. 2, 6)
               under the velocity dampers of eq. 4-5, joint-limit dampers and velocity limits. A dead-lock ends it.
  full         The paper's method: eq. 7-8 blend with the facet-switch step, zig-zag detection (3.1), the local
               graph with A* (3.2-3.4), sub-goals, back to the real goal once a sub-goal is reached.
  apf          Khatib's potential field (see ``apf.py``). A dead-lock or a collision ends it.
  lookahead    Beyond the paper: ``full``, except that a candidate sub-goal is accepted only if a short trial
               run of the constraints method from it toward q_f makes progress (the cell is "dead-lock free"
               in the sense of section 3.2, tested rather than assumed). Measured beside ``full``.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from workbench.planner import snapshot as S
from workbench.planner.apf import apf_step
from workbench.planner.constraints import stack
from workbench.planner.damper import VelocityDamper, alpha
from workbench.planner.facet_switch import FacetVectors, blend, facet_switch_steps, facet_vectors
from workbench.planner.limits import JointLimitDamper, step_bounds
from workbench.planner.local_graph import LocalGraph
from workbench.planner.params import METHODS, PlannerParams
from workbench.planner.qp import solve_step
from workbench.planner.task import goal_step
from workbench.planner.zigzag import ZigZagDetector
from workbench.errors import NoSolutionFound, ParameterError
from workbench.proximity import PairSet, active_pairs
from workbench.world import PAIR_KINDS, World


BINDING_TOL_M = 1e-5  # a damper row within this of its bound at the solution is binding


class Stepper:
    def __init__(self, world: World, q_start: np.ndarray, q_goal: np.ndarray, *, params: PlannerParams,
                 method: str = "full"):
        if method not in METHODS:
            raise ParameterError(f"unknown method {method!r} (one of {', '.join(METHODS)})")
        self.world = world
        self.method = method
        self.q_start = np.array(q_start, dtype=float)
        self.q_goal = np.array(q_goal, dtype=float)
        for label, q in (("start", self.q_start), ("goal", self.q_goal)):
            if q.shape != (world.model.nq,) or not np.all(np.isfinite(q)):
                raise ParameterError(f"{label} configuration must be {world.model.nq} finite numbers")
        self._lock = threading.Lock()
        self._pending: PlannerParams | None = None
        self._params = params
        self.q = self.q_start.copy()
        self.path: list[np.ndarray] = [self.q.copy()]
        self.events: list[S.Event] = []
        self.iteration = 0
        self.deadlocks = 0
        self.subgoals = 0
        self.subgoal: np.ndarray | None = None
        self._subgoal_since = 0
        self._tabu: list[np.ndarray] = []
        self._graph = LocalGraph(world, self.q_start, self.q_goal,
                                 accept=self._lookahead_ok if method == "lookahead" else None,
                                 max_accept_checks=params.lookahead_candidates)
        self._deadlock_q: np.ndarray | None = None
        self._t_start: float | None = None
        self.plan_time_s = 0.0
        self.iteration_times_ms: list[float] = []
        self.timing_totals_ms = {"proximity": 0.0, "facet": 0.0, "qp": 0.0, "graph": 0.0}
        self.graph_searches_ms: list[float] = []
        self.min_clearance_m = float("inf")
        self.relaxed_steps = 0
        self._configure()
        pairs = active_pairs(world, self.q, self._params.d_i_m)
        self.min_clearance_m = min(self.min_clearance_m, pairs.min_distance)
        self.snapshot = self._snapshot(S.MOVING, pairs, None, None, [], 0.0, {}, "")

    # ------------------------------------------------------------------------------------------ params
    @property
    def params(self) -> PlannerParams:
        return self._params

    def set_params(self, params: PlannerParams) -> None:
        """Replace the parameters; takes effect at the next step (safe from another thread)."""
        params.validate()
        with self._lock:
            self._pending = params

    def _configure(self) -> None:
        p = self._params
        self.detector = ZigZagDetector(window=p.zigzag_window, net_ratio=p.zigzag_net_ratio,
                                       stall_step_ratio=p.stall_step_ratio, step_rad=p.step_rad,
                                       progress_window=p.progress_window, progress_min_rad=p.progress_min_rad)
        # A pair already closer than d_s at the start or the goal gets half that clearance as its own security
        # distance, so the start is feasible and the goal reachable (documented in docs/planner.md).
        d_start = self.world.distances(self.q_start)[: self.world.n_pairs]
        d_goal = self.world.distances(self.q_goal)[: self.world.n_pairs]
        tight = np.minimum(d_start, d_goal)
        self.d_s_pair = np.minimum(p.d_s_m, np.maximum(0.5 * tight, 0.0))
        self.limit_damper = JointLimitDamper(self.world.robot.q_lower, self.world.robot.q_upper, p.joint_xi_rad,
                                             p.joint_d_i_rad, p.joint_d_s_rad)

    @property
    def done(self) -> bool:
        return self.snapshot.done

    @property
    def target(self) -> np.ndarray:
        return self.q_goal if self.subgoal is None else self.subgoal

    # ------------------------------------------------------------------------------------------ stepping
    def step(self) -> S.Snapshot:
        if self.done:
            return self.snapshot
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None and pending != self._params:
            self._params = pending
            self._configure()
        p = self._params
        t0 = time.perf_counter()
        if self._t_start is None:
            self._t_start = t0
        self.iteration += 1
        events: list[S.Event] = []
        timings: dict[str, float] = {}

        if self.iteration > p.max_iterations:
            return self._finish(S.FAILED, f"iteration budget exhausted ({p.max_iterations})", events, t0)
        if t0 - self._t_start > p.time_budget_s:
            return self._finish(S.FAILED, f"time budget exhausted ({p.time_budget_s:g} s)", events, t0)

        target = self.target
        tp = time.perf_counter()
        pairs = active_pairs(self.world, self.q, p.d_i_m, features=False)
        timings["proximity"] = (time.perf_counter() - tp) * 1e3
        if len(pairs) and float(pairs.d.min()) <= 0.0:
            # Only the APF (no constraints) or a relaxed QP can get here.
            k = int(np.argmin(pairs.d))
            if self.method == "apf":
                return self._finish(S.FAILED, f"collision ({pairs.names[k][0]} / {pairs.names[k][1]})", events, t0,
                                    pairs)
        d_s = self.d_s_pair[pairs.pair] if len(pairs) else np.zeros(0)
        dq_goal = goal_step(self.q, target, p.step_rad)
        vectors: FacetVectors | None = None
        if self.method == "apf":
            dq = apf_step(dq_goal, pairs, eta=p.apf_eta, d_i=p.d_i_m, step_rad=p.step_rad)
            lb, ub = step_bounds(self.q, self.world.robot.q_lower, self.world.robot.q_upper, p.step_rad)
            dq = np.clip(dq, lb, ub)
            timings["qp"] = 0.0
        else:
            tq = time.perf_counter()
            damper = VelocityDamper(pairs, p.xi_m, p.d_i_m, d_s)
            G, h, _ = stack([damper, self.limit_damper], self.q, self.world.model.nv)
            lb, ub = step_bounds(self.q, self.world.robot.q_lower, self.world.robot.q_upper, p.step_rad)
            try:
                sol = solve_step(dq_goal, G, h, lb, ub, solver=p.qp_solver)
                timings["qp"] = (time.perf_counter() - tq) * 1e3
                if self.method in ("full", "lookahead") and len(pairs):
                    # Eq. 7 over the active constraints, read as the damper rows that bind at the goal step's
                    # solution (the constraints that block it); the pairs the goal step leaves alone keep dq_g.
                    tf = time.perf_counter()
                    slack = G[: len(pairs)] @ sol.dq - h[: len(pairs)]
                    rows = np.flatnonzero((pairs.obstacle >= 0) & (slack > -BINDING_TOL_M))
                    if rows.size:
                        alphas = alpha(pairs.d[rows], d_s[rows], p.d_i_m)
                        vectors = facet_vectors(self.world, pairs, rows)
                        switch = facet_switch_steps(vectors, pairs, rows, p.facet_step_m, p.jacobian_damping,
                                                    step_rad=p.step_rad, dq_goal=dq_goal,
                                                    null_space_weight=p.facet_null_space_goal)
                        dq_des = blend(dq_goal, alphas, switch)  # eq. 7
                        timings["facet"] = (time.perf_counter() - tf) * 1e3
                        tq = time.perf_counter()
                        sol2 = solve_step(dq_des, G, h, lb, ub, solver=p.qp_solver)
                        timings["qp"] += (time.perf_counter() - tq) * 1e3
                        sol = sol2 if not sol2.relaxed or sol.relaxed else sol
            except NoSolutionFound as exc:
                return self._finish(S.FAILED, f"QP infeasible: {exc}", events, t0, pairs)
            dq = sol.dq
            if sol.relaxed:
                self.relaxed_steps += 1
                events.append(S.Event(self.iteration, "qp_relaxed",
                                      f"QP infeasible, relaxed (largest row violation {sol.max_violation:.2e})"))
        if not np.all(np.isfinite(dq)):
            return self._finish(S.FAILED, "numerical fault: non-finite step", events, t0, pairs)

        self.q = self.q + dq
        self.path.append(self.q.copy())
        self.min_clearance_m = min(self.min_clearance_m, pairs.min_distance)
        mode = S.SUBGOAL if self.subgoal is not None else S.MOVING

        if np.max(np.abs(self.q - self.q_goal)) < p.goal_tolerance_rad:
            return self._finish(S.REACHED, "goal reached", events, t0, pairs, vectors, dq)
        if self.subgoal is not None and np.max(np.abs(self.q - self.subgoal)) < p.subgoal_tolerance_rad:
            events.append(S.Event(self.iteration, "subgoal_reached", "sub-goal reached, back to the goal",
                                  self._ee()))
            self.subgoal = None
            self.detector.reset()
            mode = S.MOVING

        verdict = self.detector.update(self.q, float(np.linalg.norm(self.q - self.target)))
        if (verdict is None and self.subgoal is not None
                and self.iteration - self._subgoal_since > p.subgoal_max_iterations):
            verdict = "sub-goal not reached"
            events.append(S.Event(self.iteration, "subgoal_abandoned",
                                  f"sub-goal not reached in {p.subgoal_max_iterations} iterations", self._ee()))
        graph_view = None
        if verdict is not None:
            if self.method not in ("full", "lookahead"):
                events.append(S.Event(self.iteration, "deadlock", f"dead-lock detected ({verdict})", self._ee()))
                return self._finish(S.FAILED, f"dead-lock ({verdict})", events, t0, pairs, vectors, dq)
            self.deadlocks += 1
            events.append(S.Event(self.iteration, "deadlock", f"dead-lock #{self.deadlocks} ({verdict})",
                                  self._ee()))
            if self.deadlocks > p.max_deadlocks:
                return self._finish(S.FAILED, f"too many dead-locks ({p.max_deadlocks})", events, t0, pairs,
                                    vectors, dq)
            tg = time.perf_counter()
            remaining = p.time_budget_s - (tg - self._t_start)
            budget = min(p.graph_time_budget_s, max(remaining, 0.0))
            self._deadlock_q = self.q.copy()
            result = self._graph.search(self.q, p, tabu=self._tabu, deadline=tg + budget)
            timings["graph"] = (time.perf_counter() - tg) * 1e3
            self.graph_searches_ms.append(timings["graph"])
            graph_view = _graph_view(result)
            self._tabu.append(np.array(self.world.ee_pose(self.q).translation))
            events.append(S.Event(self.iteration, "graph", f"local graph: {result.reason} "
                                  f"(level {result.levels[-1].level}, {timings['graph']:.1f} ms)", self._ee()))
            if result.chosen is None:
                return self._finish(S.FAILED, f"dead-lock not escaped: {result.reason}", events, t0, pairs,
                                    vectors, dq, graph_view)
            self.subgoal = np.array(result.chosen.q)
            self._subgoal_since = self.iteration
            self._tabu.append(np.array(result.chosen.position))
            self.subgoals += 1
            self.detector.reset()
            events.append(S.Event(self.iteration, "subgoal", f"sub-goal #{self.subgoals}: F={result.chosen.F:.3f} "
                                  f"(g={result.chosen.g:.3f}, h={result.chosen.h:.3f}, k={result.chosen.k})",
                                  tuple(float(x) for x in result.chosen.position)))
            mode = S.GRAPH_SEARCH
        return self._record(mode, pairs, vectors, graph_view, events, dq, timings, t0)

    def _lookahead_ok(self, cell) -> bool:
        """A trial run of the constraints method from the cell toward q_f must make progress."""
        p = self._params
        trial = Stepper(self.world, cell.q, self.q_goal, params=p.replace(max_iterations=p.lookahead_iterations),
                        method="constraints")
        trial.run()
        if trial.snapshot.mode == S.REACHED:
            return True
        gain = float(np.linalg.norm(self._deadlock_q - self.q_goal) - np.linalg.norm(trial.q - self.q_goal))
        return gain > p.lookahead_progress * p.lookahead_iterations * p.step_rad

    def run(self, *, callback=None) -> S.Snapshot:
        """Step until the plan ends; ``callback(snapshot)`` after every step."""
        while not self.done:
            snap = self.step()
            if callback is not None:
                callback(snap)
        return self.snapshot

    # ------------------------------------------------------------------------------------------ internals
    def _ee(self) -> tuple[float, float, float]:
        return tuple(float(x) for x in self.world.ee_pose(self.q).translation)  # type: ignore[return-value]

    def _record(self, mode, pairs, vectors, graph_view, events, dq, timings, t0, reason="") -> S.Snapshot:
        elapsed = (time.perf_counter() - t0) * 1e3
        timings["total"] = elapsed
        self.iteration_times_ms.append(elapsed)
        for k in ("proximity", "facet", "qp", "graph"):
            self.timing_totals_ms[k] += timings.get(k, 0.0)
        self.plan_time_s = time.perf_counter() - (self._t_start or t0)
        self.events += events
        self.snapshot = self._snapshot(mode, pairs, vectors, graph_view, events,
                                       float(np.linalg.norm(dq)) if dq is not None else 0.0, timings, reason)
        return self.snapshot

    def _finish(self, mode, reason, events, t0, pairs=None, vectors=None, dq=None, graph_view=None) -> S.Snapshot:
        if mode == S.REACHED:
            self.q = self.q_goal.copy()
            self.path[-1] = self.q.copy()
        events = events + [S.Event(self.iteration, "reached" if mode == S.REACHED else "failed", reason,
                                   self._ee())]
        if pairs is None:
            pairs = active_pairs(self.world, self.q, self._params.d_i_m, features=False)
        self.min_clearance_m = min(self.min_clearance_m, pairs.min_distance)
        return self._record(mode, pairs, vectors, graph_view, events, dq, {}, t0, reason)

    def _snapshot(self, mode, pairs: PairSet, vectors: FacetVectors | None, graph_view, events, step, timings,
                  reason) -> S.Snapshot:
        p = self._params
        d_s = self.d_s_pair[pairs.pair] if len(pairs) else np.zeros(0)
        alphas = alpha(pairs.d, d_s, p.d_i_m) if len(pairs) else np.zeros(0)
        fa = S.frozen_array
        if vectors is None:
            vectors = _NO_VECTORS
        return S.Snapshot(
            iteration=self.iteration, mode=mode, q=fa(self.q), target=fa(self.target),
            ee_position=fa(self.world.ee_pose(self.q).translation),
            pair_names=pairs.names, pair_kind=tuple(PAIR_KINDS[int(k)] for k in pairs.kind), pair_d=fa(pairs.d),
            pair_alpha=fa(alphas), pair_p1=fa(pairs.p1), pair_p2=fa(pairs.p2), pair_n=fa(pairs.n),
            vec_pair=fa(vectors.pair, int), vec_origin=fa(vectors.origin), vec_v=fa(vectors.v),
            vec_score=fa(vectors.score), vec_chosen=fa(vectors.chosen, bool),
            graph=graph_view, events=tuple(events), min_distance_m=pairs.min_distance, step_rad=step,
            timings_ms=dict(timings), reason=reason)


_NO_VECTORS = FacetVectors(np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                           np.zeros(0), np.zeros(0, bool))


def _graph_view(result) -> S.GraphView:
    level = result.levels[-1]
    cells = tuple(S.CellView(c.offset, S.frozen_array(c.position), c.status, c.k, c.g, c.h, c.F,
                             level.chosen is not None and i == level.chosen) for i, c in enumerate(level.cells))
    return S.GraphView(level.level, level.spacing_m, S.frozen_array(level.centre), level.centre_F, cells,
                       result.reason, result.elapsed_s * 1e3)
