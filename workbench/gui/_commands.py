"""Commands the page (and scripts) post to the planner thread: small immutable values, coalesced when only the
newest one matters (a drag, the replay slider, the speed)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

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
    changes: Mapping[str, float | str]  # parameter values, or {"preset": name} (params.PRESETS)
    posted_iteration: int = -1  # stepper iteration when the GUI posted it (for the latency figure)


@dataclass(frozen=True, kw_only=True)
class Replay:
    index: int


@dataclass(frozen=True, kw_only=True)
class Export:
    client: Any = None  # viser ClientHandle to offer the download to (None: only write the file)


@dataclass(frozen=True, kw_only=True)
class SaveScene:
    client: Any = None  # viser ClientHandle to offer the saved TOML to (None: only write the file)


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


# ---------------------------------------------------------------------------------------------- inspector, runs
@dataclass(frozen=True, kw_only=True)
class SelectCell:
    """A graph cell clicked in the 3D view: its index in ``GraphView.cells`` (-1 clears the selection)."""
    index: int


@dataclass(frozen=True, kw_only=True)
class LookAt:
    target: str  # "graph", "closest pair" or "scene"


@dataclass(frozen=True, kw_only=True)
class SetAutoPause:
    kind: str  # "deadlock", "graph", "subgoal_reached"
    enabled: bool


@dataclass(frozen=True, kw_only=True)
class CompareMethods:
    methods: tuple[str, ...] = ()  # empty: every method of the registry


@dataclass(frozen=True, kw_only=True)
class ClearRuns:
    pass


# ---------------------------------------------------------------------------------------------- story, fast-forward
@dataclass(frozen=True, kw_only=True)
class Continue:
    """Go on after a story moment (the camera goes back to where it was)."""


@dataclass(frozen=True, kw_only=True)
class SetStory:
    enabled: bool


@dataclass(frozen=True, kw_only=True)
class NextEvent:
    """Run at full speed to the next dead-lock, graph, sub-goal reached or end, then draw it."""


@dataclass(frozen=True, kw_only=True)
class Finish:
    """Run at full speed to the end, then draw it."""


@dataclass(frozen=True, kw_only=True)
class ReloadScene:
    """Load the current scene again from its file: the edits (start, goal, obstacles, parameters) are dropped."""


Command = (LoadScene | SetGhostPose | SetGhostJoint | SetObstaclePose | Plan | Pause | Step | Reset | SetSpeed
           | SetMethod | SetParams | Replay | Export | SaveScene | Upload | Refresh | Call | SelectCell | LookAt
           | SetAutoPause | CompareMethods | ClearRuns | Continue | SetStory | NextEvent | Finish | ReloadScene)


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
    if isinstance(cmd, SelectCell):
        return ("cell",)
    if isinstance(cmd, LookAt):
        return ("look",)
    return None


def coalesce(cmds: Sequence[Command]) -> list[Command]:
    """Drop a coalescable command when a newer one with the same key follows it."""
    last: dict[tuple, int] = {}
    for i, c in enumerate(cmds):
        k = _coalesce_key(c)
        if k is not None:
            last[k] = i
    return [c for i, c in enumerate(cmds) if (k := _coalesce_key(c)) is None or last[k] == i]
