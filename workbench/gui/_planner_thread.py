"""The planner thread: the only owner of the World, the Stepper and every pinocchio call of the GUI.

GUI callbacks (viser's threads) post small immutable commands to ``PlannerThread.post``; the thread drains the
queue between two ticks, runs one ``Stepper.step`` per tick (``speed`` ticks per second), and hands immutable
``Frame`` objects to a ``Sink`` (the app), which pushes them to viser. Drags are coalesced: of several queued
poses of one gizmo only the newest is solved.
"""

from __future__ import annotations

import logging
import math
import queue
import re
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from workbench.errors import ParameterError, WorkbenchError
from workbench.gui._scene_view import (Placements, VisualGeometry, VisualPlacements, payload_visual, robot_visuals,
                                      wxyz_from_se3)
from workbench.ik import solve_ik
from workbench.planner.params import METHODS, PlannerParams
from workbench.planner.snapshot import REACHED, Event, GraphView, Snapshot
from workbench.planner.stepper import Stepper
from workbench.problem import Problem, TargetCheck, load_problem
from workbench.scene.model import Pose, Target

log = logging.getLogger("workbench.gui")

GUI_TIME_BUDGET_S = 3600.0  # the wall clock includes pauses and the speed throttle: rely on the iteration budget
MAX_UPLOAD_BYTES = 5 * 1024 * 1024
EVENT_LOG_LENGTH = 15
GHOSTS = ("start", "goal")


# ---------------------------------------------------------------------------------------------- commands
@dataclass(frozen=True, kw_only=True)
class LoadScene:
    spec: str


@dataclass(frozen=True, kw_only=True)
class SetGhostPose:
    which: str
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]


@dataclass(frozen=True, kw_only=True)
class SetGhostJoint:
    which: str
    index: int
    value: float


@dataclass(frozen=True, kw_only=True)
class SetObstaclePose:
    index: int
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]


@dataclass(frozen=True, kw_only=True)
class Plan:
    pass


@dataclass(frozen=True, kw_only=True)
class Pause:
    pass


@dataclass(frozen=True, kw_only=True)
class Step:
    pass


@dataclass(frozen=True, kw_only=True)
class Reset:
    pass


@dataclass(frozen=True, kw_only=True)
class SetSpeed:
    steps_per_s: float


@dataclass(frozen=True, kw_only=True)
class SetMethod:
    method: str


@dataclass(frozen=True, kw_only=True)
class SetParams:
    changes: Mapping[str, float]
    posted_iteration: int = -1  # stepper iteration when the GUI posted it (for the latency figure)


@dataclass(frozen=True, kw_only=True)
class Replay:
    index: int


@dataclass(frozen=True, kw_only=True)
class Export:
    client: Any = None  # viser ClientHandle to offer the download to (None: only write the file)


@dataclass(frozen=True, kw_only=True)
class SaveScene:
    pass


@dataclass(frozen=True, kw_only=True)
class Upload:
    name: str
    content: bytes


@dataclass(frozen=True, kw_only=True)
class Refresh:
    """Re-publish the current state (overlay toggles changed, a client connected)."""


@dataclass(frozen=True, kw_only=True)
class Call:
    """Run ``fn()`` on the planner thread (tests and examples)."""
    fn: Callable[[], Any]
    done: threading.Event = field(default_factory=threading.Event)


Command = (LoadScene | SetGhostPose | SetGhostJoint | SetObstaclePose | Plan | Pause | Step | Reset | SetSpeed
           | SetMethod | SetParams | Replay | Export | SaveScene | Upload | Refresh | Call)


def _coalesce_key(cmd: Command) -> tuple | None:
    if isinstance(cmd, SetGhostPose):
        return ("ghost", cmd.which)
    if isinstance(cmd, SetGhostJoint):
        return ("joint", cmd.which, cmd.index)
    if isinstance(cmd, SetObstaclePose):
        return ("obstacle", cmd.index)
    if isinstance(cmd, Replay):
        return ("replay",)
    if isinstance(cmd, SetSpeed):
        return ("speed",)
    if isinstance(cmd, Refresh):
        return ("refresh",)
    return None


