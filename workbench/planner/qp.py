"""The step QP: minimise 1/2 ||dq - dq_des||^2 (eq. 3) subject to stacked rows G dq <= h and bounds.

Every solve's status is checked. An infeasible problem (pairs already inside d_s pulling in incompatible
directions) is relaxed: a slack s >= 0 per row, G dq - s <= h, with cost RELAX_WEIGHT/2 ||s||^2, which is
always feasible and returns the step that violates the rows least; the caller records a ``qp_relaxed`` event.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers

from workbench.errors import NoSolutionFound

RELAX_WEIGHT = 1e4


@dataclass(frozen=True)
class StepSolution:
    dq: np.ndarray
    relaxed: bool
    solver: str
    max_violation: float  # largest row violation of the returned step (0 unless relaxed), m or rad


def _solve(P, qv, G, h, lb, ub, solver: str) -> np.ndarray | None:
    problem = qpsolvers.Problem(P, qv, G if G.shape[0] else None, h if G.shape[0] else None, lb=lb, ub=ub)
    sol = qpsolvers.solve_problem(problem, solver=solver)
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return None
    return np.asarray(sol.x)


def solve_step(dq_des: np.ndarray, G: np.ndarray, h: np.ndarray, lb: np.ndarray, ub: np.ndarray,
               *, solver: str = "piqp", feasibility_tol: float = 1e-6) -> StepSolution:
    nv = dq_des.shape[0]
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(h))):
        # A solver may silently drop a NaN row; a constraint must never vanish that way.
        raise NoSolutionFound("non-finite constraint row (numerical fault upstream)")
    dq_des = np.nan_to_num(dq_des, nan=0.0, posinf=0.0, neginf=0.0)
    dq_des = np.clip(dq_des, lb, ub)
    if G.shape[0] == 0:
        return StepSolution(dq_des, False, "none", 0.0)
    P = np.eye(nv)
    x = _solve(P, -dq_des, G, h, lb, ub, solver)
    if x is not None and np.all(G @ x - h <= feasibility_tol):
        return StepSolution(np.clip(x, lb, ub), False, solver, 0.0)
    # Relaxation: variables [dq, s].
    m = G.shape[0]
    P2 = np.zeros((nv + m, nv + m))
    P2[:nv, :nv] = np.eye(nv)
    P2[nv:, nv:] = RELAX_WEIGHT * np.eye(m)
    q2 = np.concatenate([-dq_des, np.zeros(m)])
    G2 = np.hstack([G, -np.eye(m)])
    lb2 = np.concatenate([lb, np.zeros(m)])
    ub2 = np.concatenate([ub, np.full(m, 1e6)])
    x2 = _solve(P2, q2, G2, h, lb2, ub2, solver)
    if x2 is None:
        raise NoSolutionFound(f"QP ({solver}) found no step even after relaxation ({m} rows)")
    dq = np.clip(x2[:nv], lb, ub)
    return StepSolution(dq, True, solver, float(max(0.0, np.max(G @ dq - h))))
