"""One typed object with every planner parameter. The GUI may swap it between two steps."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

from workbench.errors import ParameterError
from workbench.planner.methods import method_names

METHODS = method_names()  # the registry of workbench/planner/methods.py
QP_SOLVERS = ("piqp", "daqp")


@dataclass(frozen=True)
class PlannerParams:
    # Velocity damper (eq. 4-5). The paper used d_i = 0.30 m, d_s = 0.05 m on a large industrial arm;
    # the defaults are scaled by about 1/3 to a Panda-sized arm.
    xi_m: float = 0.02  # xi: convergence coefficient, metres per iteration (dt = 1 iteration)
    d_i_m: float = 0.10  # influence distance: a pair closer than this yields a constraint row
    d_s_m: float = 0.015  # security distance: no pair may come closer
    zeta: float = 1.0  # eq. 10: g = exp(-zeta / k)
    step_rad: float = 0.05  # largest joint displacement in one iteration (eq. 3, 6), rad
    max_iterations: int = 3000
    time_budget_s: float = 20.0  # wall-clock budget of a whole plan
    goal_tolerance_rad: float = 1e-3  # reached when max |q - q_f| is below this
    # Joint-position limits as dampers (same law as eq. 4, in joint space).
    joint_d_i_rad: float = 0.10
    joint_d_s_rad: float = 0.01
    joint_xi_rad: float = 0.05  # rad per iteration
    # Two-displacement step (eq. 7-8)
    facet_step_m: float = 0.03  # length of the facet-switch displacement dx_i at the witness point, m
    facet_null_space_goal: float = 1.0  # weight of the goal step in the null space of J added to dq_i (0: eq. 8)
    jacobian_damping: float = 1e-4  # lambda^2 in J^T (J J^T + lambda^2 I)^-1 (eq. 8), m^2
    # Zig-zag / stall detection (section 3.1)
    zigzag_window: int = 12  # iterations remembered
    zigzag_net_ratio: float = 0.15  # dead-lock when net motion over the window < ratio x path travelled
    stall_step_ratio: float = 0.05  # stall when the mean step is below ratio x step_rad
    progress_window: int = 80  # dead-lock when the distance to the target has not improved in this many steps
    progress_min_rad: float = 0.05  # ... by at least this much
    # Local graph (section 3.2-3.4)
    graph_cell_m: float = 0.06  # spacing of the 3x3x3 graph around the end-effector, m
    graph_max_level: int = 3  # level L has (2L+1)^3 cells, bigger extent and finer spacing
    graph_time_budget_s: float = 1.0  # per dead-lock
    graph_tabu_radius_m: float = 0.03  # cells this close to an earlier dead-lock or sub-goal are skipped
    graph_goal_pull_rad: float = 0.25  # a cell's IK redundancy moves at most this far toward q_f (rad/joint)
    subgoal_tolerance_rad: float = 0.03  # sub-goal reached when max |q - q_sub| is below this
    subgoal_max_iterations: int = 150  # give up on a sub-goal after this many iterations
    max_deadlocks: int = 60
    # lookahead (beyond the paper): a candidate sub-goal must let the constraints method progress from it
    lookahead_iterations: int = 25  # length of the trial run from a candidate cell
    lookahead_progress: float = 0.2  # required progress toward q_f, as a fraction of iterations x step_rad
    lookahead_candidates: int = 6  # candidates tried per graph level
    # APF (Khatib) baseline
    apf_eta: float = 0.002  # repulsive gain, m^3 per iteration
    # Solver
    qp_solver: str = "piqp"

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
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    raise ParameterError(f"parameter {f.name}: must be a positive integer (got {v!r})")
        if self.d_s_m >= self.d_i_m:
            raise ParameterError(f"parameter d_s_m: the security distance must be below d_i_m "
                                 f"(got d_s_m={self.d_s_m!r}, d_i_m={self.d_i_m!r})")
        if self.joint_d_s_rad >= self.joint_d_i_rad:
            raise ParameterError(f"parameter joint_d_s_rad: must be below joint_d_i_rad (got {self.joint_d_s_rad!r})")
        for name in ("xi_m", "step_rad", "graph_cell_m", "joint_xi_rad"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"parameter {name}: must be positive (got {getattr(self, name)!r})")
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
        for key, value in mapping.items():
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
            typ = self.field_type(ALIASES.get(key, key))
            try:
                mapping[key] = typ(raw) if typ is not str else raw
            except ValueError:
                raise ParameterError(f"--set {key}: expected {typ.__name__} (got {raw!r})") from None
        return self.with_mapping(mapping)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


ALIASES = {"xi": "xi_m", "d_i": "d_i_m", "d_s": "d_s_m", "step": "step_rad", "cell": "graph_cell_m",
           "time_budget": "time_budget_s", "iterations": "max_iterations"}
