"""The stepper: one ``step()`` is one planner iteration and returns an immutable ``Snapshot``.

The command line, the benchmark and the GUI all drive this class (through ``drivers.make_stepper``); nothing
else plans. Parameters are one ``PlannerParams`` object; ``set_params`` may be called from another thread and
applies at the next step.

A method is a composition of two parts chosen once (``methods.py``): the displacement (``displacement.py``:
goal step, goal + facet switch, potential field) and the unblocking (``unblocking.py``: none, local graph,
lookahead). ``step()`` is the paper's loop:

  1-2. the local step (``local_step.py``, shared with escape's runs): proximity, the velocity dampers (eq. 4-5)
     and the joint limits stacked, the QP of eq. 3 toward eq. 6 or toward the eq. 7 blend with the facet-switch
     steps (eq. 8), the sweep clamp;
  3. q += dq; the goal or the current sub-goal reached?
  4. dead-lock detection (section 3.1); on a dead-lock, the unblocking: a local graph and its A* path as
     sub-goals (section 3.2-3.4), or the end of the plan.
"""

from __future__ import annotations

import math
import time

import numpy as np

from workbench._arrays import all_finite, max_abs, norm
from workbench.planner._surface import StepperBase
from workbench.planner import snapshot as S
from workbench.planner.damper import alpha
from workbench.planner.displacement import DISPLACEMENTS, StepOutput
from workbench.planner.facet_switch import NO_VECTORS
from workbench.planner.local_graph import constraint_keys
from workbench.planner.local_step import LocalStep
from workbench.planner.methods import spec
from workbench.planner.params import PlannerParams
from workbench.planner.qp import prepare as prepare_qp
from workbench.planner.unblocking import make_unblocking
from workbench.planner.zigzag import ZigZagDetector
from workbench.errors import NoSolutionFound, ParameterError
from workbench.collision.proximity import PairSet
from workbench.collision.world import PAIR_KINDS, World


