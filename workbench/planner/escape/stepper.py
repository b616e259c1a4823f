"""``escape`` (beyond the paper): the paper's local method as the steering function of a bidirectional tree.

Stages, each escalation logged as an event that says why:
  direct    one constraints-method run start -> goal with a short budget (most of the paper's successes are
            fast and need nothing else);
  tree      if it stalls: RRT-Connect whose edges are constraints-method runs. Extend: a run from the nearest
            node of one tree toward a sample (uniform in the joint box, or, Barraquand-Latombe style, at a
            growing radius around a remembered dead-lock), a node every few iterations; connect: a run from the
            nearest node of the other tree toward the new node; joined when it reaches it. The trees swap roles
            after each extension. The damper lets runs slide along obstacles, so an edge goes much further than
            a straight segment that stops at the first contact. Every stalled run is a remembered dead-lock.
The joined path is resampled at step_rad per joint; like every method's, it is then shortened by the shortcut
stage (``planner/shortcut.py``) before export.

``EscapeStepper`` offers the surface of ``Stepper``: ``step()`` is one iteration of the current local run and
returns an immutable ``Snapshot`` (with ``escape``: sub-goals, dead-locks, the trees as end-effector positions).
"""

from __future__ import annotations

import time

import numpy as np

from workbench.planner._surface import StepperBase
from workbench.planner import snapshot as S
from workbench.planner.damper import alpha
from workbench.planner.segment_checker import SegmentChecker
from workbench.planner.escape.config import EscapeParams
from workbench.planner.local_run import BLOCKED, REACHED, STALLED, Connector, Straight
from workbench.planner.joint_path import densify, path_length
from workbench.planner.escape.tree import DeadlockMemory, Tree
from workbench.collision.world import PAIR_KINDS

DIRECT, TREE, DONE = "direct", "tree", "done"
MAX_SUBGOALS_SHOWN = 8


