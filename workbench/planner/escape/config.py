"""Parameters of the ``escape`` method (beyond the paper).

The ones a user tunes are also ``PlannerParams`` fields named ``escape_<name>`` (the page and ``--set`` reach
them there); their defaults are read from those fields, the one source, and ``from_planner_params`` carries a
plan's values over. The others are set here, or by passing an ``EscapeParams`` to ``EscapeStepper``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

from workbench.planner.params import PlannerParams

_PLANNER_DEFAULTS = {f.name: f.default for f in fields(PlannerParams)}


def _planner_default(name: str):
    """The default of ``PlannerParams.escape_<name>``."""
    return _PLANNER_DEFAULTS["escape_" + name]


@dataclass(frozen=True)
class EscapeParams:
    # Stage 1: one local run start -> goal (most of the paper's successes are fast)
    direct_iterations: int = _planner_default("direct_iterations")  # iteration budget of the first run
    straight_first: bool = True  # before the direct run and each connect run: the certified straight segment
    straight_queries: int = 60  # at most this many distance queries for such a segment (then: a run)
    # Stage 2: bidirectional tree whose edges are constraints-method runs
    extend_iterations: int = _planner_default("extend_iterations")  # a run toward a sample: at most this many
    connect_iterations: int = _planner_default("connect_iterations")  # a run from the other tree toward the new node
    node_every: int = 5  # a run adds a tree node every this many iterations (and at its end)
    stall_window: int = _planner_default("stall_window")  # a run ends when, over this many iterations, ...
    stall_progress_ratio: float = 0.25  # ... the distance to its target fell by less than ratio x window x step
    # probability of sampling around a remembered dead-lock (Barraquand-Latombe)
    deadlock_bias: float = _planner_default("deadlock_bias")
    deadlock_radius_rad: float = 0.3  # first sampling radius around a dead-lock, rad per joint
    deadlock_radius_growth: float = 1.5  # the radius grows by this factor each time that dead-lock is used
    deadlock_merge_rad: float = 0.15  # a new dead-lock this close (max |dq|) to a remembered one is the same one
    max_total_iterations: int = 200_000  # whole plan (the time budget usually ends it first)
    check_margin_m: float = 0.003  # a certified straight segment keeps at least this clearance everywhere
    certify_queries: int = 0  # > 0: a segment whose certification needs more distance queries counts as blocked
    qp_solver: str = ""  # the runs' QP solver ("": PlannerParams.qp_solver, the compiled projection)
    facet: bool = False  # use the paper's eq. 7-8 two-displacement step inside runs
    seed: int = 1

    def replace(self, **changes) -> "EscapeParams":
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_planner_params(cls, params, base: "EscapeParams | None" = None) -> "EscapeParams":
        base = base or cls()
        changes = {}
        for f in fields(cls):
            v = getattr(params, "escape_" + f.name, None)
            if v is not None:
                changes[f.name] = v
        return dataclasses.replace(base, **changes) if changes else base
