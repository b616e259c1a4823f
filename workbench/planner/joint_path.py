"""Joint-space paths (arrays of configurations, rad): their length, their corners and their resampling on the
exporter's grid. Shared by the shortcut stage, the local runs and escape's tree."""

from __future__ import annotations

import numpy as np


def path_length(path: np.ndarray) -> float:
    """The sum of the Euclidean joint-space lengths of the path's segments, rad."""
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


def densify(path: np.ndarray, max_step_rad: float) -> np.ndarray:
    """The path with extra points on its segments so that no joint moves more than ``max_step_rad``."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step_rad - 1e-9)))
        for s in range(1, n + 1):
            out.append(a + (b - a) * (s / n))
    return np.array(out)
