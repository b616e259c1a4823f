"""The workbench application: a viser server, its panels and views, and the planner thread behind them.

Threads: viser runs callbacks on its own threads; every callback here only reads the event and posts a command
to the planner thread. The planner thread owns the World and the Stepper, and calls back into ``Workbench``
(the ``Sink``) with immutable frames that are pushed to viser inside ``server.atomic()``.
"""

from __future__ import annotations

import contextlib
import io
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import viser

from workbench.errors import WorkbenchError
from workbench.gui import _files
from workbench.gui import _planner_thread as P
from workbench.gui import _wiring as W
from workbench.gui._inspector import inspector_html, legend_html
from workbench.gui._labels import CameraView
from workbench.gui._overlays import OverlayToggles, Overlays
from workbench.gui._panels import (NO_OBSTACLE, SPEED_DEFAULT, STORY_IDLE, STORY_OFF, Panels, build_joint_sliders,
                                   build_panels, set_param_sliders)
from workbench.gui._runs import RunRecord, runs_html
from workbench.gui._scene_view import DEFAULT_VIEW_DIRECTION, SceneView, fit_camera, fit_distance_m
from workbench.planner.params import PlannerParams
from workbench.planner.snapshot import Snapshot
from workbench.scene.model import RobotFiles
from workbench.paths import SCENES_DIR

DEFAULT_SCENES = ("paper_insertion.toml", "u_trap.toml")
LABEL_SETTLE_S = 0.25  # labels are laid out again once a moved camera has rested this long


def scene_files(scenes_dir: Path = SCENES_DIR) -> list[str]:
    """Scene file names in ``scenes/`` (TOML and MoveIt YAML), sorted. (The dropdown adds the shared MoveIt
    problems of tests/data/mbm/moveit; the MotionBenchMaker picker lists the .json families.)"""
    if not scenes_dir.is_dir():
        return []
    return sorted(p.name for p in scenes_dir.iterdir()
                  if p.is_file() and p.suffix.lower() in (".toml", ".yaml", ".yml") and not p.name.startswith("."))


def default_scene(scenes_dir: Path = SCENES_DIR) -> str:
    """The first of ``DEFAULT_SCENES`` that exists, else the first scene file; raises when there is none."""
    for name in DEFAULT_SCENES:
        if (scenes_dir / name).is_file():
            return name
    files = scene_files(scenes_dir)
    if not files:
        raise WorkbenchError(f"no scene given and no scene file in {scenes_dir}")
    return files[0]


