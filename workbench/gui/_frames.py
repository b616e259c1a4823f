"""What the planner thread hands to the page (the ``Sink``): immutable frames, one scene description per load."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Protocol

import numpy as np

from workbench.gui._cloud_display import CloudDisplay
from workbench.gui._inspector import InspectorView
from workbench.gui._runs import RunRecord
from workbench.gui._scene_view import Placements, VisualGeometry
from workbench.planner.params import PlannerParams
from workbench.planner.snapshot import Event, GraphView, Snapshot
from workbench.problem import Problem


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
    iteration: int  # the newest iteration of the run
    running: bool
    method: str
    speed: float
    path_length: int
    replay_index: int | None = None  # the inspected iteration when it is not the newest
    reason: str = ""
    params: PlannerParams | None = None  # what the stepper uses now
    inspected_mode: str = ""  # the mode at the inspected iteration
    comparing: str = ""  # "compare methods" progress, or ""
    paused_by: str = ""  # the auto-pause that stopped the run, or ""
    progress: str = ""  # a fast-forward in progress, or ""


@dataclass(frozen=True)
class CameraGoal:
    look_at: tuple[float, float, float]
    radius_m: float  # the camera backs off to fit a sphere of this radius
    save: bool = False  # remember where each camera was first (a story moment), for ``Frame.restore_camera``


@dataclass(frozen=True)
class StoryFrame:
    """The story panel: the moment told now (None: no moment, the panel says what story mode does)."""

    title: str = ""
    narration: str = ""
    iteration: int = 0
    waiting: bool = False  # Continue goes on


@dataclass(frozen=True)
class Frame:
    """What changed; ``None`` fields are left as they are. ``clear_plan`` wipes the overlays first."""

    robot: Placements | None = None
    ghosts: Mapping[str, GhostFrame] | None = None
    snapshot: Snapshot | None = None  # the inspected iteration (the newest one while it runs)
    trace: np.ndarray | None = None
    shortcut_trace: np.ndarray | None = None  # (K, 3) end-effector positions of the shortened path, once reached
    graph: GraphView | None = None  # the graph in force at that iteration
    graph_iteration: int = 0  # the iteration that searched it
    selected_cell: int | None = None
    subgoal: np.ndarray | None = None
    escape_subgoals: np.ndarray | None = None  # (K, 3) end-effector positions of the escape method's sub-goals
    subgoal_arms: tuple[Placements, ...] | None = None  # ghost arms at the last few of them (() hides them)
    inspector: InspectorView | None = None
    status: Status | None = None
    plot: tuple[np.ndarray, ...] | None = None
    events: tuple[Event, ...] | None = None
    runs: tuple[RunRecord, ...] | None = None
    obstacles: tuple[tuple[int, np.ndarray, np.ndarray], ...] | None = None  # (index, position, wxyz)
    camera: CameraGoal | None = None
    restore_camera: bool = False  # back to where the cameras were before the story moved them
    story: StoryFrame | None = None
    cell_labels: bool = False  # F on the graph's cells (a paused page: labels cost a running page frames)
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
    bounds: tuple[np.ndarray, np.ndarray]  # axis-aligned box of obstacles, start and goal arms, m
    params_reset: str = ""  # what the scene's parameters changed, said in the log
    clouds: Mapping[int, CloudDisplay] = field(default_factory=dict)  # obstacle index -> its point cloud's display


class Sink(Protocol):
    """What the planner thread calls (on its own thread); implemented by the app."""

    def scene_loaded(self, info: SceneInfo) -> None: ...

    def render(self, frame: Frame) -> None: ...

    def message(self, text: str, *, level: str = "info") -> None: ...

    def clear_message(self) -> None: ...

    def params_changed(self, params: PlannerParams, *, refused: str | None = None) -> None: ...

    def plan_state(self, *, can_export: bool, path_length: int) -> None: ...

    def download(self, client: Any, filename: str, content: bytes) -> None: ...

    def scene_option_added(self, label: str, spec: str) -> None: ...

    def ghost_status(self, text: str) -> None: ...

    def scene_selected(self, spec: str) -> None: ...

    def params_applied(self, params: PlannerParams, *, posted_iteration: int, applied_iteration: int) -> None: ...

    def story_enabled(self, enabled: bool) -> None: ...
