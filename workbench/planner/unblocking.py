"""The unblocking part of a method: what a dead-lock leads to.

- ``NoUnblocking``: the dead-lock ends the plan (constraints, facet, apf).
- ``LocalGraphUnblocking``: section 3: build the local graph around the end-effector, search it with A*, and
  hand the stepper the A* path as sub-goals (``local_graph.py``).
- ``lookahead`` (beyond the paper): the local graph, whose candidate cells must pass a short trial run of the
  constraints method toward q_f before they are accepted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from workbench.planner import snapshot as S
from workbench.planner._surface import PlanStepper
from workbench.planner.local_graph import CENTRE, GraphSearch, LocalGraph


class DeadlockedStepper(PlanStepper, Protocol):
    """What an unblocking reads of the stepper in a dead-lock: its surface and its per-pair security distances."""

    d_s_pair: np.ndarray  # (n_pairs,) m


@dataclass(frozen=True)
class Unblock:
    """The outcome of an unblocking: sub-goals to drive in order, or a failure reason."""

    subgoals: tuple[np.ndarray, ...]
    reason: str
    graph: S.GraphView | None = None
    search: GraphSearch | None = None

    @property
    def found(self) -> bool:
        return bool(self.subgoals)


class NoUnblocking:
    ends_plan = True

    def __init__(self, stepper: DeadlockedStepper):
        del stepper

    def unblock(self, stepper: DeadlockedStepper, verdict: str, deadline: float) -> Unblock:
        return Unblock((), f"dead-lock ({verdict})")


class LocalGraphUnblocking:
    ends_plan = False

    def __init__(self, stepper: DeadlockedStepper, *, lookahead: bool = False):
        p = stepper.params
        self.graph = LocalGraph(stepper.world, stepper.q_start, stepper.q_goal, d_s_pair=stepper.d_s_pair,
                                accept=(lambda cell: _lookahead_ok(stepper, cell)) if lookahead else None,
                                max_accept_checks=p.lookahead_candidates)
        self.graph.warm_up(p)  # compiled (or loaded from numba's cache) before any clock runs
        self.tabu: list[np.ndarray] = []  # end-effector positions of earlier dead-locks and sub-goals, m
        self.deadlocks: list[np.ndarray] = []  # end-effector positions of earlier dead-locks, m

    def unblock(self, stepper: DeadlockedStepper, verdict: str, deadline: float) -> Unblock:
        # The stepper's own collision rule (per-pair d_s); "global" is the one d_s for every pair (the paper's), for the ablation.
        p = stepper.params
        self.graph.d_s_pair = stepper.d_s_pair if p.graph_collision_rule == "pair" else None
        ee = np.array(stepper.world.ee_pose(stepper.q).translation)
        # Addition: a dead-lock within one cell of an earlier one recurred (the sub-goal led back to it): ask
        # for a sub-goal graph_recurrence_levels cells further per recurrence.
        recurrences = sum(np.linalg.norm(ee - d) < p.graph_cell_m for d in self.deadlocks)
        min_level = 1 + p.graph_recurrence_levels * recurrences
        self.deadlocks.append(ee)
        result = self.graph.search(stepper.q, p, tabu=self.tabu, deadline=deadline, min_level=min_level)
        self.tabu.append(ee)
        view = graph_view(result, stepper.iteration)
        if result.chosen is None:
            return Unblock((), f"dead-lock not escaped: {result.reason}", view, result)
        self.tabu.append(np.array(result.chosen.position))
        path = result.path if p.subgoal_path == "cells" else result.path[-1:]
        return Unblock(tuple(np.array(c.q) for c in path), "found", view, result)


def _lookahead_ok(stepper: DeadlockedStepper, cell) -> bool:
    """A trial run of the constraints method from the cell toward q_f must make progress (a stepper of the same
    driver as the one in the dead-lock)."""
    p = stepper.params
    trial = type(stepper)(stepper.world, cell.q, stepper.q_goal, params=p.replace(max_iterations=p.lookahead_iterations),
                    method="constraints")
    trial.run()
    if trial.snapshot.mode == S.REACHED:
        return True
    gain = float(np.linalg.norm(stepper.q - stepper.q_goal) - np.linalg.norm(trial.q - stepper.q_goal))
    return gain > p.lookahead_progress * p.lookahead_iterations * p.step_rad


def graph_view(result: GraphSearch, iteration: int) -> S.GraphView:
    chosen_offset = result.chosen.offset if result.chosen is not None else None
    cells = (result.centre,) + result.cells
    index = {c.offset: i for i, c in enumerate(cells)}
    views = tuple(S.CellView(c.offset, S.frozen_array(c.position), c.status, c.k, c.g, c.h, c.F,
                             c.offset == chosen_offset and c.status != CENTRE, max(1, c.level),
                             float(c.min_distance_m), None if c.q is None else S.frozen_array(c.q))
                  for c in cells)
    path = (0,) + tuple(index[c.offset] for c in result.path) if result.path else ()
    extent = result.spacing_m * max((c.level for c in result.cells), default=1)
    return S.GraphView(result.level, result.spacing_m, S.frozen_array(result.centre.position), result.centre.F,
                       views, result.reason, result.elapsed_s * 1e3, iteration=iteration, extent_m=extent, path=path)


def make_unblocking(kind: str, stepper: DeadlockedStepper):
    if kind == "none":
        return NoUnblocking(stepper)
    if kind == "local_graph":
        return LocalGraphUnblocking(stepper)
    if kind == "lookahead":
        return LocalGraphUnblocking(stepper, lookahead=True)
    raise ValueError(f"unknown unblocking {kind!r}")

