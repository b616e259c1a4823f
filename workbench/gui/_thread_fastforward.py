"""The planner thread's Next event and Finish: full speed in slices (``_fastforward``), then draw where it stopped."""

from __future__ import annotations

import time

from workbench.gui._commands import Finish, NextEvent
from workbench.gui._fastforward import FINISH, NEXT_EVENT, PROGRESS_AFTER_S, PROGRESS_HZ, FastForward
from workbench.gui._frames import Frame, StoryFrame
from workbench.planner.snapshot import Snapshot

class FastForwardCommands:
    """Mixed into ``PlannerThread`` (``_planner_thread``): it runs on the planner thread and uses its state."""

    def _start_fast(self, goal: str) -> None:
        self._cancel_compare()
        if self.stepper is None or self.stepper.done:
            if not self._new_stepper():
                return
        restore = self._end_moments()
        self.running = False
        self.inspect = None
        self.paused_by = ""
        self.fast = FastForward(goal=goal, from_iteration=self.stepper.iteration)
        self._last_progress = 0.0
        self._publish(Frame(status=self._status(), restore_camera=restore, story=StoryFrame() if restore else None))

    def _on_NextEvent(self, cmd: NextEvent) -> None:
        self._start_fast(NEXT_EVENT)

    def _on_Finish(self, cmd: Finish) -> None:
        self._start_fast(FINISH)

    def _fast_step(self) -> Snapshot | None:
        stepper = self.stepper
        if stepper is None or stepper.done:
            return None
        snap = stepper.step()
        moments = self._take(stepper, snap)
        if moments and self.fast is not None and self.fast.goal == NEXT_EVENT:
            self._moments.extend(moments)
        return snap

    def _fast_work(self) -> None:
        ff = self.fast
        assert ff is not None
        snap = ff.work(self._fast_step)
        now = time.perf_counter()
        if snap is None and ff.stopped is None and self.stepper is not None and not self.stepper.done:
            if now - ff.started_s >= PROGRESS_AFTER_S and now - self._last_progress >= 1.0 / PROGRESS_HZ:
                self._last_progress = now
                self._publish(Frame(status=self._status()))
            return
        self.fast = None
        if ff.goal == FINISH:
            self.finish_times_s.append(ff.stepping_s)
        stepper = self.stepper
        if stepper is not None and stepper.done and not self._run_recorded:
            self._run_recorded = True
            self._record_run(stepper, trace=self.run.trace_array(), compared=False)
        moments, self._moments = self._moments, []
        if moments:
            self._tell(moments, resume=False)
        else:
            self._publish(self._plan_frame(robot=True, plot=True, events=True, runs=True))
        if snap is not None and snap.done:
            self._after_done(snap, note=ff.summary(snap))
        else:
            self.sink.message(ff.summary(snap))
