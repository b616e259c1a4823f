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
each a straight joint segment accepted only when the checker clears it; then resampling so that no joint moves
more than ``max_step_rad`` between two points (the exporter's grid).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


def path_length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def reduce_collinear(path: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Drop vertices that lie on the straight segment between their neighbours (the dense steps of a run are
    not collinear in general; resampled straight segments are)."""
    if len(path) < 3:
        return path
    keep = [0]
    for i in range(1, len(path) - 1):
        a, b, c = path[keep[-1]], path[i], path[i + 1]
        ab, bc = b - a, c - b
        cross = np.linalg.norm(ab) * np.linalg.norm(bc) - float(ab @ bc)
        if cross > tol:
            keep.append(i)
    keep.append(len(path) - 1)
    return path[keep]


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
        seg = np.linalg.norm(np.diff(W, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        if total <= 0:
            break
        s1, s2 = np.sort(rng.uniform(0.0, total, size=2))
        i1 = int(np.searchsorted(cum, s1, side="right") - 1)
        i2 = int(np.searchsorted(cum, s2, side="right") - 1)
        i1, i2 = min(i1, len(W) - 2), min(i2, len(W) - 2)
        if i2 - i1 < 1:
            continue  # both points on one segment: already straight
        p1 = W[i1] + (W[i1 + 1] - W[i1]) * ((s1 - cum[i1]) / max(seg[i1], 1e-12))
        p2 = W[i2] + (W[i2 + 1] - W[i2]) * ((s2 - cum[i2]) / max(seg[i2], 1e-12))
        old = (cum[i1 + 1] - s1) + (cum[i2] - cum[i1 + 1]) + (s2 - cum[i2])
        if np.linalg.norm(p2 - p1) > old - 1e-6:
            continue
        if checker.segment_free(p1, p2):
            W = np.vstack([W[: i1 + 1], p1[None], p2[None], W[i2 + 1:]])
            W = _dedupe(W)
    return W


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


def _dedupe(W: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    keep = [0] + [i for i in range(1, len(W)) if np.max(np.abs(W[i] - W[i - 1])) > eps]
    if keep[-1] != len(W) - 1:
        keep[-1] = len(W) - 1
    return W[keep]


def densify(path: np.ndarray, max_step_rad: float) -> np.ndarray:
    """The path with extra points on its segments so that no joint moves more than ``max_step_rad``."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step_rad - 1e-9)))
        for s in range(1, n + 1):
            out.append(a + (b - a) * (s / n))
    return np.array(out)


@dataclass(frozen=True)
class Shortened:
    """The stage's outcome: the exported path and what it cost."""

    path: np.ndarray  # (N, nv) rad: the shortened path resampled at step_rad per joint, start and goal exact
    raw_length_rad: float  # the planner's path, joint-space length
    length_rad: float  # the shortened one
    waypoints: int  # the shortened path's corners, before resampling
    queries: int  # distance queries the checker spent
    time_s: float


def shorten(world, path: np.ndarray, params, *, q_start: np.ndarray, q_goal: np.ndarray) -> Shortened:
    """The planner's ``path`` (rad) shortened under ``params`` (``shortcut_attempts`` random shortcuts after the
    whole-path segment, ``shortcut_queries`` distance queries at most, ``shortcut_margin_m`` of certified
    clearance on every new segment; the random draws seeded by ``shortcut_seed``), resampled at ``step_rad``."""
    from workbench.planner.segment_checker import SegmentChecker

    t0 = time.perf_counter()
    raw = np.array(path, float)
    checker = SegmentChecker(world, margin_m=params.shortcut_margin_m)
    checker.budget = params.shortcut_queries if params.shortcut_queries > 0 else None
    short = shortcut(raw, checker, np.random.default_rng(params.shortcut_seed), attempts=params.shortcut_attempts,
                     greedy=False)
    final = densify(short, params.step_rad) if len(short) > 1 else raw.copy()
    final[0], final[-1] = q_start, q_goal
    return Shortened(final, path_length(raw), path_length(final), len(short), checker.queries,
                     time.perf_counter() - t0)
