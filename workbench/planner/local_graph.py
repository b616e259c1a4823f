"""The local graph (section 3.2-3.4): cells around the end-effector in a dead-lock, scored, searched with A*.

Level 1 is the paper's 3 x 3 x 3 = 27-cell cube centred on the dead-lock position (the centre is cell 14 of the
paper, offset (0, 0, 0) here), spacing ``graph_cell_m``. Each cell is an end-effector position reached by IK
(seeded from the configuration of the cell it is reached from), joined to that cell by a collision-free straight
C-space segment, tested for collision by the stepper's own rule (a pair closer than its security distance, the
per-pair d_s of the stepper), and scored

    F = g + h                                   (eq. 9)
    g = exp(-zeta / k), g = 0 when k = 0        (eq. 10, k = active constraints at the cell, d < d_i)
    h = min(1, ||q_f - q|| / ||q_f - q_i||)     (eq. 11)

ties broken by the smaller h. Level 1 evaluates all 26 cells and takes the best one better than the centre.
When none is, the graph grows (3.2: "a new graph ... is constructed", 3.4: "a bigger graph is developed and a
deeper search is performed"): level L spans +-L cells, searched best-first (A*: the open list ordered by F, then
h) from the free cells found so far, every cell evaluated once and reused by the later levels. The search stops
at the first collision-free cell better than the centre, or when the budget runs out ("when a given amount
of time has passed out, the search is stopped and failure is reported"). The budget is counted in evaluated
cells (``graph_max_cells``, so that an outcome does not depend on the machine's load) with the wall clock
(``graph_time_budget_s``) as an outer limit; ``preset=paper`` keeps the paper's time budget alone.
``graph_max_level`` (0: none) can cap the growth.

Speed: ``_cell`` is the reference evaluation of one cell (Python, pinocchio, coal). When the kernels are
compiled and the arm is a chain, all the new neighbours of a parent are evaluated in one call of
``_cell_kernel.neighbour_cells`` on the same compiled IK, broad phase and GJK, with the same results; a cell it
cannot decide goes through ``_cell``. The budgets are then checked per parent: the cell budget exactly, the
clock before each batch of at most 26 cells.

The sub-goal is the A* path, not only its last cell: each cell of the path was checked from its parent's
configuration, so the stepper drives the path cell by cell, each cell a sub-goal (``GraphSearch.path``).

Addition to the paper (``graph_tabu_radius_m``, 0 switches it off): cells this close to an earlier dead-lock or
sub-goal position are *tabu*: never chosen as a sub-goal (the search does not send the arm back where it was
blocked before) but passable, so the graph can grow through them.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from workbench.collision import proximity as _prox
from workbench.model.ik import STALL_ITERATIONS, STALL_RATIO, frame_ik, solve_ik
from workbench.planner.params import PlannerParams
from workbench.collision.proximity import near_pairs
from workbench.collision.world import World

MAX_IK_JUMP_RAD = 1.2  # a cell whose IK solution is this far (max joint) from its seed is not a neighbour
IK_ITERATIONS = 25  # a reachable cell 6 cm away converges in 2-6 damped least-squares iterations
IK_TOL_M = 1e-3  # a cell's end-effector position is reached to this
IK_POSTURE_WEIGHT = 0.3  # the null-space pull toward the cell's posture
IK_DAMPING = 1e-3  # damped least squares (ik.solve_ik's default)
IK_STEP_LIMIT_RAD = 0.5  # largest joint change of one IK iteration (ik.solve_ik's default)

_cell_kernel = None
if _prox._gjk_kernel is not None:  # compiled GJK (numba present, WORKBENCH_NO_NUMBA unset)
    from workbench.planner import _cell_kernel

FREE, COLLISION, UNREACHABLE, TABU, CENTRE = "free", "collision", "unreachable", "tabu", "centre"
_NEIGHBOURS = tuple(d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0))


class Cell(NamedTuple):
    """One evaluated cell (immutable; a named tuple: a search builds hundreds, and a frozen dataclass costs three
    times as much to construct)."""

    offset: tuple[int, int, int]
    position: np.ndarray  # end-effector target, world, m
    q: np.ndarray | None
    status: str
    k: int  # active constraints
    g: float
    h: float
    F: float
    min_distance_m: float
    parent: tuple[int, int, int] | None = None  # the cell it was reached from

    @property
    def usable(self) -> bool:
        """A candidate sub-goal."""
        return self.status == FREE

    @property
    def passable(self) -> bool:
        """The search may expand through it (free or tabu)."""
        return self.status in (FREE, TABU)

    @property
    def level(self) -> int:
        o = self.offset
        return max(abs(o[0]), abs(o[1]), abs(o[2]))


@dataclass(frozen=True)
class GraphSearch:
    centre: Cell
    cells: tuple[Cell, ...]  # every cell evaluated (level 1 first), the centre excluded
    chosen: Cell | None
    path: tuple[Cell, ...]  # from the first cell after the centre to the chosen one (empty when none)
    level: int  # the last level searched
    spacing_m: float
    zeta: float  # the zeta used (3.3: possibly increased near the goal)
    reason: str  # "found", "graph search time budget exhausted", "no cell better ... up to level L", ...
    elapsed_s: float

    @property
    def level1(self) -> tuple[Cell, ...]:
        return tuple(c for c in self.cells if c.level == 1)


def _contiguous(arrays: tuple) -> tuple:
    """The arrays of a tuple C-contiguous (a no-op for those that are): numba compiles a lazily typed kernel
    once per layout, and a second layout would compile again inside a search."""
    return tuple(np.ascontiguousarray(a) if isinstance(a, np.ndarray) else a for a in arrays)


def count_constraints(world: World, pair_rows: np.ndarray) -> int:
    """Active constraints at a cell: one per (robot body, other object) in influence. A Panda hand carries nine
    collision geometries (hand, finger boxes) on one body; counting geometries would count one obstacle
    near the hand nine times and saturate g = exp(-zeta/k) everywhere."""
    if len(pair_rows) == 0:
        return 0
    return len(set(constraint_ids(world)[pair_rows].tolist()))


def constraint_ids(world: World) -> np.ndarray:
    """One integer per world pair naming its constraint (robot body, other object) of ``constraint_keys``;
    computed once per world (``World._build`` clears it)."""
    ids = world._constraint_ids
    if ids is None:
        body, other = _key_columns(world, np.arange(world.n_pairs))
        ids = np.unique(np.stack([body, other], axis=1), axis=0, return_inverse=True)[1].reshape(-1)
        world._constraint_ids = ids
    return ids


def constraint_keys(world: World, pair_rows: np.ndarray) -> frozenset:
    """The set of active constraints as (robot body, other object) keys (see ``count_constraints``)."""
    if len(pair_rows) == 0:
        return frozenset()
    body, other = _key_columns(world, pair_rows)
    return frozenset(zip(body.tolist(), other.tolist()))


def _key_columns(world: World, pair_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(robot body, other object) of each pair: the payload counts as body -1, a robot body on the other side as
    -100 - its joint (apart from the obstacle indices)."""
    g1 = world.pair_geoms[pair_rows, 0]
    body = np.where(g1 == (world.payload_geom if world.payload_geom is not None else -2), -1, world.geom_parent[g1])
    other = world.pair_geoms[pair_rows, 1]
    other_body = np.where(world.pair_obstacle[pair_rows] >= 0, other, -100 - world.geom_parent[other])
    return body, other_body


