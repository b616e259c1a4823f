"""The control panel: typed handles of every GUI element. Callbacks are wired in ``_app`` and only post commands."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import viser

from workbench.planner.params import METHODS, PlannerParams


@dataclass(frozen=True)
class ParamSpec:
    field: str  # PlannerParams field
    label: str  # slider label (what the page shows)
    lo: float
    hi: float
    step: float
    hint: str


PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("xi_m", "xi", 0.001, 0.10, 0.001, "xi: velocity-damper convergence, m per iteration (eq. 4-5)"),
    ParamSpec("d_i_m", "d_i", 0.02, 0.40, 0.005, "d_i: influence distance, m (a pair closer than this is constrained)"),
    ParamSpec("d_s_m", "d_s", 0.0, 0.10, 0.001, "d_s: security distance, m (must stay below d_i)"),
    ParamSpec("zeta", "zeta", 0.1, 10.0, 0.1, "zeta: graph cost g = exp(-zeta / k) (eq. 10)"),
    ParamSpec("step_rad", "step", 0.005, 0.20, 0.005, "largest joint displacement per iteration, rad"),
    ParamSpec("graph_cell_m", "cell", 0.01, 0.20, 0.005, "spacing of the 3x3x3 local graph, m"),
)
SPEED_DEFAULT = 40.0
SPEED_MAX = 500.0


@dataclass
class Panels:
    scene: viser.GuiDropdownHandle[str]
    upload: viser.GuiUploadButtonHandle
    save_scene: viser.GuiButtonHandle
    scene_status: viser.GuiMarkdownHandle
    plan: viser.GuiButtonHandle
    pause: viser.GuiButtonHandle
    step: viser.GuiButtonHandle
    reset: viser.GuiButtonHandle
    speed: viser.GuiSliderHandle[float]
    method: viser.GuiDropdownHandle[str]
    params: dict[str, viser.GuiSliderHandle[float]]
    param_status: viser.GuiMarkdownHandle
    mode: viser.GuiMarkdownHandle
    message: viser.GuiMarkdownHandle
    plot: viser.GuiUplotHandle
    events: viser.GuiMarkdownHandle
    replay: viser.GuiSliderHandle[int]
    export: viser.GuiButtonHandle
    show_pairs: viser.GuiCheckboxHandle
    show_vectors: viser.GuiCheckboxHandle
    show_graph: viser.GuiCheckboxHandle
    show_trace: viser.GuiCheckboxHandle
    show_gizmos: viser.GuiCheckboxHandle
    joint_folders: dict[str, viser.GuiFolderHandle] = field(default_factory=dict)
    joints: dict[str, list[viser.GuiSliderHandle[float]]] = field(default_factory=dict)
    joints_container: viser.GuiFolderHandle | None = None


def empty_plot_data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.zeros(1), np.full(1, np.nan), np.zeros(1)


def build_panels(server: viser.ViserServer, *, scene_options: Sequence[str], scene_value: str,
                 params: PlannerParams) -> Panels:
    gui = server.gui
    with gui.add_folder("Scene"):
        scene = gui.add_dropdown("scene", tuple(scene_options), initial_value=scene_value,
                                 hint="Every scene in scenes/ plus the --scene problem")
        upload = gui.add_upload_button("Upload scene (.toml)", icon=viser.Icon.UPLOAD, mime_type=".toml",
                                       hint="Load a scene TOML; it is saved under the export directory")
        save_scene = gui.add_button("Save scene", icon=viser.Icon.DEVICE_FLOPPY,
                                    hint="Write the edited scene (obstacle poses, start and goal) as TOML")
        scene_status = gui.add_markdown("")
    with gui.add_folder("Planner"):
        plan = gui.add_button("Plan", icon=viser.Icon.PLAYER_PLAY, color="green")
        pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
        step = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT)
        reset = gui.add_button("Reset", icon=viser.Icon.REFRESH)
        speed = gui.add_slider("speed", min=1.0, max=SPEED_MAX, step=1.0, initial_value=SPEED_DEFAULT,
                               hint="planner steps per second")
        method = gui.add_dropdown("method", METHODS, initial_value="full")
        mode = gui.add_markdown("**Mode:** idle")
        message = gui.add_markdown("")
    with gui.add_folder("Parameters"):
        sliders: dict[str, viser.GuiSliderHandle[float]] = {}
        for spec in PARAM_SPECS:
            value = float(getattr(params, spec.field))
            sliders[spec.field] = gui.add_slider(spec.label, min=min(spec.lo, value), max=max(spec.hi, value),
                                                 step=spec.step, initial_value=value, hint=spec.hint)
        param_status = gui.add_markdown("")
    with gui.add_folder("Plots and events"):
        plot = gui.add_uplot(
            empty_plot_data(),
            ({"label": "iteration"},
             {"label": "min distance [mm]", "stroke": "#d62728", "scale": "mm", "width": 1.5},
             {"label": "active constraints", "stroke": "#1f77b4", "scale": "n", "width": 1.5}),
            scales={"x": {"time": False}, "mm": {"auto": True}, "n": {"auto": True}},
            axes=({}, {"scale": "mm", "label": "mm"}, {"scale": "n", "side": 1, "label": "pairs", "grid": {"show": False}}),
            aspect=1.6)
        events = gui.add_markdown("*no events*")
    with gui.add_folder("Result"):
        replay = gui.add_slider("replay", min=0, max=1, step=1, initial_value=0, disabled=True,
                                hint="waypoint of the found path")
        export = gui.add_button("Export", icon=viser.Icon.DOWNLOAD, disabled=True,
                                hint="Trajectory JSON (time-parameterised and verified); available once reached")
    with gui.add_folder("Display", expand_by_default=False):
        show_pairs = gui.add_checkbox("active pairs", True)
        show_vectors = gui.add_checkbox("V_i vectors", True)
        show_graph = gui.add_checkbox("local graph", True)
        show_trace = gui.add_checkbox("end-effector trace", True)
        show_gizmos = gui.add_checkbox("obstacle gizmos", True)
    return Panels(scene=scene, upload=upload, save_scene=save_scene, scene_status=scene_status, plan=plan,
                  pause=pause, step=step, reset=reset, speed=speed, method=method, params=sliders,
                  param_status=param_status, mode=mode, message=message, plot=plot, events=events, replay=replay,
                  export=export, show_pairs=show_pairs, show_vectors=show_vectors, show_graph=show_graph,
                  show_trace=show_trace, show_gizmos=show_gizmos)


def build_joint_sliders(server: viser.ViserServer, panels: Panels, *, joint_names: Sequence[str],
                        lower: np.ndarray, upper: np.ndarray, q: dict[str, np.ndarray]) -> None:
    """(Re)create one folder of joint sliders per ghost (the robot may change with the scene)."""
    for folder in panels.joint_folders.values():
        folder.remove()
    panels.joint_folders = {}
    panels.joints = {}
    gui = server.gui
    for which in ("start", "goal"):
        folder = gui.add_folder(f"{which.capitalize()} joints", expand_by_default=False)
        with folder:
            handles = []
            for k, name in enumerate(joint_names):
                lo, hi = float(lower[k]), float(upper[k])
                value = float(np.clip(q[which][k], lo, hi))
                handles.append(gui.add_slider(f"{which} {name}", min=round(lo, 4), max=round(hi, 4), step=0.001,
                                              initial_value=round(value, 4)))
        panels.joint_folders[which] = folder
        panels.joints[which] = handles


def set_param_sliders(panels: Panels, params: PlannerParams) -> None:
    for spec in PARAM_SPECS:
        h = panels.params[spec.field]
        value = float(getattr(params, spec.field))
        if value < h.min:
            h.min = value
        if value > h.max:
            h.max = value
        h.value = value
