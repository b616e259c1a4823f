"""The displacement part of a method: the step ``dq`` of one iteration, given the constraint rows.

- ``GoalDisplacement``: the constraints method (section 2.1): the QP of eq. 3 toward the straight line (eq. 6)
  under the rows.
- ``FacetSwitchDisplacement``: the two-displacement step (section 2.2): eq. 7 blends the goal step with the
  facet-switch step dq_i (eq. 8) of every active constraint, and the blend is the QP's desired step, still under
  every row ("this displacement is used as a subgoal in the optimization method under anti-collision
  constraints"). Which constraints are "active" is a reading (``facet_reading``): ``"binding"``, the damper rows
  that bind at the goal-step QP's solution (the constraints that block the goal motion), or ``"active"``, every
  obstacle pair within d_i as section 2.2 defines them (d < d_i, weighted by alpha), which anticipates.
- ``PotentialFieldDisplacement``: Khatib's potential field, no QP (the baseline); the step is clipped to the
  velocity and position bounds only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from workbench._numba import kernel_module
from workbench.planner import facet_switch as _facet
from workbench.planner import qp as _qp
from workbench.planner.apf import apf_step
from workbench.planner.facet_switch import NO_VECTORS, FacetVectors, facet_displacement
from workbench.planner.params import PlannerParams
from workbench.planner.qp import StepQP, StepSolution
from workbench.collision.proximity import PairSet
from workbench.collision.world import World

_two = None  # _displacement_kernel.two_displacement: the whole facet-switch displacement in one compiled call
_kernel = kernel_module("workbench.planner._displacement_kernel")  # None: the Python path alone
_two = _kernel.two_displacement if _kernel is not None else None

BINDING_TOL_M = 1e-5  # a damper row within this of its bound at the solution is binding, m
_NO_PAIRS = np.zeros(0, bool)  # never written


@dataclass
class StepInput:
    """Everything one iteration's displacement needs, computed once by the stepper."""

    world: World
    q: np.ndarray
    pairs: PairSet
    d_s: np.ndarray  # (N,) security distance of each active pair, m
    dq_goal: np.ndarray  # eq. 6 toward the current target, rad
    G: np.ndarray  # stacked rows G dq <= h (the pairs' damper rows first, one per pair)
    h: np.ndarray
    lb: np.ndarray  # per-iteration bounds, rad
    ub: np.ndarray
    params: PlannerParams


@dataclass
class StepOutput:
    dq: np.ndarray
    relaxed: bool = False
    max_violation: float = 0.0
    vectors: FacetVectors | None = None
    binding: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (N,) per active pair
    switched: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (N,) pairs in the eq. 7 blend
    vec_weight: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) eq. 7 weight of each V_i's pair
    timings_ms: dict = field(default_factory=dict)


def _binding(x: StepInput, sol: StepSolution) -> np.ndarray:
    """Which pairs' damper rows (the first rows of G) bind at the solution: G dq - h within BINDING_TOL_M of 0."""
    n = len(x.pairs)
    return sol.residual[:n] > -BINDING_TOL_M if n else _NO_PAIRS


class GoalDisplacement:
    """Section 2.1: minimise ||dq - dq_goal||^2 under the rows (eq. 3)."""

    constrained = True

    def __call__(self, x: StepInput) -> StepOutput:
        t = time.perf_counter()
        sol = StepQP(x.G, x.h, x.lb, x.ub, solver=x.params.qp_solver).solve(x.dq_goal)
        return StepOutput(sol.dq, sol.relaxed, sol.max_violation, binding=_binding(x, sol),
                          switched=np.zeros(len(x.pairs), bool), timings_ms={"qp": (time.perf_counter() - t) * 1e3})