def cost(k: int, h_raw: float, zeta: float) -> tuple[float, float, float]:
    """(g, h, F) of eq. 9-11 for k active constraints and the unclipped h ratio."""
    g = math.exp(-zeta / k) if k > 0 else 0.0  # eq. 10
    h = min(1.0, h_raw)  # eq. 11, capped at 1
    return g, h, g + h  # eq. 9


def effective_zeta(params: PlannerParams, h: float) -> float:
    """Section 3.3: "when the robot is close to the goal, it could be necessary to increase zeta". With
    ``zeta_goal_boost`` b > 0, zeta grows linearly from zeta (at h = zeta_goal_h) to zeta (1 + b) at the goal."""
    if params.zeta_goal_boost <= 0 or h >= params.zeta_goal_h:
        return params.zeta
    return params.zeta * (1.0 + params.zeta_goal_boost * (1.0 - h / params.zeta_goal_h))


class LocalGraph:
    def __init__(self, world: World, q_init: np.ndarray, q_goal: np.ndarray, *, d_s_pair: np.ndarray | None = None,
                 accept: "Callable[[Cell], bool] | None" = None, max_accept_checks: int = 6):
        """``d_s_pair`` (m, one per world pair) is the stepper's security distance: a cell is in collision
        when a pair is closer than its own d_s. ``accept`` (None in the paper's method) may veto a candidate
        sub-goal; at most ``max_accept_checks`` candidates are checked per search."""
        self.accept = accept
        self.max_accept_checks = max_accept_checks
        self.world = world
        self.q_init = np.asarray(q_init, float)
        self.q_goal = np.asarray(q_goal, float)
        self.norm0 = max(float(np.linalg.norm(self.q_goal - self.q_init)), 1e-9)
        self.d_s_pair = d_s_pair
        self._data = world.model.createData()
        self._fractions: dict[int, list[float]] = {}
        self._fraction_arrays: dict[int, np.ndarray] = {}
        self._seed_key: tuple[int, int, int] | None = None
        self._postures: tuple[np.ndarray, ...] = ()
        self._inputs: tuple | None = None  # the world's arrays of the compiled cells (``_kernel_inputs``)
        self._world_args: tuple | None = None  # (broad, narrow kernel arguments, their contiguous forms)

    def h_ratio(self, q: np.ndarray) -> float:
        e = self.q_goal - q
        return math.sqrt(float(e @ e)) / self.norm0  # eq. 11 before the cap

    def evaluate(self, q: np.ndarray, params: PlannerParams, zeta: float | None = None, *,
                 inputs: tuple | None = None) -> tuple[int, float, bool, float, float, float]:
        """(k, min distance m, in collision by the stepper's rule, g, h, F) at configuration q; with the
        ``inputs`` of ``_kernel_inputs``, by the compiled cell test when it can decide (the same figures)."""
        zeta = params.zeta if zeta is None else zeta
        if inputs is not None:
            chain, ids, n_ids, d_s, _, broad, narrow = inputs
            undecided, colliding, k, dmin, touching = _cell_kernel.cell_test(
                np.ascontiguousarray(q, dtype=float), float(params.d_i_m), d_s, ids, np.zeros(n_ids, np.int64),
                chain, broad, narrow)
            if not undecided:
                dmin = self._with_contacts(q, dmin, touching)
                return (k, dmin, colliding) + cost(k, self.h_ratio(q), zeta)
        pair, d = near_pairs(self.world, q, params.d_i_m)
        k = count_constraints(self.world, pair)
        if len(pair):
            d_s = self.d_s_pair[pair] if self.d_s_pair is not None else params.d_s_m
            colliding = bool(np.any(d < d_s))
            dmin = float(d.min())
        else:
            colliding, dmin = False, math.inf
        g, h, F = cost(k, self.h_ratio(q), zeta)
        return k, dmin, colliding, g, h, F

    def _with_contacts(self, q: np.ndarray, dmin_m: float, contacts) -> float:
        """The cell's smallest distance (m): ``dmin_m`` over the pairs the compiled GJK measured, and coal's signed
        distances of the pairs it certified in contact (``contacts``), as ``near_pairs`` would give them."""
        if len(contacts) == 0:
            return dmin_m
        return min([dmin_m] + _prox.coal_distances(self.world, q, contacts))

    def _segment_free(self, q_a: np.ndarray, q_b: np.ndarray, checks: int) -> bool:
        """The straight C-space segment between a cell and its parent is collision-free (checked at ``checks``
        interior points; addition to the paper, which tests the cell only): a neighbour must be reachable. The
        points are tried from the cell's end, where a blocked segment usually collides first."""
        fractions = self._fractions.get(checks)
        if fractions is None:
            fractions = self._fractions[checks] = np.linspace(0.0, 1.0, checks + 2)[-2:0:-1].tolist()
        dq = q_b - q_a
        for s in fractions:
            if self.world.in_collision(q_a + s * dq):
                return False
        return True

    def _postures_of(self, parent: Cell, params: PlannerParams) -> tuple[np.ndarray, ...]:
        """The IK postures of the parent's neighbours (shared by all of them): pulled toward the goal, then the
        parent's own."""
        if self._seed_key != parent.offset:
            seed_q = parent.q
            pull = np.clip(self.q_goal - seed_q, -params.graph_goal_pull_rad, params.graph_goal_pull_rad)
            self._seed_key = parent.offset
            self._postures = (seed_q + pull, seed_q)
        return self._postures

    @staticmethod
    def _tabu(positions: np.ndarray, tabu: np.ndarray, params: PlannerParams) -> list[bool]:
        """Per end-effector position (rows, m): closer than ``graph_tabu_radius_m`` to a tabu position."""
        r_tabu = params.graph_tabu_radius_m
        if not (r_tabu > 0 and len(tabu)):
            return [False] * len(positions)
        gap = positions[:, None, :] - tabu[None, :, :]
        return (np.einsum("cti,cti->ct", gap, gap).min(axis=1) < r_tabu * r_tabu).tolist()

    def _cell(self, offset, position, parent: Cell, params: PlannerParams, tabu: np.ndarray,
              zeta: float) -> Cell:
        """One cell evaluated through Python, pinocchio and coal: the reference of ``_cells_compiled``."""
        robot = self.world.robot
        seed_q = parent.q
        is_tabu = self._tabu(np.asarray(position)[None, :], tabu, params)[0]
        # Position-only IK whose redundancy is pulled toward the goal configuration (the cell's q then also
        # lowers h); if that posture collides on the way or at the cell, the least-motion posture (pulled toward
        # the parent's) is tried. A target the IK cannot reach in IK_ITERATIONS is unreachable.
        self._postures_of(parent, params)
        fallback: Cell | None = None
        for q_posture in self._postures:
            res = solve_ik(robot, position, None, q_init=seed_q, data=self._data, restarts=0,
                           max_iterations=IK_ITERATIONS, position_tol_m=IK_TOL_M, posture_weight=IK_POSTURE_WEIGHT,
                           damping=IK_DAMPING, step_limit_rad=IK_STEP_LIMIT_RAD, q_posture=q_posture)
            if not res.success:
                continue  # the goal pull can balance the task at a joint limit: the least-motion posture may reach
            if (float(np.abs(res.q - seed_q).max()) > MAX_IK_JUMP_RAD
                    or not self._segment_free(seed_q, res.q, params.graph_segment_checks)):
                continue
            k, dmin, colliding, g, h, F = self.evaluate(res.q, params, zeta)
            if colliding:
                fallback = fallback or Cell(offset, position, res.q, COLLISION, k, g, h, math.inf, dmin,
                                            parent.offset)
                continue
            # A tabu cell is free to pass through (the search expands it) but is never a sub-goal.
            return Cell(offset, position, res.q, TABU if is_tabu else FREE, k, g, h, F, dmin, parent.offset)
        return fallback or Cell(offset, position, None, UNREACHABLE, 0, 0.0, 1.0, math.inf, math.nan, parent.offset)

    def _kernel_inputs(self, params: PlannerParams) -> tuple | None:
        """The world's arrays for ``_cell_kernel.neighbour_cells`` (None: the cells go through ``_cell``: no
        compiled kernels, a model that is not a chain, or a fixed robot geometry touching an obstacle, which
        ``world.in_collision`` would report at every point)."""
        world = self.world
        fik = frame_ik(world.robot)
        if _cell_kernel is None or fik is None or _prox._gjk_kernel is None or world.chain is None:
            return None
        if world.static_collision():
            return None
        if self._inputs is None or self._inputs[0] is not world.narrow:
            c = fik.chain
            ids = constraint_ids(world)
            self._inputs = (world.narrow, _contiguous((c.parent, c.placement, c.kind, c.axis, c.idx_q, c.idx_v,
                                                       int(fik.joint), fik.placement, fik.mask)),
                            np.ascontiguousarray(ids, dtype=np.int64), int(ids.max()) + 1 if len(ids) else 1)
        _, chain, ids, n_ids = self._inputs
        d_s = (np.ascontiguousarray(self.d_s_pair, dtype=float) if self.d_s_pair is not None
               else np.full(world.n_pairs, float(params.d_s_m)))
        checks = params.graph_segment_checks
        fractions = self._fraction_arrays.get(checks)
        if fractions is None:  # the interior points of a segment, from the cell's end (never written)
            fractions = self._fraction_arrays[checks] = np.ascontiguousarray(
                np.linspace(0.0, 1.0, checks + 2)[-2:0:-1] if checks else np.zeros(0))
        # The world's arguments: moving an obstacle makes a new broad-phase tuple, so they are kept only while
        # the same tuples come back, and only when they needed no copy (a copy would miss an in-place update of
        # its original, such as the narrow phase's obstacle placements).
        src = (world.broad.kernel_args, world.narrow.kernel_args)
        cached = self._world_args
        if cached is not None and cached[0] is src[0] and cached[1] is src[1]:
            return (chain, ids, n_ids, d_s, fractions) + cached[2:]
        broad, narrow = _contiguous(src[0]), _contiguous(src[1])
        if all(a is b for a, b in zip(src[0] + src[1], broad + narrow)):
            self._world_args = src + (broad, narrow)
        return chain, ids, n_ids, d_s, fractions, broad, narrow

    def warm_up(self, params: PlannerParams) -> None:
        """Run the compiled cells once on this world (one cell at the end-effector of ``q_init``), so that
        numba compiles them, or loads them from its disk cache, here and not inside a search's time budget:
        compiling from scratch takes tens of seconds. The stepper calls it when it is built."""
        inputs = self._kernel_inputs(params)
        if inputs is None:
            return
        parent = Cell((0, 0, 0), self.world.ee_position(self.q_init), self.q_init.copy(), CENTRE, 0, 0.0, 1.0, 1.0,
                      math.inf)
        self._seed_key = None
        self._cells_compiled([(1, 0, 0)], parent.position[None, :].copy(), parent, params, np.zeros((0, 3)), 1.0,
                             inputs)
        self.evaluate(self.q_init, params, inputs=inputs)
        self._seed_key = None

    def _cells_compiled(self, offsets: list[tuple[int, int, int]], positions: np.ndarray, parent: Cell,
                        params: PlannerParams, tabu: np.ndarray, zeta: float, inputs: tuple) -> list[Cell]:
        """``_cell`` for every offset in one compiled call (``_cell_kernel``); a cell the kernel cannot decide
        goes through ``_cell``; a collision cell with pairs in contact asks coal for their distances alone
        (for all its pairs when it has more than ``_cell_kernel.MAX_CONTACTS`` of them)."""
        chain, ids, n_ids, d_s, fractions, broad, narrow = inputs
        world = self.world
        robot = world.robot
        postures = np.ascontiguousarray(np.stack(self._postures_of(parent, params)))
        status, qs, ks, dmins, n_contact, contacts = _cell_kernel.neighbour_cells(
            np.ascontiguousarray(parent.q, dtype=float), positions, postures,
            np.ascontiguousarray(robot.q_lower, dtype=float), np.ascontiguousarray(robot.q_upper, dtype=float),
            IK_TOL_M, IK_ITERATIONS, IK_POSTURE_WEIGHT, IK_DAMPING, IK_STEP_LIMIT_RAD, STALL_RATIO,
            STALL_ITERATIONS, MAX_IK_JUMP_RAD, fractions, float(params.d_i_m), d_s, ids, n_ids, chain, broad, narrow)
        e = self.q_goal - qs
        h_raw = (np.sqrt(np.einsum("ci,ci->c", e, e)) / self.norm0).tolist()  # eq. 11 before the cap
        tabu_cell = self._tabu(positions, tabu, params)
        ks_l, d_l = ks.tolist(), dmins.tolist()
        out = []
        for i, (off, st) in enumerate(zip(offsets, status.tolist())):
            position = positions[i]
            if st == _cell_kernel.FREE:
                g, h, F = cost(ks_l[i], h_raw[i], zeta)
                out.append(Cell(off, position, qs[i], TABU if tabu_cell[i] else FREE, ks_l[i], g, h, F, d_l[i],
                                parent.offset))
            elif st == _cell_kernel.COLLISION:
                q = qs[i]
                n_touch = int(n_contact[i])
                if n_touch > _cell_kernel.MAX_CONTACTS:
                    k, dmin, _, g, h, _ = self.evaluate(q, params, zeta)
                else:
                    k, dmin = ks_l[i], self._with_contacts(q, d_l[i], contacts[i, :n_touch].tolist())
                    g, h, _ = cost(k, h_raw[i], zeta)
                out.append(Cell(off, position, q, COLLISION, k, g, h, math.inf, dmin, parent.offset))
            elif st == _cell_kernel.UNREACHABLE:
                out.append(Cell(off, position, None, UNREACHABLE, 0, 0.0, 1.0, math.inf, math.nan, parent.offset))
            else:
                out.append(self._cell(off, position, parent, params, tabu, zeta))
        return out

    def search(self, q: np.ndarray, params: PlannerParams, *, tabu: list[np.ndarray] | None = None,
               deadline: float | None = None, min_level: int = 1) -> GraphSearch:
        """``min_level`` > 1: a sub-goal must lie at least that many cells away (a dead-lock that recurred
        where an earlier, nearer sub-goal led back to it asks for a bigger graph)."""
        t0 = time.perf_counter()
        deadline = deadline if deadline is not None else t0 + params.graph_time_budget_s
        tabu = np.array(tabu, dtype=float).reshape(-1, 3) if tabu is not None and len(tabu) else np.zeros((0, 3))
        self._seed_key = None  # offsets name cells of this search only
        p0 = self.world.ee_position(q)
        zeta = effective_zeta(params, min(1.0, self.h_ratio(q)))
        inputs = self._kernel_inputs(params)
        k0, d0, _, g0, h0, F0 = self.evaluate(q, params, zeta, inputs=inputs)
        centre = Cell((0, 0, 0), p0, np.array(q), CENTRE, k0, g0, h0, F0, d0)
        spacing = params.graph_cell_m
        cells: dict[tuple[int, int, int], Cell] = {}
        cap = params.graph_max_level

        def key(c: Cell) -> tuple[float, float]:
            return (c.F, c.h)  # ties go to the smaller h

        def better(c: Cell) -> bool:
            return c.usable and c.F < F0 and c.level >= min_level

        def result(chosen: Cell | None, level: int, reason: str) -> GraphSearch:
            path: list[Cell] = []
            c = chosen
            while c is not None and c.offset != (0, 0, 0):
                path.append(c)
                c = cells.get(c.parent) if c.parent != (0, 0, 0) else None
            return GraphSearch(centre, tuple(cells.values()), chosen, tuple(reversed(path)), level, spacing, zeta,
                               reason, time.perf_counter() - t0)

        checks = [0]

        def pick(candidates: list[Cell]) -> Cell | None:
            for c in sorted(candidates, key=key):
                if self.accept is None:
                    return c
                if checks[0] >= self.max_accept_checks:
                    return None
                checks[0] += 1
                if self.accept(c):
                    return c
            return None


        def expand(parent: Cell, level: int) -> tuple[list[Cell], bool]:
            """Evaluate the unseen neighbours of ``parent`` within ``level``; (new cells, pruned by the level).
            The budgets are checked before each cell, or, compiled, before each parent's batch of cells (the
            cell budget exactly: the batch stops at it; the clock may run over by one batch, about a ms)."""
            new, pruned = [], False
            todo = []
            o0, o1, o2 = parent.offset
            if len(cells) == (2 * level + 1) ** 3 - 1:  # every cell within the level evaluated: nothing new; a
                # neighbour lies beyond the level exactly when the parent is on the level's boundary
                return new, max(abs(o0), abs(o1), abs(o2)) == level
            for d0, d1, d2 in _NEIGHBOURS:
                off = (o0 + d0, o1 + d1, o2 + d2)
                if off in cells or off == (0, 0, 0):
                    continue
                if abs(off[0]) > level or abs(off[1]) > level or abs(off[2]) > level:
                    pruned = True
                    continue
                if inputs is None:
                    if time.perf_counter() > deadline:
                        raise TimeoutError("time")
                    if params.graph_max_cells and len(cells) >= params.graph_max_cells:
                        raise TimeoutError("cells")
                    c = self._cell(off, p0 + spacing * np.array(off), parent, params, tabu, zeta)
                    cells[off] = c
                    new.append(c)
                else:
                    todo.append(off)
            if todo:
                if time.perf_counter() > deadline:
                    raise TimeoutError("time")
                room = params.graph_max_cells - len(cells) if params.graph_max_cells else len(todo)
                if room <= 0:
                    raise TimeoutError("cells")
                batch = todo[:room]
                positions = p0 + spacing * np.array(batch, dtype=float)
                for c in self._cells_compiled(batch, positions, parent, params, tabu, zeta, inputs):
                    cells[c.offset] = c
                    new.append(c)
                if len(batch) < len(todo):
                    raise TimeoutError("cells")
            return new, pruned

        counter = itertools.count()
        open_list: list[tuple[float, float, int, Cell]] = []
        waiting: list[Cell] = []  # free cells with neighbours beyond the current level
        level = 1
        try:
            # Level 1: the paper's 26 cells, all evaluated, the best better than the centre chosen.
            new, _ = expand(centre, 1)
            chosen = pick([c for c in new if better(c)])
            if chosen is not None:
                return result(chosen, 1, "found")
            for c in new:
                if c.passable:
                    heapq.heappush(open_list, (c.F, c.h, next(counter), c))
            # Bigger graphs: best-first growth, one level at a time, everything evaluated so far reused.
            while True:
                while open_list:
                    _, _, _, u = heapq.heappop(open_list)
                    new, pruned = expand(u, level)
                    if pruned:
                        waiting.append(u)
                    chosen = pick([c for c in new if better(c)])
                    if chosen is not None:
                        return result(chosen, level, "found")
                    for c in new:
                        if c.passable:
                            heapq.heappush(open_list, (c.F, c.h, next(counter), c))
                if not waiting:
                    return result(None, level, f"no cell better than the dead-lock: every reachable cell "
                                               f"searched (level {level})")
                if cap and level >= cap:
                    return result(None, level, f"no cell better than the dead-lock up to level {cap}")
                level += 1
                for u in waiting:
                    heapq.heappush(open_list, (u.F, u.h, next(counter), u))
                waiting = []
        except TimeoutError as exc:
            if str(exc) == "cells":
                return result(None, level, f"graph search budget exhausted ({params.graph_max_cells} cells, "
                                           f"level {level})")
            return result(None, level, f"graph search time budget exhausted ({params.graph_time_budget_s:g} s, "
                                       f"level {level}, {len(cells)} cells)")
