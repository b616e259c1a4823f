"""The planner thread's story mode: pause on a moment of the paper's method (``_story``), frame it, Continue."""

from __future__ import annotations

from workbench.gui._commands import Continue, SetStory
from workbench.gui._frames import CameraGoal, Frame, StoryFrame
from workbench.gui._story import Moment

class StoryCommands:
    """Mixed into ``PlannerThread`` (``_planner_thread``): it runs on the planner thread and uses its state."""

    def _tell(self, moments: list[Moment], *, resume: bool) -> None:
        """Pause on the first of ``moments`` (the rest wait for Continue): narration, camera, full frame.
        ``resume``: Continue after the last of them runs the plan on (it was running when they came)."""
        self._resume_running = resume
        self.running = False
        self._moments = list(moments[1:])
        self._show_moment(moments[0])

    def _show_moment(self, m: Moment) -> None:
        self.moment = m
        self.inspect = None
        self.paused_by = f"story: {m.title} at iteration {m.iteration}"
        camera = CameraGoal(m.focus_centre, m.focus_radius_m, save=not self._camera_saved)
        self._camera_saved = True
        self._publish(self._plan_frame(robot=True, plot=True, events=True, runs=self.stepper is not None
                                       and self.stepper.done, camera=camera,
                                       story=StoryFrame(m.title, m.narration, m.iteration, True)))

    def _end_moments(self) -> bool:
        """Forget the moment shown; True when the cameras must go back to where they were."""
        self.moment = None
        self._moments = []
        restore, self._camera_saved = self._camera_saved, False
        return restore

    def _on_Continue(self, cmd: Continue) -> None:
        if self.moment is None:
            return
        if self._moments:
            self._show_moment(self._moments.pop(0))
            return
        restore = self._end_moments()
        self.paused_by = ""
        self.inspect = None
        self.selected_cell = None
        done = self.stepper is None or self.stepper.done
        self.running = self._resume_running and not done and self.compare is None
        self._publish(self._plan_frame(robot=True, plot=True, events=False, restore_camera=restore,
                                       story=StoryFrame()))

    def _close_moment(self) -> None:
        """End the moment shown (if any) without resuming: the cameras go back, the story panel clears."""
        if self.moment is None and not self._camera_saved:
            return
        restore = self._end_moments()
        self.paused_by = ""
        self._publish(Frame(restore_camera=restore, story=StoryFrame(), status=self._status()))

    def _on_SetStory(self, cmd: SetStory) -> None:
        self.story_choice = bool(cmd.enabled)
        self.story.enabled = bool(cmd.enabled)
        if not cmd.enabled and self.moment is not None:
            self._moments = []  # the moments still to tell of this iteration are dropped with the story
            self._on_Continue(Continue())
