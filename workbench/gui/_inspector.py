"""The inspector panel and the legend, as HTML built from one snapshot (pure functions: no viser, no pinocchio).

For the inspected iteration: the active pairs (robot body / object, d, alpha, binding in the QP, switched), the
V_i of the switched pairs with the chosen one and the eq. 7 weights, the dead-lock detector's figures and verdict,
and for a graph in force the table of the paper's 26 first-level cells (status, F, g, h, k) sorted by F.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass

import numpy as np

from workbench.gui import _palette as C
from workbench.gui._cloud_display import MAX_DISPLAY_POINTS
from workbench.gui._history import GraphSpan
from workbench.planner.snapshot import CellView, GraphView, Snapshot

MAX_PAIR_ROWS = 12
TABLE = "border-collapse:collapse;font-size:11px;line-height:1.25;width:100%"
TH = "text-align:left;border-bottom:1px solid #999;padding:1px 3px"
TD = "padding:1px 3px;border-bottom:1px solid #eee"


@dataclass(frozen=True)
class InspectorView:
    """What the inspector shows: the snapshot of one iteration and the graph in force then."""

    snapshot: Snapshot
    last_iteration: int  # the newest iteration of the run
    span: GraphSpan | None
    selected_cell: int | None  # index into ``span.graph.cells``
    exact: bool = True  # False when the iteration was thinned away and the nearest earlier one is shown


def _num(v: float, fmt: str = ".3f") -> str:
    return format(v, fmt) if math.isfinite(v) else ("inf" if v > 0 else ("-inf" if v < 0 else "nan"))


def _swatch(rgb, *, outline: bool = False) -> str:
    border = f"border:2px solid {C.css(rgb)};background:transparent" if outline else f"background:{C.css(rgb)}"
    return f"<span style='display:inline-block;width:10px;height:10px;{border};margin-right:3px'></span>"


def _table(head: list[str], rows: list[str], cls: str) -> str:
    th = "".join(f"<th style='{TH}'>{h}</th>" for h in head)
    return f"<table class='{cls}' style='{TABLE}'><tr>{th}</tr>{''.join(rows)}</table>"


def _row(cells: list[str], *, style: str = "", attrs: str = "") -> str:
    return f"<tr style='{style}' {attrs}>" + "".join(f"<td style='{TD}'>{c}</td>" for c in cells) + "</tr>"


def short_body(name: str) -> str:
    """A body name without the robot's prefix (``panda_leftfinger_0`` -> ``leftfinger_0``): the table is narrow."""
    for prefix in ("panda_", "ur_", "xarm_", "kinova_"):
        if name.startswith(prefix) and len(name) > len(prefix):
            return name[len(prefix):]
    return name


def _flag(arr: np.ndarray, i: int) -> bool:
    return bool(arr[i]) if i < len(arr) else False


# ---------------------------------------------------------------------------------------------- sections
def pairs_html(s: Snapshot) -> str:
    if not s.n_active:
        return "<p style='margin:2px 0'><b>Active pairs:</b> none within d_i</p>"
    order = np.argsort(s.pair_d)
    rows = []
    for i in order[:MAX_PAIR_ROWS]:
        i = int(i)
        a, b = s.pair_names[i]
        rgb = tuple(int(x) for x in C.alpha_rgb(np.array([s.pair_alpha[i]]))[0])
        binding = _flag(s.pair_binding, i)
        switched = _flag(s.pair_switched, i)
        role = ", ".join(r for r, on in (("binding", binding), ("switched", switched)) if on) or "-"
        rows.append(_row([f"{_swatch(rgb)}{i}", html.escape(short_body(a)), html.escape(short_body(b)),
                          _num(1000 * float(s.pair_d[i]), ".1f"), _num(float(s.pair_alpha[i]), ".2f"), role],
                         style="font-weight:600" if binding else "", attrs=f"data-pair='{i}'"))
    more = (f"<p style='margin:0;color:#555'>... and {s.n_active - MAX_PAIR_ROWS} farther pairs</p>"
            if s.n_active > MAX_PAIR_ROWS else "")
    n_bind = int(np.count_nonzero(s.pair_binding)) if len(s.pair_binding) else 0
    return (f"<p style='margin:2px 0'><b>Active pairs:</b> {s.n_active} within d_i, {n_bind} binding in the QP</p>"
            + _table(["#", "robot body", "object", "d mm", "alpha", "in QP / eq. 7"], rows, "wb-pairs") + more)


