"""The iterations of a local run (``local_run.Run.step``) in one compiled call (numba, cached on disk).

A run's iteration in Python is five compiled calls (proximity, the damper rows, the limit rows, the goal step and
bounds, the projection QP) joined by some forty lines of Python: about 55 µs an iteration on the reference VM,
against 13 µs in this one call. ``advance`` runs the same kernels in the same order on the same arrays, and the run's own
tests (penetration undo, reached, stalled, budget), for as many iterations as it is asked, so its path is the
Python form's to the last digit (tests/test_local_run_kernel.py).

It hands an iteration back to Python (``HAND_OFF``, that iteration not done) where the compiled parts do not
decide: a pair the compiled GJK leaves to coal, a normal it cannot make sound, a QP the projection does not solve
(DAQP, then the relaxation, decide in Python), a step that ended near a point cloud's tile (certified in Python). The caller then makes that one iteration in Python and may call
again.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from workbench import _cholesky_kernel
from workbench._kernel_cache import flush_if_changed
from workbench.collision import _broad_kernel, _gjk_kernel, _proximity_kernel, _shape_kinds
from workbench.model import _kinematics_kernel
from workbench.planner import _damper_kernel, _limit_kernel, _projection_kernel

# ``advance``'s outcomes (``local_run`` maps them to a run's status)
RUNNING, REACHED, STALLED, BUDGET, UNDO, BLOCKED, HAND_OFF = 0, 1, 2, 3, 4, 5, 6
PROJECTION_ITERATIONS = 200  # as ``qp._PROJECTION_ITERATIONS``: active-set changes of one projection


@njit(cache=True, error_model="numpy")
def advance(q0, target, F, I, d_i_m, xi_m, d_s_pair, lower, upper, joint_xi_rad, joint_d_i_rad, joint_d_s_rad,
            step_rad, goal_tol_rad, stall_window, stall_ratio, max_iterations, iterations, dists, n_dists, calls,
            cloud_pair, cloud_near_m):
    """At most ``calls`` iterations of a run at ``q0`` (rad) toward ``target``, ``iterations`` done before, the
    last distances to the target (at least ``stall_window`` + 1 of them when there are that many) in
    ``dists[:n_dists]`` (rad; ``dists`` has room for ``calls`` more). A step that ends within ``cloud_near_m``
    of a pair marked in ``cloud_pair`` (a robot part and a point cloud's tile) is handed back: Python certifies it.

    Returns (outcome, calls made (an iteration, or the check that ended the run), iterations made, the
    configurations they reached (k, nv) rad, n_dists after, the smallest pair distance among the iterations
    made (m), the smallest seen by any proximity query of the call, an undone one included (m), the last step dq
    (rad), and the last proximity query: placements H, pair indices, d, p1, unit normals, p2, J1, J2, dd/dq;
    the pairs' rows only when it was sound, not on ``HAND_OFF``)."""
    nv = q0.shape[0]
    q = q0.copy()
    Q = np.empty((calls, nv))
    made = 0  # calls made (an iteration, or the check that ended the run)
    it = 0  # iterations made
    nq = 0  # configurations reached (rows of Q)
    min_kept = np.inf
    min_seen = np.inf
    dq = np.zeros(nv)
    chain, broad, narrow, pair_joint1, pair_joint2, support_mask = _proximity_kernel.unpack(F, I)
    H, keep, d, p1, n_raw, left, n_u, p2, J1, J2, grad, ok = _proximity_kernel.active_rows(
        q, chain, broad, narrow, d_i_m, pair_joint1, pair_joint2, support_mask)
    outcome = RUNNING
    for c in range(calls):
        if c:
            H, keep, d, p1, n_raw, left, n_u, p2, J1, J2, grad, ok = _proximity_kernel.active_rows(
                q, chain, broad, narrow, d_i_m, pair_joint1, pair_joint2, support_mask)
        if not ok:  # a pair left to coal, or a normal to repair: this iteration in Python
            outcome = HAND_OFF
            break
        N = d.shape[0]
        d_min = np.inf
        for i in range(N):
            d_min = min(d_min, d[i])
        min_seen = min(min_seen, d_min)
        if iterations + it and N and d_min < 0.0:  # the last step went through a pair: undone, the run ends
            made += 1
            outcome = UNDO
            break
        near_cloud = False
        if iterations + it:
            for i in range(N):
                near_cloud = near_cloud or (cloud_pair[keep[i]] and d[i] < cloud_near_m)
        if near_cloud:  # the last step ended near a point cloud: Python certifies it (``Connector.step_clear``)
            outcome = HAND_OFF
            break
        if N:
            min_kept = min(min_kept, d_min)
        d_s = np.empty(N)
        for i in range(N):
            d_s[i] = d_s_pair[keep[i]]
        Gd, hd = _damper_kernel.damper_rows(grad, d, d_s, xi_m, d_i_m)  # eq. 4-5, the pairs' rows first
        Gl, hl = _limit_kernel.limit_rows(q, lower, upper, joint_xi_rad, joint_d_i_rad, joint_d_s_rad)
        m = N + hl.shape[0]
        G = np.empty((m, nv))
        h = np.empty(m)
        G[:N] = Gd
        h[:N] = hd
        G[N:] = Gl
        h[N:] = hl
        goal, lb, ub = _limit_kernel.goal_and_bounds(q, target, lower, upper, step_rad)  # eq. 2, 6
        x, status, _ = _projection_kernel.solve_step(G, h, lb, ub, goal, PROJECTION_ITERATIONS)  # eq. 3
        if status == -2:  # a non-finite row: no step (NoSolutionFound), the run is blocked
            made += 1
            outcome = BLOCKED
            break
        if m and status != 1:  # DAQP and the relaxation decide, in Python
            outcome = HAND_OFF
            break
        made += 1
        it += 1
        finite = True
        for j in range(nv):
            finite = finite and math.isfinite(x[j])
        if not finite:
            outcome = BLOCKED
            break
        dq = x
        largest = 0.0
        for j in range(nv):
            q[j] = q[j] + dq[j]
            largest = max(largest, abs(q[j] - target[j]))
        if largest < goal_tol_rad:
            Q[nq] = target
            nq += 1
            outcome = REACHED
            break
        Q[nq] = q
        nq += 1
        s = 0.0
        for j in range(nv):
            s += (q[j] - target[j]) * (q[j] - target[j])
        dists[n_dists] = math.sqrt(s)
        n_dists += 1
        w = stall_window
        if n_dists > w and (dists[n_dists - 1 - w] - dists[n_dists - 1]
                            < stall_ratio * min(w * step_rad, dists[n_dists - 1 - w])):
            outcome = STALLED
            break
        if iterations + it >= max_iterations:
            outcome = BUDGET
            break
    return outcome, made, it, Q[:nq], n_dists, min_kept, min_seen, dq, H, keep, d, p1, n_u, p2, J1, J2, grad


# The cached run embeds the kernels of other files: flushed when one of them changes.
flush_if_changed((advance,), (_proximity_kernel, _broad_kernel, _gjk_kernel, _shape_kinds, _kinematics_kernel,
                              _cholesky_kernel, _damper_kernel, _limit_kernel, _projection_kernel, __file__),
                 "_local_run_kernel.dependencies")