class Workbench:
    """The browser workbench. ``start()`` serves it; the methods below drive it like the buttons do.

    Usable from tests: ``with Workbench(scene="u_trap.toml", port=0 or a free port) as wb: wb.plan(); ...``.
    """

    def __init__(self, *, scene: str | None = None, host: str = "127.0.0.1", port: int = 8080,
                 export_dir: str | Path = "exports", max_render_hz: float = P.RUN_RENDER_HZ,
                 speed: float = SPEED_DEFAULT, story: bool | None = None, verbose: bool = False,
                 robot_files: RobotFiles | None = None):
        self.requested_scene = scene
        self.robot_files = robot_files  # the arm of MoveIt problems that are not of a known arm
        self.host = host
        self.requested_port = port
        self.export_dir = Path(export_dir)
        self.max_render_hz = max_render_hz
        self.initial_speed = speed
        self.initial_story = story  # None: story mode on for the shipped scenes only
        self.verbose = verbose
        self.server: viser.ViserServer | None = None
        self.panels: Panels | None = None
        self.view: SceneView | None = None
        self.overlays: Overlays | None = None
        self.planner: P.PlannerThread | None = None
        self._scene_specs: dict[str, str] = {}  # dropdown label -> PROBLEM string
        self._current_label = ""
        self._lock = threading.RLock()
        self.render_count = 0
        self.messages: list[tuple[str, str]] = []  # (level, text), newest last
        self.downloads: list[tuple[str, int]] = []  # (filename, bytes) offered to a browser
        self.runs: tuple[RunRecord, ...] = ()
        self.scene_description = ""
        self.camera_fits = 0  # camera moves to fit a scene or a "look at" target (read by tests)
        self._saved_cameras: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # client id -> (position, look_at)
        self.story_line = ""  # the narration shown now (read by tests)
        self._running = False  # a plan runs (the last status said so)
        self._relayout_timer: threading.Timer | None = None
        self._mbm: dict[str, list[str]] = {}

    # -------------------------------------------------------------------------------------------- lifecycle
    def start(self, *, timeout: float = 120.0) -> "Workbench":
        spec = self.requested_scene or default_scene()
        options = scene_files() + _files.moveit_files()
        self._scene_specs = {name: name for name in options}
        label = spec
        if spec not in self._scene_specs:
            self._scene_specs[spec] = spec
        self._current_label = label
        self._mbm = _files.mbm_families((self.export_dir / "uploads",))

        with _quiet(not self.verbose):  # viser prints a banner before the page is usable; serve prints the URL
            server = viser.ViserServer(host=self.host, port=self.requested_port, label="Planning workbench",
                                       verbose=self.verbose)
        self.server = server
        server.scene.set_up_direction("+z")
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        # No image-based lighting: under software WebGL the environment map more than doubled the cost of a frame
        # (measured 150 -> 68 ms at 1400x900); the default lights alone shade the arm well enough.
        server.scene.configure_environment_map(None)
        server.initial_camera.position = (1.2, -1.05, 0.85)
        server.initial_camera.look_at = (0.55, 0.05, 0.3)
        server.gui.configure_theme(control_width="large", show_share_button=False)
        self.view = SceneView(server)
        self.overlays = Overlays(server, on_cell_click=lambda k: self.post(P.SelectCell(index=k)))
        self.panels = build_panels(server, scene_options=list(self._scene_specs), scene_value=label,
                                   params=PlannerParams(), mbm_families=list(self._mbm), legend_html=legend_html())
        self.panels.speed.value = float(self.initial_speed)
        if self._mbm:
            self.panels.problem.value = spec
        W.wire_panels(self, self.panels)
        self.planner = P.PlannerThread(sink=self, spec=spec, export_dir=self.export_dir, label=label,
                                       max_render_hz=self.max_render_hz, speed=float(self.initial_speed),
                                       robot_files=self.robot_files)
        self.planner.story_choice = self.initial_story

        @server.on_client_connect
        def _(client: viser.ClientHandle) -> None:
            self._rescan_scenes()
            client.camera.on_update(lambda camera: self._camera_moved())

        self.planner.start()
        if not self.planner.ready.wait(timeout):
            self.stop()
            raise WorkbenchError("the planner thread did not load the scene in time")
        if self.planner.load_error is not None:
            err = self.planner.load_error
            self.stop()
            if isinstance(err, WorkbenchError):
                raise err
            raise WorkbenchError(f"cannot load {spec}: {type(err).__name__}: {err}") from err
        return self

    def stop(self) -> None:
        if self._relayout_timer is not None:
            self._relayout_timer.cancel()
        if self.planner is not None:
            self.planner.stop()
        if self.server is not None:
            with _quiet(not self.verbose):
                self.server.stop()

    def __enter__(self) -> "Workbench":
        return self.start() if self.server is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def port(self) -> int:
        assert self.server is not None, "not started"
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        host = self.host if self.host not in ("0.0.0.0", "::", "") else "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/"

    # -------------------------------------------------------------------------------------------- programmatic API
    def post(self, cmd: P.Command) -> None:
        assert self.planner is not None, "not started"
        self.planner.post(cmd)

    def load_scene(self, spec: str) -> None:
        self.post(P.LoadScene(spec=spec))

    def plan(self) -> None:
        self.post(P.Plan())

    def pause(self) -> None:
        self.post(P.Pause())

    def step(self) -> None:
        self.post(P.Step())

    def reset(self) -> None:
        self.post(P.Reset())

    def set_speed(self, steps_per_s: float) -> None:
        assert self.panels is not None
        self.panels.speed.value = float(steps_per_s)  # server-side change: the callback ignores it
        self.post(P.SetSpeed(steps_per_s=float(steps_per_s)))

    def set_method(self, method: str) -> None:
        self.post(P.SetMethod(method=method))

    def set_params(self, **changes: float) -> None:
        self.post(P.SetParams(changes=changes, posted_iteration=self.iteration))

    def inspect(self, iteration: int) -> None:
        """Show iteration ``iteration`` of the run (as the inspector's slider does)."""
        self.post(P.Replay(index=int(iteration)))

    def select_cell(self, index: int) -> None:
        self.post(P.SelectCell(index=int(index)))

    def compare_methods(self, *methods: str) -> None:
        self.post(P.CompareMethods(methods=tuple(methods)))

    def set_auto_pause(self, kind: str, enabled: bool) -> None:
        assert self.panels is not None
        self.panels.auto_pause[kind].value = bool(enabled)  # the checkbox callback posts the command

    def look_at(self, target: str) -> None:
        self.post(P.LookAt(target=target))

    def proceed(self) -> None:
        """Continue after a story moment."""
        self.post(P.Continue())

    def set_story(self, enabled: bool) -> None:
        assert self.panels is not None
        self.panels.story_enabled.value = bool(enabled)
        self.post(P.SetStory(enabled=bool(enabled)))

    def next_event(self) -> None:
        self.post(P.NextEvent())

    def finish(self) -> None:
        self.post(P.Finish())

    def export(self) -> None:
        self.post(P.Export())

    def save_scene(self) -> None:
        self.post(P.SaveScene())

    def sync(self, timeout: float = 30.0) -> None:
        """Wait until the planner thread has handled every command posted so far."""
        assert self.planner is not None
        self.planner.call(lambda: None, timeout)

    def wait_for(self, predicate: Callable[[], bool], *, timeout: float = 30.0, interval: float = 0.02) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(interval)
        return bool(predicate())

    def wait_done(self, *, timeout: float = 60.0) -> Snapshot:
        if not self.wait_for(lambda: self.snapshot is not None and self.snapshot.done, timeout=timeout):
            raise TimeoutError("the plan did not end in time")
        assert self.snapshot is not None
        return self.snapshot

    @property
    def snapshot(self) -> Snapshot | None:
        return self.planner.snapshot if self.planner is not None else None

    @property
    def stepper(self):  # -> a stepper of workbench.planner.drivers.make_stepper, or None
        return self.planner.stepper if self.planner is not None else None

    @property
    def iteration(self) -> int:
        return self.planner.iteration if self.planner is not None else 0

    # -------------------------------------------------------------------------------------------- display
    def scene_spec(self, label: str) -> str:
        with self._lock:
            return self._scene_specs.get(label, label)

    def show_gizmos(self) -> None:
        """Start/goal gizmos by their checkbox (hidden while a plan runs: they cost a software-rendered page a tenth
        of each frame, and a drag would discard the run), one obstacle gizmo by the "move obstacle" choice."""
        assert self.view is not None and self.panels is not None
        for g in self.view.ghosts.values():
            g.set_gizmo_visible(bool(self.panels.show_ghost_gizmos.value) and not self._running)
        choice = W.obstacle_choice(self.panels)
        for o in self.view.obstacles:
            o.set_gizmo_visible(choice != NO_OBSTACLE and o.name == choice)

    def show_cloud_layers(self) -> None:
        """A point cloud's points and its voxels (collision model) by their checkboxes (display only)."""
        assert self.view is not None and self.panels is not None
        self.view.set_cloud_layers(points=bool(self.panels.show_cloud_points.value),
                                   voxels=bool(self.panels.show_cloud_voxels.value))

    def _cloud_panel(self, info: P.SceneInfo) -> None:
        """The cloud checkboxes and what is drawn of each cloud, shown for a scene with a point-cloud obstacle."""
        p = self.panels
        assert p is not None
        has_cloud = bool(info.clouds)
        for h in (p.show_cloud_points, p.show_cloud_voxels, p.cloud_status):
            h.visible = has_cloud
        p.cloud_status.content = "  \n".join(f"**{_md_escape(c.name)}** (point cloud): {_md_escape(c.summary())}"
                                             for _, c in sorted(info.clouds.items()))
        self.show_cloud_layers()

    def visible_gizmos(self) -> list[str]:
        assert self.view is not None
        out = [f"{w} gizmo" for w, g in self.view.ghosts.items() if g.gizmo.visible]
        return out + [f"obstacle {o.name}" for o in self.view.obstacles if o.gizmo.visible]

    def _rescan_scenes(self) -> None:
        """New files in scenes/ show up in the dropdown (checked when a browser connects)."""
        assert self.panels is not None
        with self._lock:
            changed = False
            for name in scene_files():
                if name not in self._scene_specs:
                    self._scene_specs[name] = name
                    changed = True
            if changed:
                self.panels.scene.options = tuple(self._scene_specs)

    def _rescan_mbm(self) -> None:
        assert self.panels is not None
        mbm = _files.mbm_families((self.export_dir / "uploads",))
        if list(mbm) != list(self._mbm) and mbm:
            self._mbm = mbm
            self.panels.mbm_family.options = tuple(mbm)

    def _fit_camera(self, look_at, radius_m: float, *, save: bool = False) -> None:
        assert self.server is not None
        for cid, client in self.server.get_clients().items():
            if save:
                self._saved_cameras[cid] = (np.array(client.camera.position), np.array(client.camera.look_at))
            fit_camera(client.camera, look_at=np.asarray(look_at), radius_m=radius_m)
        self.camera_fits += 1

    def _restore_cameras(self) -> None:
        assert self.server is not None
        clients = self.server.get_clients()
        for cid, (position, look_at) in self._saved_cameras.items():
            client = clients.get(cid)
            if client is not None:
                client.camera.position = position  # position first: viser moves look_at along with it
                client.camera.look_at = look_at
        self._saved_cameras = {}

    def _camera_moved(self) -> None:
        """(viser thread) A browser's camera moved: once it has rested LABEL_SETTLE_S, lay the labels out again for
        it (display only: no planner work)."""
        with self._lock:
            if self._relayout_timer is not None:
                self._relayout_timer.cancel()
            self._relayout_timer = threading.Timer(LABEL_SETTLE_S, self._relayout_labels)
            self._relayout_timer.daemon = True
            self._relayout_timer.start()

    def _relayout_labels(self) -> None:
        if self.server is None or self.overlays is None:
            return
        with self.server.atomic():
            self.overlays.relayout(self._label_camera())

    def _label_camera(self) -> CameraView | None:
        """The camera labels are laid out for: the first connected client's."""
        assert self.server is not None
        for client in self.server.get_clients().values():
            view = CameraView.of(client.camera)
            if view is not None:
                return view
        return None

    # -------------------------------------------------------------------------------------------- sink (planner thread)
    def scene_loaded(self, info: P.SceneInfo) -> None:
        assert self.server is not None and self.view is not None and self.panels is not None
        with self.server.atomic():
            if self.view.build_robot(geometries=info.geometries, key=info.geometry_key):
                W.wire_ghost_gizmos(self)
            self.view.build_obstacles(info.problem.world.obstacles, clouds=info.clouds)
            W.wire_obstacle_gizmos(self)
            self._cloud_panel(info)
            names = tuple(o.name for o in self.view.obstacles)
            self.panels.obstacle_gizmo.options = (NO_OBSTACLE,) + names
            self.panels.obstacle_gizmo.value = NO_OBSTACLE
            self.show_gizmos()
            robot = info.problem.world.robot
            build_joint_sliders(self.server, self.panels, joint_names=robot.joint_names, lower=robot.q_lower,
                                upper=robot.q_upper, q=dict(info.ghost_q))
            W.wire_joint_sliders(self, self.panels)
            assert self.overlays is not None
            self.overlays.clear()
            with self._lock:
                label = info.label
                if label not in self._scene_specs:
                    # A scene loaded by PROBLEM string (API) or from the dropdown: keep the label the user sees.
                    match = [k for k, v in self._scene_specs.items() if v == info.spec]
                    label = match[0] if match else label
                    self._scene_specs.setdefault(label, info.spec)
                    self.panels.scene.options = tuple(self._scene_specs)
                self._current_label = label
                self.panels.scene.value = label
            self.panels.problem.value = info.spec
            fragment = info.spec.partition("#")[2]
            family = info.spec.rpartition("/")[0]
            if fragment and family in self._mbm:
                self.panels.mbm_family.value = family
                self.panels.mbm_index.value = int(info.spec.rpartition("/")[2])
            desc = info.problem.scene.description.strip().replace("\n", " ")
            if len(desc) > 240:
                desc = desc[:240].rsplit(" ", 1)[0] + " ..."
            self.scene_description = f"Scene **{_md_escape(info.problem.scene.name)}**" + (
                f": {_md_escape(desc)}" if desc else "")
            self.panels.scene_status.content = self.scene_description
            lo, hi = (np.asarray(b, dtype=float) for b in info.bounds)
            centre, radius = 0.5 * (lo + hi), max(0.5 * float(np.linalg.norm(hi - lo)), 0.2)
            self.server.initial_camera.look_at = tuple(centre)
            self.server.initial_camera.position = tuple(
                centre + DEFAULT_VIEW_DIRECTION * fit_distance_m(radius, np.deg2rad(50.0)))
            self._fit_camera(centre, radius)
            self._render_runs(())

    def render(self, frame: P.Frame) -> None:
        assert self.server is not None and self.view is not None and self.overlays is not None
        p = self.panels
        assert p is not None
        with self.server.atomic():
            if frame.clear_plan:
                self.overlays.clear()
                self.view.set_subgoal_arms(())
                p.inspector.content = inspector_html(None)
            if frame.robot is not None and self.view.robot is not None:
                self.view.robot.set_placements(frame.robot)
            if frame.ghosts:
                for which, g in frame.ghosts.items():
                    ghost = self.view.ghosts.get(which)
                    if ghost is not None:
                        ghost.update(placements=g.placements, valid=g.valid, ee_wxyz=g.ee_wxyz,
                                     ee_position=g.ee_position, move_gizmo=g.move_gizmo)
                    for k, h in enumerate(p.joints.get(which, [])):
                        value = float(np.clip(round(float(g.q[k]), 4), h.min, h.max))
                        h.value = value
            if frame.subgoal_arms is not None:
                self.view.set_subgoal_arms(frame.subgoal_arms)
            if frame.obstacles:
                for i, position, wxyz in frame.obstacles:
                    if 0 <= i < len(self.view.obstacles):
                        self.view.obstacles[i].set_pose(position=position, wxyz=wxyz)
            if frame.runs is not None:
                self._render_runs(frame.runs)
            if frame.restore_camera:
                self._restore_cameras()
            if frame.camera is not None:
                self._fit_camera(frame.camera.look_at, frame.camera.radius_m, save=frame.camera.save)
            if frame.story is not None:
                self._render_story(frame.story)
            if frame.snapshot is not None:
                toggles = self._toggles()
                camera = self._label_camera()
                if frame.camera is not None and camera is not None:  # lay labels out for where it is going
                    camera = _fitted_view(camera, frame.camera.look_at, frame.camera.radius_m)
                self.overlays.render(snapshot=frame.snapshot, trace=frame.trace, graph=frame.graph,
                                     graph_iteration=frame.graph_iteration, selected_cell=frame.selected_cell,
                                     subgoal=frame.subgoal, toggles=toggles, escape_subgoals=frame.escape_subgoals,
                                     camera=camera, cell_labels=frame.cell_labels,
                                     shortcut_trace=frame.shortcut_trace)
                self.overlays.runs.set(self.runs, self._run_visibility(), toggles.runs)
            if frame.inspector is not None:
                p.inspector.content = inspector_html(frame.inspector)
            if frame.status is not None:
                p.mode.content = _status_markdown(frame.status, frame.snapshot)
                self._replay_slider(frame.status)
                running = bool(frame.status.running or frame.status.progress)
                if running != self._running:
                    self._running = running
                    self.show_gizmos()
            if frame.plot is not None:
                p.plot.data = frame.plot
            if frame.events is not None:
                p.events.content = _events_markdown(frame.events)
        self.render_count += 1

    def _render_story(self, story: P.StoryFrame) -> None:
        p = self.panels
        assert p is not None
        if story.narration:
            self.story_line = story.narration
            p.story_text.content = f"**{_md_escape(story.title.capitalize())}** — {_md_escape(story.narration)}"
            p.story_continue.disabled = not story.waiting
        else:
            self.story_line = ""
            p.story_text.content = STORY_IDLE if p.story_enabled.value else STORY_OFF
            p.story_continue.disabled = True

    def story_enabled(self, enabled: bool) -> None:
        assert self.panels is not None
        self.panels.story_enabled.value = bool(enabled)
        if not self.story_line:
            self.panels.story_text.content = STORY_IDLE if enabled else STORY_OFF

    def _toggles(self) -> OverlayToggles:
        p = self.panels
        assert p is not None
        return OverlayToggles(pairs=bool(p.show_pairs.value), vectors=bool(p.show_vectors.value),
                              graph=bool(p.show_graph.value), trace=bool(p.show_trace.value),
                              runs=bool(p.show_runs.value))

    def _replay_slider(self, status: P.Status) -> None:
        p = self.panels
        assert p is not None
        last = int(status.iteration)
        if last >= 1:
            if p.replay.max != last:
                p.replay.max = last
            value = last if status.replay_index is None else int(status.replay_index)
            if p.replay.value != value:
                p.replay.value = value
            p.replay.disabled = False
        else:
            p.replay.disabled = True
            p.replay.value = 0
            if p.replay.max != 1:
                p.replay.max = 1  # a new run starts from a fresh slider

    def _run_visibility(self) -> dict[int, bool]:
        assert self.panels is not None
        return {n: bool(b.value) for n, b in self.panels.run_boxes.items()}

    def _render_runs(self, runs: tuple[RunRecord, ...]) -> None:
        """The runs table, one checkbox per run (its trace in the 3D view), the traces."""
        assert self.server is not None and self.panels is not None and self.overlays is not None
        p = self.panels
        self.runs = tuple(runs)
        numbers = [r.number for r in runs]
        if numbers != list(p.run_boxes):
            old = self._run_visibility()
            if p.run_boxes_folder is not None:
                p.run_boxes_folder.remove()
                p.run_boxes_folder = None
            p.run_boxes = {}
            if runs:
                with p.runs_folder:
                    p.run_boxes_folder = self.server.gui.add_folder("Show runs")
                    with p.run_boxes_folder:
                        for r in runs:
                            p.run_boxes[r.number] = self.server.gui.add_checkbox(
                                f"{r.number} {r.method}", old.get(r.number, True),
                                hint=f"show the trace of run {r.number} ({r.method}, {r.mode})")
                W.wire_run_boxes(self, p.run_boxes)
        visible = self._run_visibility()
        p.runs_table.content = runs_html(self.runs, visible=visible)
        self.overlays.runs.set(self.runs, visible, bool(p.show_runs.value))

    def message(self, text: str, *, level: str = "info") -> None:
        assert self.panels is not None
        self.messages.append((level, text))
        del self.messages[:-50]
        prefix = "**Error:** " if level == "error" else ""
        self.panels.message.content = prefix + _md_escape(text)

    def clear_message(self) -> None:
        """A new plan, a reset, a new scene or a changed start/goal: earlier outcomes and errors no longer hold."""
        assert self.panels is not None
        self.panels.message.content = ""

    def params_changed(self, params: PlannerParams, *, refused: str | None = None) -> None:
        assert self.panels is not None
        set_param_sliders(self.panels, params)  # reverts a refused slider
        if refused:
            self.messages.append(("error", refused))
            self.panels.param_status.content = "**Refused:** " + _md_escape(refused)
        else:
            self.panels.param_status.content = "Next step uses " + _params_text(params)

    def params_applied(self, params: PlannerParams, *, posted_iteration: int, applied_iteration: int) -> None:
        assert self.panels is not None
        self.panels.param_status.content = (f"Applied by the planner at iteration {applied_iteration} "
                                            f"(changed at iteration {posted_iteration}): "
                                            + _params_text(params))

    def plan_state(self, *, can_export: bool, path_length: int) -> None:
        assert self.panels is not None
        self.panels.export.disabled = not can_export

    def download(self, client: Any, filename: str, content: bytes) -> None:
        self.downloads.append((filename, len(content)))
        client.send_file_download(filename, content, save_immediately=True)

    def scene_option_added(self, label: str, spec: str) -> None:
        assert self.panels is not None
        with self._lock:
            self._scene_specs[label] = spec
            self.panels.scene.options = tuple(self._scene_specs)
            self.panels.scene.value = label
        self._rescan_mbm()

    def scene_selected(self, spec: str) -> None:
        assert self.panels is not None
        with self._lock:
            labels = [k for k, v in self._scene_specs.items() if v == spec]
            if labels:
                self.panels.scene.value = labels[0]
        self.panels.problem.value = spec

    def ghost_status(self, text: str) -> None:
        assert self.panels is not None
        self.panels.scene_status.content = (self.scene_description + "  \n" if self.scene_description else "") + text