class Stepper(StepperBase):
    # "displacement": the facet switch and its QPs when one compiled call runs them (not split by part)
    timing_parts = ("proximity", "facet", "qp", "displacement", "graph")

    def __init__(self, world: World, q_start: np.ndarray, q_goal: np.ndarray, *, params: PlannerParams,
                 method: str = "full"):
        self.spec = spec(method)
        if self.spec.unblocking == "tree":
            raise ParameterError(f"method {method!r} has a driver of its own: build it with drivers.make_stepper")
        super().__init__(world, q_start, q_goal, params=params, method=method)
        self._subgoal_queue: list[np.ndarray] = []  # the rest of the A* path, driven cell by cell
        self._subgoal_since = 0
        self._detector_view = None
        self.displacement = DISPLACEMENTS[self.spec.displacement]()
        self.local = LocalStep(world, self.q_start, self.q_goal, params, displacement=self.displacement)
        self._configure()
        self.unblocking = make_unblocking(self.spec.unblocking, self)
        prepare_qp(self._params.qp_solver)
        pairs = self.local.pairs(self.q)
        self.min_clearance_m = min(self.min_clearance_m, pairs.min_distance)
        self.snapshot = self._snapshot(S.MOVING, pairs, StepOutput(np.zeros(world.model.nv)), None, [], {}, "")

    # ------------------------------------------------------------------------------------------ params
    def _configure(self) -> None:
        p = self._params
        self.detector = ZigZagDetector(window=p.zigzag_window, net_ratio=p.zigzag_net_ratio,
                                       stall_step_ratio=p.stall_step_ratio, step_rad=p.step_rad,
                                       progress_window=p.progress_window, progress_min_rad=p.progress_min_rad,
                                       same_constraints_window=p.same_constraints_window)
        self.local.set_params(p)

    @property
    def d_s_pair(self) -> np.ndarray:
        """(n_pairs,) each world pair's security distance, m (``local_step.SecurityRule``; the local graph's
        cells use it too)."""
        return self.local.d_s_pair

    @property
    def limit_damper(self):
        return self.local.limit_damper

    @property
    def target(self) -> np.ndarray:
        return self.q_goal if self.subgoal is None else self.subgoal

    # ------------------------------------------------------------------------------------------ stepping
    def step(self) -> S.Snapshot:
        if self.done:
            return self.snapshot
        if self._take_params():
            self._configure()
        p = self._params
        t0 = time.perf_counter()
        if self._t_start is None:
            self._t_start = t0
        self.iteration += 1
        self._detector_view = None
        events: list[S.Event] = []
        timings: dict[str, float] = {}
        if self.iteration > p.max_iterations:
            return self._finish(S.FAILED, f"iteration budget exhausted ({p.max_iterations})", events, t0)
        if t0 - self._t_start > p.time_budget_s:
            return self._finish(S.FAILED, f"time budget exhausted ({p.time_budget_s:g} s)", events, t0)

        # 1. Proximity: every pair within d_i.
        tp = time.perf_counter()
        pairs = self.local.pairs(self.q)
        timings["proximity"] = (time.perf_counter() - tp) * 1e3
        if not self.displacement.constrained and len(pairs) and float(pairs.d.min()) <= 0.0:
            k = int(np.argmin(pairs.d))  # only a method without constraint rows can get here
            return self._finish(S.FAILED, f"collision ({pairs.names[k][0]} / {pairs.names[k][1]})", events, t0,
                                pairs)

        # 2. The displacement under the velocity dampers (eq. 4-5) and the joint limits, then the sweep clamp.
        try:
            out = self.local(self.q, pairs, self.target)
        except NoSolutionFound as exc:
            return self._finish(S.FAILED, f"QP infeasible: {exc}", events, t0, pairs)
        for k, v in out.timings_ms.items():
            timings[k] = timings.get(k, 0.0) + v
        if out.relaxed:
            self.relaxed_steps += 1
            events.append(S.Event(self.iteration, "qp_relaxed",
                                  f"QP infeasible, relaxed (largest row violation {out.max_violation:.2e})"))
        if not all_finite(out.dq):
            out.dq = np.zeros_like(out.dq)  # the step is not taken: the snapshot shows none
            return self._finish(S.FAILED, "numerical fault: non-finite step", events, t0, pairs, out)

        # 3. Move; the goal or the sub-goal reached?
        self.q = self.q + out.dq
        self.path.append(self.q.copy())
        self.min_clearance_m = min(self.min_clearance_m, pairs.min_distance)
        mode = S.SUBGOAL if self.subgoal is not None else S.MOVING
        to_goal = self.q - self.q_goal  # rad (also the detector's distance when no sub-goal is driven)
        if max_abs(to_goal) < p.goal_tolerance_rad:
            return self._finish(S.REACHED, "goal reached", events, t0, pairs, out)
        if self.subgoal is not None and max_abs(self.q - self.subgoal) < p.subgoal_tolerance_rad:
            self._next_subgoal(events)
            mode = S.SUBGOAL if self.subgoal is not None else S.MOVING

        # 4. Dead-lock detection (section 3.1), then the unblocking.
        active = constraint_keys(self.world, pairs.pair) if p.same_constraints_window else None
        verdict = self.detector.update(self.q, norm(to_goal if self.subgoal is None else self.q - self.subgoal),
                                       active)
        self._detector_view = self.detector.figures()  # the figures that fired, before a sub-goal resets them
        if (verdict is None and self.subgoal is not None and p.subgoal_max_iterations
                and self.iteration - self._subgoal_since > p.subgoal_max_iterations):
            verdict = "sub-goal not reached"
            self._detector_view = self._detector_view[:-1] + (verdict,)
            events.append(S.Event(self.iteration, "subgoal_abandoned",
                                  f"sub-goal not reached in {p.subgoal_max_iterations} iterations", self._ee()))
        graph_view = None
        if verdict is not None:
            self.deadlocks += 1
            events.append(S.Event(self.iteration, "deadlock", f"dead-lock #{self.deadlocks} ({verdict})",
                                  self._ee()))
            if self.unblocking.ends_plan:
                return self._finish(S.FAILED, f"dead-lock ({verdict})", events, t0, pairs, out)
            if p.max_deadlocks and self.deadlocks > p.max_deadlocks:
                return self._finish(S.FAILED, f"too many dead-locks ({p.max_deadlocks})", events, t0, pairs, out)
            tg = time.perf_counter()
            budget = min(p.graph_time_budget_s, max(p.time_budget_s - (tg - self._t_start), 0.0))
            result = self.unblocking.unblock(self, verdict, tg + budget)
            timings["graph"] = (time.perf_counter() - tg) * 1e3
            self.graph_searches_ms.append(timings["graph"])
            graph_view = result.graph
            if graph_view is not None:
                events.append(S.Event(self.iteration, "graph",
                                      f"local graph: {graph_view.reason} (level {graph_view.level}, "
                                      f"{len(graph_view.cells) - 1} cells, {timings['graph']:.1f} ms)", self._ee()))
            if not result.found:
                return self._finish(S.FAILED, result.reason, events, t0, pairs, out, graph_view)
            self.subgoals += 1
            self._subgoal_queue = list(result.subgoals)
            c = result.search.chosen if result.search is not None else None
            detail = f": F={c.F:.3f} (g={c.g:.3f}, h={c.h:.3f}, k={c.k})" if c is not None else ""
            events.append(S.Event(self.iteration, "subgoal",
                                  f"sub-goal #{self.subgoals}{detail}, A* path of {len(result.subgoals)} cell(s)",
                                  tuple(float(v) for v in c.position) if c is not None else None))
            self._next_subgoal(events, announce=False)
            mode = S.GRAPH_SEARCH
        return self._record(mode, pairs, out, graph_view, events, timings, t0)

    def _next_subgoal(self, events: list[S.Event], announce: bool = True) -> None:
        """Drive the next cell of the A* path; after the last one, back to the real goal (3.iv-v)."""
        if announce and not self._subgoal_queue:
            events.append(S.Event(self.iteration, "subgoal_reached", "sub-goal reached, back to the goal",
                                  self._ee()))
        self.subgoal = self._subgoal_queue.pop(0) if self._subgoal_queue else None
        self._subgoal_since = self.iteration
        self.detector.reset()

    # ------------------------------------------------------------------------------------------ internals
    def _ee(self) -> tuple[float, float, float]:
        return tuple(self.world.ee_position(self.q).tolist())  # type: ignore[return-value]

    def _record(self, mode, pairs, out: StepOutput, graph_view, events, timings, t0, reason="") -> S.Snapshot:
        elapsed = (time.perf_counter() - t0) * 1e3
        timings["total"] = elapsed
        self.iteration_times_ms.append(elapsed)
        for k in self.timing_totals_ms:
            self.timing_totals_ms[k] += timings.get(k, 0.0)
        self.plan_time_s = time.perf_counter() - (self._t_start or t0)
        self.events += events
        self.snapshot = self._snapshot(mode, pairs, out, graph_view, events, timings, reason)
        return self.snapshot

    def _finish(self, mode, reason, events, t0, pairs=None, out: StepOutput | None = None,
                graph_view=None) -> S.Snapshot:
        if mode == S.REACHED:
            self.q = self.q_goal.copy()
            self.path[-1] = self.q.copy()
        events = events + [S.Event(self.iteration, "reached" if mode == S.REACHED else "failed", reason,
                                   self._ee())]
        if pairs is None:
            pairs = self.local.pairs(self.q)
        if out is None:
            out = StepOutput(np.zeros(self.world.model.nv))
        self.min_clearance_m = min(self.min_clearance_m, pairs.min_distance)
        return self._record(mode, pairs, out, graph_view, events, {}, t0, reason)

    def _snapshot(self, mode, pairs: PairSet, out: StepOutput, graph_view, events, timings, reason) -> S.Snapshot:
        p = self._params
        n = len(pairs)
        d_s = self.local.pair_d_s(pairs)
        alphas = alpha(pairs.d, d_s, p.d_i_m) if n else np.zeros(0)
        fa = S.frozen_array
        sa = S.sealed_array  # arrays made by this iteration's proximity, facet switch and displacement
        vectors = out.vectors if out.vectors is not None else NO_VECTORS
        binding = out.binding if out.binding.shape == (n,) else np.zeros(n, bool)
        switched = out.switched if out.switched.shape == (n,) else np.zeros(n, bool)
        weight = out.vec_weight if out.vec_weight.shape == (len(vectors),) else np.zeros(len(vectors))
        return S.Snapshot(
            iteration=self.iteration, mode=mode, q=fa(self.q), target=fa(self.target),
            ee_position=sa(self.world.ee_position(self.q)),
            pair_names=pairs.names, pair_kind=tuple(PAIR_KINDS[k] for k in pairs.kind.tolist()), pair_d=sa(pairs.d),
            pair_alpha=sa(alphas), pair_p1=sa(pairs.p1), pair_p2=sa(pairs.p2), pair_n=sa(pairs.n),
            vec_pair=sa(vectors.pair, np.int64), vec_origin=sa(vectors.origin), vec_v=sa(vectors.v),
            vec_score=sa(vectors.score), vec_chosen=sa(vectors.chosen, bool),
            graph=graph_view, events=tuple(events), min_distance_m=pairs.min_distance,
            step_rad=norm(out.dq), timings_ms=dict(timings), reason=reason,
            pair_binding=sa(binding, bool), pair_switched=sa(switched, bool), vec_weight=sa(weight),
            detector=S.DetectorView(*self._detector_view) if self._detector_view is not None else self.detector.view(),
            graph_iteration=graph_view.iteration if graph_view is not None else 0,
            method=self.method)
