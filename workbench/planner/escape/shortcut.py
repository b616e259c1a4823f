"""Shortening a joined path: random shortcuts between two points anywhere on the path (not only its vertices,
as OMPL's ``shortcutPath`` does), each a straight joint segment accepted only when the dense checker clears
it; then resampling so that no joint moves more than ``max_step_rad`` between two points (the exporter's grid).
"""

from __future__ import annotations

import time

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


def shortcut(path: np.ndarray, checker, rng: np.random.Generator, *, attempts: int, deadline: float) -> np.ndarray:
    """Shortened copy of ``path`` (waypoints, rad): first the whole path as one segment, then random pairs of
    points on it."""
    W = np.array(path, float)
    if len(W) < 3:
        return W
    if checker.segment_free(W[0], W[-1]):
        return W[[0, -1]]
    W = reduce_collinear(W)
    for _ in range(int(attempts)):
        if time.perf_counter() > deadline or len(W) < 3:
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
