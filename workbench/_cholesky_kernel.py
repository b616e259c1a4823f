"""The Cholesky factorisation and solve of a small symmetric positive-definite system, the one form that the
kinematics kernel's damped least squares (``model/_kinematics_kernel.py``) and the projection QP's dual step
(``planner/_projection_kernel.py``) share. Compiled by numba (cached) unless kernels are switched off
(``_numba``); then the same source runs as Python, as the kinematics kernel does.

Both work in place on the leading n x n block of caller-owned buffers, so the projection reuses its scratch
arrays from one active-set change to the next. ``tests/test_compiled_kernels.py`` checks them against numpy.
"""

from __future__ import annotations

import math

from workbench import _numba

PIVOT_FLOOR = 1e-300  # a pivot below this (a singular or indefinite block) is taken as this: no division by 0


def cholesky_into(M, L, n):
    """L (n x n, lower) with L L^T = M over the leading n x n block of M, whose lower triangle alone is read."""
    for i in range(n):
        for k in range(i + 1):
            s = M[i, k]
            for j in range(k):
                s -= L[i, j] * L[k, j]
            if i == k:
                L[i, i] = math.sqrt(max(s, PIVOT_FLOOR))
            else:
                L[i, k] = s / L[k, k]


def cholesky_solve_into(L, b, x, n):
    """x = (L L^T)^-1 b over the leading n entries: forward substitution into x, then back substitution in x."""
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= L[i, j] * x[j]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= L[j, i] * x[j]
        x[i] = s / L[i, i]


_njit = _numba.njit()
if _njit is not None:
    cholesky_into = _njit("void(float64[:, :], float64[:, :], int64)", cache=True)(cholesky_into)
    cholesky_solve_into = _njit("void(float64[:, :], float64[:], float64[:], int64)", cache=True)(cholesky_solve_into)
del _njit
