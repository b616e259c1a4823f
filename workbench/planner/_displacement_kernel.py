"""The two-displacement step of ``displacement.FacetSwitchDisplacement`` in one compiled call (numba, cached).

Section 2.2 as the displacement runs it: the goal-step QP (eq. 3, ``_projection_kernel.solve_step``), the damper
rows that bind at its solution (the ``"binding"`` reading; ``"active"`` takes every obstacle pair within d_i),
the V_i and eq. 8 steps of those pairs and their eq. 7 blend (``_facet_kernels.facet_step``), then the QP again
toward the blend. In Python these are three compiled calls joined by the QP wrapper, the binding test and the
facet wrapper: on the reference VM the joins cost more than the three kernels' work (about 60 of the 80 µs of
a u_trap displacement). ``two_displacement`` runs the same kernels in one call, so its step is the Python
path's to the last digit.

Status: 1 done; 0 not done, the caller takes the Python path. That happens when a QP is not solved by the
projection (infeasible or undecided: DAQP and the relaxation live in Python; a non-finite row too), when an
obstacle of the rows is not a box or an eq. 8 system is singular (the piecewise facet path). ``goal_solved``
then says whether the goal-step QP was solved here, so the caller can start from its solution.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench import _cholesky_kernel
from workbench._kernel_cache import flush_if_changed
from workbench.planner import _facet_kernels as facet_kernels
from workbench.planner import _projection_kernel as projection_kernel


_SIG = ("Tuple((int64, float64[:], boolean[:], int64[:], int64[:], float64[:, :], float64[:, :], float64[:, :], "
        "float64[:], boolean[:], boolean[:], float64[:], boolean, float64[:], float64[:]))("
        "float64[:, :], float64[:], float64[:], float64[:], float64[:], int64, float64, boolean, int64[:], float64[:], "
        "float64[:], float64, float64[:, :], float64[:, :], float64[:, :, :], float64[:, :, :], float64[:, :], "
        "float64[:, :], int64[:], float64, float64, float64, float64, float64, float64, boolean, int64)")


@njit(_SIG, cache=True)  # typed: compiled at import, and an argument of another type is refused (TypeError)
def two_displacement(G, h, lb, ub, dq_goal, n_pairs, binding_tol, reading_binding, obstacle, d, d_s, d_i, p2, n,
                     J1, obs_R, obs_t, obs_half, obs_facets, box_tol, min_norm, facet_step_m, damping, step_rad,
                     null_space_weight, use_goal, max_iterations):
    """(status, dq, binding (n_pairs,), V_i pair, facet, origin, V, V', score, chosen, switched (n_pairs,),
    vec_weight, goal_solved, goal dq, goal residual). ``G``'s first ``n_pairs`` rows are the pairs' dampers."""
    nv = dq_goal.shape[0]
    e3 = np.zeros((0, 3))
    ei = np.zeros(0, np.int64)
    ef = np.zeros(0)
    eb = np.zeros(0, np.bool_)
    no_switch = np.zeros(n_pairs, np.bool_)
    x1 = dq_goal.copy()
    r1 = np.zeros(0)
    goal_solved = False
    candidates = np.ones(n_pairs, np.bool_)
    if reading_binding or n_pairs == 0:
        x1, st, r1 = projection_kernel.solve_step(G, h, lb, ub, dq_goal, max_iterations)
        if st != 1:
            return 0, x1, eb, ei, ei, e3, e3, e3, ef, eb, no_switch, ef, False, x1, r1
        goal_solved = True
        for k in range(n_pairs):
            candidates[k] = r1[k] > -binding_tol
    count = 0
    for k in range(n_pairs):
        if candidates[k] and obstacle[k] >= 0:
            count += 1
    rows = np.empty(count, np.int64)
    count = 0
    for k in range(n_pairs):
        if candidates[k] and obstacle[k] >= 0:
            rows[count] = k
            count += 1
    if count == 0:  # no facet to switch: the goal step's solution
        if not goal_solved:
            x1, st, r1 = projection_kernel.solve_step(G, h, lb, ub, dq_goal, max_iterations)
            if st != 1:
                return 0, x1, eb, ei, ei, e3, e3, e3, ef, eb, no_switch, ef, False, x1, r1
            goal_solved = True
        binding = np.empty(n_pairs, np.bool_)
        for k in range(n_pairs):
            binding[k] = r1[k] > -binding_tol
        return 1, x1, binding, ei, ei, e3, e3, e3, ef, eb, no_switch, ef, True, x1, r1
    pair, facet, origin, v, v_robot, score, chosen, dq_des, switched, vec_weight, solved = facet_kernels.facet_step(
        rows, n_pairs, d, d_s, d_i, p2, n, J1, obstacle, obs_R, obs_t, obs_half, obs_facets, box_tol, min_norm,
        facet_step_m, damping, step_rad, dq_goal, null_space_weight, use_goal)
    if not solved:
        return 0, x1, eb, ei, ei, e3, e3, e3, ef, eb, no_switch, ef, goal_solved, x1, r1
    x2, st, r2 = projection_kernel.solve_step(G, h, lb, ub, dq_des, max_iterations)
    if st != 1:
        return 0, x2, eb, ei, ei, e3, e3, e3, ef, eb, no_switch, ef, goal_solved, x1, r1
    binding = np.empty(n_pairs, np.bool_)
    for k in range(n_pairs):
        binding[k] = r2[k] > -binding_tol
    return 1, x2, binding, pair, facet, origin, v, v_robot, score, chosen, switched, vec_weight, goal_solved, x1, r1


CACHED = (two_displacement,)  # the functions that embed kernels of other files


def _flush_if_dependencies_changed() -> None:
    flush_if_changed(CACHED, (facet_kernels, projection_kernel, _cholesky_kernel, __file__),
                     "_displacement_kernel.dependencies")


_flush_if_dependencies_changed()
