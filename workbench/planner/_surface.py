"""What every stepper shares: its surface (``PlanStepper``), its start and goal checked once, its bookkeeping, and
parameters swapped between two steps (``StepperBase``)."""

from __future__ import annotations

import threading
from typing import Any, Protocol, runtime_checkable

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


@runtime_checkable
class PlanStepper(Protocol):
    """What the command line, the benchmark and the page read of a stepper (``drivers.make_stepper`` builds one
    for every method). ``step()`` advances one iteration and returns an immutable ``Snapshot``."""

    world: Any
    method: str
    q_start: np.ndarray
    q_goal: np.ndarray
    q: np.ndarray
    path: list[np.ndarray]  # the configurations visited (the solution once the plan has succeeded)
    events: list
    iteration: int
    deadlocks: int
    subgoals: int
    subgoal: np.ndarray | None
    snapshot: Any
    plan_time_s: float
    iteration_times_ms: list[float]
    timing_totals_ms: dict[str, float]
    graph_searches_ms: list[float]
    min_clearance_m: float
    relaxed_steps: int

    @property
    def params(self) -> Any: ...

    @property
    def done(self) -> bool: ...

    @property
    def target(self) -> np.ndarray: ...

    def set_params(self, params) -> None: ...

    def step(self) -> Any: ...

    def run(self, *, callback=None) -> Any: ...


class StepperBase:
    """The bookkeeping every stepper keeps (the attributes of ``PlanStepper``), its parameter inbox and its run
    loop; a stepper adds its ``step()`` and its ``target``."""

    timing_parts: tuple[str, ...] = ()  # the keys of timing_totals_ms, ms

    def __init__(self, world, q_start, q_goal, *, params, method: str):
        self.world = world
        self.method = method
        self.q_start, self.q_goal = checked_configurations(world, q_start, q_goal)
        self._inbox = ParamsInbox()
        self._params = params
        self.q = self.q_start.copy()
        self.path: list[np.ndarray] = [self.q.copy()]
        self.events: list = []
        self.iteration = 0
        self.deadlocks = 0
        self.subgoals = 0
        self.subgoal: np.ndarray | None = None
        self._t_start: float | None = None
        self.plan_time_s = 0.0
        self.iteration_times_ms: list[float] = []
        self.timing_totals_ms = dict.fromkeys(self.timing_parts, 0.0)
        self.graph_searches_ms: list[float] = []
        self.min_clearance_m = float("inf")
        self.relaxed_steps = 0

    @property
    def params(self):
        return self._params

    def set_params(self, params) -> None:
        """Replace the parameters; takes effect at the next step (safe from another thread)."""
        self._inbox.post(params)

    def _take_params(self) -> bool:
        """At the start of a step: the parameters posted since the last step, if any (True when they changed)."""
        pending = self._inbox.take(self._params)
        if pending is None:
            return False
        self._params = pending
        return True

    @property
    def done(self) -> bool:
        return self.snapshot.done

    def run(self, *, callback=None):
        """Step until the plan ends; ``callback(snapshot)`` after every step."""
        while not self.done:
            snap = self.step()
            if callback is not None:
                callback(snap)
        return self.snapshot
