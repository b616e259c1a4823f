"""Runs side by side: a summary of every finished run of the current problem (its trace kept for the 3D view, one
colour per run) and the "compare methods" job that runs each method on the problem without blocking the page."""

from __future__ import annotations

import html
import math
import time
from dataclasses import dataclass, fields
from typing import Callable

import numpy as np

from workbench.planner.params import PlannerParams

MAX_RUNS = 8
RUN_RGB = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (140, 86, 75), (23, 190, 207), (188, 189, 34),
           (127, 127, 127), (148, 103, 189))
IGNORED_PARAMS = ("time_budget_s",)  # the GUI lifts the wall-clock budget (pauses count): not a user change
TRACE_POINTS = 800  # a kept trace is thinned to this many points


@dataclass(frozen=True)
class RunRecord:
    number: int  # 1, 2, ... within the problem
    method: str
    changed: tuple[tuple[str, float | int | str], ...]  # parameters that differ from the scene's
    mode: str
    reason: str
    iterations: int
    deadlocks: int
    subgoals: int
    clearance_m: float  # least distance of any pair along the run, m
    time_s: float  # planning (compute) time, s
    trace: np.ndarray  # (K, 3) end-effector positions, m
    compared: bool = False  # run by "compare methods"
    path_length_rad: float = math.nan  # joint-space length of the planner's path, rad
    duration_s: float = math.nan  # duration of the time-parameterised trajectory (as exported), s
    setup: tuple = ()  # (method, parameters, start, goal) as compared between runs
    versus: str = ""  # what differs from the run before it ("re-run of #2" when nothing does)
    duration_pending: bool = False  # the trajectory's duration is being computed

    @property
    def rgb(self) -> tuple[int, int, int]:
        return RUN_RGB[(self.number - 1) % len(RUN_RGB)]

    @property
    def label(self) -> str:
        return f"run {self.number}: {self.method}"


def changed_params(params: PlannerParams, base: PlannerParams) -> tuple[tuple[str, float | int | str], ...]:
    return tuple((f.name, getattr(params, f.name)) for f in fields(PlannerParams)
                 if f.name not in IGNORED_PARAMS and getattr(params, f.name) != getattr(base, f.name))


def thin_trace(points: np.ndarray, max_points: int = TRACE_POINTS) -> np.ndarray:
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if len(points) <= max_points:
        return points
    idx = np.unique(np.r_[np.linspace(0, len(points) - 1, max_points).astype(int), len(points) - 1])
    return points[idx]


def path_length(path) -> float:
    q = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum()) if len(q) > 1 else 0.0


def _setup(stepper) -> tuple:
    params = tuple((f.name, getattr(stepper.params, f.name)) for f in fields(PlannerParams)
                   if f.name not in IGNORED_PARAMS)
    return (str(getattr(stepper, "method", "")), params, tuple(np.round(np.asarray(stepper.q_start), 6)),
            tuple(np.round(np.asarray(stepper.q_goal), 6)))


def versus(setup: tuple, previous: "RunRecord | None") -> str:
    """What differs between this run's setup and the run before it, in a few words."""
    if previous is None or not previous.setup:
        return "first run"
    method, params, start, goal = setup
    p_method, p_params, p_start, p_goal = previous.setup
    diffs = []
    if method != p_method:
        diffs.append(f"method {method}")
    old = dict(p_params)
    diffs += [f"{name} {_fmt_value(old.get(name))}->{_fmt_value(v)}" for name, v in params if old.get(name) != v]
    if start != p_start:
        diffs.append("start moved")
    if goal != p_goal:
        diffs.append("goal moved")
    return ", ".join(diffs) if diffs else f"re-run of #{previous.number}"