def coalesce(cmds: Sequence[Command]) -> list[Command]:
    """Drop a coalescable command when a newer one with the same key follows it."""
    last: dict[tuple, int] = {}
    for i, c in enumerate(cmds):
        k = _coalesce_key(c)
        if k is not None:
            last[k] = i
    return [c for i, c in enumerate(cmds) if (k := _coalesce_key(c)) is None or last[k] == i]


# ---------------------------------------------------------------------------------------------- frames
@dataclass(frozen=True)
class GhostFrame:
    placements: Placements
    q: np.ndarray
    valid: bool
    message: str
    ee_position: np.ndarray
    ee_wxyz: np.ndarray
    move_gizmo: bool  # the gizmo follows (joint slider, scene load); not while the user drags it


@dataclass(frozen=True)
class Status:
    mode: str  # a Snapshot mode, or "idle"
    iteration: int
    running: bool
    method: str
    speed: float
    path_length: int
    replay_index: int | None = None
    reason: str = ""
    params: PlannerParams | None = None  # what the stepper uses now


@dataclass(frozen=True)
class Frame:
    """What changed; ``None`` fields are left as they are. ``clear_plan`` wipes the overlays first."""

    robot: Placements | None = None
    ghosts: Mapping[str, GhostFrame] | None = None
    snapshot: Snapshot | None = None
    trace: np.ndarray | None = None
    graph: GraphView | None = None
    subgoal: np.ndarray | None = None
    status: Status | None = None
    plot: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    events: tuple[Event, ...] | None = None
    clear_plan: bool = False


@dataclass(frozen=True)
class SceneInfo:
    """Sent once per loaded scene: what the view has to (re)build."""

    spec: str
    label: str
    problem: Problem
    geometries: tuple[VisualGeometry, ...]
    geometry_key: tuple
    params: PlannerParams
    ghost_q: Mapping[str, np.ndarray]


class Sink(Protocol):
    """What the planner thread calls (on its own thread); implemented by the app."""

    def scene_loaded(self, info: SceneInfo) -> None: ...

    def render(self, frame: Frame) -> None: ...

    def message(self, text: str, *, level: str = "info") -> None: ...

    def params_changed(self, params: PlannerParams, *, refused: str | None = None) -> None: ...

    def plan_state(self, *, can_export: bool, path_length: int) -> None: ...

    def download(self, client: Any, filename: str, content: bytes) -> None: ...

    def scene_option_added(self, label: str, spec: str) -> None: ...

    def ghost_status(self, text: str) -> None: ...

    def scene_selected(self, spec: str) -> None: ...

    def params_applied(self, params: PlannerParams, *, posted_iteration: int, applied_iteration: int) -> None: ...


@dataclass
class Ghost:
    q: np.ndarray
    valid: bool = True
    message: str = ""


def sanitize_filename(name: str, *, suffix: str = ".toml", max_length: int = 80) -> str:
    """A safe file name from an uploaded one: no directories, only ``[A-Za-z0-9._-]``, the given suffix."""
    base = Path(str(name).replace("\\", "/")).name
    stem = base[: -len(suffix)] if base.lower().endswith(suffix) else base
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._-")[: max_length - len(suffix)]
    if not stem:
        stem = "upload"
    return stem + suffix


def _stem(spec: str) -> str:
    path, _, fragment = spec.partition("#")
    stem = Path(path).stem + (("-" + fragment) if fragment else "")
    return re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._-") or "scene"


