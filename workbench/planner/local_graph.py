"""The local graph (section 3.2-3.4): cells around the end-effector in a dead-lock, scored, searched with A*.

Level 1 is the paper's 3 x 3 x 3 = 27-cell cube centred on the dead-lock position (the centre is cell 14 of the
paper, offset (0, 0, 0) here), spacing ``graph_cell_m``. Each cell is an end-effector position reached by IK
(orientation kept, seeded from the dead-lock configuration), tested for collision (a cell closer than d_s to
anything counts as in collision), and scored

    F = g + h                                   (eq. 9)
    g = exp(-zeta / k), g = 0 when k = 0        (eq. 10, k = active constraints at the cell, d < d_i)
    h = min(1, ||q_f - q|| / ||q_f - q_i||)     (eq. 11)

ties broken by the smaller h. The search stops at the first collision-free cell whose F is below the centre's
(best-first by F: the A* open list ordered by the cost). When no cell of a level beats the centre, level L + 1
has (2L + 3)^3 cells with spacing graph_cell_m (L + 2) / (2L + 2): a bigger and finer graph. A time budget
bounds the whole search; running out is reported as a failure with its reason.

One addition to the paper: cells within half a spacing of an earlier dead-lock or sub-goal position are *tabu*
(skipped), so a search never sends the arm back where it was blocked before.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from workbench.geometry.shapes import pose_from_se3
from workbench.ik import solve_ik
from workbench.planner.params import PlannerParams
from workbench.proximity import active_pairs
from workbench.world import World

SEGMENT_CHECKS = 4
MAX_IK_JUMP_RAD = 1.2  # a cell whose IK solution is this far (max joint) from its seed is not a neighbour

FREE, COLLISION, UNREACHABLE, TABU, CENTRE = "free", "collision", "unreachable", "tabu", "centre"


@dataclass(frozen=True)
class Cell:
    offset: tuple[int, int, int]
    position: np.ndarray  # end-effector target, world, m
    q: np.ndarray | None
    status: str
    k: int  # active constraints
    g: float
    h: float
    F: float
    min_distance_m: float

    @property
    def usable(self) -> bool:
        return self.status == FREE


@dataclass(frozen=True)
class GraphLevel:
    level: int
    spacing_m: float
    centre: np.ndarray  # end-effector position of the dead-lock, m
    centre_F: float
    cells: tuple[Cell, ...]
    chosen: int | None  # index into cells
    elapsed_s: float


@dataclass(frozen=True)
class GraphSearch:
    levels: tuple[GraphLevel, ...]
    chosen: Cell | None
    reason: str  # "found", "time budget exhausted", "no better cell up to level L"
    elapsed_s: float


def count_constraints(world: World, pair_rows: np.ndarray) -> int:
    """Active constraints at a cell: one per (robot body, other object) in influence. A Panda hand carries nine
    collision geometries (hand, finger boxes) on one body; counting geometries would count one obstacle
    near the hand nine times and saturate g = exp(-zeta/k) everywhere."""
    if len(pair_rows) == 0:
        return 0
    g1 = world.pair_geoms[pair_rows, 0]
    body = np.where(g1 == (world.payload_geom if world.payload_geom is not None else -2), -1, world.geom_parent[g1])
    other = world.pair_geoms[pair_rows, 1]
    other_body = np.where(world.pair_obstacle[pair_rows] >= 0, other, -100 - world.geom_parent[other])
    return len(set(zip(body.tolist(), other_body.tolist())))


def cost(k: int, h_raw: float, zeta: float) -> tuple[float, float, float]:
    """(g, h, F) of eq. 9-11 for k active constraints and the unclipped h ratio."""
    g = math.exp(-zeta / k) if k > 0 else 0.0  # eq. 10
    h = min(1.0, h_raw)  # eq. 11, capped at 1
    return g, h, g + h  # eq. 9


class LocalGraph:
    def __init__(self, world: World, q_init: np.ndarray, q_goal: np.ndarray,
                 accept: "Callable[[Cell], bool] | None" = None, max_accept_checks: int = 6):
        """``accept`` (None in the paper's method) may veto a candidate sub-goal; at most
        ``max_accept_checks`` candidates are checked per level."""
        self.accept = accept
        self.max_accept_checks = max_accept_checks
        self.world = world
        self.q_init = np.asarray(q_init, float)
        self.q_goal = np.asarray(q_goal, float)
        self.norm0 = max(float(np.linalg.norm(self.q_goal - self.q_init)), 1e-9)
        self._data = world.model.createData()

    def evaluate(self, q: np.ndarray, params: PlannerParams) -> tuple[int, float, float, float, float]:
        """(k, min distance, g, h, F) at configuration q."""
        pairs = active_pairs(self.world, q, params.d_i_m, features=False)
        k = count_constraints(self.world, pairs.pair)
        g, h, F = cost(k, float(np.linalg.norm(self.q_goal - q)) / self.norm0, params.zeta)
        return k, pairs.min_distance, g, h, F

    def _segment_free(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        """The straight C-space segment between a cell and its neighbour is collision-free (checked at
        SEGMENT_CHECKS interior points): a neighbour in the graph must be reachable, not only free itself."""
        for s in np.linspace(0.0, 1.0, SEGMENT_CHECKS + 2)[1:-1]:
            if self.world.in_collision(q_a + s * (q_b - q_a)):
                return False
        return True

    def _cell(self, offset, position, seed_q, R_keep, params: PlannerParams, tabu: list[np.ndarray],
              spacing: float) -> Cell:
        robot = self.world.robot
        if any(np.linalg.norm(position - t) < params.graph_tabu_radius_m for t in tabu):
            return Cell(offset, position, None, TABU, 0, 0.0, 1.0, math.inf, math.nan)
        # Position-only IK whose redundancy is pulled toward the goal configuration (the cell's q then also
        # lowers h); the current orientation is the fallback.
        pull = np.clip(self.q_goal - seed_q, -params.graph_goal_pull_rad, params.graph_goal_pull_rad)
        res = solve_ik(robot, position, None, q_init=seed_q, data=self._data, restarts=0, max_iterations=60,
                       position_tol_m=1e-3, posture_weight=0.3, q_posture=seed_q + pull)
        if not res.success:
            res = solve_ik(robot, position, R_keep, q_init=seed_q, data=self._data, restarts=0, max_iterations=60,
                           position_tol_m=1e-3, orientation_tol_rad=2e-2)
        if not res.success or np.max(np.abs(res.q - seed_q)) > MAX_IK_JUMP_RAD:
            return Cell(offset, position, None, UNREACHABLE, 0, 0.0, 1.0, math.inf, math.nan)
        if not self._segment_free(seed_q, res.q):
            return Cell(offset, position, None, UNREACHABLE, 0, 0.0, 1.0, math.inf, math.nan)
        k, dmin, g, h, F = self.evaluate(res.q, params)
        status = COLLISION if dmin < params.d_s_m else FREE
        return Cell(offset, position, res.q, status, k, g, h, F if status == FREE else math.inf, dmin)

    def search(self, q: np.ndarray, params: PlannerParams, *, tabu: list[np.ndarray] | None = None,
               deadline: float | None = None) -> GraphSearch:
        t0 = time.perf_counter()
        deadline = deadline if deadline is not None else t0 + params.graph_time_budget_s
        tabu = list(tabu or [])
        M = self.world.ee_pose(q)
        p0 = np.array(M.translation)
        R_keep = np.array(pose_from_se3(M).quat_xyzw)
        k0, d0, g0, h0, F0 = self.evaluate(q, params)
        levels: list[GraphLevel] = []
        for level in range(1, params.graph_max_level + 1):
            tl = time.perf_counter()
            spacing = params.graph_cell_m * (level + 1) / (2 * level)
            cells, chosen, out_of_time = self._search_level(level, spacing, p0, q, R_keep, F0, params, tabu,
                                                            deadline)
            centre = Cell((0, 0, 0), p0, np.array(q), CENTRE, k0, g0, h0, F0, d0)
            levels.append(GraphLevel(level, spacing, p0, F0, (centre,) + tuple(cells),
                                     None if chosen is None else chosen + 1, time.perf_counter() - tl))
            if chosen is not None:
                return GraphSearch(tuple(levels), cells[chosen], "found", time.perf_counter() - t0)
            if out_of_time:
                return GraphSearch(tuple(levels), None, "graph search time budget exhausted",
                                   time.perf_counter() - t0)
        return GraphSearch(tuple(levels), None, f"no cell better than the dead-lock up to level "
                           f"{params.graph_max_level}", time.perf_counter() - t0)

    def _search_level(self, level, spacing, p0, q, R_keep, F0, params, tabu, deadline):
        def better(c: Cell) -> bool:
            return c.usable and c.F < F0

        def key(c: Cell) -> tuple[float, float]:
            return (c.F, c.h)  # ties go to the smaller h

        if level == 1:  # the paper's 27-cell graph: every cell is evaluated and shown
            cells = []
            for off in itertools.product((-1, 0, 1), repeat=3):
                if off == (0, 0, 0):
                    continue
                cells.append(self._cell(off, p0 + spacing * np.array(off), q, R_keep, params, tabu, spacing))
            good = sorted((i for i, c in enumerate(cells) if better(c)), key=lambda i: key(cells[i]))
            if self.accept is not None:
                good = [i for i in good[: self.max_accept_checks] if self.accept(cells[i])][:1]
            chosen = good[0] if good else None
            return cells, chosen, time.perf_counter() > deadline
        # Bigger, finer graph: best-first (A*) expansion from the centre through collision-free cells.
        cells: list[Cell] = []
        seen = {(0, 0, 0)}
        counter = itertools.count()
        open_list: list[tuple[float, float, int, int]] = []
        parent_q = {(0, 0, 0): np.array(q)}
        frontier = [(0, 0, 0)]
        checks = 0
        while True:
            for origin in frontier:
                for d in itertools.product((-1, 0, 1), repeat=3):
                    off = (origin[0] + d[0], origin[1] + d[1], origin[2] + d[2])
                    if off in seen or max(abs(c) for c in off) > level:
                        continue
                    seen.add(off)
                    if time.perf_counter() > deadline:
                        return cells, None, True
                    c = self._cell(off, p0 + spacing * np.array(off), parent_q[origin], R_keep, params, tabu,
                                   spacing)
                    cells.append(c)
                    if c.usable:
                        parent_q[off] = c.q
                        heapq.heappush(open_list, (c.F, c.h, next(counter), len(cells) - 1))
            if not open_list:
                return cells, None, False
            _, _, _, idx = heapq.heappop(open_list)
            if better(cells[idx]):
                if self.accept is None:
                    return cells, idx, False
                if checks < self.max_accept_checks:
                    checks += 1
                    if self.accept(cells[idx]):
                        return cells, idx, False
            frontier = [cells[idx].offset]
