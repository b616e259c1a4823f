"""``proximity.active_pairs`` for a chain robot in one compiled call (numba, cached on disk).

The Python form makes four compiled calls per query (the chain's forward kinematics, the broad phase, GJK over
the candidates, the rows of the kept pairs), each paying numba's entry and the boxing of its arrays, and joins
them with a dozen numpy operations; on the reference VM those crossings cost about half of the 70-100 µs of a
query. ``active_rows`` runs the same four kernels in one call, so its pairs are those of the Python form to the
last digit. What GJK leaves to coal (another shape, contact, penetration, no convergence) comes back in
``left``, and the rows are then built by the caller after coal, as in the Python form.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench import _broad_kernel as BK
from workbench import _gjk_kernel as GK
from workbench import _kinematics_kernel as KK
from workbench._kernel_cache import flush_if_changed


@njit(cache=True)
def active_rows(q, chain, broad, narrow, d_i, J, pair_joint1, pair_joint2, support_mask):
    """At configuration q (rad), with ``J`` pinocchio's world joint Jacobians at q: (joint placements H, kept
    pair indices, distances m, robot-side witness points, raw normals, pairs left to coal, and when nothing is
    left and every normal is sound (``ok``): unit normals, other-side witness points, J1, J2, dd/dq)."""
    H = KK.forward(q, chain[0], chain[1], chain[2], chain[3], chain[4])
    cand = BK.candidates(H, *broad, d_i)
    keep, d, p1, n_raw, left = GK.candidates_distances(H, cand, *narrow, d_i)
    N = keep.shape[0]
    j1 = np.empty(N, np.int64)
    j2 = np.empty(N, np.int64)
    for i in range(N):
        j1[i] = pair_joint1[keep[i]]
        j2[i] = pair_joint2[keep[i]]
    if left.shape[0]:
        n_e = np.zeros((0, 3))
        J_e = np.zeros((0, 3, J.shape[1]))
        return H, keep, d, p1, n_raw, left, n_e, n_e, J_e, J_e, np.zeros((0, J.shape[1])), False
    n, p2, J1, J2, grad, ok = BK.pair_rows(J, p1, n_raw, d, j1, j2, support_mask)
    return H, keep, d, p1, n_raw, left, n, p2, J1, J2, grad, ok


CACHED = (active_rows,)  # the functions that embed kernels of other files


def _flush_if_dependencies_changed() -> None:
    flush_if_changed(CACHED, (BK, GK, KK, __file__), "_proximity_kernel.dependencies")


_flush_if_dependencies_changed()
