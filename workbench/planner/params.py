"""One typed object with every planner parameter. The GUI may swap it between two steps."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

from workbench.errors import ParameterError
from workbench.model.reach import REACH_MARGIN_M
from workbench.planner.methods import method_names

METHODS = method_names()  # the registry of workbench/planner/methods.py
QP_SOLVERS = ("active_set", "daqp", "piqp")
FACET_READINGS = ("binding", "active")
CHOICES = {"facet_reading": FACET_READINGS, "graph_collision_rule": ("pair", "global"),
           "subgoal_path": ("cells", "last"), "shortcut": ("on", "off")}
# Integer parameters for which 0 means "switched off".
ZERO_IS_OFF = ("shortcut_attempts", "shortcut_queries", "shortcut_run_iterations", "shortcut_seed", "graph_max_cells", "graph_recurrence_levels", "graph_segment_checks", "same_constraints_window", "progress_window", "graph_max_level", "subgoal_max_iterations",
               "max_deadlocks")

# Presets: named groups of parameter values (``--set preset=paper``, the GUI's preset dropdown).
PRESETS: dict[str, dict[str, Any]] = {
    "default": {},  # filled below: the defaults of every parameter a preset sets, so "default" undoes "paper"
    # The paper's literal reading of everything: eq. 8 as printed (no null-space term), eq. 7 over every pair
    # within d_i, dead-lock = zig-zag/stall or an unchanged set of active constraints, a graph that grows until
    # its time budget, and none of our additions (no progress detector, no tabu, no sub-goal abandon, no cap).
    "paper": {"facet_reading": "active", "facet_null_space_goal": 0.0, "same_constraints_window": 12,
              "progress_window": 0, "graph_tabu_radius_m": 0.0, "subgoal_max_iterations": 0, "max_deadlocks": 0,
              "graph_max_level": 0, "zeta_goal_boost": 0.0, "graph_segment_checks": 0, "graph_recurrence_levels": 0, "graph_max_cells": 0,
              "graph_time_budget_s": 1.0},
}


@dataclass(frozen=True)
class PlannerParams:
    # Velocity damper (eq. 4-5). The paper used d_i = 0.30 m, d_s = 0.05 m on a large industrial arm;
    # the defaults are scaled by about 1/3 to a Panda-sized arm.
    xi_m: float = 0.02  # xi: convergence coefficient, metres per iteration (dt = 1 iteration)
    d_i_m: float = 0.10  # influence distance: a pair closer than this yields a constraint row
    d_s_m: float = 0.015  # security distance: no pair may come closer
    zeta: float = 1.0  # eq. 10: g = exp(-zeta / k)
    step_rad: float = 0.05  # largest joint displacement in one iteration (eq. 3, 6), rad
    max_iterations: int = 10000  # per plan; a backstop: time_budget_s is the plan's budget (3000 cut off box plans that reach at 3100-3700)
    time_budget_s: float = 20.0  # wall-clock budget of a whole plan
    goal_tolerance_rad: float = 1e-3  # reached when max |q - q_f| is below this
    # Joint-position limits as dampers (same law as eq. 4, in joint space).
    joint_d_i_rad: float = 0.10
    joint_d_s_rad: float = 0.01
    joint_xi_rad: float = 0.05  # rad per iteration
    # Two-displacement step (eq. 7-8)
    facet_reading: str = "binding"  # eq. 7's "active constraints": "binding" QP rows, or "active" (d < d_i, 2.2)
    facet_step_m: float = 0.03  # length of the facet-switch displacement dx_i at the witness point, m
    facet_null_space_goal: float = 1.0  # weight of the goal step in the null space of J added to dq_i (0: eq. 8)
    jacobian_damping: float = 1e-4  # lambda^2 in J^T (J J^T + lambda^2 I)^-1 (eq. 8), m^2
    # Dead-lock detection (section 3.1)
    zigzag_window: int = 12  # iterations remembered
    zigzag_net_ratio: float = 0.15  # dead-lock when net motion over the window < ratio x path travelled
    stall_step_ratio: float = 0.05  # stall when the mean step is below ratio x step_rad
    same_constraints_window: int = 0  # 2.2/3.1: dead-lock when the active set is unchanged this long (0: off)
    # Additions to the paper (each switchable; ``preset=paper`` switches all off)
    progress_window: int = 80  # dead-lock when the distance to the target has not improved in this many steps (0: off)
    progress_min_rad: float = 0.05  # ... by at least this much
    # Local graph (section 3.2-3.4)
    graph_cell_m: float = 0.06  # spacing of the 3x3x3 graph around the end-effector, m
    graph_max_level: int = 0  # cap on the graph's growth, level L spans +-L cells (0: grow until the time budget)
    graph_max_cells: int = 4000  # per dead-lock: cells evaluated before the search reports failure (0: time only)
    graph_time_budget_s: float = 2.0  # per dead-lock, s (3.4: "when a given amount of time has passed out"): outer limit
    graph_tabu_radius_m: float = 0.03  # addition: cells this close to an earlier dead-lock or sub-goal are skipped (0: off)
    graph_segment_checks: int = 4  # addition: points checked between a cell and its parent (0: the cell only)
    graph_collision_rule: str = "pair"  # a cell collides below the stepper's per-pair d_s ("pair") or d_s_m ("global")
    subgoal_path: str = "cells"  # drive the A* path cell by cell ("cells") or straight to its last cell ("last")
    graph_recurrence_levels: int = 1  # addition: a recurring dead-lock needs a sub-goal this many levels further (0: off)
    graph_goal_pull_rad: float = 0.25  # a cell's IK redundancy moves at most this far toward q_f (rad/joint)
    zeta_goal_boost: float = 0.0  # 3.3: zeta x (1 + boost (1 - h/zeta_goal_h)) when h < zeta_goal_h (0: off)
    zeta_goal_h: float = 0.3  # h (eq. 11) below which the robot counts as close to the goal
    subgoal_tolerance_rad: float = 0.03  # sub-goal reached when max |q - q_sub| is below this
    subgoal_max_iterations: int = 150  # addition: give up on a sub-goal after this many iterations (0: never)
    max_deadlocks: int = 60  # addition: a plan ends after this many dead-locks (0: no cap)
    # lookahead (beyond the paper): a candidate sub-goal must let the constraints method progress from it
    lookahead_iterations: int = 25  # length of the trial run from a candidate cell
    lookahead_progress: float = 0.2  # required progress toward q_f, as a fraction of iterations x step_rad
    lookahead_candidates: int = 6  # candidates tried per graph level
    # escape (beyond the paper, workbench/planner/escape/config.py has the rest, with the same defaults)
    escape_direct_iterations: int = 150  # iteration budget of the first local run start -> goal
    escape_extend_iterations: int = 8  # a tree run toward a sample: at most this many iterations
    escape_connect_iterations: int = 60  # a run from the other tree toward the new node
    escape_stall_window: int = 5  # a run is stalled when it progressed too little over this many iterations
    escape_deadlock_bias: float = 0.35  # probability of sampling around a remembered dead-lock
    # The shortcut stage (shortcut.py): every method's path before export, certified straight segments
    shortcut: str = "on"  # "off": export the planner's own path
    shortcut_attempts: int = 80  # random shortcuts between two points of the path, after the whole-path segment
    shortcut_queries: int = 200  # distance queries the whole stage may spend (0: unbounded)
    shortcut_margin_m: float = 0.003  # every new segment keeps at least this clearance (certified), m
    shortcut_run_iterations: int = 800  # the bending pass: local-run iterations the stage may spend (0: off);
    # a bend keeps each pair's security distance at its configurations, the damper's guarantee (not certified)
    shortcut_run_iterations_per_rad: float = 200.0  # ... and at most this many per rad of the path's excess over
    # the straight line start -> goal (a nearly straight path spends next to nothing)
    shortcut_seed: int = 1  # the random shortcuts' generator
    # APF (Khatib) baseline
    apf_eta: float = 0.002  # repulsive gain, m^3 per iteration
    # Solver
    qp_solver: str = "active_set"  # compiled dual active set (qp.py), "daqp" (the library's) or "piqp" (interior point)

    def __post_init__(self) -> None:
        self.validate()


    def validate(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("float", float):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ParameterError(f"parameter {f.name}: must be a finite number (got {v!r})")
                if v < 0:
                    raise ParameterError(f"parameter {f.name}: must not be negative (got {v!r})")
            elif f.type in ("int", int):
                low = 0 if f.name in ZERO_IS_OFF else 1
                if isinstance(v, bool) or not isinstance(v, int) or v < low:
                    what = "a non-negative integer (0: off)" if low == 0 else "a positive integer"
                    raise ParameterError(f"parameter {f.name}: must be {what} (got {v!r})")
        if self.d_s_m >= self.d_i_m:
            raise ParameterError(f"parameter d_s_m: the security distance must be below d_i_m "
                                 f"(got d_s_m={self.d_s_m!r}, d_i_m={self.d_i_m!r})")
        if self.d_i_m > REACH_MARGIN_M:
            raise ParameterError(f"parameter d_i_m: at most {REACH_MARGIN_M} m (the world leaves out obstacles "
                                 f"beyond the robot's reach plus that; got {self.d_i_m!r})")
        if self.joint_d_s_rad >= self.joint_d_i_rad:
            raise ParameterError(f"parameter joint_d_s_rad: must be below joint_d_i_rad (got {self.joint_d_s_rad!r})")
        for name in ("xi_m", "step_rad", "graph_cell_m", "joint_xi_rad"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"parameter {name}: must be positive (got {getattr(self, name)!r})")
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ParameterError(f"parameter {name}: {getattr(self, name)!r} is not one of {', '.join(allowed)}")
        if self.qp_solver not in QP_SOLVERS:
            raise ParameterError(f"parameter qp_solver: unknown solver {self.qp_solver!r} (one of {QP_SOLVERS})")

    def replace(self, **changes: Any) -> "PlannerParams":
        return dataclasses.replace(self, **changes)

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def field_type(cls, name: str) -> type:
        for f in fields(cls):
            if f.name == name:
                return {"float": float, "int": int, "str": str}.get(f.type, f.type)  # type: ignore[arg-type]
        raise ParameterError(f"unknown parameter {name!r} (known: {', '.join(cls.names())})")

    def with_mapping(self, mapping: Mapping[str, Any]) -> "PlannerParams":
        """Apply overrides; accepts short names (xi, d_i, d_s, step) as aliases."""
        changes: dict[str, Any] = {}
        if "preset" in mapping:  # a preset first, explicit values on top of it
            preset = mapping["preset"]
            if preset not in PRESETS:
                raise ParameterError(f"parameter preset: unknown preset {preset!r} (one of {', '.join(PRESETS)})")
            changes.update(PRESETS[preset])
        for key, value in mapping.items():
            if key == "preset":
                continue
            name = ALIASES.get(key, key)
            typ = self.field_type(name)
            if typ is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if typ is int and isinstance(value, float) and value.is_integer():
                value = int(value)
            if not isinstance(value, typ) or isinstance(value, bool):
                raise ParameterError(f"parameter {name}: expected {typ.__name__} (got {value!r})")
            changes[name] = value
        return self.replace(**changes)

    def with_strings(self, assignments: list[str]) -> "PlannerParams":
        """Parse ``NAME=VALUE`` strings from the command line."""
        mapping: dict[str, Any] = {}
        for text in assignments:
            if "=" not in text:
                raise ParameterError(f"--set {text!r}: expected NAME=VALUE")
            key, raw = (s.strip() for s in text.split("=", 1))
            if key == "preset":
                mapping[key] = raw
                continue
            typ = self.field_type(ALIASES.get(key, key))
            try:
                mapping[key] = typ(raw) if typ is not str else raw
            except ValueError:
                raise ParameterError(f"--set {key}: expected {typ.__name__} (got {raw!r})") from None
        return self.with_mapping(mapping)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def preset(cls, name: str, base: "PlannerParams | None" = None) -> "PlannerParams":
        return (base or cls()).with_mapping({"preset": name})

    def changed_from(self, other: "PlannerParams") -> dict[str, Any]:
        """The parameters whose value differs from ``other`` (e.g. the defaults), for run tables."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)}


ALIASES = {"xi": "xi_m", "d_i": "d_i_m", "d_s": "d_s_m", "step": "step_rad", "cell": "graph_cell_m",
           "time_budget": "time_budget_s", "iterations": "max_iterations",
           # the shortcut stage's budgets were escape's before the stage served every method
           "escape_shortcut_attempts": "shortcut_attempts", "escape_shortcut_queries": "shortcut_queries"}


def _fill_default_preset() -> None:
    base = PlannerParams()
    for values in list(PRESETS.values()):
        for name in values:
            PRESETS["default"].setdefault(name, getattr(base, name))


_fill_default_preset()
