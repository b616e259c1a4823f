"""One damped-least-squares IK iteration with joint-limit clamping, compiled by numba when it is installed.

The local graph solves 26 IKs per level-1 evaluation, a few iterations each; in numpy one iteration costs about
25 µs of per-call overhead on 3 x 7 arrays (two ``np.linalg.solve``, a projector, clips), in this kernel about
1 µs. The same source runs uncompiled when numba is missing or ``WORKBENCH_NO_NUMBA`` is set (slower, same
arithmetic).

Clamping (an active set on the joint limits): a joint that the step would push past its limit is frozen (its
Jacobian column and posture term set to zero) and the step is solved again, up to ``n`` times. Without it, a
joint sitting at its limit keeps absorbing part of every step, the clip removes that part, and the iteration
settles a few millimetres off the target (measured at the paper_insertion dead-lock, joint 6 at its limit: 20
of 26 cells "unreachable" with 0.1-2.8 mm left).
"""

from __future__ import annotations

import os

import numpy as np


def _chol_solve(A, b):
    """Solve A x = b for a small symmetric positive-definite A (Cholesky, in place on copies)."""
    m = A.shape[0]
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = np.sqrt(max(s, 1e-300))
            else:
                L[i, j] = s / L[j, j]
    y = np.zeros(m)
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.zeros(m)
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


def _dls_step(Jt, err, q, q_ref, lower, upper, damping, posture_weight, step_limit_rad):
    """q after one clamped DLS step toward ``err`` (m, or m and rad) with the null space pulled to ``q_ref``.

    dq = Jf^T (Jf Jf^T + damping I)^-1 err + w (I - Jf^+ Jf)(q_ref - q), Jf = Jt with frozen columns zeroed,
    scaled so that max |dq_j| <= step_limit_rad, then clipped to the limits.
    """
    m, n = Jt.shape
    free = np.ones(n)
    dq = np.zeros(n)
    Jf = np.empty((m, n))
    JJ = np.empty((m, m))
    v = np.empty(n)
    for _ in range(n):
        for i in range(m):  # Jf: frozen columns zeroed; JJ = Jf Jf^T
            for j in range(n):
                Jf[i, j] = Jt[i, j] * free[j]
        for i in range(m):
            for k in range(i + 1):
                s = 0.0
                for j in range(n):
                    s += Jf[i, j] * Jf[k, j]
                JJ[i, k] = s
                JJ[k, i] = s
        A = JJ.copy()
        for i in range(m):
            A[i, i] += damping
        y = _chol_solve(A, err)
        for j in range(n):  # dq = Jf^T y
            s = 0.0
            for i in range(m):
                s += Jf[i, j] * y[i]
            dq[j] = s
        if posture_weight > 0.0:
            for j in range(n):
                v[j] = posture_weight * (q_ref[j] - q[j]) * free[j]
            A0 = JJ.copy()
            Jv = np.zeros(m)
            for i in range(m):
                A0[i, i] += 1e-10  # the projector's inverse, regularised only against exact rank loss
                for j in range(n):
                    Jv[i] += Jf[i, j] * v[j]
            z = _chol_solve(A0, Jv)
            for j in range(n):  # dq += (I - Jf^+ Jf) v
                s = 0.0
                for i in range(m):
                    s += Jf[i, j] * z[i]
                dq[j] += v[j] - s
        big = 0.0
        for j in range(n):
            big = max(big, abs(dq[j]))
        if big > step_limit_rad:
            dq *= step_limit_rad / big
        changed = False
        for j in range(n):
            if free[j] > 0.0 and ((q[j] + dq[j] > upper[j] and dq[j] > 0.0) or
                                  (q[j] + dq[j] < lower[j] and dq[j] < 0.0)):
                if (dq[j] > 0.0 and upper[j] - q[j] < 1e-9) or (dq[j] < 0.0 and q[j] - lower[j] < 1e-9):
                    free[j] = 0.0  # at the limit and pushed outward: frozen
                    changed = True
        if not changed:
            break
    out = np.empty(n)
    for j in range(n):
        out[j] = min(max(q[j] + dq[j], lower[j]), upper[j])
    return out


def _position_step(J, p, target, q, q_ref, lower, upper, damping, posture_weight, step_limit_rad):
    """(q after one ``_dls_step`` toward ``target``, position error m before it): the position-only IK
    iteration, with the error taken from the end-effector position ``p`` (m) and the 6 x nv Jacobian ``J``."""
    err = np.empty(3)
    s = 0.0
    for a in range(3):
        err[a] = target[a] - p[a]
        s += err[a] * err[a]
    return _dls_step(J[:3], err, q, q_ref, lower, upper, damping, posture_weight, step_limit_rad), np.sqrt(s)


dls_step = _dls_step
position_step = _position_step
COMPILED = False
if not os.environ.get("WORKBENCH_NO_NUMBA"):
    try:
        from numba import njit

        _chol_solve = njit("float64[:](float64[:, :], float64[:])", cache=True)(_chol_solve)
        dls_step = njit("float64[:](float64[:, :], float64[:], float64[:], float64[:], float64[:], float64[:], "
                        "float64, float64, float64)", cache=True)(_dls_step)
        _dls_step = dls_step
        position_step = njit("Tuple((float64[:], float64))(float64[:, :], float64[:], float64[:], float64[:], "
                             "float64[:], float64[:], float64[:], float64, float64, float64)",
                             cache=True)(_position_step)
        COMPILED = True
    except ImportError:  # pragma: no cover
        pass
