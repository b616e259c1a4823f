"""The shortcut stage: every method's path, before export, shortened by straight joint segments that a
conservative-advancement checker certifies (``segment_checker.py``), with budgets counted in checks (never in
seconds, so the result does not depend on the machine's load). ``shorten`` is the stage (``run.finish`` calls it
unless ``shortcut = "off"``); ``shortcut`` is the algorithm:

1. the whole path as one straight segment;
2. a deterministic greedy pass over the path's vertices: from the current vertex i, the farthest vertex j first,
   then halving the distance (i + (j - i) / 2, ...), then a few bisection steps between the last failure and
   the first success (``refine``); the path jumps to the best j found (a dense run step i -> i + 1 is always
   kept as it is: the run checked it);
3. random shortcuts between two points anywhere on the path (not only its vertices, as OMPL's ``shortcutPath``
   does), ``attempts`` of them;
each a straight joint segment accepted only when the checker clears it. Then ``bend``: random shortcuts again,
each a straight segment if the checker clears it within a few queries, else a local run of the constraints
method (``local_run.py``) from one point toward the other, kept when it reaches it by a shorter way. A straight
segment that grazes an obstacle costs hundreds of certified queries (each advances by the clearance left); the
run slides along the obstacle under the velocity dampers at one proximity query per step, the way the planner's
own paths do. Last, resampling so that no joint moves more than ``max_step_rad`` between two points (the
exporter's grid).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from workbench.planner.joint_path import densify, path_length, reduce_collinear

BEND_SEGMENT_QUERIES = 20  # distance queries a straight try of the bending pass may take before the run
BEND_RUN_SLACK = 1.5  # a bending run may take this many times the iterations of a straight run ...
BEND_RUN_EXTRA = 10  # ... plus this many
BEND_STALL_WINDOW = 5  # iterations over which a bending run must progress (escape's runs use the same)


def shortcut(path: np.ndarray, checker, rng: np.random.Generator, *, attempts: int, greedy: bool = True,
             refine: int = 2, deadline: float | None = None) -> np.ndarray:
    """Shortened copy of ``path`` (waypoints, rad). ``deadline`` (perf_counter seconds) only guards the plan's
    overall time budget; the work is bounded by the check counts."""
    W = np.array(path, float)
    if len(W) < 3:
        return W
    if checker.segment_free(W[0], W[-1]):
        return W[[0, -1]]
    W = reduce_collinear(W)
    if greedy:
        W = greedy_pass(W, checker, refine=refine, deadline=deadline)
    for _ in range(int(attempts)):
        if (deadline is not None and time.perf_counter() > deadline) or len(W) < 3 or _exhausted(checker):
            break
        drawn = _draw(W, rng)
        if drawn is None:
            continue
        i1, i2, p1, p2, _ = drawn
        if checker.segment_free(p1, p2):
            W = _splice(W, i1, i2, np.array([p1, p2]))
    return W


def _draw(W: np.ndarray, rng: np.random.Generator):
    """Two random points of the path by arc length: (i1, i2, p1, p2, the path's length between them), p1 on
    segment i1 and p2 on segment i2 > i1; None when both fall on one segment or a straight line between them
    would not be shorter."""
    seg = np.linalg.norm(np.diff(W, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 0:
        return None
    s1, s2 = np.sort(rng.uniform(0.0, cum[-1], size=2))
    i1 = min(int(np.searchsorted(cum, s1, side="right") - 1), len(W) - 2)
    i2 = min(int(np.searchsorted(cum, s2, side="right") - 1), len(W) - 2)
    if i2 - i1 < 1:
        return None  # both points on one segment: already straight
    p1 = W[i1] + (W[i1 + 1] - W[i1]) * ((s1 - cum[i1]) / max(seg[i1], 1e-12))
    p2 = W[i2] + (W[i2 + 1] - W[i2]) * ((s2 - cum[i2]) / max(seg[i2], 1e-12))
    old = (cum[i1 + 1] - s1) + (cum[i2] - cum[i1 + 1]) + (s2 - cum[i2])
    if np.linalg.norm(p2 - p1) > old - 1e-6:
        return None
    return i1, i2, p1, p2, old


def bend(path: np.ndarray, checker, runs, rng: np.random.Generator, *, attempts: int, iterations: int,
         step_rad: float, segment_queries: int = BEND_SEGMENT_QUERIES) -> tuple[np.ndarray, int]:
    """(the path shortened by ``attempts`` random shortcuts, the run iterations spent). Each shortcut p1 -> p2 is
    the straight segment when ``checker`` clears it within ``segment_queries`` distance queries, else a local run
    (``runs``: a ``local_run.Connector``) p1 -> p2 of at most ``BEND_RUN_SLACK`` x max|p2 - p1| / ``step_rad`` +
    ``BEND_RUN_EXTRA`` iterations, kept when it reaches p2 along a shorter way than the path's. The runs stop
    when ``iterations`` are spent."""
    W = reduce_collinear(np.array(path, float))
    spent = 0
    saved, checker.max_queries = checker.max_queries, int(segment_queries)
    try:
        for _ in range(int(attempts)):
            if len(W) < 3 or spent >= iterations:
                break
            drawn = _draw(W, rng)
            if drawn is None:
                continue
            i1, i2, p1, p2, old = drawn
            if checker.segment_free(p1, p2):
                W = _splice(W, i1, i2, np.array([p1, p2]))
                continue
            cap = int(BEND_RUN_SLACK * float(np.max(np.abs(p2 - p1))) / step_rad) + BEND_RUN_EXTRA
            run = runs.run(p1, p2, min(cap, int(iterations) - spent))
            while not run.done:
                run.advance(run.max_iterations + 1)  # (one compiled call: the iterations and the ending check)
            spent += run.iterations
            if run.reached:
                bent = np.array(run.path)
                if path_length(bent) < old - 1e-6:
                    W = _splice(W, i1, i2, reduce_collinear(bent))
    finally:
        checker.max_queries = saved
    return W, spent


def greedy_pass(W: np.ndarray, checker, *, refine: int = 2, deadline: float | None = None,
                min_span: int = 4) -> np.ndarray:
    """From each kept vertex i, jump to the farthest vertex a straight segment reaches: the last vertex first,
    then halving the distance down to ``min_span`` vertices, then ``refine`` bisection steps toward the
    nearest failure. When no jump of ``min_span`` or more is clear, the path's own vertices up to
    i + ``min_span`` are kept (the path was valid there) and the pass goes on from there."""
    n = len(W)
    out = [0]
    i = 0
    while i < n - 1:
        if (deadline is not None and time.perf_counter() > deadline) or _exhausted(checker):
            out.extend(range(i + 1, n))
            break
        fail, found = None, None
        span = n - 1 - i
        while span >= min_span:
            j = i + span
            if checker.segment_free(W[i], W[j]):
                found = j
                break
            fail = j
            span //= 2
        if found is None:
            nxt = min(i + min_span, n - 1)
            out.extend(range(i + 1, nxt + 1))
            i = nxt
            continue
        for _ in range(refine if fail is not None else 0):
            if fail - found < 2:
                break
            mid = (found + fail) // 2
            if checker.segment_free(W[i], W[mid]):
                found = mid
            else:
                fail = mid
        out.append(found)
        i = found
    return W[out]


def _exhausted(checker) -> bool:
    budget = getattr(checker, "budget", None)
    return budget is not None and budget <= 0


def _splice(W: np.ndarray, i1: int, i2: int, middle: np.ndarray) -> np.ndarray:
    """The path W with its stretch between a point of segment i1 and a point of segment i2 replaced by ``middle``
    (from the first point to the second, both included)."""
    return _dedupe(np.vstack([W[: i1 + 1], middle, W[i2 + 1:]]))


def _dedupe(W: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    keep = [0] + [i for i in range(1, len(W)) if np.max(np.abs(W[i] - W[i - 1])) > eps]
    if keep[-1] != len(W) - 1:
        keep[-1] = len(W) - 1
    return W[keep]


@dataclass(frozen=True)
class Shortened:
    """The stage's outcome: the exported path and what it cost."""

    path: np.ndarray  # (N, nv) rad: the shortened path resampled at step_rad per joint, start and goal exact
    raw_length_rad: float  # the planner's path, joint-space length
    length_rad: float  # the shortened one
    waypoints: int  # the shortened path's corners, before resampling
    queries: int  # distance queries the checker spent
    time_s: float
    run_iterations: int = 0  # local-run iterations the bending pass spent


def shorten(world, path: np.ndarray, params, *, q_start: np.ndarray, q_goal: np.ndarray) -> Shortened:
    """The planner's ``path`` (rad) shortened under ``params`` (``shortcut_attempts`` random shortcuts after the
    whole-path segment, ``shortcut_queries`` distance queries at most, ``shortcut_margin_m`` of certified
    clearance on every new segment; the random draws seeded by ``shortcut_seed``), then bent (``bend``:
    ``shortcut_attempts`` more, with local runs of at most ``shortcut_run_iterations`` iterations in all, and
    ``shortcut_run_iterations_per_rad`` per radian the path is longer than the straight line start -> goal, so
    that a path with little to gain costs little), resampled at ``step_rad``."""
    from workbench.planner.local_run import Connector
    from workbench.planner.segment_checker import SegmentChecker

    t0 = time.perf_counter()
    raw = np.array(path, float)
    checker = SegmentChecker(world, margin_m=params.shortcut_margin_m)
    checker.budget = params.shortcut_queries if params.shortcut_queries > 0 else None
    rng = np.random.default_rng(params.shortcut_seed)
    short = shortcut(raw, checker, rng, attempts=params.shortcut_attempts, greedy=False)
    excess_rad = path_length(short) - float(np.linalg.norm(np.asarray(q_goal) - np.asarray(q_start)))
    budget = min(params.shortcut_run_iterations, int(params.shortcut_run_iterations_per_rad * excess_rad))
    spent = 0
    if budget > 0 and len(short) > 2:
        runs = Connector(world, q_start, q_goal, params, stall_window=BEND_STALL_WINDOW)
        short, spent = bend(short, checker, runs, rng, attempts=params.shortcut_attempts, iterations=budget,
                            step_rad=params.step_rad)
    final = densify(short, params.step_rad) if len(short) > 1 else raw.copy()
    final[0], final[-1] = q_start, q_goal
    return Shortened(final, path_length(raw), path_length(final), len(short), checker.queries,
                     time.perf_counter() - t0, spent)
