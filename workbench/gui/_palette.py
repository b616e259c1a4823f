"""Colours of the 3D overlays and of the legend that explains them: one place, chosen to read on white.

Every colour has a WCAG contrast ratio of at least 2.5 against white (the pale end of the F scale is drawn as an
opaque box with a dark outline), and the chosen cell / sub-goal colour is outside the F scale.
"""

from __future__ import annotations

import numpy as np

Rgb = tuple[int, int, int]

PAIR_NEAR: Rgb = (200, 30, 30)  # alpha 0: at the security distance d_s
PAIR_FAR: Rgb = (215, 130, 0)  # alpha 1: at the influence distance d_i
VECTOR: Rgb = (90, 90, 90)  # V_i not chosen
VECTOR_CHOSEN: Rgb = (0, 130, 60)  # the chosen V_i
TRACE_LIVE: Rgb = (20, 20, 20)  # the run in progress
TRACE_SHORTCUT: Rgb = (0, 100, 200)  # the reached path after the shortcut stage: what Export writes
SUBGOAL: Rgb = (220, 0, 140)  # the chosen cell, its A* path and the sub-goal sphere (outside the F scale)
F_LOW: Rgb = (8, 48, 140)  # lowest F of a graph
F_HIGH: Rgb = (105, 155, 210)  # highest F
COLLISION: Rgb = (200, 30, 30)
UNREACHABLE: Rgb = (120, 120, 120)
TABU: Rgb = (140, 80, 20)
CENTRE: Rgb = (20, 20, 20)
SELECTED: Rgb = (0, 0, 0)
ESCAPE_TREE: Rgb = (0, 140, 150)
DEADLOCK_MARK: Rgb = (200, 30, 30)
CLOUD_LOW: Rgb = (55, 60, 80)  # a point-cloud obstacle's lowest points (height in the cloud's frame)
CLOUD_HIGH: Rgb = (140, 145, 165)  # its highest
VOXEL: Rgb = (160, 130, 215)  # a point cloud's collision model: its occupied voxels

STATUS_RGB: dict[str, Rgb] = {"collision": COLLISION, "unreachable": UNREACHABLE, "tabu": TABU, "centre": CENTRE}


def css(rgb: Rgb) -> str:
    return f"rgb({rgb[0]},{rgb[1]},{rgb[2]})"


def _lerp(a: Rgb, b: Rgb, t: np.ndarray) -> np.ndarray:
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)[:, None]
    return (1.0 - t) * np.asarray(a, float) + t * np.asarray(b, float)


def alpha_rgb(alpha: np.ndarray) -> np.ndarray:
    """Pair colour from its eq. 7 weight alpha: red at d_s (0), amber at d_i (1). (N, 3) uint8."""
    return np.asarray(_lerp(PAIR_NEAR, PAIR_FAR, np.asarray(alpha, float).reshape(-1)), dtype=np.uint8).reshape(-1, 3)


def f_rgb(values: np.ndarray) -> np.ndarray:
    """Free-cell colour from F: dark blue for the graph's lowest F, light blue for its highest; grey if not finite."""
    v = np.asarray(values, dtype=float).reshape(-1)
    out = np.tile(np.asarray(UNREACHABLE, float), (len(v), 1))
    finite = np.isfinite(v)
    if finite.any():
        lo, hi = float(v[finite].min()), float(v[finite].max())
        t = (v[finite] - lo) / (hi - lo) if hi > lo else np.zeros(int(finite.sum()))
        out[finite] = _lerp(F_LOW, F_HIGH, t)
    return out.astype(np.uint8)


def contrast_on_white(rgb: Rgb) -> float:
    """WCAG contrast ratio of a colour against white."""
    c = np.asarray(rgb, float) / 255.0
    lin = np.where(c <= 0.03928, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    lum = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    return float(1.05 / (lum + 0.05))
