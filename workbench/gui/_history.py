"""What the inspector needs of the run in progress: its snapshots (immutable, so kept as they are), which local
graph was in force at each iteration, the end-effector trace and the plot series.

Memory: a snapshot of a few dozen pairs is a few kB, and a graph is shared by reference: ``MAX_KEPT`` of them
are about 100 MB. Past ``max_kept`` the plain snapshots are thinned (every other one, then every fourth...); snapshots with
events or a graph are always kept, so every dead-lock, graph search and sub-goal can still be inspected.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from workbench.planner.snapshot import GraphView, Snapshot

MAX_KEPT = 20_000  # every iteration of a run this long stays inspectable (about 100 MB at 5 kB a snapshot)
GRAPH_END_EVENTS = ("subgoal_reached", "subgoal_abandoned", "reached", "failed")


@dataclass(frozen=True)
class GraphSpan:
    """A graph and the iterations it is in force: from its search to the end of the sub-goal it proposed."""

    graph: GraphView
    start: int  # iteration of the search
    end: int | None = None  # iteration its sub-goal was reached or abandoned (None: still followed)
    end_kind: str = ""

    def note(self, iteration: int) -> str:
        if iteration == self.start:
            return f"graph searched at iteration {self.start}"
        if self.end is None or iteration <= self.end:
            return f"graph of iteration {self.start}, its sub-goal followed since"
        return f"graph of iteration {self.start} (ended at iteration {self.end}: {self.end_kind})"


class RunHistory:
    """Snapshots of one run, by iteration. Only the planner thread writes; frames carry what it reads."""

    def __init__(self, *, max_kept: int = MAX_KEPT):
        self.max_kept = max_kept
        self.stride = 1
        self._snapshots: list[Snapshot] = []
        self._iterations: list[int] = []
        self.spans: list[GraphSpan] = []
        self.trace: list[np.ndarray] = []
        self.plot_rows: list[tuple[int, float, int]] = []  # iteration, min distance (m, may be inf), pairs
        self.latest: Snapshot | None = None

    def __len__(self) -> int:
        return len(self._snapshots)

    @property
    def first_iteration(self) -> int:
        return self._iterations[0] if self._iterations else 0

    @property
    def last_iteration(self) -> int:
        return self.latest.iteration if self.latest is not None else 0

    def add(self, snap: Snapshot) -> None:
        prev = self.latest
        if prev is not None and self._snapshots and self._snapshots[-1] is prev and not self._keep(prev):
            self._snapshots.pop()  # the previous latest was only kept for being the latest
            self._iterations.pop()
        if self._iterations and snap.iteration <= self._iterations[-1]:  # a repeated (done) snapshot
            self.latest = snap
            self._snapshots[-1] = snap
            return
        self._snapshots.append(snap)
        self._iterations.append(snap.iteration)
        self.latest = snap
        self.trace.append(np.asarray(snap.ee_position, dtype=float))
        self.plot_rows.append((snap.iteration, float(snap.min_distance_m), int(snap.n_active)))
        self._track_graph(snap)
        if len(self._snapshots) > self.max_kept:
            self.stride *= 2
            kept = [s for s in self._snapshots if self._keep(s) or s is snap]
            self._snapshots = kept
            self._iterations = [s.iteration for s in kept]

    def _keep(self, s: Snapshot) -> bool:
        return bool(s.events) or s.graph is not None or s.iteration % self.stride == 0 or s.done

    def _track_graph(self, snap: Snapshot) -> None:
        ends = [e.kind for e in snap.events if e.kind in GRAPH_END_EVENTS]
        if self.spans and self.spans[-1].end is None and (ends or snap.graph is not None):
            last = self.spans[-1]
            if snap.graph is None or snap.graph is not last.graph:
                self.spans[-1] = GraphSpan(last.graph, last.start, snap.iteration, ends[0] if ends else "new graph")
        if snap.graph is not None and (not self.spans or snap.graph is not self.spans[-1].graph):
            start = snap.graph_iteration or snap.graph.iteration or snap.iteration
            self.spans.append(GraphSpan(snap.graph, int(start)))

    def at(self, iteration: int) -> Snapshot | None:
        """The kept snapshot at ``iteration``, else the nearest kept one before it."""
        if not self._snapshots:
            return None
        k = bisect.bisect_right(self._iterations, int(iteration)) - 1
        return self._snapshots[max(k, 0)]

    def span_at(self, iteration: int) -> GraphSpan | None:
        """The graph in force at ``iteration`` (its search up to the end of its sub-goal), or None."""
        for span in reversed(self.spans):
            if span.start <= iteration:
                if span.end is None or iteration <= span.end:
                    return span
                return None
        return None

    def graph_iterations(self) -> list[int]:
        return [s.start for s in self.spans]

    def trace_array(self, upto: int | None = None) -> np.ndarray:
        if not self.trace:
            return np.zeros((0, 3))
        return np.asarray(self.trace if upto is None else self.trace[: upto + 1])

    def plot(self, *, cursor: int | None, d_cap_m: float, max_points: int = 600) -> tuple[np.ndarray, ...]:
        """Series for the page: iteration, min distance (mm), active pairs, cursor (a spike at the inspected
        iteration, on its own 0-1 scale). Every value is finite: "no pair within d_i" is drawn at d_i (uPlot's
        auto range breaks on NaN), long runs are thinned to ``max_points`` keeping each bin's minimum distance."""
        cap_mm = 1000.0 * d_cap_m
        if not self.plot_rows:
            return np.zeros(2), np.full(2, cap_mm), np.zeros(2), np.zeros(2)
        h = np.array(self.plot_rows, dtype=float)
        d = h[:, 1] * 1000.0
        d = np.where(np.isfinite(d), np.minimum(d, cap_mm), cap_mm)
        it, n = h[:, 0], h[:, 2]
        if len(h) > max_points:
            bins = np.array_split(np.arange(len(h)), max_points)
            it = np.array([it[b[-1]] for b in bins])
            d = np.array([d[b].min() for b in bins])
            n = np.array([n[b].max() for b in bins])
        if len(it) == 1:  # uPlot needs two points to draw a line
            it, d, n = np.r_[it, it + 1], np.r_[d, d], np.r_[n, n]
        c = np.zeros(len(it))
        if cursor is not None:
            k = int(np.clip(np.searchsorted(it, cursor), 0, len(it) - 1))
            c[k] = 1.0
        return it, d, n, c


def finite_or(value: float, default: float) -> float:
    return value if math.isfinite(value) else default
