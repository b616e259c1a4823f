"""Planner overlays: active pairs, facet-switch vectors V_i, the local graph in force, the sub-goal, the end-effector
trace of the run in progress and of earlier runs, and what the escape method remembers. Everything is drawn from an
immutable ``Snapshot`` of the inspected iteration (plus what the planner thread derived from the run); nothing here
touches pinocchio. Colours come from ``_palette`` (the legend in the panel explains them).

Line-segment nodes keep a fixed capacity (doubled when exceeded), unused segments collapse to a point, so a frame
only changes array contents and the browser never sees points and colours of different lengths.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np
import viser

from workbench.gui import _palette as C
from workbench.gui._labels import CameraView, Placed, Wish, layout
from workbench.gui._runs import RunRecord
from workbench.planner.snapshot import EscapeView, GraphView, Snapshot

N_LABELS = 30  # label nodes kept (a pool): the sub-goal, the closest pair and the F of every first-level cell
LABEL_SCALE = 1.25  # font_screen_scale of overlay labels (15 CSS px): legible at 1400x900
CELL_LABEL_SCALE = 1.1


@dataclass(frozen=True)
class OverlayToggles:
    pairs: bool = True
    vectors: bool = True
    graph: bool = True
    trace: bool = True
    runs: bool = True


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

    def __init__(self, server: viser.ViserServer, name: str, *, chunk: int = 512, thickness: float, rgb):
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




def _rgb(a) -> tuple[int, int, int]:
    return (int(a[0]), int(a[1]), int(a[2]))


class _GraphView3D:
    """The boxes of one graph: the paper's 26 first-level cells and the centre (and the chosen cell when a higher
    level chose it), the A* path, a selection outline. Boxes are clickable.

    The boxes are a pool, made once and re-used: a new graph only moves and recolours them (a frame that created
    and removed 27 nodes and their click bindings per graph was most of what a fast run sent the page)."""

    def __init__(self, server: viser.ViserServer, *, on_click: Callable[[int], None] | None):
        self.server = server
        self.on_click = on_click
        self.graph: GraphView | None = None
        self.cells: dict[int, viser.BoxHandle] = {}  # index in graph.cells -> the box showing it
        self._pool: list[viser.BoxHandle] = []
        self._slot_cell: list[int] = []  # slot -> index in graph.cells it shows now
        self._props: list[tuple] = []  # slot -> the props it was last given
        self.path = _Segments(server, "/overlays/graph_path", capacity=8, thickness=4.0, rgb=C.SUBGOAL)
        self.selected: viser.BoxHandle = server.scene.add_box(
            "/overlays/graph_selected", color=C.SELECTED, dimensions=(0.03,) * 3, wireframe=True, visible=False,
            cast_shadow=False, receive_shadow=False)
        self.visible = True
        self.boxes_created = 0  # pool growth (read by tests: a new graph must not create nodes)

    def clear(self) -> None:
        for h in self.cells.values():
            h.visible = False
        self.cells = {}
        self.graph = None
        self.path.hide()
        self.selected.visible = False

    def _click(self, slot: int) -> Callable:
        def cb(event) -> None:
            if self.on_click is not None and slot < len(self._slot_cell) and self._slot_cell[slot] >= 0:
                self.on_click(self._slot_cell[slot])
        return cb

    def _slot(self, j: int) -> viser.BoxHandle:
        while len(self._pool) <= j:
            k = len(self._pool)
            h = self.server.scene.add_box(f"/overlays/graph/c{k}", color=C.CENTRE, dimensions=(0.01,) * 3,
                                          visible=False, cast_shadow=False, receive_shadow=False)
            if self.on_click is not None:
                h.on_click(self._click(k))
            self._pool.append(h)
            self._slot_cell.append(-1)
            self._props.append(())
            self.boxes_created += 1
        return self._pool[j]

    def build(self, graph: GraphView) -> None:
        self.graph = graph
        cells = graph.cells
        level1 = [k for k, c in enumerate(cells) if c.level == 1]
        chosen = [k for k, c in enumerate(cells) if c.chosen]
        shown = sorted(set(level1) | set(chosen)) if level1 else list(range(len(cells)))
        F = np.array([c.F if c.status == "free" and not c.chosen else np.nan for c in cells], dtype=float)
        colours = C.f_rgb(F[shown]) if shown else np.zeros((0, 3), np.uint8)
        s = graph.spacing_m
        self.cells = {}
        for j, k in enumerate(shown):
            c = cells[k]
            if c.chosen:
                props = (C.SUBGOAL, 0.5 * s, 0.9, False)
            elif c.status == "free":
                props = (_rgb(colours[j]), 0.32 * s, 0.75, False)
            elif c.status == "centre":
                props = (C.CENTRE, 0.2 * s, None, False)
            else:
                props = (C.STATUS_RGB.get(c.status, C.UNREACHABLE), 0.32 * s, None, True)
            h = self._slot(j)
            if self._props[j] != props:
                rgb, size, opacity, wire = props
                h.color = rgb
                h.dimensions = (size,) * 3
                h.opacity = opacity
                h.wireframe = wire
                self._props[j] = props
            h.position = np.asarray(c.position)
            h.visible = self.visible
            self._slot_cell[j] = k
            self.cells[k] = h
        for j in range(len(shown), len(self._pool)):
            if self._slot_cell[j] >= 0:
                self._pool[j].visible = False
                self._slot_cell[j] = -1
        pts = [np.asarray(graph.centre)] + [np.asarray(cells[k].position) for k in graph.path if 0 <= k < len(cells)]
        if len(pts) == 1 and chosen:
            pts.append(np.asarray(cells[chosen[0]].position))
        if len(pts) >= 2:
            self.path.set(np.stack([pts[:-1], pts[1:]], axis=1))
            self.path.handle.visible = self.visible
        else:
            self.path.hide()

    def select(self, k: int | None) -> None:
        g = self.graph
        if g is None or k is None or not 0 <= k < len(g.cells):
            self.selected.visible = False
            return
        self.selected.position = np.asarray(g.cells[k].position)
        self.selected.dimensions = (0.6 * g.spacing_m,) * 3
        self.selected.visible = self.visible

    def set_visible(self, visible: bool) -> None:
        if visible == self.visible:
            return
        self.visible = visible
        for h in self.cells.values():
            h.visible = visible
        self.path.handle.visible = visible and self.path.count > 0
        if not visible:
            self.selected.visible = False


def graph_label_wishes(graph: GraphView, *, graph_iteration: int, cells: bool) -> list[Wish]:
    """The graph's labels: the chosen cell (with F = g + h when ``cells``), then each free first-level cell's F,
    lowest F first (the lesser ones are dropped first when they would overlap)."""
    chosen = [c for c in graph.cells if c.chosen]
    it = graph_iteration or graph.iteration
    out: list[Wish] = []
    if chosen:
        c = chosen[0]
        text = (f"sub-goal: F {c.F:.3f} = g {c.g:.3f} + h {c.h:.3f} (k {c.k})" if cells
                else f"sub-goal (graph of it. {it})")
        out.append(Wish(text, np.asarray(c.position) + np.array([0, 0, 0.6 * graph.spacing_m]), 0.0, LABEL_SCALE))
    else:
        out.append(Wish(f"no cell chosen (graph of it. {it})",
                        np.asarray(graph.centre) + np.array([0, 0, graph.spacing_m]), 0.0, LABEL_SCALE))
    if cells:
        free = sorted((c for c in graph.level1 if c.status == "free" and not c.chosen and np.isfinite(c.F)),
                      key=lambda c: c.F)
        for rank, c in enumerate(free):
            out.append(Wish(f"F {c.F:.2f}", np.asarray(c.position), 2.0 + rank, CELL_LABEL_SCALE))
    return out


class RunTraces:
    """One polyline per kept run, in the run's colour; each can be hidden (the Runs panel's checkboxes)."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.traces: dict[int, _Segments] = {}

    def set(self, runs: tuple[RunRecord, ...], visible: dict[int, bool], show: bool) -> None:
        numbers = {r.number for r in runs}
        for n in [n for n in self.traces if n not in numbers]:
            self.traces.pop(n).handle.remove()
        for r in runs:
            seg = self.traces.get(r.number)
            if seg is None:
                if len(r.trace) < 2:
                    continue
                seg = _Segments(self.server, f"/overlays/runs/r{r.number}", capacity=max(len(r.trace) - 1, 1),
                                thickness=6.0, rgb=r.rgb)  # under the live trace (2 px): a coloured border
                seg.set(np.stack([r.trace[:-1], r.trace[1:]], axis=1))
                self.traces[r.number] = seg
            seg.handle.visible = show and visible.get(r.number, True) and seg.count > 0

    def visible_numbers(self) -> list[int]:
        return [n for n, s in self.traces.items() if s.handle.visible]