def _fitted_view(view: CameraView, look_at, radius_m: float) -> CameraView:
    """``view`` as ``fit_camera`` is about to move it (same direction, new look-at and distance)."""
    R = view.rotation()
    forward = R[:, 2]  # OpenCV: +z looks forward
    position = np.asarray(look_at, dtype=float) - forward * fit_distance_m(radius_m, view.fov_rad)
    return CameraView(position, view.wxyz, view.fov_rad, view.width_px, view.height_px)


@contextlib.contextmanager
def _quiet(enabled: bool):
    if not enabled:
        yield
        return
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _md_escape(text: str) -> str:
    for ch in ("\\", "*", "_", "`", "#", "[", "]", "<", ">"):
        text = text.replace(ch, "\\" + ch)
    return text


def _params_text(p: PlannerParams) -> str:
    return (f"xi {p.xi_m:g} m/it, d\\_i {p.d_i_m:g} m, d\\_s {p.d_s_m:g} m, zeta {p.zeta:g}, step {p.step_rad:g} rad, "
            f"cell {p.graph_cell_m:g} m")


def _status_markdown(status: P.Status, snapshot: Snapshot | None) -> str:
    state = "running" if status.running else ("done" if status.mode in ("reached", "failed") else "paused")
    if status.mode == "idle":
        state = "idle"
    mode = status.inspected_mode if status.replay_index is not None and status.inspected_mode else status.mode
    lines = [f"**Mode:** {mode}", f"**Iteration:** {status.iteration} ({status.method}, {state})"]
    if status.replay_index is not None:
        lines.append(f"**Inspecting:** iteration {status.replay_index} of {status.iteration} (the run is "
                     f"{status.mode}; Plan resumes it)")
    if snapshot is not None and snapshot.n_active and np.isfinite(snapshot.min_distance_m):
        lines.append(f"**Active pairs:** {snapshot.n_active}, closest {snapshot.min_distance_m * 1000:.1f} mm")
    if status.progress:
        lines.append(f"**Fast-forward:** {_md_escape(status.progress)}")
    if status.paused_by:
        lines.append(f"**Auto-pause:** {_md_escape(status.paused_by)}")
    if status.comparing:
        lines.append(f"**{_md_escape(status.comparing)}**")
    if status.reason:
        lines.append(f"**Reason:** {_md_escape(status.reason)}")
    if status.params is not None:
        lines.append(f"**In use:** {_params_text(status.params)}")
    return "  \n".join(lines)


def _events_markdown(events: tuple) -> str:
    if not events:
        return "*no events*"
    return "\n".join(f"- `{e.iteration}` **{e.kind}** {_md_escape(e.message)}" for e in events)


__all__ = ["Workbench", "default_scene", "scene_files"]
