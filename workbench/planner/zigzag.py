"""Zig-zag and stall detection (section 3.1): remember the recent configurations; an oscillation or a stall is a
dead-lock.

Over the last ``window`` steps: a *stall* is a mean step below ``stall_step_ratio`` x step_rad (the robot does not
move); a *zig-zag* is a net displacement below ``net_ratio`` x the path travelled (the robot moves back and forth,
the successive variations of q being "practically the same"). A slower oscillation, whose period is longer
than the window, is caught by the *progress* test: over the last ``progress_window`` steps the distance to the
target has not come below its best value before them by ``progress_min_rad``.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class ZigZagDetector:
    def __init__(self, *, window: int, net_ratio: float, stall_step_ratio: float, step_rad: float,
                 progress_window: int = 0, progress_min_rad: float = 0.0):
        self.progress_window = progress_window
        self.progress_min_rad = progress_min_rad
        self._dist: deque[float] = deque(maxlen=max(progress_window, 1) + 1)
        self._best_before = float("inf")
        self.window = window
        self.net_ratio = net_ratio
        self.stall_step_ratio = stall_step_ratio
        self.step_rad = step_rad
        self._qs: deque[np.ndarray] = deque(maxlen=window + 1)

    def reset(self) -> None:
        self._qs.clear()
        self._dist.clear()
        self._best_before = float("inf")

    def update(self, q: np.ndarray, distance_to_target_rad: float) -> str | None:
        """Add a configuration; returns "stall", "zigzag" or None."""
        self._qs.append(np.array(q, dtype=float))
        if self.progress_window > 0:
            if len(self._dist) == self._dist.maxlen:
                self._best_before = min(self._best_before, self._dist[0])
            self._dist.append(distance_to_target_rad)
            if (len(self._dist) == self._dist.maxlen and np.isfinite(self._best_before)
                    and min(self._dist) > self._best_before - self.progress_min_rad
                    and distance_to_target_rad >= self.step_rad):
                return "no progress"
        if len(self._qs) <= self.window:
            return None
        qs = np.array(self._qs)
        steps = np.linalg.norm(np.diff(qs, axis=0), axis=1)
        path = float(steps.sum())
        net = float(np.linalg.norm(qs[-1] - qs[0]))
        if distance_to_target_rad < self.step_rad:  # final approach: small steps are expected
            return None
        if path < self.stall_step_ratio * self.step_rad * self.window:
            return "stall"
        if net < self.net_ratio * path:
            return "zigzag"
        return None