class FacetSwitchDisplacement:
    """Section 2.2: eq. 7 over the active constraints, eq. 8 for each, then the QP under every row."""

    constrained = True

    def __call__(self, x: StepInput) -> StepOutput:
        p = x.params
        n = len(x.pairs)
        sol: StepSolution | None = None
        if _two is not None and p.qp_solver == "active_set" and _facet._kernels is not None:
            out, sol = self._one_call(x, n)
            if out is not None:
                return out
        tq = time.perf_counter()
        qp = StepQP(x.G, x.h, x.lb, x.ub, solver=p.qp_solver)  # the rows shared by both solves
        if sol is not None:  # the goal-step QP solved by the one-call path, which stopped later
            candidates = _binding(x, sol)
        elif p.facet_reading == "binding" or n == 0:
            sol = qp.solve(x.dq_goal)
            candidates = _binding(x, sol)
        else:  # "active": every pair within d_i (section 2.2)
            candidates = np.ones(n, bool)
        t_qp = (time.perf_counter() - tq) * 1e3
        rows = (candidates & (x.pairs.obstacle >= 0)).nonzero()[0] if n else np.zeros(0, int)
        if rows.size == 0:
            if sol is None:
                sol = qp.solve(x.dq_goal)
                t_qp = (time.perf_counter() - tq) * 1e3
            return StepOutput(sol.dq, sol.relaxed, sol.max_violation, binding=_binding(x, sol),
                              switched=np.zeros(n, bool), timings_ms={"qp": t_qp})
        tf = time.perf_counter()
        vectors, dq_des, switched, vec_weight = facet_displacement(  # eq. 7 and 8
            x.world, x.pairs, rows, x.d_s, p.d_i_m, x.dq_goal, facet_step_m=p.facet_step_m,
            damping=p.jacobian_damping, step_rad=p.step_rad, null_space_weight=p.facet_null_space_goal)
        t_facet = (time.perf_counter() - tf) * 1e3
        tq = time.perf_counter()
        sol2 = qp.solve(dq_des)
        t_qp += (time.perf_counter() - tq) * 1e3
        if sol is not None and sol2.relaxed and not sol.relaxed:
            sol2 = sol  # the blend made the problem infeasible: keep the goal step
        return StepOutput(sol2.dq, sol2.relaxed, sol2.max_violation, vectors=vectors, binding=_binding(x, sol2),
                          switched=switched, vec_weight=vec_weight,
                          timings_ms={"qp": t_qp, "facet": t_facet})

    @staticmethod
    def _one_call(x: StepInput, n: int) -> tuple[StepOutput | None, StepSolution | None]:
        """The displacement above in one compiled call (``_displacement_kernel``, the same kernels): (its output,
        None), or (None, the goal-step solution if it got that far) when the Python path must finish: a QP the
        projection does not solve, an obstacle that is not a box, a singular eq. 8 system, an argument of
        another type (tests/test_displacement_kernel.py checks that this path is the one that runs). Timed as one part, "displacement" (the facet switch and its two QPs)."""
        p, pairs, world = x.params, x.pairs, x.world
        t = time.perf_counter()
        try:
            (status, dq, binding, pair, facet, origin, v, v_robot, score, chosen, switched, vec_weight, goal_solved,
             x1, r1) = _two(x.G, x.h, x.lb, x.ub, x.dq_goal, n, BINDING_TOL_M, p.facet_reading == "binding",
                            pairs.obstacle, pairs.d, x.d_s, float(p.d_i_m), pairs.p2, pairs.n, pairs.J1,
                            world.obs_rotation, world.obs_translation, world.obs_half, world.obs_facets,
                            _facet._BOX_TOL_M, _facet.MIN_V_NORM_M, float(p.facet_step_m), float(p.jacobian_damping),
                            float(p.step_rad), float(p.facet_null_space_goal),
                            p.facet_null_space_goal > 0, _qp._PROJECTION_ITERATIONS)
        except TypeError:  # an argument of a type the signature refuses (a read-only array): the Python path
            return None, None
        if status != 1:
            return None, StepSolution(x1, False, "active_set", 0.0, r1) if goal_solved else None
        vectors = FacetVectors(pair, facet, origin, v, v_robot, score, chosen) if pair.shape[0] else NO_VECTORS
        return StepOutput(dq, binding=binding, vectors=vectors, switched=switched, vec_weight=vec_weight,
                          timings_ms={"displacement": (time.perf_counter() - t) * 1e3}), None


class PotentialFieldDisplacement:
    """Khatib's potential field (``apf.py``): no constraint rows, the step clipped to the bounds."""

    constrained = False

    def __call__(self, x: StepInput) -> StepOutput:
        p = x.params
        dq = apf_step(x.dq_goal, x.pairs, eta=p.apf_eta, d_i=p.d_i_m, step_rad=p.step_rad)
        n = len(x.pairs)
        return StepOutput(np.clip(dq, x.lb, x.ub), binding=np.zeros(n, bool), switched=np.zeros(n, bool),
                          timings_ms={"qp": 0.0})


DISPLACEMENTS = {"goal": GoalDisplacement, "facet": FacetSwitchDisplacement, "apf": PotentialFieldDisplacement}
