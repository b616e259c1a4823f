"""The planner thread: the only owner of the World, the steppers and every pinocchio call of the GUI.

GUI callbacks (viser's threads) post small immutable commands (``_commands``) to ``PlannerThread.post``; the thread
drains the queue between two ticks, runs one ``step`` per tick (``speed`` ticks per second), keeps every snapshot of
the run (``_history``) so any iteration can be inspected, and hands immutable ``Frame`` objects (``_frames``) to a
``Sink`` (the app), which pushes them to viser. Drags are coalesced: of several queued poses of one gizmo only the
newest is solved. "Compare methods" runs on this thread too, a slice of steps between two command drains.
"""

from __future__ import annotations

import concurrent.futures
import logging
import queue
import threading
import time
import traceback
from collections import deque
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from workbench.errors import ParameterError, WorkbenchError
from workbench.gui import _files
from workbench.gui._commands import (Call, ClearRuns, Command, CompareMethods, Continue, Export, Finish, LoadScene,
                                     LookAt, NextEvent, Pause, Plan, Refresh, ReloadScene, Replay, Reset, SaveScene,
                                     SelectCell, SetAutoPause, SetGhostJoint, SetGhostPose, SetMethod,
                                     SetObstaclePose, SetParams, SetSpeed, SetStory, Step, Upload, coalesce)
from workbench.gui._cloud_display import CloudDisplay, cloud_displays
from workbench.gui._fastforward import FastForward
from workbench.gui._files import MAX_UPLOAD_BYTES, sanitize_filename
from workbench.gui._frames import CameraGoal, Frame, GhostFrame, SceneInfo, Sink, Status, StoryFrame  # noqa: F401
from workbench.gui._history import RunHistory
from workbench.gui._inspector import InspectorView
from workbench.gui._runs import CompareJob, RunRecord
from workbench.gui._scene_view import VisualPlacements, payload_visual, robot_visuals
from workbench.gui._ghost import GHOSTS, Ghost
from workbench.gui._story import Moment, Story
from workbench.gui._thread_fastforward import FastForwardCommands
from workbench.gui._thread_ghosts import GhostCommands
from workbench.gui._thread_runs import RunCommands
from workbench.gui._thread_story import StoryCommands
from workbench.planner.drivers import make_stepper
from workbench.planner.params import METHODS, PlannerParams
from workbench.planner.snapshot import REACHED, Event, GraphView, Snapshot
from workbench.paths import SCENES_DIR, scene_path
from workbench.problem import Problem, load_problem
from workbench.scene.model import RobotFiles

log = logging.getLogger("workbench.gui")

GUI_TIME_BUDGET_S = 3600.0  # the wall clock includes pauses and the speed throttle: rely on the iteration budget
EVENT_LOG_LENGTH = 15
AUTO_PAUSE = {"deadlock": "dead-lock", "graph": "graph search", "subgoal_reached": "sub-goal reached"}
SUMMARY_PARAMS = ("xi_m", "d_i_m", "d_s_m", "zeta", "step_rad", "graph_cell_m")
# While a plan runs the page gets one update (3D view and panels together) at most RUN_RENDER_HZ times a second.
# viser's page renders on demand, but every update keeps it rendering for 250 ms; under software WebGL (no GPU) a
# frame costs it 60-90 ms at 1400x900, so updates closer than about half a second apart keep it rendering all the
# time and it answers no click (measured: 8 updates a second left 20 % of the idle frame rate, a Pause took 4 s;
# 2 a second still only 30 %, 1.5 about 45 %).
# On a machine with a GPU, ``workbench serve --redraw-hz 20`` is smooth.
RUN_RENDER_HZ = 1.0
_NO_TRACE = np.zeros((0, 3))  # no shortened path to draw (never written)


def shipped_scene(spec: str) -> bool:
    """A scene file of the repository's scenes/ folder (story mode is on by default for those)."""
    path = scene_path(spec.partition("#")[0])
    try:
        return path.resolve().parent == SCENES_DIR.resolve() and path.is_file()
    except OSError:
        return False

