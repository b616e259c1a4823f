"""Fast-forward: Next event and Finish run the stepper at full speed on the planner thread, drawing nothing but a
progress line until they stop, then the page draws where they stopped. Every iteration still goes into the run's
history (``_history.MAX_KEPT`` of them), so the inspector can scrub through what was skipped.

The thread runs a slice of steps (``SLICE_S``) between two drains of its command queue: a Pause, a parameter or a
scene change posted meanwhile is handled within one slice.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

from workbench.planner.snapshot import Snapshot

NEXT_EVENT, FINISH = "next event", "finish"
STOP_KINDS = ("deadlock", "graph", "subgoal_reached", "reached", "failed")  # what Next event stops at
SLICE_S = 0.1  # stepping between two command drains, s
PROGRESS_HZ = 1.0  # progress lines while fast-forwarding (each update keeps the page rendering a while)
PROGRESS_AFTER_S = 2.0  # the first progress line: a short fast-forward ends on an idle page, which draws it at once


@dataclass
class FastForward:
    """A fast-forward in progress."""

    goal: str  # NEXT_EVENT or FINISH
    from_iteration: int
    started_s: float = field(default_factory=time.perf_counter)
    stepping_s: float = 0.0  # time spent stepping (the Finish figure), s
    steps: int = 0
    stopped: Snapshot | None = None  # the snapshot it stopped at

    def stops_at(self, snap: Snapshot) -> bool:
        if snap.done:
            return True
        if self.goal == FINISH:
            return False
        return snap.iteration > self.from_iteration and any(e.kind in STOP_KINDS for e in snap.events)

    def work(self, step: Callable[[], Snapshot | None], *, slice_s: float = SLICE_S) -> Snapshot | None:
        """Step until a stop or the end of the slice; ``step`` advances the stepper and records the snapshot (None
        when there is nothing to step). Returns the snapshot it stopped at, or None to go on."""
        t0 = time.perf_counter()
        end = t0 + slice_s
        try:
            while True:
                snap = step()
                if snap is None:
                    return self._stop(None)
                self.steps += 1
                if self.stops_at(snap):
                    return self._stop(snap)
                if time.perf_counter() >= end:
                    return None
        finally:
            self.stepping_s += time.perf_counter() - t0

    def _stop(self, snap: Snapshot | None) -> Snapshot | None:
        self.stopped = snap
        return snap

    def progress(self, iteration: int) -> str:
        what = "to the next event" if self.goal == NEXT_EVENT else "to the end"
        return (f"running {what} at full speed: iteration {iteration} "
                f"({self.steps} steps in {self.stepping_s:.1f} s)")

    def summary(self, snap: Snapshot | None) -> str:
        if snap is None:
            return f"{self.goal}: nothing to run"
        kinds = [e.kind for e in snap.events if e.kind in STOP_KINDS]
        where = f"stopped at iteration {snap.iteration}" + (f" ({', '.join(kinds)})" if kinds else "")
        return f"{self.goal}: {self.steps} steps in {self.stepping_s:.2f} s, {where}"
