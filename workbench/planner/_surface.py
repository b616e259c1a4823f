"""What every stepper shares: its start and goal checked once, and parameters swapped between two steps."""

from __future__ import annotations

import threading

import numpy as np

from workbench.errors import ParameterError


def checked_configurations(world, q_start, q_goal) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal as float arrays of the robot's size, finite, or a ParameterError naming which."""
    out = []
    for label, q in (("start", q_start), ("goal", q_goal)):
        q = np.array(q, dtype=float)
        if q.shape != (world.model.nq,) or not np.all(np.isfinite(q)):
            raise ParameterError(f"{label} configuration must be {world.model.nq} finite numbers")
        out.append(q)
    return out[0], out[1]


class ParamsInbox:
    """``post`` from any thread (the GUI's); ``take`` at the start of a step returns the newest parameters posted
    since the last take that differ from ``current``, or None."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending = None

    def post(self, params) -> None:
        params.validate()
        with self._lock:
            self._pending = params

    def take(self, current):
        if self._pending is None:  # nothing posted (a plain read; a post racing it is taken at the next step)
            return None
        with self._lock:
            pending, self._pending = self._pending, None
        return pending if pending is not None and pending != current else None