__all__ = ["PlannerThread", "StoryFrame", "RUN_RENDER_HZ", "Continue", "SetStory", "NextEvent", "Finish",
           "ReloadScene", "Frame", "GhostFrame", "SceneInfo", "Sink", "Status", "CameraGoal", "sanitize_filename",
           "MAX_UPLOAD_BYTES", "Command", "Call", "ClearRuns", "CompareMethods", "Export", "LoadScene", "LookAt",
           "Pause", "Plan", "Refresh", "Replay", "Reset", "SaveScene", "SelectCell", "SetAutoPause", "SetGhostJoint",
           "SetGhostPose", "SetMethod", "SetObstaclePose", "SetParams", "SetSpeed", "Step", "Upload", "coalesce"]


def _bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        return np.zeros(3), np.ones(3)
    return pts.min(axis=0), pts.max(axis=0)


class PlannerThread(GhostCommands, RunCommands, StoryCommands, FastForwardCommands):
    """Consumes commands, owns the problem and the steppers, publishes frames to the sink. The handlers of each
    concern live in their own module: start/goal/obstacle edits (``_thread_ghosts``), runs and Compare methods
    (``_thread_runs``), story mode (``_thread_story``), Next event and Finish (``_thread_fastforward``)."""

    def __init__(self, *, sink: Sink, spec: str, export_dir: Path, label: str | None = None,
                 max_render_hz: float = RUN_RENDER_HZ, speed: float = 40.0, robot_files: RobotFiles | None = None):
        self.sink = sink
        self.robot_files = robot_files  # every problem the page opens is loaded with them
        self.export_dir = Path(export_dir)
        self.max_render_hz = max_render_hz
        self.speed = speed
        self.method = "full"
        self._initial = (spec, label or spec)
        self._queue: queue.Queue[Command] = queue.Queue()
        self._stop = threading.Event()
        self.ready = threading.Event()
        self.load_error: BaseException | None = None
        self._thread = threading.Thread(target=self._main, name="workbench-planner", daemon=True)

        self.spec = spec
        self.problem: Problem | None = None
        self.params: PlannerParams | None = None
        self.scene_params: PlannerParams | None = None  # the scene's own (what "parameters changed" compares to)
        self.ghosts: dict[str, Ghost] = {}
        self.stepper: Any = None  # made by workbench.planner.drivers.make_stepper
        self.running = False
        self.run = RunHistory()
        self.event_log: deque[Event] = deque(maxlen=EVENT_LOG_LENGTH)
        self.inspect: int | None = None  # the inspected iteration; None: follow the newest
        self.selected_cell: int | None = None
        self.auto_pause = {kind: False for kind in AUTO_PAUSE}
        self.paused_by = ""
        self.runs: list[RunRecord] = []
        self._run_number = 0
        self._run_recorded = False
        self.compare: CompareJob | None = None
        self._compare_total = 0
        self.bounds: tuple[np.ndarray, np.ndarray] = (np.zeros(3), np.ones(3))
        self.clouds: dict[int, CloudDisplay] = {}  # the scene's point-cloud obstacles as the page draws them
        self.last_export: Path | None = None
        self.last_saved_scene: Path | None = None
        self.last_upload: Path | None = None
        self._placements: VisualPlacements | None = None
        self._ik_data = None
        # Figures (read by tests and the measurement script)
        self.steps = 0
        self.render_times: deque[float] = deque(maxlen=2000)  # perf_counter of every plan frame published
        self.render_ms: deque[float] = deque(maxlen=2000)
        self.param_latency_steps: list[int] = []  # steps between a posted change and the stepper using it
        self.param_log: list[tuple[int, int]] = []  # (iteration when posted, iteration of the first step using it)
        self._pending_param_checks: list[tuple[int, PlannerParams]] = []
        self._last_publish = 0.0
        self._events_dirty = False
        self._last_reset_note = ""
        # Story mode and fast-forward
        self.story = Story(enabled=True)
        self.story_choice: bool | None = None  # the user's checkbox; None: on for shipped scenes only
        self.moment: Moment | None = None  # the story moment shown now
        self._moments: list[Moment] = []  # moments of the same iteration still to tell
        self._camera_saved = False
        self._resume_running = True  # Continue runs the plan on (it was running when the moment came)
        self.fast: FastForward | None = None
        self._last_progress = 0.0
        self.finish_times_s: list[float] = []  # stepping time of every Finish (read by tests)
        self._timing_pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="wb-timing")
        self._loads = 0  # scenes loaded (a late trajectory duration of an earlier scene's run is dropped)
        self._held_timing: list[tuple] = []  # runs to time once Compare methods is done
        self._shortcut_cache: tuple[Any, np.ndarray] | None = None  # (the reached stepper, its shortened EE path)

    # -------------------------------------------------------------------------------------------- public
    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._queue.put(Refresh())
        self._thread.join(timeout)
        self._timing_pool.shutdown(wait=False, cancel_futures=True)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def post(self, cmd: Command) -> None:
        self._queue.put(cmd)

    def call(self, fn: Callable[[], Any], timeout: float = 30.0) -> None:
        cmd = Call(fn=fn)
        self.post(cmd)
        if not cmd.done.wait(timeout):
            raise TimeoutError("planner thread did not run the call in time")

    @property
    def iteration(self) -> int:
        s = self.stepper
        return s.iteration if s is not None else 0

    @property
    def snapshot(self) -> Snapshot | None:
        """The newest snapshot of the run in progress."""
        return self.run.latest

    @property
    def last_graph(self) -> GraphView | None:
        return self.run.spans[-1].graph if self.run.spans else None

    @property
    def history(self) -> list[tuple[int, float, int]]:
        return self.run.plot_rows

    # -------------------------------------------------------------------------------------------- loop
    def _main(self) -> None:
        spec, label = self._initial
        try:
            self._load(spec, label)
        except BaseException as exc:  # reported by Workbench.start
            self.load_error = exc
            self.ready.set()
            return
        self.ready.set()
        next_tick = time.perf_counter()
        while not self._stop.is_set():
            now = time.perf_counter()
            if self.compare is not None or self.fast is not None:
                timeout = 0.0
            elif self.running:
                timeout = next_tick - now
            else:
                timeout = 0.25
            for cmd in coalesce(self._drain(timeout)):
                if self._stop.is_set():
                    break
                self._handle(cmd)
            if self._stop.is_set():
                break
            if self.compare is not None:
                self._compare_work()
                continue
            if self.fast is not None:
                self._fast_work()
                continue
            now = time.perf_counter()
            if self.running and now >= next_tick:
                self._advance(force_publish=False)
                period = 1.0 / max(self.speed, 1e-3)
                next_tick = max(next_tick + period, now - period)
            elif not self.running:
                next_tick = time.perf_counter()

    def _drain(self, timeout: float) -> list[Command]:
        out: list[Command] = []
        try:
            out.append(self._queue.get(timeout=timeout) if timeout > 0 else self._queue.get_nowait())
        except queue.Empty:
            return out
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return out

    def _handle(self, cmd: Command) -> None:
        try:
            handler = getattr(self, "_on_" + type(cmd).__name__)
            handler(cmd)
        except WorkbenchError as exc:
            self.sink.message(str(exc), level="error")
        except Exception as exc:  # a bug must not kill the thread: show it, log the traceback
            log.error("planner thread: %s\n%s", exc, traceback.format_exc())
            self.sink.message(f"internal error: {type(exc).__name__}: {exc}", level="error")
        finally:
            if isinstance(cmd, Call):
                cmd.done.set()

    # -------------------------------------------------------------------------------------------- scene
    def _load(self, spec: str, label: str) -> None:
        problem = load_problem(spec, robot_files=self.robot_files)
        clouds = cloud_displays(problem.world.obstacles)  # before any state changes: a refusal keeps the scene
        robot = problem.world.robot
        geometries = robot_visuals(robot)
        if problem.world.payload is not None:
            geometries = geometries + (payload_visual(problem.world.payload),)
        key = (robot.name, robot.urdf_path, id(robot.visual_model),
               None if problem.world.payload is None else repr(problem.world.payload))
        params = problem.params.replace(time_budget_s=max(problem.params.time_budget_s, GUI_TIME_BUDGET_S))
        previous = self.params
        self._cancel_compare()
        self._discard_plan(publish=False)
        self.runs = []
        self._run_number = 0
        self._loads += 1
        self.problem = problem
        self.spec = spec
        self.params = params
        self.scene_params = params
        self._placements = VisualPlacements(robot=robot, payload=problem.world.payload)
        self._ik_data = robot.model.createData()
        self.ghosts = {}
        for which, check in (("start", problem.start), ("goal", problem.goal)):
            q = check.q if check.q is not None else robot.neutral()
            self.ghosts[which] = Ghost(np.array(q, dtype=float), check.valid,
                                       "" if check.valid else check.reason())
        self.clouds = clouds
        self.bounds = self._scene_bounds()
        reset = ""
        if previous is not None and previous != params:
            diffs = [f"{n} {getattr(previous, n):g} -> {getattr(params, n):g}" for n in SUMMARY_PARAMS
                     if getattr(previous, n) != getattr(params, n)]
            reset = "parameters reset to the scene's values" + (": " + ", ".join(diffs) if diffs else "")
        self.sink.scene_loaded(SceneInfo(spec=spec, label=label, problem=problem, geometries=geometries,
                                         geometry_key=key, params=params,
                                         ghost_q={w: g.q.copy() for w, g in self.ghosts.items()},
                                         bounds=self.bounds, params_reset=reset, clouds=self.clouds))
        self.sink.params_changed(params)
        self.story.enabled = shipped_scene(spec) if self.story_choice is None else self.story_choice
        self.sink.story_enabled(self.story.enabled)
        frame = Frame(robot=self._placements(self.ghosts["start"].q),
                      ghosts={w: self._ghost_frame(w, move_gizmo=True) for w in GHOSTS},
                      status=self._status(), plot=self._plot(), events=(), runs=(), clear_plan=True)
        self._publish(frame)
        self._ghost_status()
        self.sink.plan_state(can_export=False, path_length=0)
        self._last_reset_note = reset

    def _scene_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Obstacles (clipped to 1.5 m around the robot: a floor slab must not push the camera away), and the
        start and goal arms."""
        from workbench.geometry.shapes import display_mesh, se3

        problem = self._require_problem()
        pts = []
        for i, o in enumerate(problem.world.obstacles):
            m = se3(o.pose)
            cloud = self.clouds.get(i)
            v = cloud.corners if cloud is not None else np.asarray(display_mesh(o.shape).vertices, dtype=float)
            pts.append(v @ np.asarray(m.rotation).T + np.asarray(m.translation))
        assert self._placements is not None
        for g in self.ghosts.values():
            pts.append(self._placements(g.q).position)
        allp = np.clip(np.concatenate(pts, axis=0), -1.5, 1.5)
        return _bounds(allp)

    def _on_LoadScene(self, cmd: LoadScene) -> None:
        try:
            self._load(cmd.spec, cmd.spec)
        except WorkbenchError:
            self.sink.scene_selected(self.spec)  # the dropdown goes back to the scene still loaded
            raise
        note = self._last_reset_note
        self.sink.message(f"loaded {cmd.spec}" + (f"; {note}" if note else ""))

    def _on_Upload(self, cmd: Upload) -> None:
        path, spec = _files.store_upload(self.export_dir, cmd.name, cmd.content)
        label = f"upload: {path.name}" + (spec[len(str(path)):] if spec != str(path) else "")
        try:
            self._load(spec, label)
        except WorkbenchError as exc:
            if path.suffix.lower() in (".yaml", ".yml") and "does not exist" in str(exc):
                self.sink.message(f"stored {path.name}: upload its MoveIt counterpart (the _scene or _request "
                                  f"file of the same number) to open the problem ({exc})", level="error")
                return
            path.unlink(missing_ok=True)
            raise
        self.last_upload = path
        self.sink.scene_option_added(label, spec)
        note = self._last_reset_note
        self.sink.message(f"loaded uploaded {spec if spec != str(path) else path.name} (saved as {path})"
                          + (f"; {note}" if note else ""))

    def _on_SaveScene(self, cmd: SaveScene) -> None:
        path, copied = _files.save_scene(self._require_problem(), self.ghosts, self.export_dir, self.spec)
        self.last_saved_scene = path
        beside = (f" (its point cloud{'s' if len(copied) > 1 else ''} copied beside it: "
                  f"{', '.join(p.name for p in copied)})") if copied else ""
        if cmd.client is not None:
            self.sink.download(cmd.client, path.name, path.read_bytes())
            self.sink.message(f"saved scene to {path}{beside} and offered it as a download"
                              + ("; the download holds the TOML only" if copied else ""))
        else:
            self.sink.message(f"saved scene to {path}{beside}")

    def _on_ReloadScene(self, cmd: ReloadScene) -> None:
        self._load(self.spec, self.spec)
        note = self._last_reset_note
        self.sink.message(f"reloaded {self.spec} from its file (edits dropped)" + (f"; {note}" if note else ""))

    def _require_problem(self) -> Problem:
        if self.problem is None:
            raise WorkbenchError("no scene loaded")
        return self.problem

    # -------------------------------------------------------------------------------------------- planning
    def _new_stepper(self) -> bool:
        problem = self._require_problem()
        bad = [f"{w} {g.message}" for w, g in self.ghosts.items() if not g.valid]
        if bad:
            self.sink.message("cannot plan: " + "; ".join(bad), level="error")
            return False
        assert self.params is not None
        self._discard_plan(publish=False)
        self.stepper = make_stepper(problem.world, self.ghosts["start"].q, self.ghosts["goal"].q,
                                    params=self.params, method=self.method)
        self.run.add(self.stepper.snapshot)
        return True

    def _discard_plan(self, *, publish: bool) -> None:
        self.stepper = None
        self.running = False
        self.run = RunHistory()
        self.event_log.clear()
        self.inspect = None
        self.selected_cell = None
        self.paused_by = ""
        self._run_recorded = False
        self._pending_param_checks = []
        self.fast = None
        self.story.reset()
        restore = self._end_moments()
        self.sink.clear_message()
        if publish:
            robot = self._placements(self.ghosts["start"].q) if self._placements and self.ghosts else None
            self._publish(Frame(robot=robot, status=self._status(), plot=self._plot(), events=(), clear_plan=True,
                                restore_camera=restore, story=StoryFrame()))
        elif restore:
            self._publish(Frame(restore_camera=True, story=StoryFrame()))
        self.sink.plan_state(can_export=False, path_length=0)

    def _on_Plan(self, cmd: Plan) -> None:
        if self.stepper is None or self.stepper.done:
            if not self._new_stepper():
                return
        self.fast = None
        restore = self._end_moments()
        self.running = True
        self.inspect = None
        self.paused_by = ""
        self._publish(self._plan_frame(robot=True, plot=True, events=True, restore_camera=restore,
                                       story=StoryFrame() if restore else None))

    def _on_Pause(self, cmd: Pause) -> None:
        self.running = False
        if self.compare is not None:
            self._cancel_compare(note="compare methods stopped")
        if self.fast is not None:
            self.fast = None
            self.sink.message(f"stopped at iteration {self.iteration}")
            self._publish(self._plan_frame(robot=True, plot=True, events=True))
        else:
            self._publish(Frame(status=self._status()))

    def _on_Step(self, cmd: Step) -> None:
        """One iteration forward: the next kept snapshot when inspecting an earlier one, else one planner step."""
        self.running = False
        self.fast = None
        self._close_moment()
        self.paused_by = ""
        if self.inspect is not None and self.stepper is not None and self.inspect < self.run.last_iteration:
            nxt = self.run.at(self.inspect + 1)
            self.inspect = nxt.iteration if nxt is not None and nxt.iteration > self.inspect else self.inspect + 1
            if self.inspect >= self.run.last_iteration:
                self.inspect = None
            self.selected_cell = None
            self._publish(self._plan_frame(robot=True, plot=True, events=False))
            return
        if self.stepper is None or self.stepper.done:
            if not self._new_stepper():
                return
        self.inspect = None
        self._advance(force_publish=True)

    def _on_Reset(self, cmd: Reset) -> None:
        self._cancel_compare()
        self._discard_plan(publish=True)

    def _on_SetSpeed(self, cmd: SetSpeed) -> None:
        self.speed = float(min(max(cmd.steps_per_s, 0.1), 10_000.0))

    def _on_SetMethod(self, cmd: SetMethod) -> None:
        if cmd.method not in METHODS:
            raise ParameterError(f"unknown method {cmd.method!r} (one of {', '.join(METHODS)})")
        if cmd.method != self.method:
            self.method = cmd.method
            self._discard_plan(publish=True)
            self.sink.message(f"method {cmd.method}: press Plan")

    def _on_SetParams(self, cmd: SetParams) -> None:
        assert self.params is not None
        try:
            new = self.params.with_mapping(dict(cmd.changes))
        except ParameterError as exc:
            self.sink.params_changed(self.params, refused=str(exc))
            return
        self.params = new
        if self.stepper is not None:
            self.stepper.set_params(new)
            if not self.stepper.done:
                posted = cmd.posted_iteration if cmd.posted_iteration >= 0 else self.stepper.iteration
                self._pending_param_checks.append((posted, new))
        self.sink.params_changed(new)

    def _on_SetAutoPause(self, cmd: SetAutoPause) -> None:
        if cmd.kind not in self.auto_pause:
            raise WorkbenchError(f"unknown auto-pause {cmd.kind!r} (one of {', '.join(self.auto_pause)})")
        self.auto_pause[cmd.kind] = bool(cmd.enabled)

    # -------------------------------------------------------------------------------------------- inspector
    def _on_Replay(self, cmd: Replay) -> None:
        """Inspect iteration ``index``: robot, pairs, V_i, graph, mode and tables from its snapshot. Pauses."""
        if self.stepper is None or self.run.latest is None:
            return
        self.running = False
        if self.fast is not None:  # scrubbing stops a fast-forward where it is
            self.fast = None
            self.sink.message(f"stopped at iteration {self.iteration} to inspect")
        i = int(min(max(cmd.index, 0), self.run.last_iteration))
        self.inspect = None if i >= self.run.last_iteration else i
        self.selected_cell = None
        self._publish(self._plan_frame(robot=True, plot=True, events=False))

    def _on_SelectCell(self, cmd: SelectCell) -> None:
        self.selected_cell = None if cmd.index < 0 else int(cmd.index)
        self._publish(self._plan_frame(robot=False, plot=False, events=False))

    def _on_LookAt(self, cmd: LookAt) -> None:
        snap = self._inspected()
        if cmd.target == "scene":
            lo, hi = self.bounds
        elif cmd.target == "graph":
            span = self.run.span_at(snap.iteration) if snap is not None else None
            if span is None:
                raise WorkbenchError("look at graph: no local graph in force at this iteration")
            lo, hi = _bounds(np.array([c.position for c in span.graph.cells if c.level == 1 or c.chosen]
                                      + [np.asarray(span.graph.centre)]))
            margin = 1.5 * span.graph.spacing_m  # some of the arm and obstacles around it
            lo, hi = lo - margin, hi + margin
        elif cmd.target == "closest pair":
            if snap is None or not snap.n_active:
                raise WorkbenchError("look at closest pair: no pair within d_i at this iteration")
            i = int(np.argmin(snap.pair_d))
            lo, hi = _bounds(np.array([snap.pair_p1[i], snap.pair_p2[i]]))
            centre = 0.5 * (lo + hi)
            lo, hi = centre - 0.08, centre + 0.08
        else:
            raise WorkbenchError(f"look at {cmd.target!r}: expected graph, closest pair or scene")
        centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
        radius = max(0.5 * float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))), 0.05)
        self._publish(Frame(camera=CameraGoal(tuple(float(v) for v in centre), radius)))

    def _inspected(self) -> Snapshot | None:
        return self.run.at(self.inspect) if self.inspect is not None else self.run.latest

    def _on_Refresh(self, cmd: Refresh) -> None:
        if self.problem is None:
            return
        self._publish(self._plan_frame(robot=True, plot=True, events=True, runs=True,
                                       ghosts={w: self._ghost_frame(w, move_gizmo=True) for w in GHOSTS}))

    def _on_Call(self, cmd: Call) -> None:
        cmd.fn()

    def _on_Export(self, cmd: Export) -> None:
        problem = self._require_problem()
        stepper = self.stepper
        if stepper is None or stepper.snapshot.mode != REACHED:
            self.sink.message("Export is available once the planner has reached the goal", level="error")
            return
        self.sink.message("exporting: time parameterisation and dense verification...")
        path, text, summary = _files.export_plan(problem, stepper, self.export_dir, self.spec)
        self.last_export = path
        if cmd.client is not None:
            self.sink.download(cmd.client, path.name, text.encode("utf-8"))
        self.sink.message(f"exported {path} ({summary})")

    # -------------------------------------------------------------------------------------------- stepping
    def _take(self, stepper, snap: Snapshot) -> list[Moment]:
        """Record one step's snapshot: history, parameter checks, event log, story. Returns its story moments."""
        self.steps += 1
        self.run.add(snap)
        if self._pending_param_checks:
            still = []
            for posted, params in self._pending_param_checks:
                if stepper.params == params or stepper.params is params:
                    self.param_latency_steps.append(snap.iteration - posted)
                    self.param_log.append((posted, snap.iteration))
                    self.sink.params_applied(params, posted_iteration=posted, applied_iteration=snap.iteration)
                else:
                    still.append((posted, params))
            self._pending_param_checks = still
        if snap.events:
            self.event_log.extend(snap.events)
            self._events_dirty = True
        return self.story.moments(snap)

    def _advance(self, *, force_publish: bool) -> None:
        stepper = self.stepper
        if stepper is None or stepper.done:
            self.running = False
            return
        was_running = self.running  # False for Step
        snap = stepper.step()
        moments = self._take(stepper, snap)
        done = snap.done
        kinds = {e.kind for e in snap.events}
        if self.running and not done:
            hit = [label for kind, label in AUTO_PAUSE.items() if self.auto_pause[kind] and kind in kinds]
            if hit:
                self.running = False
                self.paused_by = f"paused on {hit[0]} at iteration {snap.iteration}"
                force_publish = True
        now = time.perf_counter()
        if done:
            self.running = False
        if done and not self._run_recorded:
            self._run_recorded = True
            self._record_run(stepper, trace=self.run.trace_array(), compared=False)
        if moments:
            self._tell(moments, resume=was_running)
            self._after_done(snap)
            return
        due = now - self._last_publish >= 0.9 / self.max_render_hz  # jitter: do not halve the rate at ~max_hz
        if force_publish or done or due:
            # One update carries the 3D view and the panels: every update the page receives keeps it rendering
            # for a while, so panels sent on their own would cost as much as a 3D frame.
            self._publish(self._plan_frame(robot=True, plot=True, events=self._events_dirty or done, runs=done))
        self._after_done(snap)

    def _after_done(self, snap: Snapshot, *, note: str = "") -> None:
        if snap.done and self.stepper is not None:
            self.sink.plan_state(can_export=snap.mode == REACHED, path_length=len(getattr(self.stepper, "path", ())))
            self.sink.message(f"{snap.mode}: {snap.reason} after {snap.iteration} iterations"
                              + (f" ({note})" if note else ""))

    def _plan_frame(self, *, robot: bool, plot: bool, events: bool, runs: bool = False,
                    ghosts: Mapping[str, GhostFrame] | None = None,
                    camera: CameraGoal | None = None, restore_camera: bool = False,
                    story: StoryFrame | None = None) -> Frame:
        snap = self._inspected()
        placements = None
        if robot and self._placements is not None:
            if snap is not None:
                placements = self._placements(np.asarray(snap.q))
            elif self.ghosts:
                placements = self._placements(self.ghosts["start"].q)
        span = self.run.span_at(snap.iteration) if snap is not None else None
        subgoal = None
        escape_subgoals = None
        subgoal_arms: tuple = ()
        inspector = None
        if snap is not None and self._placements is not None and self.stepper is not None:
            following = np.asarray(snap.target).shape == self.stepper.q_goal.shape and \
                np.abs(np.asarray(snap.target) - self.stepper.q_goal).max() > 1e-9
            if following and not snap.done:
                subgoal = np.array(self._placements.ee_pose(np.asarray(snap.target)).translation)
            if snap.escape is not None and snap.escape.subgoals_q:
                escape_subgoals = np.array([self._placements.ee_pose(np.asarray(q)).translation
                                            for q in snap.escape.subgoals_q[-20:]])
                if robot:
                    subgoal_arms = tuple(self._placements(np.asarray(q)) for q in snap.escape.subgoals_q[-3:])
            exact = self.inspect is None or snap.iteration == self.inspect
            inspector = InspectorView(snapshot=snap, last_iteration=self.run.last_iteration, span=span,
                                      selected_cell=self.selected_cell if span is not None else None, exact=exact)
        if events:
            self._events_dirty = False
        return Frame(robot=placements, ghosts=ghosts, snapshot=snap, trace=self.run.trace_array(),
                     shortcut_trace=self._shortcut_trace(),
                     graph=span.graph if span is not None else None,
                     graph_iteration=span.start if span is not None else 0,
                     selected_cell=self.selected_cell, subgoal=subgoal, escape_subgoals=escape_subgoals,
                     subgoal_arms=subgoal_arms if robot else None,
                     inspector=inspector, status=self._status(),
                     plot=self._plot() if plot else None,
                     events=tuple(self.event_log) if events else None, runs=tuple(self.runs) if runs else None,
                     clear_plan=snap is None, camera=camera, restore_camera=restore_camera, story=story,
                     cell_labels=not self.running and self.fast is None)

    def _shortcut_trace(self) -> np.ndarray | None:
        """End-effector positions (K, 3) of the reached path after the shortcut stage (``planner/shortcut.py``,
        what Export writes), computed once per reached stepper; an empty array when there is none to draw."""
        stepper = self.stepper
        if stepper is None or self._placements is None or stepper.snapshot.mode != REACHED:
            return _NO_TRACE
        if stepper.params.shortcut != "on":
            return _NO_TRACE
        if self._shortcut_cache is None or self._shortcut_cache[0] is not stepper:
            from workbench.planner.shortcut import shorten

            short = shorten(stepper.world, np.array(stepper.path), stepper.params, q_start=stepper.q_start,
                            q_goal=stepper.q_goal)
            ee = np.array([self._placements.ee_pose(q).translation for q in short.path])
            self._shortcut_cache = (stepper, ee)
            self.sink.message(f"shortcut stage: {short.raw_length_rad:.2f} rad -> {short.length_rad:.2f} rad "
                              f"({short.waypoints} corners, {short.time_s * 1e3:.0f} ms): the blue line, what "
                              "Export writes")
        return self._shortcut_cache[1]

    def _plot(self) -> tuple[np.ndarray, ...]:
        snap = self._inspected()
        d_i = self.params.d_i_m if self.params is not None else 0.1
        return self.run.plot(cursor=snap.iteration if snap is not None else None, d_cap_m=d_i)

    def _status(self) -> Status:
        snap = self.run.latest
        inspected = self._inspected()
        comparing = ""
        if self.compare is not None:
            k = self._compare_total - len(self.compare.methods)
            current = getattr(self.compare.current, "method", "")
            comparing = f"comparing methods: {current or 'starting'} ({k}/{self._compare_total})"
        return Status(mode=snap.mode if snap is not None else "idle",
                      iteration=snap.iteration if snap is not None else 0, running=self.running,
                      method=self.method, speed=self.speed,
                      path_length=len(getattr(self.stepper, "path", ())) if self.stepper is not None else 0,
                      replay_index=self.inspect, reason=snap.reason if snap is not None else "",
                      params=self.stepper.params if self.stepper is not None else None,
                      inspected_mode=inspected.mode if inspected is not None else "", comparing=comparing,
                      paused_by=self.paused_by,
                      progress=self.fast.progress(self.iteration) if self.fast is not None else "")

    def _publish(self, frame: Frame) -> None:
        t0 = time.perf_counter()
        self.sink.render(frame)
        t1 = time.perf_counter()
        if frame.snapshot is not None:
            self.render_times.append(t1)
            self.render_ms.append((t1 - t0) * 1e3)
            self._last_publish = t1
