"""The step QP: minimise 1/2 ||dq - dq_des||^2 (eq. 3) subject to stacked rows G dq <= h and bounds.

Every solve's status is checked. An infeasible problem (pairs already inside d_s pulling in incompatible
directions) is relaxed: a slack s >= 0 per row, G dq - s <= h, with cost RELAX_WEIGHT/2 ||s||^2, which is
always feasible and returns the step that violates the rows least; the caller records a ``qp_relaxed`` event.

The solvers are called directly, not through qpsolvers (whose per-call problem checks and set-up cost more
than the solve of a 7-variable QP):

  piqp  ``piqp.DenseSolver``, one per (variables, rows) shape and thread, set up once and then ``update()``d:
        the same solver with the same default settings as ``qpsolvers.solve_problem(..., solver="piqp")``,
        so it returns the same steps (checked bit for bit on the paper scenes' QPs).
  daqp  ``daqp.solve`` (dual active set; a one-shot call is already cheaper than piqp's update), the step
        bounds passed as DAQP's simple bounds. It agrees with piqp to piqp's tolerance (about 1e-4 rad at
        most on the paper scenes' QPs), so plans may differ in the last digits.
  active_set  (the default) ``_projection_kernel.project``: the same dual active-set idea compiled by numba
        for this QP's identity Hessian, about 1 µs a solve against DAQP's 4 µs plus 8 µs of its binding's
        per-call work. A problem it finds infeasible or cannot decide (nearly dependent rows, the iteration
        cap ``_PROJECTION_ITERATIONS``) goes to DAQP, and so does the relaxation below. tests/test_qp.py
        checks it against DAQP on 6,000 random problems, rank-deficient and infeasible ones included.
"""

from __future__ import annotations

import functools
import math
import threading
from typing import NamedTuple

import numpy as np

from workbench._arrays import writable as _writable
from workbench._numba import kernel_module
from workbench.errors import NoSolutionFound

RELAX_WEIGHT = 1e4
_NON_FINITE = "non-finite constraint row (numerical fault upstream)"
_NO_RESIDUAL = np.zeros(0)  # the residual of a problem without rows (never written)
SOLVERS = ("active_set", "daqp", "piqp")
_PROJECTION_ITERATIONS = 200  # active-set changes; a 7-variable step QP needs a handful
_INF = 1e30  # DAQP's infinity
_MAX_CACHED = 64  # piqp workspaces kept per thread (one per distinct (variables, rows) shape)
_local = threading.local()


class StepSolution(NamedTuple):  # a tuple: built twice per iteration, a frozen dataclass costs 2 µs more
    dq: np.ndarray
    relaxed: bool
    solver: str
    max_violation: float  # largest row violation of the returned step (0 unless relaxed), m or rad
    residual: np.ndarray  # (m,) G dq - h of the returned step, m or rad (<= 0 where a row is met; ~0 binds)


def _piqp_cache() -> dict:
    cache = getattr(_local, "piqp", None)
    if cache is None:
        cache = _local.piqp = {}
    return cache


def _solve_piqp(P, qv, G, h, lb, ub, key) -> np.ndarray | None:
    import piqp

    cache = _piqp_cache()
    solver = cache.get(key)
    if solver is None:
        solver = piqp.DenseSolver()
        solver.settings.verbose = False
        solver.setup(P, qv, None, None, G, None, h, lb, ub)
        if len(cache) >= _MAX_CACHED:
            cache.pop(next(iter(cache)))
        cache[key] = solver
    else:  # same shape and the same P for this key: only the data that moves
        solver.update(c=qv, G=G, h_u=h, x_l=lb, x_u=ub)
    status = solver.solve()
    if status != piqp.PIQP_SOLVED:
        cache.pop(key, None)  # a fresh workspace next time, whatever state the failure left
        return None
    return np.array(solver.result.x)


def _solve_daqp(P, qv, G, bupper, blower) -> np.ndarray | None:
    global _daqp_solve
    if _daqp_solve is None:
        from daqp import solve as _daqp_solve
    x, _, exitflag, _ = _daqp_solve(P, qv, G, bupper, blower)
    if exitflag <= 0:
        return None
    return np.asarray(x)


_daqp_solve = None  # daqp.solve, imported at the first solve
_project = None  # _projection_kernel.solve_step, imported with the first StepQP of that solver


@functools.lru_cache(maxsize=None)
def _minus_inf(m: int) -> np.ndarray:
    return np.full(m, -_INF)  # DAQP's lower bounds of m inequality rows (never written)


def _solve(P, qv, G, h, lb, ub, solver: str, key, daqp_bounds=None) -> np.ndarray | None:
    if solver == "piqp":
        x = _solve_piqp(P, qv, G, h, lb, ub, key)
    elif solver == "daqp":
        if daqp_bounds is None:
            daqp_bounds = _daqp_bounds(h, lb, ub)
        x = _solve_daqp(P, qv, G, *daqp_bounds)
    else:
        raise NoSolutionFound(f"unknown QP solver {solver!r} (one of {', '.join(SOLVERS)})")
    if x is None or not math.isfinite(float(x.sum())):
        return None
    return x


def _rows_finite(G: np.ndarray, h: np.ndarray) -> bool:
    """No NaN nor infinity in the rows (one sum each: a NaN or an infinity anywhere makes it non-finite)."""
    return math.isfinite(float(G.sum()) + float(h.sum()))


@functools.lru_cache(maxsize=None)
def _eye(n: int) -> np.ndarray:
    return np.eye(n)  # never written (DAQP wants a writable buffer)