def vectors_html(s: Snapshot) -> str:
    m = len(s.vec_pair)
    if m == 0:
        return "<p style='margin:2px 0'><b>V_i:</b> no pair switched this iteration</p>"
    rows = []
    for k in np.argsort(-np.asarray(s.vec_score)):
        k = int(k)
        pi = int(s.vec_pair[k])
        chosen = bool(s.vec_chosen[k])
        names = s.pair_names[pi] if pi < s.n_active else ("?", "?")
        v = np.asarray(s.vec_v[k]) * 1000.0
        w = float(s.vec_weight[k]) if k < len(s.vec_weight) else math.nan
        rgb = C.VECTOR_CHOSEN if chosen else C.VECTOR
        rows.append(_row([f"{_swatch(rgb)}{pi}", html.escape(f"{short_body(names[0])} / {short_body(names[1])}"),
                          f"({v[0]:.0f}, {v[1]:.0f}, {v[2]:.0f})", _num(1000 * float(s.vec_score[k]), ".1f"),
                          _num(w, ".3f"), "<b>chosen</b>" if chosen else "-"],
                         style="font-weight:600" if chosen else "", attrs=f"data-vector='{k}'"))
    return ("<p style='margin:2px 0'><b>V_i of switched pairs</b> (eq. 7 weight (1 - alpha)/N)</p>"
            + _table(["pair", "bodies", "V_i mm", "score mm", "weight", ""], rows, "wb-vectors"))


def detector_html(s: Snapshot) -> str:
    d = s.detector
    if d is None:
        return "<p style='margin:2px 0'><b>Detector:</b> <i>no figures in this snapshot</i></p>"
    ratio = d.net_rad / d.path_rad if d.path_rad > 0 else math.nan
    verdict = (f"<span style='color:{C.css(C.COLLISION)};font-weight:700'>fired: {html.escape(d.verdict)}</span>"
               if d.verdict else "quiet")
    return ("<p style='margin:2px 0'><b>Detector</b> (section 3.1): " + verdict + "</p>"
            + _table(["window", "path rad", "net rad", "net/path", "mean step", "no progress", "same set"],
                     [_row([str(d.window), _num(d.path_rad), _num(d.net_rad), _num(ratio, ".2f"),
                            _num(d.mean_step_rad, ".4f"), f"{d.no_progress_iterations} it.",
                            f"{d.same_constraints_iterations} it."])], "wb-detector"))


def _cell_status_html(c: CellView) -> str:
    if c.chosen:
        return f"{_swatch(C.SUBGOAL)}<b>chosen</b>"
    if c.status == "free":
        return f"{_swatch(C.F_LOW)}free"
    return f"{_swatch(C.STATUS_RGB.get(c.status, C.UNREACHABLE), outline=True)}{html.escape(c.status)}"


NOT_EVALUATED = "&ndash;"  # a cell without a configuration (unreachable by IK, tabu) has no g, h or k


def evaluated(c: CellView) -> bool:
    """Whether the cell's g, h and k were computed: it has a configuration (IK reached it, it is not tabu)."""
    return c.status not in ("unreachable", "tabu") and (c.q is not None or c.status in ("free", "centre"))


def graph_rows(graph: GraphView) -> list[tuple[int, CellView]]:
    """The 26 first-level cells (index into ``graph.cells``, cell) sorted by F (not finite last), then offset."""
    items = [(k, c) for k, c in enumerate(graph.cells) if c.level == 1 and c.status != "centre"]
    return sorted(items, key=lambda kc: (not math.isfinite(kc[1].F), kc[1].F if math.isfinite(kc[1].F) else 0.0,
                                         kc[1].offset))


def graph_html(span: GraphSpan | None, iteration: int, selected: int | None) -> str:
    if span is None:
        return "<p style='margin:2px 0'><b>Local graph:</b> none in force at this iteration</p>"
    g = span.graph
    rows = []
    for rank, (k, c) in enumerate(graph_rows(g), start=1):
        sel = selected == k
        style = ("background:#fde3f1;" if c.chosen else "") + ("outline:2px solid #000;font-weight:700" if sel else "")
        mark = "&#9654; " if sel else ""
        figures = [_num(c.F), _num(c.g), _num(c.h), str(c.k)] if evaluated(c) else [NOT_EVALUATED] * 4
        rows.append(_row([f"{mark}{rank}", "({:+d},{:+d},{:+d})".format(*c.offset), _cell_status_html(c),
                          *figures], style=style,
                         attrs=f"data-cell='{k}'" + (" data-selected='1'" if sel else "")
                         + (" data-chosen='1'" if c.chosen else "")))
    extra = []
    chosen = [(k, c) for k, c in enumerate(g.cells) if c.chosen]
    if chosen and chosen[0][1].level != 1:
        k, c = chosen[0]
        extra.append(f"chosen at level {c.level}: offset ({c.offset[0]:+d},{c.offset[1]:+d},{c.offset[2]:+d}), "
                     f"F {_num(c.F)}, g {_num(c.g)}, h {_num(c.h)}, k {c.k}")
    if not chosen:
        extra.append("no cell chosen: " + html.escape(g.reason))
    if selected is not None and 0 <= selected < len(g.cells) and g.cells[selected].level != 1:
        c = g.cells[selected]
        extra.append(f"&#9654; selected: level {c.level} cell ({c.offset[0]:+d},{c.offset[1]:+d},{c.offset[2]:+d}), "
                     f"{html.escape(c.status)}, F {_num(c.F)}, g {_num(c.g)}, h {_num(c.h)}, k {c.k}")
    head = (f"<p style='margin:2px 0'><b>Local graph</b>: {html.escape(span.note(iteration))}; level {g.level}, "
            f"cell {g.spacing_m * 1000:.0f} mm, {len(g.cells)} cells, centre F {_num(g.centre_F)}, "
            f"{g.elapsed_ms:.0f} ms. {html.escape(g.reason)}</p>")
    foot = "".join(f"<p style='margin:1px 0'>{e}</p>" for e in extra)
    return (head + _table(["F rank", "offset", "status", "F", "g", "h", "k"], rows, "wb-cells") + foot
            + "<p style='margin:1px 0;color:#555'>Click a cell in the 3D view to select its row.</p>")