class PlannerThread:
    """Consumes commands, owns the problem and the stepper, publishes frames to the sink."""

    def __init__(self, *, sink: Sink, spec: str, export_dir: Path, label: str | None = None,
                 max_render_hz: float = 30.0, plot_hz: float = 4.0, speed: float = 40.0):
        self.sink = sink
        self.export_dir = Path(export_dir)
        self.max_render_hz = max_render_hz
        self.plot_hz = plot_hz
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
        self.ghosts: dict[str, Ghost] = {}
        self.stepper: Stepper | None = None
        self.running = False
        self.snapshot: Snapshot | None = None
        self.last_graph: GraphView | None = None
        self.history: list[tuple[int, float, int]] = []
        self.trace: list[np.ndarray] = []
        self.event_log: deque[Event] = deque(maxlen=EVENT_LOG_LENGTH)
        self.replay_index: int | None = None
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
        self._last_plot = 0.0
        self._events_dirty = False

    # -------------------------------------------------------------------------------------------- public
    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        self._queue.put(Refresh())
        self._thread.join(timeout)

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
            if self.running:
                timeout = next_tick - now
            else:
                timeout = 0.25
            for cmd in coalesce(self._drain(timeout)):
                if self._stop.is_set():
                    break
                self._handle(cmd)
            if self._stop.is_set():
                break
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
        problem = load_problem(spec)
        robot = problem.world.robot
        geometries = robot_visuals(robot)
        if problem.world.payload is not None:
            geometries = geometries + (payload_visual(problem.world.payload),)
        key = (robot.name, robot.urdf_path, id(robot.visual_model),
               None if problem.world.payload is None else repr(problem.world.payload))
        params = problem.params.replace(time_budget_s=max(problem.params.time_budget_s, GUI_TIME_BUDGET_S))
        self._discard_plan(publish=False)
        self.problem = problem
        self.spec = spec
        self.params = params
        self._placements = VisualPlacements(robot=robot, payload=problem.world.payload)
        self._ik_data = robot.model.createData()
        self.ghosts = {}
        for which, check in (("start", problem.start), ("goal", problem.goal)):
            q = check.q if check.q is not None else robot.neutral()
            self.ghosts[which] = Ghost(np.array(q, dtype=float), check.valid,
                                       "" if check.valid else check.reason())
        self.sink.scene_loaded(SceneInfo(spec=spec, label=label, problem=problem, geometries=geometries,
                                         geometry_key=key, params=params,
                                         ghost_q={w: g.q.copy() for w, g in self.ghosts.items()}))
        self.sink.params_changed(params)
        frame = Frame(robot=self._placements(self.ghosts["start"].q),
                      ghosts={w: self._ghost_frame(w, move_gizmo=True) for w in GHOSTS},
                      status=self._status(), plot=self._plot(), events=(), clear_plan=True)
        self._publish(frame)
        self._ghost_status()
        self.sink.plan_state(can_export=False, path_length=0)

    def _on_LoadScene(self, cmd: LoadScene) -> None:
        try:
            self._load(cmd.spec, cmd.spec)
        except WorkbenchError:
            self.sink.scene_selected(self.spec)  # the dropdown goes back to the scene still loaded
            raise
        self.sink.message(f"loaded {cmd.spec}")

    def _on_Upload(self, cmd: Upload) -> None:
        if len(cmd.content) > MAX_UPLOAD_BYTES:
            raise WorkbenchError(f"upload {cmd.name!r}: too large ({len(cmd.content)} bytes, at most "
                                 f"{MAX_UPLOAD_BYTES})")
        if not cmd.name.lower().endswith(".toml"):
            raise WorkbenchError(f"upload {cmd.name!r}: only scene TOML files (.toml) can be uploaded")
        try:
            text = cmd.content.decode("utf-8")
        except UnicodeDecodeError:
            raise WorkbenchError(f"upload {cmd.name!r}: not UTF-8 text") from None
        from workbench.trajectory.export import write_atomic

        name = sanitize_filename(cmd.name)
        path = write_atomic(self.export_dir / "uploads" / name, text)
        try:
            self._load(str(path), f"upload: {name}")
        except WorkbenchError:
            path.unlink(missing_ok=True)
            raise
        self.last_upload = path
        self.sink.scene_option_added(f"upload: {name}", str(path))
        self.sink.message(f"loaded uploaded scene {name} (saved as {path})")

    def _on_SaveScene(self, cmd: SaveScene) -> None:
        from workbench.scene.toml_format import dump_scene_toml
        from workbench.trajectory.export import write_atomic

        problem = self._require_problem()
        scene = replace(problem.scene, obstacles=problem.world.obstacles,
                        start=Target(joints=tuple(float(x) for x in self.ghosts["start"].q)),
                        goal=Target(joints=tuple(float(x) for x in self.ghosts["goal"].q)))
        self.export_dir.mkdir(parents=True, exist_ok=True)
        text = dump_scene_toml(scene, base_dir=self.export_dir)
        path = write_atomic(self.export_dir / f"{_stem(self.spec)}-edited.toml", text)
        self.last_saved_scene = path
        self.sink.message(f"saved scene to {path}")

    def _require_problem(self) -> Problem:
        if self.problem is None:
            raise WorkbenchError("no scene loaded")
        return self.problem

    # -------------------------------------------------------------------------------------------- ghosts
    def _check_ghost(self, which: str, q: np.ndarray, ik_error: str | None) -> Ghost:
        problem = self._require_problem()
        robot = problem.world.robot
        violations = robot.limit_violations(q)
        clearance, pair = problem.world.clearance(q)
        if ik_error:
            return Ghost(q, False, ik_error)
        if violations:
            return Ghost(q, False, "outside joint limits: " + "; ".join(violations))
        if clearance <= 0.0:
            return Ghost(q, False, f"in collision ({pair}, {clearance * 1000:.1f} mm)")
        return Ghost(q, True, f"clearance {clearance * 1000:.1f} mm")

    def _ghost_frame(self, which: str, *, move_gizmo: bool) -> GhostFrame:
        assert self._placements is not None
        g = self.ghosts[which]
        ee = self._placements.ee_pose(g.q)
        return GhostFrame(self._placements(g.q), g.q.copy(), g.valid, g.message, np.array(ee.translation),
                          wxyz_from_se3(ee), move_gizmo)

    def _ghost_status(self) -> None:
        lines = []
        for which in GHOSTS:
            g = self.ghosts[which]
            lines.append(f"**{which}:** {'valid' if g.valid else 'INVALID'} ({g.message})" if g.message
                         else f"**{which}:** {'valid' if g.valid else 'INVALID'}")
        self.sink.ghost_status("  \n".join(lines))

    def _ghost_changed(self, which: str, *, move_gizmo: bool) -> None:
        self._discard_plan(publish=False)
        ghosts = {which: self._ghost_frame(which, move_gizmo=move_gizmo)}
        robot = self._placements(self.ghosts["start"].q) if self._placements else None  # idle: the robot at start
        self._publish(Frame(robot=robot, ghosts=ghosts, status=self._status(), plot=self._plot(), events=(),
                            clear_plan=True))
        self._ghost_status()

    def _on_SetGhostPose(self, cmd: SetGhostPose) -> None:
        problem = self._require_problem()
        g = self.ghosts[cmd.which]
        w, x, y, z = (float(v) for v in cmd.wxyz)
        res = solve_ik(problem.world.robot, np.asarray(cmd.position, dtype=float), np.array([x, y, z, w], dtype=float),
                       q_init=g.q, data=self._ik_data, restarts=2, max_iterations=100)
        ik_error = None if res.success else (f"IK failed (position error {res.position_error_m * 1000:.1f} mm, "
                                             f"orientation error {res.orientation_error_rad:.3f} rad)")
        self.ghosts[cmd.which] = self._check_ghost(cmd.which, np.array(res.q, dtype=float), ik_error)
        self._ghost_changed(cmd.which, move_gizmo=False)

    def _on_SetGhostJoint(self, cmd: SetGhostJoint) -> None:
        self._require_problem()
        q = self.ghosts[cmd.which].q.copy()
        q[cmd.index] = float(cmd.value)
        self.ghosts[cmd.which] = self._check_ghost(cmd.which, q, None)
        self._ghost_changed(cmd.which, move_gizmo=True)

    def _on_SetObstaclePose(self, cmd: SetObstaclePose) -> None:
        problem = self._require_problem()
        info = problem.world.obstacle_info[cmd.index]
        w, x, y, z = cmd.wxyz
        n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
        pose = Pose(tuple(float(v) for v in cmd.position), (x / n, y / n, z / n, w / n))  # type: ignore[arg-type]
        problem.world.set_obstacle_pose(info.name, pose)
        problem.scene = problem.scene.with_obstacle_pose(info.name, pose)
        for which in GHOSTS:  # validity may change; the q does not
            self.ghosts[which] = self._check_ghost(which, self.ghosts[which].q, None)
        self._publish(Frame(ghosts={w_: self._ghost_frame(w_, move_gizmo=False) for w_ in GHOSTS}))
        self._ghost_status()

    # -------------------------------------------------------------------------------------------- planning
    def _new_stepper(self) -> bool:
        problem = self._require_problem()
        bad = [f"{w} {g.message}" for w, g in self.ghosts.items() if not g.valid]
        if bad:
            self.sink.message("cannot plan: " + "; ".join(bad), level="error")
            return False
        assert self.params is not None
        self._discard_plan(publish=False)
        self.stepper = Stepper(problem.world, self.ghosts["start"].q, self.ghosts["goal"].q, params=self.params,
                               method=self.method)
        self.snapshot = self.stepper.snapshot
        self.trace = [np.array(self.snapshot.ee_position)]
        return True

    def _discard_plan(self, *, publish: bool) -> None:
        self.stepper = None
        self.running = False
        self.snapshot = None
        self.last_graph = None
        self.history = []
        self.trace = []
        self.event_log.clear()
        self.replay_index = None
        self._pending_param_checks = []
        if publish:
            robot = self._placements(self.ghosts["start"].q) if self._placements and self.ghosts else None
            self._publish(Frame(robot=robot, status=self._status(), plot=self._plot(), events=(), clear_plan=True))
        self.sink.plan_state(can_export=False, path_length=0)

    def _on_Plan(self, cmd: Plan) -> None:
        if self.stepper is None or self.stepper.done:
            if not self._new_stepper():
                return
        self.running = True
        self.replay_index = None
        self._publish(Frame(status=self._status()))

    def _on_Pause(self, cmd: Pause) -> None:
        self.running = False
        self._publish(Frame(status=self._status()))

    def _on_Step(self, cmd: Step) -> None:
        self.running = False
        if self.stepper is None or self.stepper.done:
            if not self._new_stepper():
                return
        self._advance(force_publish=True)

    def _on_Reset(self, cmd: Reset) -> None:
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

    def _on_Replay(self, cmd: Replay) -> None:
        if self.stepper is None or self._placements is None:
            return
        path = self.stepper.path
        i = int(min(max(cmd.index, 0), len(path) - 1))
        self.replay_index = i
        self._publish(Frame(robot=self._placements(path[i]), status=self._status()))

    def _on_Refresh(self, cmd: Refresh) -> None:
        if self.problem is None:
            return
        self._publish(self._plan_frame(robot=True, plot=True, events=True,
                                       ghosts={w: self._ghost_frame(w, move_gizmo=True) for w in GHOSTS}))

    def _on_Call(self, cmd: Call) -> None:
        cmd.fn()

    def _on_Export(self, cmd: Export) -> None:
        from workbench.planner.run import finish
        from workbench.trajectory.export import dumps, write_atomic

        problem = self._require_problem()
        stepper = self.stepper
        if stepper is None or stepper.snapshot.mode != REACHED:
            self.sink.message("Export is available once the planner has reached the goal", level="error")
            return
        self.sink.message("exporting: time parameterisation and dense verification...")
        checks = {}
        for which in GHOSTS:
            q = stepper.q_start if which == "start" else stepper.q_goal
            clearance, pair = problem.world.clearance(q)
            checks[which] = TargetCheck(q=q.copy(), in_limits=True, in_collision=clearance <= 0.0,
                                        clearance_m=clearance, closest_pair=pair)
        snapshot_problem = Problem(scene=problem.scene, world=problem.world, start=checks["start"],
                                   goal=checks["goal"], params=stepper.params)
        result = finish(snapshot_problem, stepper, method=stepper.method)
        if result.document is None:
            self.sink.message(f"nothing to export: {result.reason}", level="error")
            return
        if not result.success:
            self.sink.message(f"not exported: {result.reason}", level="error")
            return
        text = dumps(result.document)
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        path = write_atomic(self.export_dir / f"{_stem(self.spec)}-{stepper.method}-{stamp}.json", text)
        self.last_export = path
        if cmd.client is not None:
            self.sink.download(cmd.client, path.name, text.encode("utf-8"))
        summary = result.verification.summary() if result.verification is not None else ""
        self.sink.message(f"exported {path} ({summary})")

    # -------------------------------------------------------------------------------------------- stepping
    def _advance(self, *, force_publish: bool) -> None:
        stepper = self.stepper
        if stepper is None or stepper.done:
            self.running = False
            return
        snap = stepper.step()
        self.steps += 1
        self.snapshot = snap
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
        d = snap.min_distance_m
        self.history.append((snap.iteration, d * 1000.0 if math.isfinite(d) else math.nan, snap.n_active))
        self.trace.append(np.array(snap.ee_position))
        if snap.graph is not None:
            self.last_graph = snap.graph
        if snap.events:
            self.event_log.extend(snap.events)
            self._events_dirty = True
        now = time.perf_counter()
        done = snap.done
        if done:
            self.running = False
        due = now - self._last_publish >= 0.75 / self.max_render_hz  # jitter: do not halve the rate at ~max_hz
        if force_publish or done or due or snap.graph is not None:
            plot = done or force_publish or (now - self._last_plot >= 1.0 / self.plot_hz)
            self._publish(self._plan_frame(robot=True, plot=plot, events=self._events_dirty or done))
        if done:
            self.sink.plan_state(can_export=snap.mode == REACHED, path_length=len(stepper.path))
            self.sink.message(f"{snap.mode}: {snap.reason} after {snap.iteration} iterations")

    def _plan_frame(self, *, robot: bool, plot: bool, events: bool,
                    ghosts: Mapping[str, GhostFrame] | None = None) -> Frame:
        snap = self.snapshot
        placements = None
        if robot and self._placements is not None:
            if self.stepper is not None and self.replay_index is not None:
                placements = self._placements(self.stepper.path[self.replay_index])
            elif snap is not None:
                placements = self._placements(np.asarray(snap.q))
            elif self.ghosts:
                placements = self._placements(self.ghosts["start"].q)
        subgoal = None
        if snap is not None and self.stepper is not None and self.stepper.subgoal is not None and not snap.done:
            assert self._placements is not None
            subgoal = np.array(self._placements.ee_pose(np.asarray(snap.target)).translation)
        trace = np.array(self.trace) if self.trace else np.zeros((0, 3))
        if events:
            self._events_dirty = False
        return Frame(robot=placements, ghosts=ghosts, snapshot=snap, trace=trace, graph=self.last_graph,
                     subgoal=subgoal, status=self._status(), plot=self._plot() if plot else None,
                     events=tuple(self.event_log) if events else None, clear_plan=snap is None)

    def _plot(self, max_points: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Min distance (mm) and active pairs per iteration; long runs are thinned to ``max_points`` for the page
        (the minimum distance of each thinned bin is kept, so close calls stay visible)."""
        if not self.history:
            return np.zeros(1), np.full(1, np.nan), np.zeros(1)
        h = np.array(self.history, dtype=float)
        if len(h) > max_points:
            bins = np.array_split(np.arange(len(h)), max_points)
            it = np.array([h[b[-1], 0] for b in bins])
            with np.errstate(all="ignore"):
                d = np.array([np.nanmin(h[b, 1]) if np.isfinite(h[b, 1]).any() else np.nan for b in bins])
            n = np.array([h[b, 2].max() for b in bins])
            return it, d, n
        return h[:, 0], h[:, 1], h[:, 2]

    def _status(self) -> Status:
        snap = self.snapshot
        return Status(mode=snap.mode if snap is not None else "idle",
                      iteration=snap.iteration if snap is not None else 0, running=self.running,
                      method=self.method, speed=self.speed,
                      path_length=len(self.stepper.path) if self.stepper is not None else 0,
                      replay_index=self.replay_index, reason=snap.reason if snap is not None else "",
                      params=self.stepper.params if self.stepper is not None else None)

    def _publish(self, frame: Frame) -> None:
        t0 = time.perf_counter()
        self.sink.render(frame)
        t1 = time.perf_counter()
        if frame.snapshot is not None:
            self.render_times.append(t1)
            self.render_ms.append((t1 - t0) * 1e3)
            self._last_publish = t1
        if frame.plot is not None:
            self._last_plot = t1