def _daqp_bounds(h: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DAQP's (upper, lower) bound vectors: the simple bounds first, then the rows G dq <= h (no lower side)."""
    return np.concatenate((ub, h)), np.concatenate((lb, _minus_inf(h.shape[0])))


def _load_projection() -> None:
    """The compiled projection, or False when numba is missing or ``WORKBENCH_NO_NUMBA`` is set (then the
    ``active_set`` solver hands every problem to DAQP)."""
    global _project
    _project = False
    kernel = kernel_module("workbench.planner._projection_kernel")
    if kernel is not None:
        _project = kernel.solve_step


def prepare(solver: str) -> None:
    """Load what ``solver`` needs before the first solve (the stepper calls it when it is built): importing the
    compiled projection compiles it, or loads it from numba's cache, outside any plan's clock."""
    if solver == "active_set" and _project is None:
        _load_projection()


class StepQP:
    """The step QP of one iteration: minimise 1/2 ||dq - dq_des||^2 (eq. 3) subject to G dq <= h and
    lb <= dq <= ub. The rows are checked and laid out for the solver once; ``solve`` is then called for each
    desired step of the iteration (the goal step, then the eq. 7 blend), which share the rows."""

    __slots__ = ("G", "h", "lb", "ub", "solver", "m", "nv", "_key", "_daqp_bounds")

    def __init__(self, G: np.ndarray, h: np.ndarray, lb: np.ndarray, ub: np.ndarray, *, solver: str = "piqp"):
        m = G.shape[0]
        prepare(solver)
        if m and (not G.flags.c_contiguous or G.dtype != np.float64 or not G.flags.writeable):
            G = np.ascontiguousarray(G, dtype=float) if G.flags.writeable else np.array(G, dtype=float)
        if m and (not h.flags.c_contiguous or h.dtype != np.float64 or not h.flags.writeable):
            h = np.ascontiguousarray(h, dtype=float) if h.flags.writeable else np.array(h, dtype=float)
        # A solver may silently drop a NaN row; a constraint must never vanish that way. The compiled
        # projection checks every entry itself at each solve; the others are checked here.
        if m and not (solver == "active_set" and _project) and not _rows_finite(G, h):
            raise NoSolutionFound(_NON_FINITE)
        self.G, self.h, self.lb, self.ub, self.solver, self.m = G, h, lb, ub, solver, m
        self.nv = lb.shape[0]
        self._key = ("step", self.nv, m)
        self._daqp_bounds = _daqp_bounds(h, lb, ub) if solver == "daqp" and m else None

    def solve(self, dq_des: np.ndarray, *, feasibility_tol: float = 1e-6) -> StepSolution:
        G, h, lb, ub, solver, m, nv = self.G, self.h, self.lb, self.ub, self.solver, self.m, self.nv
        if solver == "active_set" and _project and m:
            try:  # the clip of dq_des, the check of the rows and the projection in one compiled call
                x, status, residual = _project(G, h, _writable(lb), _writable(ub), _writable(dq_des),
                                               _PROJECTION_ITERATIONS)
            except Exception:  # noqa: BLE001  (whatever went wrong, DAQP below decides)
                status = -1
            if status == 1:  # every row rechecked to 1e-9 and inside the bounds
                return StepSolution(x, False, solver, 0.0, residual)
            if status == -2 or not _rows_finite(G, h):  # (checked before DAQP)
                raise NoSolutionFound(_NON_FINITE)
        if not math.isfinite(float(dq_des.sum())):
            dq_des = np.nan_to_num(dq_des, nan=0.0, posinf=0.0, neginf=0.0)
        dq_des = np.minimum(np.maximum(dq_des, lb), ub)
        if m == 0:
            return StepSolution(dq_des, False, "none", 0.0, _NO_RESIDUAL)
        if solver == "active_set":  # infeasible, undecided or not compiled: DAQP decides, and relaxes if it must
            solver = "daqp"
            if self._daqp_bounds is None:  # kept for this iteration's other solve
                self._daqp_bounds = _daqp_bounds(h, lb, ub)
        x = _solve(_eye(nv), -dq_des, G, h, lb, ub, solver, self._key, self._daqp_bounds)
        if x is not None and float((G @ x - h).max()) <= feasibility_tol:
            x = np.minimum(np.maximum(x, lb), ub)
            return StepSolution(x, False, solver, 0.0, G @ x - h)
        # Relaxation: variables [dq, s].
        P2 = np.zeros((nv + m, nv + m))
        P2[:nv, :nv] = np.eye(nv)
        P2[nv:, nv:] = RELAX_WEIGHT * np.eye(m)
        q2 = np.concatenate([-dq_des, np.zeros(m)])
        G2 = np.hstack([G, -np.eye(m)])
        lb2 = np.concatenate([lb, np.zeros(m)])
        ub2 = np.concatenate([ub, np.full(m, 1e6)])
        x2 = _solve(P2, q2, G2, h, lb2, ub2, solver, ("relax", nv, m))  # (never active_set: P2 is not I)
        if x2 is None:
            raise NoSolutionFound(f"QP ({solver}) found no step even after relaxation ({m} rows)")
        dq = np.clip(x2[:nv], lb, ub)
        residual = G @ dq - h
        return StepSolution(dq, True, solver, float(max(0.0, np.max(residual))), residual)


def solve_step(dq_des: np.ndarray, G: np.ndarray, h: np.ndarray, lb: np.ndarray, ub: np.ndarray,
               *, solver: str = "piqp", feasibility_tol: float = 1e-6) -> StepSolution:
    """One step QP (``StepQP``) solved once."""
    return StepQP(G, h, lb, ub, solver=solver).solve(dq_des, feasibility_tol=feasibility_tol)