def inspector_html(view: InspectorView | None) -> str:
    if view is None:
        return "<p style='margin:0;color:#555'><i>Nothing to inspect: press Plan or Step.</i></p>"
    s = view.snapshot
    where = "latest" if s.iteration == view.last_iteration else f"of {view.last_iteration}"
    note = "" if view.exact else " <i>(nearest kept snapshot: long runs keep every event, thin the rest)</i>"
    events = "; ".join(f"{e.kind}: {e.message}" for e in s.events)
    head = (f"<p style='margin:2px 0' class='wb-inspect-head' data-iteration='{s.iteration}'>"
            f"<b>Iteration {s.iteration}</b> ({where}){note}: <b>{html.escape(s.mode)}</b>, "
            f"{html.escape(s.method or '')} step {s.step_rad:.4f} rad, "
            + (f"closest {1000 * s.min_distance_m:.1f} mm" if math.isfinite(s.min_distance_m)
               else "no pair within d_i") + (f"<br>events: {html.escape(events)}" if events else "")
            + "</p>")
    return (head + escape_html(s) + pairs_html(s) + vectors_html(s) + detector_html(s)
            + graph_html(view.span, s.iteration, view.selected_cell))


def escape_html(s: Snapshot) -> str:
    e = s.escape
    if e is None:
        return ""
    n_nodes = len(e.nodes)
    goal_side = int(np.count_nonzero(np.asarray(e.node_tree) == 1)) if len(e.node_tree) else 0
    return (f"<p style='margin:2px 0'><b>Escape</b>: {html.escape(e.stage or '-')}; "
            f"{_count(len(e.subgoals_q), 'sub-goal')} (ghost arms: the last 3), "
            f"{_count(len(e.deadlocks), 'dead-lock')} remembered, tree of {_count(n_nodes, 'node')} "
            f"({n_nodes - goal_side} from the start, {goal_side} from the goal), {len(e.edges)} edges</p>")


def _count(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def legend_html() -> str:
    def grad(a, b) -> str:
        return (f"<span style='display:inline-block;width:34px;height:10px;margin-right:3px;"
                f"background:linear-gradient(90deg,{C.css(a)},{C.css(b)})'></span>")
    items = [
        (grad(C.PAIR_NEAR, C.PAIR_FAR), "pair, colour by alpha: d_s (0) to d_i (1); thick: binding in the QP"),
        (_swatch(C.VECTOR), "V_i of a switched pair"),
        (_swatch(C.VECTOR_CHOSEN), "the chosen V_i"),
        (_swatch(C.TRACE_LIVE), "end-effector trace of the run in progress"),
        (_swatch(C.TRACE_SHORTCUT), "the reached path after the shortcut stage: what Export writes"),
        (_swatch((31, 119, 180)) + _swatch((255, 127, 14)), "earlier runs, one colour each (Runs table)"),
        (_swatch(C.SUBGOAL), "chosen cell, its A* path and the sub-goal"),
        (grad(C.F_LOW, C.F_HIGH), "free cell by F: lowest to highest"),
        (_swatch(C.COLLISION, outline=True), "cell in collision"),
        (_swatch(C.UNREACHABLE, outline=True), "cell unreachable (IK)"),
        (_swatch(C.TABU, outline=True), "tabu cell (near an earlier dead-lock)"),
        (_swatch(C.CENTRE), "dead-lock cell (graph centre)"),
        (_swatch(C.SELECTED, outline=True), "cell selected in the table"),
        (_swatch(C.ESCAPE_TREE), "escape: tree of runs"),
        (grad(C.CLOUD_LOW, C.CLOUD_HIGH), f"point-cloud obstacle, by height in its frame (at most "
                                          f"{MAX_DISPLAY_POINTS:,} points drawn; Display says how many)"),
        (_swatch(C.VOXEL), "its collision model, the occupied voxels (Display: cloud voxels); its pairs name "
                           "a tile of it, cloud#k"),
    ]
    return ("<div class='wb-legend' style='font-size:11px;line-height:1.35'>"
            + "".join(f"<div>{sw}{html.escape(text)}</div>" for sw, text in items) + "</div>")
