"""Immutable snapshots of the stepper: what one iteration did, for the CLI, the benchmark and the GUI."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MOVING, DEADLOCK, GRAPH_SEARCH, SUBGOAL, REACHED, FAILED = (
    "moving", "dead-lock", "graph search", "sub-goal", "reached", "failed")
MODES = (MOVING, DEADLOCK, GRAPH_SEARCH, SUBGOAL, REACHED, FAILED)


def frozen_array(a, dtype=float) -> np.ndarray:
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


@dataclass(frozen=True)
class CellView:
    offset: tuple[int, int, int]
    position: np.ndarray
    status: str
    k: int
    g: float
    h: float
    F: float
    chosen: bool


@dataclass(frozen=True)
class GraphView:
    level: int
    spacing_m: float
    centre: np.ndarray
    centre_F: float
    cells: tuple[CellView, ...]
    reason: str
    elapsed_ms: float


@dataclass(frozen=True)
class Event:
    iteration: int
    kind: str  # deadlock, graph, subgoal, subgoal_reached, subgoal_abandoned, qp_relaxed, reached, failed
    message: str
    position: tuple[float, float, float] | None = None  # end-effector, m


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

    @property
    def done(self) -> bool:
        return self.mode in (REACHED, FAILED)

    @property
    def n_active(self) -> int:
        return len(self.pair_names)

    @property
    def pairs(self) -> tuple[PairView, ...]:
        return tuple(PairView(self.pair_names[i], self.pair_kind[i], float(self.pair_d[i]), float(self.pair_alpha[i]),
                              self.pair_p1[i], self.pair_p2[i], self.pair_n[i], "") for i in range(self.n_active))

    @property
    def vectors(self) -> tuple[VectorView, ...]:
        return tuple(VectorView(int(self.vec_pair[i]), self.vec_origin[i], self.vec_v[i], float(self.vec_score[i]),
                                bool(self.vec_chosen[i])) for i in range(len(self.vec_pair)))
