"""Story mode: the run pauses by itself at each moment of the paper's method and says, in plain words, what
happened and why. Pure logic over snapshots (no viser, no pinocchio): the planner thread asks ``Story.moments``
after each step and pauses on the first one; the page shows the narration, a Continue button, and frames the
moment in the camera.

The moments, in the order the paper tells them:

1. the first dead-lock (section 3.1): which detector fired, on which figures;
2. the local graph (sections 3.2-3.4): the 26 cells, F = g + h (eq. 9-11), the chosen cell and its A* path;
3. each sub-goal reached: the planner goes back to the real goal;
4. the goal reached (or the run failed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.planner.snapshot import FAILED, REACHED, GraphView, Snapshot

DEADLOCK, GRAPH, SUBGOAL_REACHED, GOAL = "dead-lock", "local graph", "sub-goal reached", "goal"
KINDS = (DEADLOCK, GRAPH, SUBGOAL_REACHED, GOAL)


@dataclass(frozen=True)
class Moment:
    """One pause of the story: what to say and what to frame (a sphere, world m)."""

    kind: str  # one of KINDS
    iteration: int
    narration: str  # one plain-words line (markdown-safe: no markup characters but what it means)
    focus_centre: tuple[float, float, float]
    focus_radius_m: float
    number: int = 1  # the sub-goal's number in the run (sub-goals reached)
    heading: str = ""  # the title when it is not the kind's

    @property
    def title(self) -> str:
        if self.heading:
            return self.heading
        return self.kind if self.kind != SUBGOAL_REACHED else f"sub-goal #{self.number} reached"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _fmt(v: float, spec: str = ".2f") -> str:
    return format(v, spec) if math.isfinite(v) else "-"


def deadlock_narration(snap: Snapshot) -> str:
    d = snap.detector
    verdict = d.verdict if d is not None and d.verdict else next(
        (e.message.rpartition("(")[2].rstrip(")") for e in snap.events if e.kind == "deadlock"), "dead-lock")
    head = f"Iteration {snap.iteration}: the arm is stuck. The dead-lock detector (section 3.1) fired on {verdict!s}"
    if d is None:
        return head + "."
    if verdict == "zigzag":
        why = (f": over its last {d.window} iterations the arm travelled {_fmt(d.path_rad)} rad yet ended "
               f"{_fmt(d.net_rad)} rad from where it began, going back and forth between two local minima")
    elif verdict == "stall":
        why = (f": its steps shrank to {_fmt(d.mean_step_rad, '.4f')} rad on average over {d.window} iterations, "
               f"the constraints hold it in place")
    elif verdict == "no progress":
        why = f": the distance to the goal has not improved for {d.no_progress_iterations} iterations"
    elif verdict == "same constraints":
        why = f": the same constraints have been active for {d.same_constraints_iterations} iterations"
    else:
        why = (f" (path {_fmt(d.path_rad)} rad, net {_fmt(d.net_rad)} rad over {d.window} iterations)")
    return head + why + ". The paper's answer: a local graph around the end-effector."


def chosen_cell(graph: GraphView):
    return next((c for c in graph.cells if c.chosen), None)


def graph_narration(snap: Snapshot, graph: GraphView) -> str:
    free = sum(1 for c in graph.level1 if c.status == "free")
    c = chosen_cell(graph)
    head = (f"Iteration {snap.iteration}: the local graph (sections 3.2-3.4) tries {len(graph.level1)} cells around "
            f"the end-effector, {graph.spacing_m * 100:.0f} cm apart; {free} are free. Each free cell costs "
            f"F = g + h (eq. 9): g = exp(-zeta/k) grows with its k active constraints (eq. 10), h is its distance "
            f"to the goal (eq. 11).")
    if c is None:
        return head + f" No cell beats the dead-lock cell: {graph.reason}."
    level = "" if c.level == 1 else f" (found at level {c.level}, a wider graph)"
    steps = max(len(graph.path) - 1, 1)  # the path starts at the dead-lock cell
    return (head + f" A* picks the magenta cell{level}: F {_fmt(c.F, '.3f')} = g {_fmt(c.g, '.3f')} + "
            f"h {_fmt(c.h, '.3f')} with k = {c.k}, below the dead-lock cell's F {_fmt(graph.centre_F, '.3f')}; "
            f"its A* path of {_plural(steps, 'cell')} becomes the sub-goal.")


def subgoal_narration(snap: Snapshot, number: int) -> str:
    return (f"Iteration {snap.iteration}: sub-goal #{number} reached. The dead-lock is behind the arm, so the "
            f"planner aims at the real goal again (section 3, step v).")


def goal_narration(snap: Snapshot, *, deadlocks: int, subgoals: int) -> str:
    if snap.mode == REACHED:
        return (f"Iteration {snap.iteration}: goal reached, after {_plural(deadlocks, 'dead-lock')} and "
                f"{_plural(subgoals, 'sub-goal')}. Export the trajectory, or Compare methods to see what each part "
                f"of the paper adds.")
    return f"Iteration {snap.iteration}: the run failed: {snap.reason}."


class Story:
    """Which snapshots are moments of the story. One per run: ``reset`` at each new run."""

    def __init__(self, *, enabled: bool = True):
        self.enabled = enabled
        self.reset()

    def reset(self) -> None:
        self.told: list[Moment] = []
        self._deadlock_told = False
        self._graph_told = False
        self.deadlocks = 0
        self.subgoals = 0
        self._lo = np.full(3, np.inf)  # bounds of the end-effector's path so far, m (the goal moment frames it)
        self._hi = np.full(3, -np.inf)

    def moments(self, snap: Snapshot, *, ee_position: np.ndarray | None = None) -> list[Moment]:
        """The moments of ``snap``, in the order they are told (a dead-lock and its graph share an iteration)."""
        kinds = [e.kind for e in snap.events]
        self.deadlocks += kinds.count("deadlock")
        self.subgoals += kinds.count("subgoal")
        ee = np.asarray(snap.ee_position if ee_position is None else ee_position, dtype=float)
        if np.isfinite(ee).all():
            self._lo, self._hi = np.minimum(self._lo, ee), np.maximum(self._hi, ee)
        if not self.enabled:
            return []
        out: list[Moment] = []
        if "deadlock" in kinds and not self._deadlock_told:
            self._deadlock_told = True
            focus = np.asarray(snap.pair_p1[int(np.argmin(snap.pair_d))]) if snap.n_active else ee
            centre = 0.5 * (focus + ee)
            radius = max(0.12, 0.5 * float(np.linalg.norm(focus - ee)) + 0.1)
            out.append(Moment(DEADLOCK, snap.iteration, deadlock_narration(snap), _t(centre), radius))
        if snap.graph is not None and not self._graph_told:
            self._graph_told = True
            g = snap.graph
            pts = np.array([np.asarray(c.position) for c in g.cells if c.level == 1 or c.chosen]
                           + [np.asarray(g.centre)])
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            radius = 0.5 * float(np.linalg.norm(hi - lo)) + 0.5 * g.spacing_m
            out.append(Moment(GRAPH, snap.iteration, graph_narration(snap, g), _t(0.5 * (lo + hi)), radius))
        if "subgoal_reached" in kinds:
            number = max(self.subgoals, 1)  # the sub-goal followed is the last one proposed
            out.append(Moment(SUBGOAL_REACHED, snap.iteration, subgoal_narration(snap, number), _t(ee), 0.25,
                              number=number))
        if snap.mode in (REACHED, FAILED):
            lo, hi = (self._lo, self._hi) if np.isfinite(self._lo).all() else (ee, ee)
            out.append(Moment(GOAL, snap.iteration, goal_narration(snap, deadlocks=self.deadlocks,
                                                                   subgoals=self.subgoals),
                              _t(0.5 * (lo + hi)), max(0.2, 0.5 * float(np.linalg.norm(hi - lo)) + 0.1),
                              heading="goal reached" if snap.mode == REACHED else "the run failed"))
        self.told.extend(out)
        return out


def _t(p) -> tuple[float, float, float]:
    a = np.asarray(p, dtype=float).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))
