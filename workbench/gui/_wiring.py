"""Page callbacks. Each one runs on a viser thread and only posts a command to the planner thread, or changes what
is displayed (a gizmo shown, a text field filled); none plans or touches pinocchio."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Protocol

import viser

from workbench.gui import _commands as C
from workbench.gui._panels import NO_OBSTACLE, PARAM_SPECS, Panels

if TYPE_CHECKING:
    from workbench.gui._scene_view import ObstacleView, SceneView


class Workbench(Protocol):
    """What the callbacks use of the app (``_app.Workbench``): posting a command and display-only changes."""

    view: "SceneView | None"

    @property
    def iteration(self) -> int: ...

    def post(self, cmd: C.Command) -> None: ...

    def scene_spec(self, label: str) -> str: ...

    def show_gizmos(self) -> None: ...

    def show_cloud_layers(self) -> None: ...


def user(fn: Callable[[Any], None]) -> Callable[[Any], None]:
    """Only react to changes made in a browser (a server-side ``.value =`` also fires callbacks)."""
    def cb(event: Any) -> None:
        if event.client is not None:
            fn(event)
    return cb


def wire_panels(wb: "Workbench", p: Panels) -> None:
    def post(cmd: C.Command) -> None:  # looked up at call time (a test may wrap Workbench.post)
        wb.post(cmd)
    p.plan.on_click(lambda e: post(C.Plan()))
    p.next_event.on_click(lambda e: post(C.NextEvent()))
    p.finish.on_click(lambda e: post(C.Finish()))
    p.story_continue.on_click(lambda e: post(C.Continue()))
    p.story_enabled.on_update(user(lambda e: post(C.SetStory(enabled=bool(p.story_enabled.value)))))
    p.reload_scene.on_click(lambda e: post(C.ReloadScene()))
    p.pause.on_click(lambda e: post(C.Pause()))
    p.step.on_click(lambda e: post(C.Step()))
    p.reset.on_click(lambda e: post(C.Reset()))
    p.export.on_click(lambda e: post(C.Export(client=e.client)))
    p.save_scene.on_click(lambda e: post(C.SaveScene(client=e.client)))
    p.compare.on_click(lambda e: post(C.CompareMethods()))
    p.clear_runs.on_click(lambda e: post(C.ClearRuns()))
    p.speed.on_update(user(lambda e: post(C.SetSpeed(steps_per_s=float(p.speed.value)))))
    p.method.on_update(user(lambda e: post(C.SetMethod(method=str(p.method.value)))))
    p.replay.on_update(user(lambda e: post(C.Replay(index=int(p.replay.value)))))
    p.look_at.on_click(lambda e: post(C.LookAt(target=str(p.look_at.value))))
    for kind, box in p.auto_pause.items():
        box.on_update(lambda e, kind=kind, box=box: post(C.SetAutoPause(kind=kind, enabled=bool(box.value))))

    def on_scene(e: Any) -> None:
        label = str(p.scene.value)
        post(C.LoadScene(spec=wb.scene_spec(label)))

    p.scene.on_update(user(on_scene))
    p.open_problem.on_click(lambda e: post(C.LoadScene(spec=str(p.problem.value).strip())))

    def mbm_spec() -> str:
        return f"{p.mbm_family.value}/{int(p.mbm_index.value)}"

    def on_mbm_pick(e: Any) -> None:  # display only: the text field shows what "Open MBM problem" opens
        p.problem.value = mbm_spec()

    p.mbm_family.on_update(user(on_mbm_pick))
    p.mbm_index.on_update(user(on_mbm_pick))
    p.open_mbm.on_click(lambda e: post(C.LoadScene(spec=mbm_spec())))

    def on_upload(e: Any) -> None:
        f = p.upload.value
        post(C.Upload(name=str(f.name), content=bytes(f.content)))

    p.upload.on_upload(on_upload)

    p.preset.on_update(user(lambda e: post(C.SetParams(changes={"preset": str(p.preset.value)},
                                                        posted_iteration=wb.iteration))))

    for spec in PARAM_SPECS:
        handle = p.params[spec.field]

        def on_param(e: Any, field: str = spec.field, h: viser.GuiSliderHandle[float] = handle) -> None:
            post(C.SetParams(changes={field: float(h.value)}, posted_iteration=wb.iteration))

        handle.on_update(user(on_param))

    for box in (p.show_pairs, p.show_vectors, p.show_graph, p.show_trace, p.show_runs):
        box.on_update(lambda e: post(C.Refresh()))

    p.show_ghost_gizmos.on_update(lambda e: wb.show_gizmos())
    p.obstacle_gizmo.on_update(lambda e: wb.show_gizmos())
    p.show_cloud_points.on_update(lambda e: wb.show_cloud_layers())
    p.show_cloud_voxels.on_update(lambda e: wb.show_cloud_layers())


def wire_run_boxes(wb: "Workbench", boxes: dict[int, viser.GuiCheckboxHandle]) -> None:
    for box in boxes.values():
        box.on_update(lambda e: wb.post(C.Refresh()))


def wire_joint_sliders(wb: "Workbench", p: Panels) -> None:
    for which, handles in p.joints.items():
        for k, h in enumerate(handles):
            def cb(e: Any, which: str = which, k: int = k, h: viser.GuiSliderHandle[float] = h) -> None:
                if e.client is not None:
                    wb.post(C.SetGhostJoint(which=which, index=k, value=float(h.value)))
            h.on_update(cb)


def wire_ghost_gizmos(wb: "Workbench") -> None:
    assert wb.view is not None
    for which, ghost in wb.view.ghosts.items():
        def on_ghost(e: Any, which: str = which, g: viser.TransformControlsHandle = ghost.gizmo) -> None:
            if e.client is None:
                return
            wb.post(C.SetGhostPose(which=which, position=tuple(float(v) for v in g.position),
                                   wxyz=tuple(float(v) for v in g.wxyz)))
        ghost.gizmo.on_update(on_ghost)


def wire_obstacle_gizmos(wb: "Workbench") -> None:
    assert wb.view is not None
    for i, obstacle in enumerate(wb.view.obstacles):
        def on_obstacle(e: Any, i: int = i, o: "ObstacleView" = obstacle) -> None:
            if e.client is None:
                return
            position, wxyz = o.pose_from_gizmo(position=o.gizmo.position, wxyz=o.gizmo.wxyz)
            wb.post(C.SetObstaclePose(index=i, position=position, wxyz=wxyz))  # type: ignore[arg-type]
        obstacle.gizmo.on_update(on_obstacle)


def obstacle_choice(p: Panels) -> str:
    return str(p.obstacle_gizmo.value) if p.obstacle_gizmo.value else NO_OBSTACLE
