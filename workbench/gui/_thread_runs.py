"""The planner thread's runs: a record of each finished run (its trajectory duration timed beside the thread),
and Compare methods, a slice of steps between two command drains."""

from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np

from workbench.errors import ParameterError, WorkbenchError
from workbench.gui._commands import Call, ClearRuns, CompareMethods
from workbench.gui._frames import Frame
from workbench.gui._runs import MAX_RUNS, CompareJob, summarise
from workbench.planner.drivers import make_stepper
from workbench.planner.params import METHODS
from workbench.planner.snapshot import REACHED

log = logging.getLogger("workbench.gui")
TIMING_DELAY_S = 1.5  # a finished run's trajectory is timed this long after its end has been drawn

class RunCommands:
    """Mixed into ``PlannerThread`` (``_planner_thread``): it runs on the planner thread and uses its state."""

    def _record_run(self, stepper, *, trace: np.ndarray, compared: bool, time_s: float | None = None) -> None:
        assert self.scene_params is not None
        self._run_number += 1
        if time_s is None:  # compute time: the interactive run's wall clock includes pauses and the throttle
            times = getattr(stepper, "iteration_times_ms", None)
            time_s = float(np.sum(times)) / 1000.0 if times else float(getattr(stepper, "plan_time_s", 0.0))
        record = summarise(stepper, number=self._run_number, base=self.scene_params, trace=trace, time_s=time_s,
                           compared=compared, previous=self.runs[-1] if self.runs else None)
        if stepper.snapshot.mode == REACHED and self.problem is not None:
            # The trajectory's duration takes TOPP-RA a few seconds on a long path: computed beside the thread,
            # the row shows it when it is ready (the end of the run is drawn at once).
            record = dataclasses.replace(record, duration_pending=True)
            job = (self.problem.world.robot, np.array(stepper.path), record.number, self._loads)
            self._held_timing.append(job)
            if self.compare is None:  # a comparison's runs are timed after it: their times must not share the CPU
                self._submit_timing()
        self.runs.append(record)
        del self.runs[:-MAX_RUNS]

    def _submit_timing(self) -> None:
        """Hand the held runs to the timing thread."""
        for job in self._held_timing:
            self._timing_pool.submit(self._time_run, *job)
        self._held_timing = []

    def _time_run(self, robot, path: np.ndarray, number: int, load: int) -> None:
        """(Timing thread.) The duration of the trajectory the export would write, handed to the planner thread."""
        from workbench.errors import TrajectoryError
        from workbench.trajectory.timing import executable_timing

        time.sleep(TIMING_DELAY_S)  # TOPP-RA holds the GIL most of its time: the run's end goes to the page first
        try:
            timed, _ = executable_timing(path, robot.v_max, robot.a_max, lower=robot.q_lower, upper=robot.q_upper)
            duration = float(timed.times[-1])
        except (TrajectoryError, ValueError) as exc:
            log.info("no trajectory duration for run %d: %s", number, exc)
            duration = math.nan
        except Exception as exc:  # a bug must not leave the row waiting: log it, show no duration
            log.error("timing run %d failed: %s: %s", number, type(exc).__name__, exc)
            duration = math.nan
        self.post(Call(fn=lambda: self._duration_ready(number, load, duration)))

    def _duration_ready(self, number: int, load: int, duration_s: float) -> None:
        if load != self._loads:  # the scene changed since: that run is gone
            return
        for k, r in enumerate(self.runs):
            if r.number == number:
                self.runs[k] = dataclasses.replace(r, duration_s=duration_s, duration_pending=False)
                self._publish(Frame(runs=tuple(self.runs)))
                return

    def _on_ClearRuns(self, cmd: ClearRuns) -> None:
        self.runs = []
        self._publish(Frame(runs=()))

    def _on_CompareMethods(self, cmd: CompareMethods) -> None:
        self._require_problem()
        bad = [f"{w} {g.message}" for w, g in self.ghosts.items() if not g.valid]
        if bad:
            raise WorkbenchError("cannot compare: " + "; ".join(bad))
        methods = [m for m in (cmd.methods or METHODS) if m in METHODS]
        unknown = [m for m in cmd.methods if m not in METHODS]
        if unknown:
            raise ParameterError(f"unknown method {unknown[0]!r} (one of {', '.join(METHODS)})")
        self.running = False
        self._close_moment()
        cut = self.fast is not None
        self.fast = None
        if cut:
            self._publish(self._plan_frame(robot=True, plot=True, events=True))
        assert self.problem is not None
        budget = float(self.problem.params.time_budget_s)
        self.compare = CompareJob(methods=list(methods), wall_budget_s=budget)
        self._compare_total = len(methods)
        self.sink.message(f"comparing {', '.join(methods)} on this problem (each within {budget:g} s)...")
        self._publish(Frame(status=self._status()))

    def _compare_work(self) -> None:
        job = self.compare
        assert job is not None and self.problem is not None and self.params is not None
        problem, params = self.problem, self.params.replace(time_budget_s=job.wall_budget_s)

        def make(method: str):
            return make_stepper(problem.world, self.ghosts["start"].q, self.ghosts["goal"].q, params=params,
                                method=method)

        def finish(stepper, elapsed: float, trace: np.ndarray) -> None:
            if not stepper.done:  # over the wall-clock budget: recorded as stopped
                self.sink.message(f"compare: {stepper.method} stopped after {elapsed:.1f} s", level="error")
            self._record_run(stepper, trace=trace, compared=True, time_s=elapsed)
            self._publish(Frame(runs=tuple(self.runs), status=self._status()))

        try:
            job.work(make, finish)
        except WorkbenchError as exc:
            job.current = None
            self.sink.message(f"compare: {exc}", level="error")
        if job.done:
            self.compare = None
            self._submit_timing()
            last = self.runs[-self._compare_total:]
            self.sink.message("compared: " + ", ".join(f"{r.method} {r.mode} ({r.iterations} it.)" for r in last))
            self._publish(Frame(runs=tuple(self.runs), status=self._status()))

    def _cancel_compare(self, note: str = "") -> None:
        if self.compare is not None:
            self.compare = None
            self._submit_timing()  # the runs it finished still get their durations
            if note:
                self.sink.message(note)
            self._publish(Frame(runs=tuple(self.runs), status=self._status()))
