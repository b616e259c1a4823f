"""Live planner overlays: active pairs, facet-switch vectors V_i, the local graph, the sub-goal and the end-effector
trace. Everything is drawn from an immutable ``Snapshot`` (plus the trace and last graph kept by the planner thread);
nothing here touches pinocchio.

Line-segment nodes keep a fixed capacity (doubled when exceeded), unused segments collapse to a point, so a frame
only changes array contents and the browser never sees points and colours of different lengths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from workbench.planner.snapshot import GraphView, Snapshot

RED = np.array([230, 40, 40], dtype=float)
GREEN = np.array([40, 200, 70], dtype=float)
VECTOR_RGB = (90, 170, 255)
CHOSEN_RGB = (255, 0, 200)
TRACE_RGB = (255, 140, 0)
SUBGOAL_RGB = (255, 200, 0)
N_PAIR_LABELS = 3


@dataclass(frozen=True)
class OverlayToggles:
    pairs: bool = True
    vectors: bool = True
    graph: bool = True
    trace: bool = True


def alpha_rgb(alpha: np.ndarray) -> np.ndarray:
    """Colour of a pair from its eq. 7 weight: red at d_s (alpha 0), green at d_i (alpha 1). (N, 3) uint8."""
    a = np.clip(np.asarray(alpha, dtype=float), 0.0, 1.0)[:, None]
    return np.asarray((1.0 - a) * RED + a * GREEN, dtype=np.uint8).reshape(-1, 3)


def f_rgb(values: np.ndarray) -> np.ndarray:
    """Cell colour from its F: green for the lowest F of the graph, yellow, red for the highest. (N, 3) uint8."""
    v = np.asarray(values, dtype=float)
    out = np.tile(np.array([120, 120, 120], dtype=float), (len(v), 1))
    finite = np.isfinite(v)
    if finite.any():
        lo, hi = float(v[finite].min()), float(v[finite].max())
        t = (v[finite] - lo) / (hi - lo) if hi > lo else np.zeros(int(finite.sum()))
        t = t[:, None]
        yellow = np.array([240, 220, 40], dtype=float)
        out[finite] = np.where(t < 0.5, GREEN + (yellow - GREEN) * (2 * t), yellow + (RED - yellow) * (2 * t - 1))
    return out.astype(np.uint8)


def arrow_segments(origin: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Arrows as line segments: a shaft origin -> origin + v and a head of two short segments. (3M, 2, 3)."""
    origin = np.asarray(origin, dtype=float).reshape(-1, 3)
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    tip = origin + v
    length = np.linalg.norm(v, axis=1, keepdims=True)
    u = np.divide(v, length, out=np.zeros_like(v), where=length > 1e-12)
    # A side direction perpendicular to the shaft (any will do; the head is drawn in that plane).
    ref = np.where(np.abs(u[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    side = np.cross(u, ref)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    head = np.minimum(0.3 * length, 0.015)
    back = tip - u * head
    h1 = back + side * head * 0.6
    h2 = back - side * head * 0.6
    segs = np.stack([np.stack([origin, tip], 1), np.stack([tip, h1], 1), np.stack([tip, h2], 1)], 1)
    return segs.reshape(-1, 2, 3)


class _Segments:
    """A line-segments node with a fixed capacity (grown by doubling)."""

    def __init__(self, server: viser.ViserServer, name: str, *, capacity: int, thickness: float,
                 rgb: tuple[int, int, int] = (255, 255, 255)):
        self.server = server
        self.name = name
        self.thickness = thickness
        self.rgb = rgb
        self.capacity = capacity
        self.count = 0
        self.handle: viser.LineSegmentsHandle = self._make(capacity)

    def _make(self, capacity: int) -> viser.LineSegmentsHandle:
        return self.server.scene.add_line_segments(
            self.name, np.zeros((capacity, 2, 3), dtype=np.float32),
            np.tile(np.array(self.rgb, dtype=np.uint8), (capacity, 2, 1)), thickness=self.thickness,
            thickness_units="screen", visible=False)

    def set(self, points: np.ndarray, colors: np.ndarray | None = None) -> None:
        """``points`` (N, 2, 3); ``colors`` (N, 3) or (N, 2, 3) uint8, or None for the node's colour."""
        points = np.asarray(points, dtype=np.float32).reshape(-1, 2, 3)
        n = len(points)
        self.count = n
        if n == 0:
            self.handle.visible = False
            return
        if n > self.capacity:
            while self.capacity < n:
                self.capacity *= 2
            self.handle.remove()
            self.handle = self._make(self.capacity)
        pts = np.empty((self.capacity, 2, 3), dtype=np.float32)
        pts[:n] = points
        pts[n:] = points[-1, 1]  # unused segments collapse onto the last point
        cols = np.empty((self.capacity, 2, 3), dtype=np.uint8)
        if colors is None:
            cols[:] = np.array(self.rgb, dtype=np.uint8)
        else:
            c = np.asarray(colors, dtype=np.uint8)
            cols[:n] = c[:, None, :] if c.ndim == 2 else c
            cols[n:] = cols[n - 1]
        self.handle.points = pts
        self.handle.colors = cols
        self.handle.visible = True

    def hide(self) -> None:
        self.count = 0
        self.handle.visible = False


class _Trace:
    """A growing polyline as chunks of ``chunk`` segments: a frame re-sends only the last, unfinished chunk."""

    def __init__(self, server: viser.ViserServer, name: str, *, chunk: int = 64, thickness: float, rgb):
        self.server = server
        self.name = name
        self.chunk = chunk
        self.thickness = thickness
        self.rgb = rgb
        self.chunks: list[_Segments] = []
        self.count = 0  # segments drawn
        self._visible = True

    @property
    def visible(self) -> bool:
        return self._visible and self.count > 0

    def set(self, points: np.ndarray) -> None:
        """``points`` (K, 3): the whole trace so far (it only grows between two ``clear`` calls)."""
        n = max(len(points) - 1, 0)
        if n < self.count:
            self.clear()
        if n == 0:
            return
        first_dirty = self.count // self.chunk
        for c in range(first_dirty, (n - 1) // self.chunk + 1):
            if c >= len(self.chunks):
                self.chunks.append(_Segments(self.server, f"{self.name}/c{c}", capacity=self.chunk,
                                             thickness=self.thickness, rgb=self.rgb))
            lo, hi = c * self.chunk, min((c + 1) * self.chunk, n)
            seg = np.stack([points[lo:hi], points[lo + 1:hi + 1]], axis=1)
            self.chunks[c].set(seg)
            if not self._visible:
                self.chunks[c].handle.visible = False
        self.count = n

    def set_visible(self, visible: bool) -> None:
        if visible == self._visible:
            return
        self._visible = visible
        for c in self.chunks:
            c.handle.visible = visible and c.count > 0

    def clear(self) -> None:
        for c in self.chunks:
            c.handle.remove()
        self.chunks = []
        self.count = 0


class Overlays:
    """Handles of every overlay; ``render`` updates them from one snapshot."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.pairs = _Segments(server, "/overlays/pairs", capacity=32, thickness=4.0)
        self.pair_labels: list[viser.LabelHandle] = [
            server.scene.add_label(f"/overlays/pair_label_{k}", "", font_screen_scale=0.75, visible=False)
            for k in range(N_PAIR_LABELS)]
        self.vectors = _Segments(server, "/overlays/vectors", capacity=48, thickness=2.0, rgb=VECTOR_RGB)
        self.vectors_chosen = _Segments(server, "/overlays/vectors_chosen", capacity=24, thickness=5.0,
                                        rgb=CHOSEN_RGB)
        self.trace = _Trace(server, "/overlays/trace", thickness=2.5, rgb=TRACE_RGB)
        self.subgoal: viser.IcosphereHandle = server.scene.add_icosphere(
            "/overlays/subgoal", radius=0.018, color=SUBGOAL_RGB, visible=False, cast_shadow=False,
            receive_shadow=False)
        self.subgoal_label: viser.LabelHandle = server.scene.add_label(
            "/overlays/subgoal/label", "sub-goal", position=(0.0, 0.0, 0.03), font_screen_scale=0.8, visible=False)
        self.graph_cells: list[viser.BoxHandle] = []
        self.graph_labels: list[viser.LabelHandle] = []
        self._graph: GraphView | None = None
        self._graph_visible = True
        self.renders = 0

    # -------------------------------------------------------------------------------------------- pieces
    def _render_pairs(self, snap: Snapshot, show: bool) -> None:
        n = snap.n_active
        if not show or n == 0:
            self.pairs.hide()
            for h in self.pair_labels:
                h.visible = False
            return
        segs = np.stack([snap.pair_p1, snap.pair_p2], axis=1)
        self.pairs.set(segs, alpha_rgb(snap.pair_alpha))
        order = np.argsort(snap.pair_d)
        for k, h in enumerate(self.pair_labels):
            if k < n:
                i = int(order[k])
                h.text = f"{snap.pair_d[i] * 1000:.1f} mm"
                h.position = 0.5 * (snap.pair_p1[i] + snap.pair_p2[i])
                h.visible = True
            else:
                h.visible = False

    def _render_vectors(self, snap: Snapshot, show: bool) -> None:
        m = len(snap.vec_pair)
        if not show or m == 0:
            self.vectors.hide()
            self.vectors_chosen.hide()
            return
        chosen = np.asarray(snap.vec_chosen, dtype=bool)
        other = ~chosen
        if other.any():
            self.vectors.set(arrow_segments(snap.vec_origin[other], snap.vec_v[other]))
        else:
            self.vectors.hide()
        if chosen.any():
            self.vectors_chosen.set(arrow_segments(snap.vec_origin[chosen], snap.vec_v[chosen]))
        else:
            self.vectors_chosen.hide()

    def _clear_graph(self) -> None:
        for h in self.graph_cells:
            h.remove()
        for h in self.graph_labels:
            h.remove()
        self.graph_cells = []
        self.graph_labels = []
        self._graph = None

    def _render_graph(self, graph: GraphView | None, show: bool) -> None:
        if graph is None:
            if self._graph is not None:
                self._clear_graph()
            return
        if graph is not self._graph:
            self._clear_graph()
            self._graph = graph
            cells = graph.cells
            F = np.array([c.F if c.status == "free" else np.nan for c in cells], dtype=float)
            colours = f_rgb(F)
            size = 0.45 * graph.spacing_m
            labelled = self._labelled_cells(graph)
            for k, c in enumerate(cells):
                name = f"/overlays/graph/c{k}"
                if c.chosen:
                    h = self.server.scene.add_box(name, color=SUBGOAL_RGB, dimensions=(size * 1.25,) * 3, opacity=0.85,
                                                  position=c.position, cast_shadow=False, receive_shadow=False)
                elif c.status == "collision":
                    h = self.server.scene.add_box(name, color=(200, 20, 20), dimensions=(size,) * 3, wireframe=True,
                                                  position=c.position, cast_shadow=False, receive_shadow=False)
                elif c.status == "free":
                    h = self.server.scene.add_box(name, color=tuple(int(x) for x in colours[k]),
                                                  dimensions=(size,) * 3, opacity=0.45, position=c.position,
                                                  cast_shadow=False, receive_shadow=False)
                elif c.status == "centre":
                    h = self.server.scene.add_box(name, color=(255, 255, 255), dimensions=(size * 0.5,) * 3,
                                                  opacity=0.6, position=c.position, cast_shadow=False,
                                                  receive_shadow=False)
                else:  # unreachable (IK failed) or tabu
                    rgb = (90, 90, 90) if c.status == "unreachable" else (150, 60, 200)
                    h = self.server.scene.add_box(name, color=rgb, dimensions=(size,) * 3, wireframe=True,
                                                  position=c.position, cast_shadow=False, receive_shadow=False)
                self.graph_cells.append(h)
                if k in labelled:
                    text = f"{c.F:.2f} ({c.g:.2f}, {c.h:.2f})"
                    if c.chosen:
                        text = "* " + text
                    self.graph_labels.append(self.server.scene.add_label(
                        f"/overlays/graph/l{k}", text, position=np.asarray(c.position) + np.array([0, 0, size]),
                        font_screen_scale=0.6 if not c.chosen else 0.8))
            self._graph_visible = True
        if show != self._graph_visible:
            for h in self.graph_cells:
                h.visible = show
            for h in self.graph_labels:
                h.visible = show
            self._graph_visible = show

    @staticmethod
    def _labelled_cells(graph: GraphView, limit: int = 8) -> set[int]:
        """The chosen cell and the ``limit`` lowest-F free cells (27 labels in a 12 cm cube are unreadable)."""
        free = [k for k, c in enumerate(graph.cells) if c.status == "free" and np.isfinite(c.F)]
        chosen = {k for k, c in enumerate(graph.cells) if c.chosen}
        if len(free) > limit:
            free = sorted(free, key=lambda k: graph.cells[k].F)[:limit]
        return set(free) | chosen

    # -------------------------------------------------------------------------------------------- frame
    def render(self, *, snapshot: Snapshot | None, trace: np.ndarray | None, graph: GraphView | None,
               subgoal: np.ndarray | None, toggles: OverlayToggles) -> None:
        if snapshot is None:
            self.clear()
            return
        self._render_pairs(snapshot, toggles.pairs)
        self._render_vectors(snapshot, toggles.vectors)
        self._render_graph(graph, toggles.graph)
        if trace is not None:
            self.trace.set(trace)
        self.trace.set_visible(toggles.trace)
        if subgoal is not None:
            self.subgoal.position = subgoal
            self.subgoal.visible = True
            self.subgoal_label.visible = True
        else:
            self.subgoal.visible = False
            self.subgoal_label.visible = False
        self.renders += 1

    def clear(self) -> None:
        self.pairs.hide()
        for h in self.pair_labels:
            h.visible = False
        self.vectors.hide()
        self.vectors_chosen.hide()
        self.trace.clear()
        self.subgoal.visible = False
        self.subgoal_label.visible = False
        self._clear_graph()
