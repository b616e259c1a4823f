"""The velocity-damper rows of ``damper.VelocityDamper.rows`` (eq. 4 and 5) in one compiled loop (numba, cached on
disk).

The numpy form is five array operations on a handful of pairs (a negation, two subtractions, a product and a
quotient), about 3.5 µs of dispatch per iteration for a microsecond of arithmetic; this loop writes the same
rows in one call. Same arithmetic in the same order, so the same floats: G = -dd/dq and
h = xi (d - d_s) / (d_i - d_s), one row per pair.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit("Tuple((float64[:, :], float64[:]))(float64[:, :], float64[:], float64[:], float64, float64)", cache=True)
def damper_rows(grad, d, d_s, xi_m, d_i_m):
    """(G, h) of the rows G dq <= h: per pair, -(dd/dq) dq <= xi (d - d_s) / (d_i - d_s) (m per iteration)."""
    n, nv = grad.shape
    G = np.empty((n, nv))
    h = np.empty(n)
    for i in range(n):
        for j in range(nv):
            G[i, j] = -grad[i, j]
        h[i] = xi_m * (d[i] - d_s[i]) / (d_i_m - d_s[i])
    return G, h
