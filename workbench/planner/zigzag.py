"""Dead-lock detection (section 3.1): remember the recent configurations; an oscillation or a stall is a dead-lock.

Over the last ``window`` steps: a *stall* is a mean step below ``stall_step_ratio`` x step_rad (the robot does not
move); a *zig-zag* is a net displacement below ``net_ratio`` x the path travelled (the robot moves back and forth,
the successive variations of q being "practically the same").

Two more tests, each switched off by a window of 0:
- *same constraints* (the paper's 2.2 and 3.1: "a dead-lock situation can be detected when the active geometrical
  constraints remain the same through several iterations"): the set of active constraints has not changed for
  ``same_constraints_window`` iterations while the distance to the target has not decreased by one step.
- *no progress* (our addition, for oscillations slower than the window): over the last ``progress_window`` steps
  the distance to the target has not come below its best value before them by ``progress_min_rad``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from workbench._arrays import norm
from workbench.planner.snapshot import DetectorView


FROZEN_RATIO = 1e-3  # in the final approach (small steps expected), only a mean step below this x step_rad stalls


class ZigZagDetector:
    def __init__(self, *, window: int, net_ratio: float, stall_step_ratio: float, step_rad: float,
                 progress_window: int = 0, progress_min_rad: float = 0.0, same_constraints_window: int = 0):
        self.window = window
        self.net_ratio = net_ratio
        self.stall_step_ratio = stall_step_ratio
        self.step_rad = step_rad
        self.progress_window = progress_window
        self.progress_min_rad = progress_min_rad
        self.same_constraints_window = same_constraints_window
        self._qs: deque[np.ndarray] = deque(maxlen=window + 1)
        self._steps: deque[float] = deque(maxlen=window)  # |q_k - q_k-1| of the remembered configurations, rad
        self._dist: deque[float] = deque(maxlen=max(progress_window, 1) + 1)
        # min(self._dist) kept as it slides (a deque of (index, distance), distances increasing): the same
        # value as min() over the window, without its pass over 80 values each iteration (3 µs)
        self._dist_min: deque[tuple[int, float]] = deque()
        self.reset()

    def reset(self) -> None:
        self._qs.clear()
        self._steps.clear()
        self._dist.clear()
        self._dist_min.clear()
        self._n_dist = 0
        self._best_before = float("inf")
        self._best = float("inf")
        self._since_best = 0
        self._active_key: frozenset | None = None
        self._same_since = 0
        self._same_start_dist = float("inf")
        self._figures = (0.0, 0.0, 0.0)
        self.verdict: str | None = None

    def update(self, q: np.ndarray, distance_to_target_rad: float, active: frozenset | None = None) -> str | None:
        """Add a configuration (and the set of active constraints there); returns the verdict or None:
        "stall", "zigzag", "same constraints" or "no progress"."""
        q = q.copy() if type(q) is np.ndarray and q.dtype == np.float64 else np.array(q, dtype=float)
        self.verdict = self._update(q, float(distance_to_target_rad), active)
        return self.verdict

    def _update(self, q: np.ndarray, dist: float, active: frozenset | None) -> str | None:
        if self._qs:
            self._steps.append(norm(q - self._qs[-1]))
        self._qs.append(q)
        if dist < self._best - 1e-9:
            self._best, self._since_best = dist, 0
        else:
            self._since_best += 1
        final_approach = dist < self.step_rad  # small steps are expected there
        if self.same_constraints_window > 0 and active is not None:
            if active and active == self._active_key:
                self._same_since += 1
            else:
                self._active_key, self._same_since, self._same_start_dist = active, 0, dist
            if (self._same_since >= self.same_constraints_window and not final_approach
                    and dist > self._same_start_dist - self.step_rad):
                return "same constraints"
        if self.progress_window > 0:
            if len(self._dist) == self._dist.maxlen:
                self._best_before = min(self._best_before, self._dist[0])
            self._dist.append(dist)
            window_min = self._dist_min
            while window_min and window_min[-1][1] >= dist:
                window_min.pop()
            window_min.append((self._n_dist, dist))
            if window_min[0][0] <= self._n_dist - self._dist.maxlen:  # it left the window with this append
                window_min.popleft()
            self._n_dist += 1
            if (len(self._dist) == self._dist.maxlen and math.isfinite(self._best_before)
                    and window_min[0][1] > self._best_before - self.progress_min_rad and not final_approach):
                return "no progress"
        if len(self._qs) <= self.window:
            return None
        path = math.fsum(self._steps)  # the window's steps, summed exactly
        net = norm(self._qs[-1] - self._qs[0])
        self._figures = (path, net, path / self.window)
        stall_ratio = FROZEN_RATIO if final_approach else self.stall_step_ratio  # small steps expected there
        if path < stall_ratio * self.step_rad * self.window:
            return "stall"
        if net < self.net_ratio * path:  # an oscillation, in the final approach too
            return "zigzag"
        return None

    def figures(self) -> tuple:
        """The fields of ``view()`` in order, as a plain tuple (what the stepper keeps every iteration: a
        ``DetectorView`` is built from it only for the snapshot)."""
        path, net, mean = self._figures
        return (self.window, path, net, mean, self._since_best, self._same_since, self.verdict)

    def view(self) -> DetectorView:
        return DetectorView(*self.figures())
