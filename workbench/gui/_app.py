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
from workbench.gui import _planner_thread as P
from workbench.gui._overlays import OverlayToggles, Overlays
from workbench.gui._panels import (PARAM_SPECS, SPEED_DEFAULT, Panels, build_joint_sliders, build_panels,
                                   set_param_sliders)
from workbench.gui._scene_view import SceneView
from workbench.planner.params import PlannerParams
from workbench.planner.snapshot import Snapshot
from workbench.planner.stepper import Stepper
from workbench.problem import SCENES_DIR

DEFAULT_SCENES = ("paper_insertion.toml", "u_trap.toml")


def scene_files(scenes_dir: Path = SCENES_DIR) -> list[str]:
    """Scene file names in ``scenes/`` (TOML and MoveIt YAML), sorted."""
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
                 export_dir: str | Path = "exports", max_render_hz: float = 30.0, speed: float = SPEED_DEFAULT,
                 verbose: bool = False):
        self.requested_scene = scene
        self.host = host
        self.requested_port = port
        self.export_dir = Path(export_dir)
        self.max_render_hz = max_render_hz
        self.initial_speed = speed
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

    # -------------------------------------------------------------------------------------------- lifecycle
    def start(self, *, timeout: float = 120.0) -> "Workbench":
        spec = self.requested_scene or default_scene()
        options = scene_files()
        self._scene_specs = {name: name for name in options}
        label = spec
        if spec not in self._scene_specs:
            self._scene_specs[spec] = spec
        self._current_label = label

        with _quiet(not self.verbose):  # viser prints a banner before the page is usable; serve prints the URL
            server = viser.ViserServer(host=self.host, port=self.requested_port, label="Planning workbench",
                                       verbose=self.verbose)
        self.server = server
        server.scene.set_up_direction("+z")
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        server.initial_camera.position = (1.2, -1.05, 0.85)
        server.initial_camera.look_at = (0.55, 0.05, 0.3)
        server.gui.configure_theme(control_width="large", show_share_button=False)
        self.view = SceneView(server)
        self.overlays = Overlays(server)
        self.panels = build_panels(server, scene_options=list(self._scene_specs), scene_value=label,
                                   params=PlannerParams())
        self.panels.speed.value = float(self.initial_speed)
        self._wire(self.panels)
        self.planner = P.PlannerThread(sink=self, spec=spec, export_dir=self.export_dir, label=label,
                                       max_render_hz=self.max_render_hz, speed=float(self.initial_speed))

        @server.on_client_connect
        def _(client: viser.ClientHandle) -> None:
            self._rescan_scenes()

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
    def stepper(self) -> Stepper | None:
        return self.planner.stepper if self.planner is not None else None

    @property
    def iteration(self) -> int:
        return self.planner.iteration if self.planner is not None else 0

    # -------------------------------------------------------------------------------------------- callbacks
    def _wire(self, p: Panels) -> None:
        def user(fn: Callable[[Any], None]) -> Callable[[Any], None]:
            """Only react to changes made in a browser (a server-side ``.value =`` also fires callbacks)."""
            def cb(event: Any) -> None:
                if event.client is not None:
                    fn(event)
            return cb

        p.plan.on_click(lambda e: self.post(P.Plan()))
        p.pause.on_click(lambda e: self.post(P.Pause()))
        p.step.on_click(lambda e: self.post(P.Step()))
        p.reset.on_click(lambda e: self.post(P.Reset()))
        p.export.on_click(lambda e: self.post(P.Export(client=e.client)))
        p.save_scene.on_click(lambda e: self.post(P.SaveScene()))
        p.speed.on_update(user(lambda e: self.post(P.SetSpeed(steps_per_s=float(p.speed.value)))))
        p.method.on_update(user(lambda e: self.post(P.SetMethod(method=str(p.method.value)))))
        p.replay.on_update(user(lambda e: self.post(P.Replay(index=int(p.replay.value)))))

        def on_scene(e: Any) -> None:
            label = str(p.scene.value)
            spec = self._scene_specs.get(label, label)
            self.post(P.LoadScene(spec=spec))

        p.scene.on_update(user(on_scene))

        def on_upload(e: Any) -> None:
            f = p.upload.value
            self.post(P.Upload(name=str(f.name), content=bytes(f.content)))

        p.upload.on_upload(on_upload)

        for spec in PARAM_SPECS:
            handle = p.params[spec.field]

            def on_param(e: Any, field: str = spec.field, h: viser.GuiSliderHandle[float] = handle) -> None:
                self.post(P.SetParams(changes={field: float(h.value)}, posted_iteration=self.iteration))

            handle.on_update(user(on_param))

        for box in (p.show_pairs, p.show_vectors, p.show_graph, p.show_trace):
            box.on_update(lambda e: self.post(P.Refresh()))

        def on_gizmos(e: Any) -> None:
            assert self.view is not None
            for o in self.view.obstacles:
                o.set_gizmo_visible(bool(p.show_gizmos.value))

        p.show_gizmos.on_update(on_gizmos)

    def _wire_joint_sliders(self) -> None:
        assert self.panels is not None
        for which, handles in self.panels.joints.items():
            for k, h in enumerate(handles):
                def cb(e: Any, which: str = which, k: int = k, h: viser.GuiSliderHandle[float] = h) -> None:
                    if e.client is not None:
                        self.post(P.SetGhostJoint(which=which, index=k, value=float(h.value)))
                h.on_update(cb)

    def _wire_ghost_gizmos(self) -> None:
        assert self.view is not None
        for which, ghost in self.view.ghosts.items():
            def on_ghost(e: Any, which: str = which, g: viser.TransformControlsHandle = ghost.gizmo) -> None:
                if e.client is None:
                    return
                self.post(P.SetGhostPose(which=which, position=tuple(float(v) for v in g.position),
                                         wxyz=tuple(float(v) for v in g.wxyz)))
            ghost.gizmo.on_update(on_ghost)

    def _wire_obstacle_gizmos(self) -> None:
        assert self.view is not None
        for i, obstacle in enumerate(self.view.obstacles):
            def on_obstacle(e: Any, i: int = i, g: viser.TransformControlsHandle = obstacle.gizmo) -> None:
                if e.client is None:
                    return
                self.post(P.SetObstaclePose(index=i, position=tuple(float(v) for v in g.position),
                                            wxyz=tuple(float(v) for v in g.wxyz)))
            obstacle.gizmo.on_update(on_obstacle)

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

    # -------------------------------------------------------------------------------------------- sink (planner thread)
    def scene_loaded(self, info: P.SceneInfo) -> None:
        assert self.server is not None and self.view is not None and self.panels is not None
        with self.server.atomic():
            if self.view.build_robot(geometries=info.geometries, key=info.geometry_key):
                self._wire_ghost_gizmos()
            self.view.build_obstacles(info.problem.world.obstacles)
            for o in self.view.obstacles:
                o.set_gizmo_visible(bool(self.panels.show_gizmos.value))
            self._wire_obstacle_gizmos()
            robot = info.problem.world.robot
            build_joint_sliders(self.server, self.panels, joint_names=robot.joint_names, lower=robot.q_lower,
                                upper=robot.q_upper, q=dict(info.ghost_q))
            self._wire_joint_sliders()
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
            desc = info.problem.scene.description.strip().replace("\n", " ")
            if len(desc) > 240:
                desc = desc[:240].rsplit(" ", 1)[0] + " ..."
            self.panels.message.content = f"Scene **{info.problem.scene.name}**" + (f": {desc}" if desc else "")

    def render(self, frame: P.Frame) -> None:
        assert self.server is not None and self.view is not None and self.overlays is not None
        p = self.panels
        assert p is not None
        with self.server.atomic():
            if frame.clear_plan:
                self.overlays.clear()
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
            if frame.snapshot is not None:
                toggles = OverlayToggles(pairs=bool(p.show_pairs.value), vectors=bool(p.show_vectors.value),
                                         graph=bool(p.show_graph.value), trace=bool(p.show_trace.value))
                self.overlays.render(snapshot=frame.snapshot, trace=frame.trace, graph=frame.graph,
                                     subgoal=frame.subgoal, toggles=toggles)
            if frame.status is not None:
                p.mode.content = _status_markdown(frame.status, frame.snapshot)
            if frame.plot is not None:
                p.plot.data = frame.plot
            if frame.events is not None:
                p.events.content = _events_markdown(frame.events)
        self.render_count += 1

    def message(self, text: str, *, level: str = "info") -> None:
        assert self.panels is not None
        self.messages.append((level, text))
        del self.messages[:-50]
        prefix = "**Error:** " if level == "error" else ""
        self.panels.message.content = prefix + _md_escape(text)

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
        p = self.panels
        p.export.disabled = not can_export
        if path_length >= 2:
            p.replay.max = path_length - 1
            p.replay.value = path_length - 1
            p.replay.disabled = False
        else:
            p.replay.disabled = True
            p.replay.value = 0

    def download(self, client: Any, filename: str, content: bytes) -> None:
        self.downloads.append((filename, len(content)))
        client.send_file_download(filename, content, save_immediately=True)

    def scene_option_added(self, label: str, spec: str) -> None:
        assert self.panels is not None
        with self._lock:
            self._scene_specs[label] = spec
            self.panels.scene.options = tuple(self._scene_specs)
            self.panels.scene.value = label

    def scene_selected(self, spec: str) -> None:
        assert self.panels is not None
        with self._lock:
            labels = [k for k, v in self._scene_specs.items() if v == spec]
            if labels:
                self.panels.scene.value = labels[0]

    def ghost_status(self, text: str) -> None:
        assert self.panels is not None
        self.panels.scene_status.content = text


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
    lines = [f"**Mode:** {status.mode}", f"**Iteration:** {status.iteration} ({status.method}, {state})"]
    if snapshot is not None and snapshot.n_active:
        lines.append(f"**Active pairs:** {snapshot.n_active}, closest {snapshot.min_distance_m * 1000:.1f} mm")
    if status.reason:
        lines.append(f"**Reason:** {_md_escape(status.reason)}")
    if status.params is not None:
        lines.append(f"**In use:** {_params_text(status.params)}")
    if status.replay_index is not None:
        lines.append(f"**Replay:** waypoint {status.replay_index} / {max(status.path_length - 1, 0)}")
    return "  \n".join(lines)


def _events_markdown(events: tuple) -> str:
    if not events:
        return "*no events*"
    return "\n".join(f"- `{e.iteration}` **{e.kind}** {_md_escape(e.message)}" for e in events)


__all__ = ["Workbench", "default_scene", "scene_files"]