def summarise(stepper, *, number: int, base: PlannerParams, trace: np.ndarray, time_s: float,
              compared: bool = False, duration_s: float = math.nan, previous: "RunRecord | None" = None
              ) -> RunRecord:
    """A record of a finished (or stopped) run; works with any stepper of ``make_stepper``."""
    snap = stepper.snapshot
    setup = _setup(stepper)
    return RunRecord(number=number, method=str(getattr(stepper, "method", snap.method)),
                     changed=changed_params(stepper.params, base), mode=snap.mode, reason=snap.reason,
                     iterations=int(snap.iteration), deadlocks=int(getattr(stepper, "deadlocks", 0)),
                     subgoals=int(getattr(stepper, "subgoals", 0)),
                     clearance_m=float(getattr(stepper, "min_clearance_m", math.nan)), time_s=float(time_s),
                     trace=thin_trace(trace), compared=compared,
                     path_length_rad=path_length(getattr(stepper, "path", ())), duration_s=float(duration_s),
                     setup=setup, versus=versus(setup, previous))


def _fmt_value(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


@dataclass(frozen=True)
class _Column:
    title: str
    value: Callable[[RunRecord], float]  # the figure (nan: none)
    text: Callable[[RunRecord], str]
    better: str  # "low" or "high": which end is best (among the runs that reached the goal)


def _finite(v: float) -> bool:
    return v is not None and math.isfinite(v)


COLUMNS: tuple[_Column, ...] = (
    _Column("iterations", lambda r: r.iterations, lambda r: str(r.iterations), "low"),
    _Column("dead-locks", lambda r: r.deadlocks, lambda r: str(r.deadlocks), "low"),
    _Column("sub-goals", lambda r: r.subgoals, lambda r: str(r.subgoals), "low"),
    _Column("path length, rad", lambda r: r.path_length_rad,
            lambda r: f"{r.path_length_rad:.2f}" if _finite(r.path_length_rad) else "-", "low"),
    _Column("trajectory, s", lambda r: r.duration_s,
            lambda r: "..." if r.duration_pending else (f"{r.duration_s:.2f}" if _finite(r.duration_s) else "-"),
            "low"),
    _Column("planning time, s", lambda r: r.time_s, lambda r: f"{r.time_s:.3f}", "low"),
    _Column("min clearance, mm", lambda r: 1000 * r.clearance_m,
            lambda r: f"{1000 * r.clearance_m:.1f}" if _finite(r.clearance_m) else "-", "high"),
)
BEST_MARK = "&#9733;"  # a star beside the best figure of each row
TH_STYLE = "text-align:left;padding:3px 5px;border-bottom:1px solid #999;white-space:nowrap"
TD_STYLE = "padding:3px 5px;border-bottom:1px solid #e3e3e3;text-align:right;white-space:nowrap"
LABEL_STYLE = "padding:3px 5px;border-bottom:1px solid #e3e3e3;text-align:left;color:#333;white-space:nowrap"


def best_numbers(runs: tuple[RunRecord, ...]) -> dict[str, set[int]]:
    """For each column, the run numbers holding its best figure (among runs that reached the goal)."""
    out: dict[str, set[int]] = {}
    for col in COLUMNS:
        cands = [(col.value(r), r.number) for r in runs if r.mode == "reached" and _finite(col.value(r))]
        if len(cands) < 2:
            out[col.title] = set()
            continue
        best = (min if col.better == "low" else max)(v for v, _ in cands)
        holders = {n for v, n in cands if v == best}
        out[col.title] = holders if len(holders) < len(cands) else set()  # a tie of all tells nothing
    return out


RUNS_PER_BLOCK = 3  # runs side by side in one table: more do not fit the panel legibly


def runs_html(runs: tuple[RunRecord, ...], *, visible: dict[int, bool] | None = None) -> str:
    """The runs table, one column per run and one row per figure (legible in the narrow panel; three runs per
    table, newer ones below): the result, iterations, dead-locks, sub-goals, path length, trajectory duration,
    planning time and minimum clearance, the best of each row starred; each run says what differs from the run
    before it."""
    if not runs:
        return "<p style='margin:0;color:#555'><i>No finished run yet. Plan, or press Compare methods.</i></p>"
    best = best_numbers(runs)
    blocks = [runs[k:k + RUNS_PER_BLOCK] for k in range(0, len(runs), RUNS_PER_BLOCK)]
    note = (f"<p style='margin:2px 0;color:#555;font-size:11px'>{BEST_MARK} best of the row among the runs that "
            f"reached the goal; planning time is compute time (pauses and the speed throttle excluded).</p>")
    return "".join(_block(block, best, visible) for block in blocks) + note


def _block(runs: tuple[RunRecord, ...], best: dict[str, set[int]], visible: dict[int, bool] | None) -> str:
    head = [f"<th style='{TH_STYLE}'></th>"]
    for r in runs:
        faded = "" if (visible or {}).get(r.number, True) else "opacity:0.25;"
        swatch = (f"<span style='display:inline-block;width:10px;height:10px;background:rgb{r.rgb};"
                  f"margin-right:4px;{faded}'></span>")
        head.append(f"<th style='{TH_STYLE}' data-run='{r.number}'>{swatch}#{r.number} {html.escape(r.method)}</th>")
    rows = ["<tr>" + "".join(head) + "</tr>"]

    def row(title: str, cells: list[str], attrs: str = "") -> str:
        return (f"<tr {attrs}><td style='{LABEL_STYLE}'>{title}</td>"
                + "".join(f"<td style='{TD_STYLE}'>{c}</td>" for c in cells) + "</tr>")

    results = []
    for r in runs:
        ok = r.mode == "reached"
        results.append(f"<span style='color:{'#1a7f37' if ok else '#b42318'};font-weight:700' "
                       f"title='{html.escape(r.reason)}'>{html.escape(r.mode)}</span>")
    rows.append(row("result", results, "data-row='result'"))
    for col in COLUMNS:
        cells = []
        for r in runs:
            text = html.escape(col.text(r))
            if r.number in best[col.title]:
                text = f"<b data-best='1'>{BEST_MARK} {text}</b>"
            cells.append(text)
        rows.append(row(col.title, cells, f"data-row='{html.escape(col.title)}'"))
    rows.append(row("vs run before", [f"<span style='color:#555;white-space:normal'>{html.escape(r.versus)}</span>"
                                      for r in runs], "data-row='versus'"))
    rows.append(row("params changed", ["<span style='white-space:normal'>" + html.escape(
        ", ".join(f"{k}={_fmt_value(v)}" for k, v in r.changed) or "scene's") + "</span>" for r in runs],
        "data-row='changed'"))
    return (f"<table class='wb-runs' style='{TABLE_STYLE}'>{''.join(rows)}</table>")


TABLE_STYLE = "border-collapse:collapse;font-size:12px;line-height:1.3;width:100%;margin-bottom:6px"


@dataclass
class CompareJob:
    """Runs ``methods`` one after the other on the planner thread, a slice of steps per call of ``work``."""

    methods: list[str]
    current: object | None = None  # the stepper of the method being run
    started: float = 0.0
    total: int = 0
    wall_budget_s: float = 20.0
    trace: list = None  # type: ignore[assignment]  # end-effector positions of the current method

    @property
    def done(self) -> bool:
        return self.current is None and not self.methods

    def work(self, make, finish, *, slice_s: float = 0.05) -> None:
        """Step the current method for about ``slice_s``; ``make(method)`` builds a stepper, ``finish(stepper,
        elapsed_s, trace)`` records it. A method that exceeds ``wall_budget_s`` is recorded as stopped."""
        if self.current is None:
            if not self.methods:
                return
            self.current = make(self.methods.pop(0))
            self.started = time.perf_counter()
            self.trace = [np.asarray(self.current.snapshot.ee_position, dtype=float)]
        stepper = self.current
        t_end = time.perf_counter() + slice_s
        while not stepper.done and time.perf_counter() < t_end:
            self.trace.append(np.asarray(stepper.step().ee_position, dtype=float))
        elapsed = time.perf_counter() - self.started
        if stepper.done or elapsed > self.wall_budget_s:
            self.current = None
            finish(stepper, elapsed, np.asarray(self.trace))
