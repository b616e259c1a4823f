"""Immutable snapshots of the stepper: what one iteration did, for the CLI, the benchmark and the GUI."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench._records import fast_frozen

MOVING, DEADLOCK, GRAPH_SEARCH, SUBGOAL, REACHED, FAILED = (
    "moving", "dead-lock", "graph search", "sub-goal", "reached", "failed")
MODES = (MOVING, DEADLOCK, GRAPH_SEARCH, SUBGOAL, REACHED, FAILED)


def sealed_array(a: np.ndarray, dtype=float) -> np.ndarray:
    """``a`` itself made read-only, without a copy, when it is an array of ``dtype`` built for this iteration
    that nothing writes afterwards (the stepper's pair and facet-vector arrays); otherwise ``frozen_array``."""
    if type(a) is np.ndarray and a.dtype == dtype:
        a.flags.writeable = False
        return a
    return frozen_array(a, dtype)


def frozen_array(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` as ``dtype`` (the snapshot owns it: later writes to ``a`` do not show)."""
    if type(a) is np.ndarray and a.dtype == dtype:
        out = a.copy()  # the common case, without np.array's conversion machinery
    else:
        out = np.array(a, dtype=dtype, copy=True)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class PairView:
    names: tuple[str, str]
    kind: str
    d_m: float
    alpha: float
    p1: np.ndarray
    p2: np.ndarray
    normal: np.ndarray
    feature: str  # face, edge, vertex, smooth or "" for robot/robot pairs


@dataclass(frozen=True)
class VectorView:
    pair: int
    origin: np.ndarray
    v: np.ndarray
    score_m: float
    chosen: bool


@fast_frozen
@dataclass(frozen=True)
class CellView:
    offset: tuple[int, int, int]  # integer grid offset from the dead-lock cell, in units of ``spacing_m``
    position: np.ndarray  # end-effector target, world, m
    status: str  # free, collision, unreachable, tabu, centre
    k: int  # active constraints at the cell (eq. 10)
    g: float  # eq. 10
    h: float  # eq. 11
    F: float  # eq. 9 (inf unless free)
    chosen: bool
    level: int = 1  # the graph level that evaluated the cell
    min_distance_m: float = float("nan")
    q: np.ndarray | None = None  # the cell's configuration (IK), rad; None when unreachable or tabu


@fast_frozen
@dataclass(frozen=True)
class GraphView:
    """One local-graph search (section 3.2-3.4). ``cells`` holds the centre and every cell evaluated, over all
    levels (level 1 first: the paper's 26 neighbours); ``level`` is the last level searched."""

    level: int
    spacing_m: float
    centre: np.ndarray
    centre_F: float
    cells: tuple[CellView, ...]
    reason: str
    elapsed_ms: float
    iteration: int = 0  # the iteration that built the graph
    extent_m: float = 0.0  # half-width of the region searched, m
    path: tuple[int, ...] = ()  # A* path, indices into ``cells``, from the centre to the chosen cell

    @property
    def level1(self) -> tuple[CellView, ...]:
        """The paper's 26 neighbour cells of the first level (the centre excluded)."""
        return tuple(c for c in self.cells if c.level == 1 and c.status != "centre")


@fast_frozen
@dataclass(frozen=True)
class DetectorView:
    """The dead-lock detector's figures at one iteration (section 3.1 and its additions)."""

    window: int  # iterations remembered
    path_rad: float  # path travelled over the window, rad
    net_rad: float  # net displacement over the window, rad
    mean_step_rad: float
    no_progress_iterations: int  # iterations since the distance to the target last improved
    same_constraints_iterations: int  # iterations with an unchanged set of active constraints
    verdict: str | None  # "stall", "zigzag", "no progress", "same constraints", ... or None


@dataclass(frozen=True)
class EscapeView:
    """What a method beyond the paper remembers (drawn live by the GUI): sub-goal configurations (ghost arms),
    remembered dead-locks, and a tree or roadmap of constraints-method runs (end-effector positions)."""

    subgoals_q: tuple[np.ndarray, ...] = ()  # configurations, rad
    deadlocks: tuple[tuple[float, float, float], ...] = ()  # end-effector positions, m
    nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) end-effector positions, m
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), int))  # (E, 2) node indices
    node_tree: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (K,) 0 start tree, 1 goal tree
    stage: str = ""  # what the method is doing now


@fast_frozen
@dataclass(frozen=True)
class Event:
    iteration: int
    kind: str  # deadlock, graph, subgoal, subgoal_reached, subgoal_abandoned, qp_relaxed, reached, failed
    message: str
    position: tuple[float, float, float] | None = None  # end-effector, m


@fast_frozen
@dataclass(frozen=True)
class Snapshot:
    """One iteration. Pair and vector data are read-only arrays (one row each); ``pairs`` and ``vectors`` give
    the same as small view objects."""

    iteration: int
    mode: str
    q: np.ndarray
    target: np.ndarray  # the goal being followed (the real goal or a sub-goal)
    ee_position: np.ndarray
    pair_names: tuple[tuple[str, str], ...]
    pair_kind: tuple[str, ...]
    pair_d: np.ndarray  # (N,) m
    pair_alpha: np.ndarray  # (N,) eq. 7 weight
    pair_p1: np.ndarray  # (N, 3) robot-side witness points, m
    pair_p2: np.ndarray  # (N, 3) other-side witness points, m
    pair_n: np.ndarray  # (N, 3)
    vec_pair: np.ndarray  # (M,) pair row of each V_i
    vec_origin: np.ndarray  # (M, 3) m
    vec_v: np.ndarray  # (M, 3) m
    vec_score: np.ndarray  # (M,) m
    vec_chosen: np.ndarray  # (M,) bool
    graph: GraphView | None
    events: tuple[Event, ...]  # events of this iteration
    min_distance_m: float
    step_rad: float  # norm of this iteration's dq
    timings_ms: dict = field(default_factory=dict)  # proximity, facet, qp, graph, total
    reason: str = ""  # why the plan ended (reached / failed)
    pair_binding: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (N,) row binds at the goal-step QP
    pair_switched: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (N,) pair enters the eq. 7 blend
    vec_weight: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) eq. 7 weight (1 - alpha)/N of V_i's pair
    detector: DetectorView | None = None
    graph_iteration: int = 0  # iteration of the graph in ``graph`` (0: no graph this iteration)
    escape: EscapeView | None = None  # methods beyond the paper only
    method: str = ""

    @property
    def done(self) -> bool:
        return self.mode in (REACHED, FAILED)

    @property
    def n_active(self) -> int:
        return len(self.pair_names)

    @property
    def is_graph_iteration(self) -> bool:
        return self.graph is not None

    @property
    def pairs(self) -> tuple[PairView, ...]:
        return tuple(PairView(self.pair_names[i], self.pair_kind[i], float(self.pair_d[i]), float(self.pair_alpha[i]),
                              self.pair_p1[i], self.pair_p2[i], self.pair_n[i], "") for i in range(self.n_active))

    @property
    def vectors(self) -> tuple[VectorView, ...]:
        return tuple(VectorView(int(self.vec_pair[i]), self.vec_origin[i], self.vec_v[i], float(self.vec_score[i]),
                                bool(self.vec_chosen[i])) for i in range(len(self.vec_pair)))