class Overlays:
    """Handles of every overlay; ``render`` draws one inspected iteration."""

    def __init__(self, server: viser.ViserServer, *, on_cell_click: Callable[[int], None] | None = None):
        self.server = server
        self.pairs = _Segments(server, "/overlays/pairs", capacity=32, thickness=4.0)
        self.pairs_binding = _Segments(server, "/overlays/pairs_binding", capacity=16, thickness=8.0)
        self.vectors = _Segments(server, "/overlays/vectors", capacity=48, thickness=3.0, rgb=C.VECTOR)
        self.vectors_chosen = _Segments(server, "/overlays/vectors_chosen", capacity=24, thickness=6.0,
                                        rgb=C.VECTOR_CHOSEN)
        self.trace = _Trace(server, "/overlays/trace", thickness=2.0, rgb=C.TRACE_LIVE)
        self.shortcut = _Trace(server, "/overlays/shortcut", thickness=4.0, rgb=C.TRACE_SHORTCUT)
        self._shortcut_points: np.ndarray | None = None  # the array drawn (a new one redraws the line)
        self.runs = RunTraces(server)
        self.graph = _GraphView3D(server, on_click=on_cell_click)
        self.subgoal: viser.IcosphereHandle = server.scene.add_icosphere(
            "/overlays/subgoal", radius=0.014, color=C.SUBGOAL, visible=False, cast_shadow=False,
            receive_shadow=False)
        self.escape_tree = _Segments(server, "/overlays/escape_tree", capacity=64, thickness=2.0, rgb=C.ESCAPE_TREE)
        self.escape_marks = _Segments(server, "/overlays/escape_marks", capacity=24, thickness=3.0,
                                      rgb=C.DEADLOCK_MARK)
        self.labels: list[viser.LabelHandle] = [
            server.scene.add_label(f"/overlays/label_{k}", "", font_screen_scale=LABEL_SCALE, visible=False,
                                   anchor="center-center")
            for k in range(N_LABELS)]
        self.placed: list[Placed] = []  # the labels of the last render, with their boxes on screen
        self._wishes: list[Wish] = []  # what the last render wanted labelled (laid out again when the camera moves)
        self._label_lock = threading.Lock()  # renders (planner thread) and re-layouts (a camera move) both place
        self.renders = 0

    @property
    def graph_cells(self) -> dict[int, viser.BoxHandle]:
        return self.graph.cells

    def visible_labels(self) -> list[tuple[str, np.ndarray]]:
        return [(h.text, np.asarray(h.position)) for h in self.labels if h.visible]

    # -------------------------------------------------------------------------------------------- pieces
    def _render_pairs(self, snap: Snapshot, show: bool) -> None:
        n = snap.n_active
        if not show or n == 0:
            self.pairs.hide()
            self.pairs_binding.hide()
            return
        segs = np.stack([snap.pair_p1, snap.pair_p2], axis=1)
        colours = C.alpha_rgb(snap.pair_alpha)
        binding = np.zeros(n, bool)
        if len(snap.pair_binding) == n:
            binding = np.asarray(snap.pair_binding, bool)
        if (~binding).any():
            self.pairs.set(segs[~binding], colours[~binding])
        else:
            self.pairs.hide()
        if binding.any():
            self.pairs_binding.set(segs[binding], colours[binding])
        else:
            self.pairs_binding.hide()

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

    def _render_escape(self, escape: EscapeView | None, subgoal_points: np.ndarray | None) -> None:
        if escape is None:
            self.escape_tree.hide()
            self.escape_marks.hide()
            return
        nodes = np.asarray(escape.nodes, dtype=float).reshape(-1, 3)
        edges = np.asarray(escape.edges, dtype=int).reshape(-1, 2)
        ok = (edges >= 0).all(axis=1) & (edges < len(nodes)).all(axis=1) if len(edges) else np.zeros(0, bool)
        if ok.any():
            self.escape_tree.set(np.stack([nodes[edges[ok, 0]], nodes[edges[ok, 1]]], axis=1))
        else:
            self.escape_tree.hide()
        marks = [np.asarray(p, dtype=float) for p in escape.deadlocks]
        if subgoal_points is not None:
            marks += [np.asarray(p, dtype=float) for p in subgoal_points]
        if marks:
            d = 0.012
            segs = [seg for p in marks for seg in ((p - (d, 0, 0), p + (d, 0, 0)), (p - (0, d, 0), p + (0, d, 0)),
                                                   (p - (0, 0, d), p + (0, 0, d)))]
            self.escape_marks.set(np.asarray(segs))
        else:
            self.escape_marks.hide()

    def _render_labels(self, wanted: list[Wish], camera: CameraView | None) -> None:
        with self._label_lock:
            self._wishes = list(wanted)
            self._place(layout(wanted, camera, max_labels=N_LABELS))

    def relayout(self, camera: CameraView | None) -> None:
        """Lay the current labels out again for ``camera`` (a browser moved its view)."""
        with self._label_lock:
            if self._wishes:
                self._place(layout(self._wishes, camera, max_labels=N_LABELS))

    def _place(self, placed: list[Placed]) -> None:
        self.placed = placed
        for k, h in enumerate(self.labels):
            if k < len(placed):
                if h.text != placed[k].text:
                    h.text = placed[k].text
                if h.font_screen_scale != placed[k].scale:
                    h.font_screen_scale = placed[k].scale
                h.position = placed[k].position
                h.visible = True
            else:
                h.visible = False

    # -------------------------------------------------------------------------------------------- frame
    def render(self, *, snapshot: Snapshot | None, trace: np.ndarray | None, graph: GraphView | None,
               graph_iteration: int = 0, selected_cell: int | None = None, subgoal: np.ndarray | None,
               toggles: OverlayToggles, escape_subgoals: np.ndarray | None = None,
               camera: CameraView | None = None, cell_labels: bool = False,
               shortcut_trace: np.ndarray | None = None) -> None:
        """Draw one inspected iteration. ``cell_labels``: F on every first-level cell and F = g + h on the chosen
        one (while paused: labels cost a running page frames); ``camera`` lays labels out without overlap."""
        if snapshot is None:
            self.clear()
            return
        self._render_pairs(snapshot, toggles.pairs)
        self._render_vectors(snapshot, toggles.vectors)
        if graph is None:
            if self.graph.graph is not None:
                self.graph.clear()
        elif graph is not self.graph.graph:
            self.graph.build(graph)
        self.graph.set_visible(toggles.graph)
        self.graph.select(selected_cell)
        if trace is not None:
            self.trace.set(trace)
        self.trace.set_visible(toggles.trace)
        if shortcut_trace is not None and shortcut_trace is not self._shortcut_points:
            self.shortcut.clear()
            self.shortcut.set(shortcut_trace)
            self._shortcut_points = shortcut_trace
        self.shortcut.set_visible(toggles.trace)
        self._render_escape(snapshot.escape, escape_subgoals)
        if subgoal is not None:
            self.subgoal.position = subgoal
            self.subgoal.visible = True
        else:
            self.subgoal.visible = False
        wanted: list[Wish] = []
        if graph is not None and toggles.graph:
            wanted.extend(graph_label_wishes(graph, graph_iteration=graph_iteration, cells=cell_labels))
        elif subgoal is not None:
            wanted.append(Wish("sub-goal", np.asarray(subgoal) + np.array([0, 0, 0.03]), 0.0, LABEL_SCALE))
        if toggles.pairs and snapshot.n_active:
            i = int(np.argmin(snapshot.pair_d))
            d_mm = float(snapshot.pair_d[i]) * 1000
            if np.isfinite(d_mm):
                wanted.append(Wish(f"closest {d_mm:.1f} mm",
                                   0.5 * (np.asarray(snapshot.pair_p1[i]) + np.asarray(snapshot.pair_p2[i])), 1.0,
                                   LABEL_SCALE))
        self._render_labels(wanted, camera)
        self.renders += 1

    def clear(self) -> None:
        self.pairs.hide()
        self.pairs_binding.hide()
        self.vectors.hide()
        self.vectors_chosen.hide()
        self.trace.clear()
        self.shortcut.clear()
        self._shortcut_points = None
        self.subgoal.visible = False
        self.graph.clear()
        self.escape_tree.hide()
        self.escape_marks.hide()
        self._render_labels([], None)
