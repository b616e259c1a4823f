"""The control panel: typed handles of every GUI element. Callbacks are wired in ``_app`` and only post commands
(or change what is displayed)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import viser

from workbench.gui._cloud_display import MAX_DISPLAY_POINTS
from workbench.planner.params import METHODS, PRESETS, PlannerParams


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
SPEED_DEFAULT = 8.0  # steps per second: u_trap's ~70 iterations take ~9 s, slow enough to follow by eye
SPEED_MAX = 500.0
LOOK_AT = ("graph", "closest pair", "scene")
AUTO_PAUSE_LABELS = {"deadlock": "pause on dead-lock", "graph": "pause on graph search",
                     "subgoal_reached": "pause on sub-goal reached"}
NO_OBSTACLE = "none"


STORY_IDLE = ("**Story mode** pauses the run at each moment of the paper's method: the first dead-lock, the "
              "local graph, each sub-goal reached and the goal, and says what happened. Press **Plan**.")
STORY_OFF = "*Story mode is off: the run goes on without pausing.*"


@dataclass
class Panels:
    story_text: viser.GuiMarkdownHandle
    story_continue: viser.GuiButtonHandle
    story_enabled: viser.GuiCheckboxHandle
    scene: viser.GuiDropdownHandle[str]
    reload_scene: viser.GuiButtonHandle
    problem: viser.GuiTextHandle
    open_problem: viser.GuiButtonHandle
    mbm_family: viser.GuiDropdownHandle[str]
    mbm_index: viser.GuiNumberHandle[int]
    open_mbm: viser.GuiButtonHandle
    upload: viser.GuiUploadButtonHandle
    save_scene: viser.GuiButtonHandle
    scene_status: viser.GuiMarkdownHandle
    plan: viser.GuiButtonHandle
    next_event: viser.GuiButtonHandle
    finish: viser.GuiButtonHandle
    pause: viser.GuiButtonHandle
    step: viser.GuiButtonHandle
    reset: viser.GuiButtonHandle
    speed: viser.GuiSliderHandle[float]
    method: viser.GuiDropdownHandle[str]
    auto_pause: dict[str, viser.GuiCheckboxHandle]
    mode: viser.GuiMarkdownHandle
    message: viser.GuiMarkdownHandle
    params: dict[str, viser.GuiSliderHandle[float]]
    preset: viser.GuiDropdownHandle[str]
    param_status: viser.GuiMarkdownHandle
    replay: viser.GuiSliderHandle[int]
    inspector: viser.GuiHtmlHandle
    plot: viser.GuiUplotHandle
    events: viser.GuiMarkdownHandle
    runs_table: viser.GuiHtmlHandle
    compare: viser.GuiButtonHandle
    clear_runs: viser.GuiButtonHandle
    runs_folder: viser.GuiFolderHandle
    export: viser.GuiButtonHandle
    look_at: viser.GuiButtonGroupHandle
    show_pairs: viser.GuiCheckboxHandle
    show_vectors: viser.GuiCheckboxHandle
    show_graph: viser.GuiCheckboxHandle
    show_trace: viser.GuiCheckboxHandle
    show_runs: viser.GuiCheckboxHandle
    show_ghost_gizmos: viser.GuiCheckboxHandle
    obstacle_gizmo: viser.GuiDropdownHandle[str]
    show_cloud_points: viser.GuiCheckboxHandle
    show_cloud_voxels: viser.GuiCheckboxHandle
    cloud_status: viser.GuiMarkdownHandle
    legend: viser.GuiHtmlHandle
    run_boxes: dict[int, viser.GuiCheckboxHandle] = field(default_factory=dict)
    run_boxes_folder: viser.GuiFolderHandle | None = None
    joint_folders: dict[str, viser.GuiFolderHandle] = field(default_factory=dict)
    joints: dict[str, list[viser.GuiSliderHandle[float]]] = field(default_factory=dict)
    joints_container: viser.GuiFolderHandle | None = None


PLOT_SERIES = ({"label": "iteration"},
               {"label": "min distance [mm] (d_i when none within d_i)", "stroke": "#c81e1e", "scale": "mm",
                "width": 2},
               {"label": "active pairs", "stroke": "#1f5fa8", "scale": "n", "width": 1.5},
               {"label": "inspected iteration", "stroke": "#111111", "scale": "c", "width": 2,
                "points": {"show": False}})


def empty_plot_data() -> tuple[np.ndarray, ...]:
    return np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)


def build_panels(server: viser.ViserServer, *, scene_options: Sequence[str], scene_value: str,
                 params: PlannerParams, mbm_families: Sequence[str], legend_html: str) -> Panels:
    gui = server.gui
    with gui.add_folder("Story"):
        story_text = gui.add_markdown(STORY_IDLE)
        story_continue = gui.add_button("Continue", icon=viser.Icon.PLAYER_PLAY, color="green", disabled=True,
                                        hint="Go on from this moment (the camera goes back)")
        story_enabled = gui.add_checkbox("story mode", True, hint="Pause at each moment of the paper's method "
                                                                  "(on by default for the shipped scenes)")
    with gui.add_folder("Scene"):
        scene = gui.add_dropdown("scene", tuple(scene_options), initial_value=scene_value,
                                 hint="Scenes in scenes/, the shared MoveIt problems and every problem opened")
        reload_scene = gui.add_button("Reload scene", icon=viser.Icon.REFRESH,
                                      hint="Load this scene again from its file: start, goal, obstacle and "
                                           "parameter edits are dropped")
        problem = gui.add_text("problem", initial_value=scene_value,
                               hint="PATH, PATH#FAMILY/INDEX (MotionBenchMaker .json) or a MoveIt scene .yaml")
        open_problem = gui.add_button("Open problem", icon=viser.Icon.FOLDER_OPEN)
        families = tuple(mbm_families) or ("(none)",)
        mbm_family = gui.add_dropdown("MBM family", families, initial_value=families[0],
                                      hint="MotionBenchMaker files in tests/data/mbm and uploaded ones")
        mbm_index = gui.add_number("MBM index", initial_value=1, min=0, max=100_000, step=1)
        open_mbm = gui.add_button("Open MBM problem", icon=viser.Icon.FOLDER_OPEN)
        upload = gui.add_upload_button("Upload problem", icon=viser.Icon.UPLOAD, mime_type=".toml,.yaml,.yml,.json",
                                       hint="A scene TOML, a MoveIt scene/request YAML (upload both) or a "
                                            "MotionBenchMaker JSON; stored under the export directory")
        save_scene = gui.add_button("Save scene", icon=viser.Icon.DEVICE_FLOPPY,
                                    hint="Write the edited scene (obstacle poses, start and goal) as TOML under the "
                                         "export directory and download it")
        scene_status = gui.add_markdown("")
    with gui.add_folder("Planner"):
        plan = gui.add_button("Plan", icon=viser.Icon.PLAYER_PLAY, color="green")
        next_event = gui.add_button("Next event", icon=viser.Icon.PLAYER_SKIP_FORWARD,
                                    hint="Run at full speed to the next dead-lock, graph, sub-goal reached or end")
        finish = gui.add_button("Finish", icon=viser.Icon.PLAYER_TRACK_NEXT_FILLED,
                                hint="Run at full speed to the end (every iteration stays inspectable)")
        pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
        step = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT,
                              hint="One iteration: the next snapshot when inspecting an earlier one, else one step")
        reset = gui.add_button("Reset", icon=viser.Icon.REFRESH)
        speed = gui.add_slider("speed", min=1.0, max=SPEED_MAX, step=1.0, initial_value=SPEED_DEFAULT,
                               hint="planner steps per second")
        method = gui.add_dropdown("method", METHODS, initial_value="full")
        auto_pause = {kind: gui.add_checkbox(label, False) for kind, label in AUTO_PAUSE_LABELS.items()}
        mode = gui.add_markdown("**Mode:** idle")
        message = gui.add_markdown("")
    with gui.add_folder("Inspector"):
        look_at = gui.add_button_group("look at", LOOK_AT, hint="Frame the local graph, the closest pair or "
                                                                "the whole scene")
        replay = gui.add_slider("iteration", min=0, max=1, step=1, initial_value=0, disabled=True,
                                hint="inspect any iteration of the run: robot, pairs, V_i, graph and tables")
        inspector = gui.add_html("")
    with gui.add_folder("Plots and events"):
        plot = gui.add_uplot(
            empty_plot_data(), PLOT_SERIES,
            scales={"x": {"time": False}, "mm": {"auto": True}, "n": {"auto": True},
                    "c": {"auto": False, "range": [0.0, 1.0]}},
            axes=({}, {"scale": "mm", "label": "mm"},
                  {"scale": "n", "side": 1, "label": "pairs", "grid": {"show": False}}),
            aspect=1.6)
        events = gui.add_markdown("*no events*")
    with gui.add_folder("Runs") as runs_folder:
        compare = gui.add_button("Compare methods", icon=viser.Icon.CHART_BAR,
                                 hint="Run every method on the current start, goal and parameters")
        clear_runs = gui.add_button("Clear runs", icon=viser.Icon.TRASH)
        runs_table = gui.add_html("")
    with gui.add_folder("Parameters"):
        preset = gui.add_dropdown("preset", tuple(PRESETS), initial_value="default",
                                  hint="paper: the paper's literal reading of everything, none of our additions "
                                       "(docs/planner.md); default: our readings and additions")
        sliders: dict[str, viser.GuiSliderHandle[float]] = {}
        for spec in PARAM_SPECS:
            value = float(getattr(params, spec.field))
            sliders[spec.field] = gui.add_slider(spec.label, min=min(spec.lo, value), max=max(spec.hi, value),
                                                 step=spec.step, initial_value=value, hint=spec.hint)
        param_status = gui.add_markdown("")
    with gui.add_folder("Result"):
        export = gui.add_button("Export", icon=viser.Icon.DOWNLOAD, disabled=True,
                                hint="Trajectory JSON (time-parameterised and verified); available once reached")
    with gui.add_folder("Display"):
        show_pairs = gui.add_checkbox("active pairs", True)
        show_vectors = gui.add_checkbox("V_i vectors", True)
        show_graph = gui.add_checkbox("local graph", True)
        show_trace = gui.add_checkbox("end-effector trace", True)
        show_runs = gui.add_checkbox("earlier runs", True)
        show_ghost_gizmos = gui.add_checkbox("start/goal gizmos", True)
        obstacle_gizmo = gui.add_dropdown("move obstacle", (NO_OBSTACLE,), initial_value=NO_OBSTACLE,
                                          hint="Show the transform gizmo of one obstacle")
        # Shown only for a scene with a point-cloud obstacle (``scene_loaded``).
        show_cloud_points = gui.add_checkbox("cloud points", True, visible=False,
                                             hint="A point-cloud obstacle's points (at most "
                                                  f"{MAX_DISPLAY_POINTS:,} drawn, a random subset beyond)")
        show_cloud_voxels = gui.add_checkbox("cloud voxels", False, visible=False,
                                             hint="A point-cloud obstacle's collision model: its occupied voxels, "
                                                  "what the planner keeps away from")
        cloud_status = gui.add_markdown("", visible=False)
    with gui.add_folder("Legend"):
        legend = gui.add_html(legend_html)
    return Panels(story_text=story_text, story_continue=story_continue, story_enabled=story_enabled,
                  scene=scene, reload_scene=reload_scene, next_event=next_event, finish=finish, problem=problem, open_problem=open_problem, mbm_family=mbm_family,
                  mbm_index=mbm_index, open_mbm=open_mbm, upload=upload, save_scene=save_scene,
                  scene_status=scene_status, plan=plan, pause=pause, step=step, reset=reset, speed=speed,
                  method=method, auto_pause=auto_pause, mode=mode, message=message, params=sliders, preset=preset,
                  param_status=param_status, replay=replay, inspector=inspector, plot=plot, events=events,
                  runs_table=runs_table, compare=compare, clear_runs=clear_runs, runs_folder=runs_folder,
                  export=export, look_at=look_at, show_pairs=show_pairs, show_vectors=show_vectors,
                  show_graph=show_graph, show_trace=show_trace, show_runs=show_runs,
                  show_ghost_gizmos=show_ghost_gizmos, obstacle_gizmo=obstacle_gizmo,
                  show_cloud_points=show_cloud_points, show_cloud_voxels=show_cloud_voxels,
                  cloud_status=cloud_status, legend=legend)


def short_joint_names(names: Sequence[str]) -> list[str]:
    """Joint labels that fit the panel: the robot's common prefix dropped (``panda_joint1`` -> ``joint1``)."""
    names = list(names)
    if len(names) > 1:
        prefix = names[0]
        for n in names[1:]:
            while not n.startswith(prefix):
                prefix = prefix[:-1]
        cut = prefix.rfind("_") + 1  # cut at a word boundary only
        if 0 < cut and all(len(n) > cut for n in names):
            names = [n[cut:] for n in names]
    if len(names) > 1 and all(n.endswith("_joint") and len(n) > 6 for n in names):
        names = [n[: -len("_joint")] for n in names]
    return [n if len(n) <= 14 else n[:13] + "." for n in names]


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
            for k, (name, label) in enumerate(zip(joint_names, short_joint_names(joint_names))):
                lo, hi = float(lower[k]), float(upper[k])
                value = float(np.clip(q[which][k], lo, hi))
                handles.append(gui.add_slider(label, min=round(lo, 4), max=round(hi, 4), step=0.001,
                                              initial_value=round(value, 4), hint=f"{which} {name}, rad"))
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
