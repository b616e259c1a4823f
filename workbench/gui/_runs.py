"""Runs side by side: a summary of every finished run of the current problem (its trace kept for the 3D view, one
colour per run) and the "compare methods" job that runs each method on the problem without blocking the page."""

from __future__ import annotations

import html
import math
import time
from dataclasses import dataclass, fields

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
    clearance_m: float
    time_s: float
    trace: np.ndarray  # (K, 3) end-effector positions, m
    compared: bool = False  # run by "compare methods"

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


def summarise(stepper, *, number: int, base: PlannerParams, trace: np.ndarray, time_s: float,
              compared: bool = False) -> RunRecord:
    """A record of a finished (or stopped) run; works with any stepper of ``make_stepper``."""
    snap = stepper.snapshot
    return RunRecord(number=number, method=str(getattr(stepper, "method", snap.method)),
                     changed=changed_params(stepper.params, base), mode=snap.mode, reason=snap.reason,
                     iterations=int(snap.iteration), deadlocks=int(getattr(stepper, "deadlocks", 0)),
                     subgoals=int(getattr(stepper, "subgoals", 0)),
                     clearance_m=float(getattr(stepper, "min_clearance_m", math.nan)), time_s=float(time_s),
                     trace=thin_trace(trace), compared=compared)


def _fmt_value(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def runs_html(runs: tuple[RunRecord, ...], *, visible: dict[int, bool] | None = None) -> str:
    """The runs table: method, parameters changed, result, iterations, dead-locks, sub-goals, clearance, time."""
    if not runs:
        return "<p style='margin:0;color:#555'><i>No finished run yet. Plan, or press Compare methods.</i></p>"
    rows = []
    for r in runs:
        swatch = (f"<span style='display:inline-block;width:10px;height:10px;background:rgb{r.rgb};"
                  f"margin-right:4px;{'' if (visible or {}).get(r.number, True) else 'opacity:0.25;'}'></span>")
        changed = ", ".join(f"{k}={_fmt_value(v)}" for k, v in r.changed) or "scene's"
        ok = r.mode == "reached"
        result = (f"<span style='color:{'#1a7f37' if ok else '#b42318'};font-weight:600'>{html.escape(r.mode)}</span>"
                  f"<br><span style='color:#555'>{html.escape(r.reason[:60])}</span>")
        clearance = f"{r.clearance_m * 1000:.1f}" if math.isfinite(r.clearance_m) else "-"
        rows.append(f"<tr><td>{swatch}{r.number}</td><td>{html.escape(r.method)}</td>"
                    f"<td>{html.escape(changed)}</td><td>{result}</td><td>{r.iterations}</td><td>{r.deadlocks}</td>"
                    f"<td>{r.subgoals}</td><td>{clearance}</td><td>{r.time_s:.2f}</td></tr>")
    head = ("<tr><th>#</th><th>method</th><th>params changed</th><th>result</th><th>it.</th><th>dead-locks</th>"
            "<th>sub-goals</th><th>clear. mm</th><th>time s</th></tr>")
    return (f"<table class='wb-runs' style='{TABLE_STYLE}'>{head}{''.join(rows)}</table>")


TABLE_STYLE = "border-collapse:collapse;font-size:11px;line-height:1.25;width:100%"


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