class EscapeStepper(StepperBase):
    timing_parts = ("proximity", "facet", "qp", "displacement", "graph", "run")

    def __init__(self, world, q_start: np.ndarray, q_goal: np.ndarray, *, params, method: str = "escape",
                 escape: EscapeParams | None = None):
        super().__init__(world, q_start, q_goal, params=params, method=method)
        self._escape_base = escape
        self.stage = DIRECT
        self.runs = 0
        self.straight_checks = 0
        self.straight_ms = 0.0
        self._configure()
        self._trees = [Tree(self.q_start, self._ee_of(self.q_start), 0), Tree(self.q_goal, self._ee_of(self.q_goal), 1)]
        self._memory = DeadlockMemory(radius_rad=self.escape.deadlock_radius_rad,
                                      growth=self.escape.deadlock_radius_growth,
                                      merge_rad=self.escape.deadlock_merge_rad)
        self._subgoals_q: list[np.ndarray] = []
        self._view: S.EscapeView | None = None
        self._run = None
        self._action: tuple = ()
        self._active = 0  # the tree that extends next
        self._pending_connect: tuple[int, int] | None = None  # (tree, node) the other tree connects toward
        pairs = self.connector.local.pairs(self.q)
        self.min_clearance_m = min(self.min_clearance_m, pairs.min_distance)
        self.snapshot = self._snapshot(S.MOVING, pairs, [], 0.0, {}, "")

    # ------------------------------------------------------------------------------------------ params
    def _configure(self) -> None:
        p = self._params
        self.escape = EscapeParams.from_planner_params(p, self._escape_base)
        e = self.escape
        self.connector = Connector(self.world, self.q_start, self.q_goal, p, facet=e.facet,
                                   stall_window=e.stall_window, stall_progress_ratio=e.stall_progress_ratio,
                                   qp_solver=e.qp_solver)
        self.checker = SegmentChecker(self.world, margin_m=e.check_margin_m, max_queries=e.certify_queries)
        self.rng = np.random.default_rng(e.seed)
        self.lower, self.upper = self.world.robot.q_lower, self.world.robot.q_upper

    @property
    def target(self) -> np.ndarray:
        return self.q_goal if self._run is None else self._run.target

    # ------------------------------------------------------------------------------------------ stepping
    def step(self) -> S.Snapshot:
        """One iteration of the current local run (the first of the next run when none is under way)."""
        return self._advance(1, draw=True)

    def run(self, *, callback=None):
        """Step until the plan ends. Without ``callback`` the plan goes a whole local run per call (compiled,
        ``local_run.Run.advance``) and builds a snapshot only at the end: the same iterations, events, path and
        counts as ``step()`` after ``step()`` (tests/test_escape.py), without the snapshots nobody reads. The
        time budget and parameters posted by ``set_params`` are then looked at between runs (a run is at most
        ``direct_iterations``, 150, iterations): a plan that the time budget ends may end a run later."""
        if callback is not None:
            return super().run(callback=callback)
        while not self.done:
            self._advance(self.escape.max_total_iterations, draw=False)
        return self.snapshot

    def _advance(self, calls: int, *, draw: bool) -> S.Snapshot:
        """At most ``calls`` iterations of the current run (it starts the next run when none is under way), each
        counted as a stepper iteration; ``draw``: the snapshot of the last one (else only when the plan ends)."""
        if self.done:
            return self.snapshot
        if self._take_params():
            self._configure()
        p, e = self._params, self.escape
        t0 = time.perf_counter()
        if self._t_start is None:
            self._t_start = t0
        self.iteration += 1
        events: list[S.Event] = []
        if t0 - self._t_start > p.time_budget_s:
            return self._fail(f"time budget exhausted ({p.time_budget_s:g} s) {self._tree_summary()}", events, t0)
        if self.iteration > e.max_total_iterations:
            return self._fail(f"iteration budget exhausted ({e.max_total_iterations}) {self._tree_summary()}",
                              events, t0)
        if self._run is None:
            self._start_next_run(events)
        run = self._run
        before = dict(run.timings_ms)
        made = run.advance(min(calls, e.max_total_iterations - self.iteration + 1))
        self.iteration += max(made, 1) - 1  # a run done from the start still took this iteration
        status = run.status
        timings = {k: run.timings_ms[k] - before[k] for k in before}
        if run.iterations and run.last_dq is not None:
            self.q = run.q.copy()
        if run.last_pairs is not None:
            pairs = run.last_pairs
            seen_m = run.last_seen_m
        else:
            pairs = self.connector.local.pairs(self.q)
            seen_m = pairs.min_distance
        self.min_clearance_m = min(self.min_clearance_m, seen_m)
        self.path = run.path  # the run being drawn; the solution replaces it at the end
        mode = S.MOVING if self.stage == DIRECT else S.SUBGOAL
        if run.done:
            self.relaxed_steps += run.relaxed
            if run.relaxed:
                events.append(S.Event(self.iteration, "qp_relaxed", "QP infeasible: the run ends where it stood",
                                      self._ee()))
            solution = self._on_run_end(run, events)
            if solution is not None:
                return self._finish_success(solution, events, t0, pairs, timings, max(made, 1))
            if status in (STALLED, BLOCKED):
                mode = S.DEADLOCK
            if self.snapshot.done:
                return self.snapshot
        dq = run.last_dq if run.last_dq is not None else np.zeros_like(self.q)
        return self._record(mode, pairs, events, float(np.linalg.norm(dq)), timings, t0, iterations=max(made, 1),
                            draw=draw)

    # ------------------------------------------------------------------------------------------ the tree
    def _start_next_run(self, events) -> None:
        p, e = self._params, self.escape
        self.runs += 1
        if self.stage == DIRECT:
            self._action = ("direct",)
            self.subgoal = None
            if e.straight_first and self._straight_free(self.q_start, self.q_goal):
                self._run = Straight(self.q_start, self.q_goal, p.step_rad)
                events.append(S.Event(self.iteration, "straight", "the straight segment start -> goal is certified "
                                      "free: no run needed", self._ee()))
                return
            self._run = self.connector.run(self.q_start, self.q_goal, min(e.direct_iterations, p.max_iterations))
            return
        if self._action and self._action[0] == "extend" and self._pending_connect is not None:
            a, k_new = self._pending_connect
            self._pending_connect = None
            b = 1 - a
            q_new = self._trees[a].q[k_new]
            kb, _ = self._trees[b].nearest(q_new)
            self._action = ("connect", b, kb, a, k_new)
            self.subgoal = q_new.copy()
            if e.straight_first and self._straight_free(self._trees[b].q[kb], q_new):
                self._run = Straight(self._trees[b].q[kb], q_new, p.step_rad)  # joined by a certified segment
                return
            self._run = self.connector.run(self._trees[b].q[kb], q_new, min(e.connect_iterations, p.max_iterations))
            return
        a = self._active
        self._active = 1 - a
        if len(self._memory) and self.rng.random() < e.deadlock_bias:
            q_rand, i, radius = self._memory.sample(self.rng, self.lower, self.upper)
            why = f"around dead-lock #{i + 1} (radius {radius:.2f} rad)"
        else:
            q_rand = self.rng.uniform(self.lower, self.upper)
            why = "uniform"
        k, _ = self._trees[a].nearest(q_rand)
        self.subgoals += 1
        self._subgoals_q.append(q_rand)
        self._subgoals_q = self._subgoals_q[-MAX_SUBGOALS_SHOWN:]
        self._view = None
        self.subgoal = q_rand
        self._action = ("extend", a, k, why)
        self._run = self.connector.run(self._trees[a].q[k], q_rand, min(e.extend_iterations, p.max_iterations))

    def _straight_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Is the straight segment a -> b certified free within ``straight_queries`` distance queries?"""
        e = self.escape
        ck = self.checker
        ts = time.perf_counter()
        saved, ck.max_queries = ck.max_queries, e.straight_queries
        try:
            ok = ck.segment_free(a, b)
        finally:
            ck.max_queries = saved
        self.straight_checks += 1
        self.straight_ms += (time.perf_counter() - ts) * 1e3
        return ok

    def _on_run_end(self, run, events) -> np.ndarray | None:
        """Book-keeping at the end of a run; returns the joined path when the trees (or start and goal) meet."""
        kind = self._action[0]
        self._run = None
        self._view = None
        if kind == "direct":
            if run.status == REACHED:
                return np.array(run.path)
            self._remember_deadlock(run, events)
            self._grow(0, 0, run)
            self.stage = TREE
            self._pending_connect = None
            events.append(S.Event(self.iteration, "escalate",
                                  f"direct run {run.status} after {run.iterations} iterations, "
                                  f"{np.linalg.norm(run.q - self.q_goal):.2f} rad from the goal: growing a "
                                  "bidirectional tree of constraints-method runs", self._ee()))
            # Next: the goal tree connects toward where the direct run ended (RRT-Connect's connect step).
            self._pending_connect = (0, self._trees[0].size - 1)
            self._action = ("extend",)
            self._active = 1
            return None
        if kind == "extend":
            _, a, k, why = self._action
            if run.status in (STALLED, BLOCKED):
                self._remember_deadlock(run, events)
            k_new = self._grow(a, k, run)
            self._pending_connect = (a, k_new) if k_new is not None else None
            self._action = ("extend",)
            return None
        # connect: a run of tree b toward node k_new of tree a
        _, b, kb, a, k_new = self._action
        self._action = ()
        self._pending_connect = None
        last = self._grow(b, kb, run)
        if run.status == REACHED and last is None:
            last = kb  # reached a target less than half a step from node kb: the run's own step joins them
        if run.status == REACHED:
            events.append(S.Event(self.iteration, "connect",
                                  f"trees joined after {self.runs} runs ({self._trees[0].size} + "
                                  f"{self._trees[1].size} nodes, {len(self._memory)} dead-locks remembered)",
                                  self._ee()))
            ka, kb_end = k_new, last
            if a == 0:
                start_part = self._trees[0].path_to_root(ka)[::-1]
                goal_part = self._trees[1].path_to_root(kb_end)
            else:
                start_part = self._trees[0].path_to_root(kb_end)[::-1]
                goal_part = self._trees[1].path_to_root(ka)
            # The two parts meet at the same configuration (the run reached node k_new), kept once; a target
            # reached within half a step of node kb keeps both (the run's own step joins them).
            same = np.array_equal(start_part[-1], goal_part[0])
            return np.vstack([start_part, goal_part[1:] if same else goal_part])
        if run.status in (STALLED, BLOCKED):
            self._remember_deadlock(run, events)
        return None

    def _grow(self, t: int, k: int, run) -> int | None:
        """Add the run's path to tree t below node k: a node every ``node_every`` iterations and at the end."""
        tree = self._trees[t]
        path = np.array(run.path)
        if len(path) < 2 or np.max(np.abs(path[-1] - path[0])) < 0.5 * self._params.step_rad:
            return None
        every = max(1, self.escape.node_every)
        idx = list(range(every, len(path) - 1, every)) + [len(path) - 1]
        prev_i, prev_k = 0, k
        for i in idx:
            prev_k = tree.add(path[i], prev_k, path[prev_i + 1: i + 1], self._ee_of(path[i]))
            prev_i = i
        return prev_k

    def _remember_deadlock(self, run, events) -> None:
        self.deadlocks += 1
        i, new = self._memory.add(run.q, self._ee_of(run.q))
        if new:
            self._view = None
            events.append(S.Event(self.iteration, "deadlock",
                                  f"dead-lock #{i + 1} remembered: a run {run.status} "
                                  f"{np.linalg.norm(run.q - run.target):.2f} rad short of its target; later samples "
                                  "are drawn around it at a growing radius", self._memory.ee[i]))

    def _tree_summary(self) -> str:
        return (f"(no path: {self.runs} runs, trees of {self._trees[0].size} + {self._trees[1].size} nodes, "
                f"{len(self._memory)} dead-locks remembered)")

    # ------------------------------------------------------------------------------------------ the end
    def _finish_success(self, joined: np.ndarray, events, t0, pairs, timings, iterations: int = 1) -> S.Snapshot:
        """The joined path, resampled at step_rad per joint; the shortcut stage (``planner/shortcut.py``, applied
        to every method's path before export) shortens it."""
        final = densify(joined, self._params.step_rad)
        final[0], final[-1] = self.q_start, self.q_goal
        self.path = [q.copy() for q in final]
        self.q = self.q_goal.copy()
        self.subgoal = None
        self.stage = DONE
        events.append(S.Event(self.iteration, "reached", f"goal reached: a path of {path_length(final):.2f} rad "
                              f"through {self.runs} runs", self._ee()))
        snap = self._record(S.REACHED, pairs, events, 0.0, timings, t0, "goal reached", iterations=iterations)
        self.min_clearance_m = min(self.min_clearance_m, min(self.world.clearance(q)[0] for q in final))
        return snap

    def _fail(self, reason, events, t0) -> S.Snapshot:
        self._run = None
        self.subgoal = None
        self.stage = DONE
        events = events + [S.Event(self.iteration, "failed", reason, self._ee())]
        pairs = self.connector.local.pairs(self.q)
        return self._record(S.FAILED, pairs, events, 0.0, {}, t0, reason)

    # ------------------------------------------------------------------------------------------ snapshots
    def _ee_of(self, q) -> np.ndarray:
        return np.array(self.world.ee_pose(q).translation)

    def _ee(self) -> tuple[float, float, float]:
        return tuple(float(x) for x in self._ee_of(self.q))  # type: ignore[return-value]

    def _record(self, mode, pairs, events, step, timings, t0, reason="", *, iterations: int = 1,
                draw: bool = True) -> S.Snapshot:
        """The bookkeeping of ``iterations`` iterations that took the time since t0 (each gets its share in
        ``iteration_times_ms``), and their snapshot when ``draw`` or when the plan ends."""
        elapsed = (time.perf_counter() - t0) * 1e3
        timings["total"] = elapsed
        if iterations == 1:
            self.iteration_times_ms.append(elapsed)
        else:
            self.iteration_times_ms += [elapsed / iterations] * iterations
        for k in self.timing_totals_ms:
            self.timing_totals_ms[k] += timings.get(k, 0.0)
        self.plan_time_s = time.perf_counter() - (self._t_start or t0)
        self.events += events
        if draw or mode in (S.REACHED, S.FAILED):
            self.snapshot = self._snapshot(mode, pairs, events, step, timings, reason)
        return self.snapshot

    def _escape_view(self) -> S.EscapeView:
        if self._view is None:
            nodes, edges, labels, offset = [], [], [], 0
            for tree in self._trees:
                nodes += tree.ee
                labels += [tree.label] * tree.size
                edges += [(offset + c, offset + par) for c, par in enumerate(tree.parent) if par >= 0]
                offset += tree.size
            self._view = S.EscapeView(
                subgoals_q=tuple(S.frozen_array(q) for q in self._subgoals_q),
                deadlocks=tuple(self._memory.ee),
                nodes=S.frozen_array(np.array(nodes).reshape(-1, 3)),
                edges=S.frozen_array(np.array(edges, int).reshape(-1, 2), int),
                node_tree=S.frozen_array(np.array(labels, int), int), stage=self.stage)
        return self._view

    def _snapshot(self, mode, pairs, events, step, timings, reason) -> S.Snapshot:
        p = self._params
        view = self._escape_view()
        if view.stage != self.stage:
            self._view = None
            view = self._escape_view()
        if len(pairs):
            d_s = self.connector.d_s_pair[pairs.pair]
            alphas = _ro(alpha(pairs.d, d_s, p.d_i_m))
            d, p1, p2, n = (S.frozen_array(a) for a in (pairs.d, pairs.p1, pairs.p2, pairs.n))
            kinds = tuple(PAIR_KINDS[int(k)] for k in pairs.kind)
        else:
            alphas = d = _EMPTY
            p1 = p2 = n = _EMPTY3
            kinds = ()
        return S.Snapshot(
            iteration=self.iteration, mode=mode, q=_ro(self.q.copy()), target=_ro(np.array(self.target, float)),
            ee_position=_ro(self._ee_of(self.q)),
            pair_names=pairs.names, pair_kind=kinds, pair_d=d,
            pair_alpha=alphas, pair_p1=p1, pair_p2=p2, pair_n=n,
            vec_pair=_EMPTY_INT, vec_origin=_EMPTY3, vec_v=_EMPTY3,
            vec_score=_EMPTY, vec_chosen=_EMPTY_BOOL,
            graph=None, events=tuple(events), min_distance_m=pairs.min_distance, step_rad=step,
            timings_ms=dict(timings), reason=reason, escape=view, method=self.method)


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


_EMPTY = S.frozen_array(np.zeros(0))
_EMPTY3 = S.frozen_array(np.zeros((0, 3)))
_EMPTY_INT = S.frozen_array(np.zeros(0), int)
_EMPTY_BOOL = S.frozen_array(np.zeros(0), bool)
