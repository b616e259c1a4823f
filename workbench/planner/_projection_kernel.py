"""The step QP of eq. 3 as a projection, solved by a dual active-set method (Goldfarb and Idnani, 1983),
compiled by numba (``qp.py``'s ``"active_set"`` solver).

The step QP has an identity Hessian: minimise 1/2 ||x - d||^2 subject to G x <= h and lb <= x <= ub, the
Euclidean projection of the desired step d on a polytope of 7 dimensions and a handful of rows. DAQP solves it
in about 4 µs, but every call through its Python binding costs 8 µs more (argument checks, the bound
vectors, the result tuple). This kernel starts from the unconstrained minimiser x = d and, while a row is
violated, adds the most violated one to the active set, dropping rows whose multipliers would turn negative
(the partial steps of the dual method). With H = I the primal direction of row a is its projection on the null
space of the active normals N, z = a - N (N^T N)^-1 N^T a, and the dual direction r = (N^T N)^-1 N^T a. The
bounds are rows +-e_j like the others.

Rounding: a row nearly parallel to the active ones leaves a direction z of rounding noise, which a fixed cutoff
took for a real one (a huge step, then a "solution" that broke a row by centimetres). z counts as zero below
``_REL_TOL`` of the row's own length, a full step must have a positive length, and before it reports a
solution the kernel checks every row again, the active ones too; anything else is status -1.

Returns (x, status): status 1 solved (every row and bound met to ``_FEAS_TOL``), 0 infeasible (a violated row
that the active rows make impossible: the caller relaxes the problem), -1 not decided (iteration cap, a
degenerate step, a final check that fails: the caller hands the problem to DAQP). ``tests/test_qp.py`` checks
it against DAQP on random problems, rank-deficient and infeasible ones included.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from workbench import _cholesky_kernel
from workbench._cholesky_kernel import cholesky_into, cholesky_solve_into
from workbench._kernel_cache import flush_if_changed

_TOL = 1e-12  # m or rad: a row is violated beyond this
_REL_TOL = 1e-10  # a primal direction with ||z||^2 below this fraction of ||a||^2 is zero (a dependent row)
_FEAS_TOL = 1e-9  # m or rad: the final check of every row before status 1


@njit(cache=True)
def _row(G, h, lb, ub, i, a):
    """Row i of [G; I; -I] (x <= ub, -x <= -lb) into ``a``; returns its right-hand side."""
    m, nv = G.shape
    for c in range(nv):
        a[c] = 0.0
    if i < m:
        for c in range(nv):
            a[c] = G[i, c]
        return h[i]
    j = i - m
    if j < nv:
        a[j] = 1.0
        return ub[j]
    a[j - nv] = -1.0
    return -lb[j - nv]


@njit("Tuple((float64[:], int64))(float64[:, :], float64[:], float64[:], float64[:], float64[:], int64)",
      cache=True, error_model="numpy")  # a division by zero gives inf or nan (then caught below), never an exception
def project(G, h, lb, ub, d, max_iterations):
    m, nv = G.shape
    n_rows = m + 2 * nv
    x = d.copy()
    active = np.empty(nv, np.int64)  # the active rows (at most nv: their normals stay independent)
    u = np.zeros(nv)  # their multipliers
    N = np.zeros((nv, nv))  # their normals, one per row
    n_act = 0
    a = np.empty(nv)
    z = np.empty(nv)
    r = np.empty(nv)
    M = np.empty((nv, nv))
    L = np.empty((nv, nv))
    w = np.empty(nv)
    is_active = np.zeros(n_rows, np.bool_)
    for _ in range(max_iterations):
        # The most violated row.
        p, worst = -1, _TOL
        for i in range(n_rows):
            if is_active[i]:
                continue
            if i < m:
                s = -h[i]
                for c in range(nv):
                    s += G[i, c] * x[c]
            elif i < m + nv:
                s = x[i - m] - ub[i - m]
            else:
                s = lb[i - m - nv] - x[i - m - nv]
            if s > worst:
                p, worst = i, s
        if p < 0:
            for c in range(nv):  # violations are below _TOL: clip them away on the bounds
                x[c] = min(max(x[c], lb[c]), ub[c])
            for i in range(m):  # every row again, the active ones too: their tightness was only assumed
                s = -h[i]
                for c in range(nv):
                    s += G[i, c] * x[c]
                if not s <= _FEAS_TOL:  # (a nan fails too)
                    return x, -1
            return x, 1
        b_p = _row(G, h, lb, ub, p, a)
        aa = 0.0
        for c in range(nv):
            aa += a[c] * a[c]
        u_p = 0.0
        while True:
            # r = (N^T N)^-1 N^T a, z = a - N r (Cholesky of the active normals' Gram matrix).
            for i in range(n_act):
                s = 0.0
                for c in range(nv):
                    s += N[i, c] * a[c]
                w[i] = s
                for k in range(i + 1):
                    t = 0.0
                    for c in range(nv):
                        t += N[i, c] * N[k, c]
                    M[i, k] = t
            cholesky_into(M, L, n_act)
            cholesky_solve_into(L, w, r, n_act)
            zz = 0.0
            for c in range(nv):
                s = a[c]
                for i in range(n_act):
                    s -= N[i, c] * r[i]
                z[c] = s
                zz += s * s
            # The dual step limit: the first active multiplier to reach zero.
            t2, k_drop = np.inf, -1
            for i in range(n_act):
                if r[i] > _TOL:
                    t = u[i] / r[i]
                    if t < t2:
                        t2, k_drop = t, i
            if zz > _REL_TOL * aa:  # relative: a direction this short is rounding noise
                viol = -b_p
                za = 0.0
                for c in range(nv):
                    viol += a[c] * x[c]
                    za += z[c] * a[c]
                if not (za > 0.0 and viol > 0.0):
                    return x, -1  # a step that would not move toward the row: undecided, DAQP decides
                t1 = viol / za  # the full step: the row becomes tight
            else:
                t1 = np.inf
                if k_drop < 0:
                    return x, 0  # the row cannot be met with the active ones held: infeasible
            t = min(t1, t2)
            if t1 < np.inf:
                for c in range(nv):
                    x[c] -= t * z[c]
            for i in range(n_act):
                u[i] -= t * r[i]
            u_p += t
            if t1 <= t2:  # full step: the row joins the active set
                if n_act == nv:
                    return x, -1  # independent normals never get here; dependent ones from rounding may
                for c in range(nv):
                    N[n_act, c] = a[c]
                active[n_act] = p
                u[n_act] = u_p
                is_active[p] = True
                n_act += 1
                break
            # Partial step: drop the blocking row and try again with the same p.
            is_active[active[k_drop]] = False
            for i in range(k_drop, n_act - 1):
                active[i] = active[i + 1]
                u[i] = u[i + 1]
                for c in range(nv):
                    N[i, c] = N[i + 1, c]
            n_act -= 1
    return x, -1


@njit("Tuple((float64[:], int64, float64[:]))(float64[:, :], float64[:], float64[:], float64[:], float64[:], int64)",
      cache=True, error_model="numpy")
def solve_step(G, h, lb, ub, d, max_iterations):
    """``StepQP.solve`` of the ``active_set`` solver in one call: a desired step with a non-finite entry is zeroed
    there and clipped to the bounds (as ``StepQP.solve`` does), the rows are checked, then ``project``.

    Returns (x, status, residual): status as ``project``'s, or -2 for a non-finite row (a numerical fault
    upstream: the caller raises); residual (m,) = G x - h of the returned x (m or rad), which tells the caller
    which rows bind without another product."""
    m, nv = G.shape
    dc = np.empty(nv)
    for c in range(nv):
        v = d[c] if math.isfinite(d[c]) else 0.0
        dc[c] = min(max(v, lb[c]), ub[c])
    residual = np.empty(m)
    for i in range(m):
        if not math.isfinite(h[i]):
            return dc, -2, residual
        for c in range(nv):
            if not math.isfinite(G[i, c]):
                return dc, -2, residual
    if m == 0:
        return dc, 1, residual
    x, status = project(G, h, lb, ub, dc, max_iterations)
    for i in range(m):
        s = -h[i]
        for c in range(nv):
            s += G[i, c] * x[c]
        residual[i] = s
    return x, status, residual


# The cached projection embeds the Cholesky of another file: flushed when it changes.
flush_if_changed((project, solve_step), (_cholesky_kernel, __file__), "_projection_kernel.dependencies")
