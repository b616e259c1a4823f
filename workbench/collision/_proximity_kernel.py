"""``proximity.active_pairs`` for a chain robot in one compiled call (numba, cached on disk).

The Python form makes four compiled calls per query (the chain's forward kinematics, the broad phase, GJK over
the candidates, the rows of the kept pairs), each paying numba's entry and the boxing of its arrays, and joins
them with a dozen numpy operations; on the reference VM those crossings cost about half of the 70-100 µs of a
query. ``active_rows`` runs the same four kernels in one call, so its pairs are those of the Python form to the
last digit. What GJK leaves to coal (another shape, contact, penetration, no convergence) comes back in
``left``, and the rows are then built by the caller after coal, as in the Python form.

``active_rows_packed`` is the form the proximity layer calls: the world's arrays come in the two buffers of
``World.packed`` (``collision/_packed.py``) and ``unpack`` takes them back as views, by position (``SIGNATURE``), so
numba unboxes four arrays per call instead of 36. (Returning the rows in one buffer as well was tried: the views
Python then makes cost what the boxing saved.)

``contact`` (and ``contact_packed``) is the boolean collision test on the same parts: the broad phase's
candidates below ``CLEAR_M``, GJK to the first pair in contact. ``World.in_collision`` and the local graph's
segment test (``planner/_cell_kernel``) run it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench.collision import _broad_kernel as broad_kernel
from workbench.collision import _gjk_kernel as gjk_kernel
from workbench.collision import _shape_kinds
from workbench.model import _kinematics_kernel as kinematics_kernel
from workbench import _cholesky_kernel
from workbench._kernel_cache import flush_if_changed


@njit(cache=True)
def active_rows(q, chain, broad, narrow, d_i, pair_joint1, pair_joint2, support_mask):
    """At configuration q (rad): (joint placements H, kept pair indices, distances m, robot-side witness points,
    raw normals, pairs left to coal, and when nothing is left and every normal is sound (``ok``): unit normals,
    other-side witness points, J1, J2, dd/dq). The world joint Jacobians are the chain's own at q
    (``_kinematics_kernel.world_jacobian``: pinocchio's ``data.J`` to 1e-15, without its call), so pinocchio's
    data is left as it was."""
    H = kinematics_kernel.forward(q, chain[0], chain[1], chain[2], chain[3], chain[4])
    J = kinematics_kernel.world_jacobian(H, chain[2], chain[3], chain[4], q.shape[0])  # idx_q: a chain's idx_v
    cand = broad_kernel.candidates(H, *broad, d_i)
    keep, d, p1, n_raw, left = gjk_kernel.candidates_distances(H, cand, *narrow, d_i)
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
    n, p2, J1, J2, grad, ok = broad_kernel.pair_rows(J, p1, n_raw, d, j1, j2, support_mask)
    return H, keep, d, p1, n_raw, left, n, p2, J1, J2, grad, ok


# The layout of ``World.packed`` (``collision/_packed.py``): entry codes, "f"/"i" for float64/int64 and the number of
# dimensions, in the order of the chain's kinematics (5), the broad phase (15 arrays, the grid's 5 and the pair
# count as a 1-array), the narrow phase (15) and the rows (pair_joint1, pair_joint2, support_mask). ``World`` packs in
# this order; a test checks the two agree.
SIGNATURE = ("i1", "f3", "i1", "f2", "i1",
             "i1", "f2", "f3", "f2", "f2", "i1", "i1", "i1", "f1", "f2", "i1", "i1", "i1", "i1", "f1",
             "f1", "i1", "i1", "i1", "i1", "i1",
             "i1", "i1", "i1", "f3", "i1", "f2", "f2", "i1", "i1", "i1", "i1", "f2", "f2", "f2", "i1",
             "i1", "i1", "f2")


# Entry k's header is I[5 k: 5 k + 5] = (offset, ndim, d0, d1, d2): ``_packed.HEADER`` == 5 (tests/test_packed.py).
@njit(cache=True)
def _f1(F, I, k):
    o = I[5 * k]
    return F[o: o + I[5 * k + 2]]


@njit(cache=True)
def _f2(F, I, k):
    o, a, b = I[5 * k], I[5 * k + 2], I[5 * k + 3]
    return F[o: o + a * b].reshape((a, b))


@njit(cache=True)
def _f3(F, I, k):
    o, a, b, c = I[5 * k], I[5 * k + 2], I[5 * k + 3], I[5 * k + 4]
    return F[o: o + a * b * c].reshape((a, b, c))


@njit(cache=True)
def _i1(I, k):
    o = I[5 * k]
    return I[o: o + I[5 * k + 2]]


@njit(cache=True)
def unpack(F, I):
    """The views of ``World.packed`` by position (``SIGNATURE``): (chain, broad, narrow, pair_joint1,
    pair_joint2, support_mask), as ``active_rows`` takes them."""
    chain = (_i1(I, 0), _f3(F, I, 1), _i1(I, 2), _f2(F, I, 3), _i1(I, 4))
    broad = (_i1(I, 5), _f2(F, I, 6), _f3(F, I, 7), _f2(F, I, 8), _f2(F, I, 9), _i1(I, 10), _i1(I, 11), _i1(I, 12),
             _f1(F, I, 13), _f2(F, I, 14), _i1(I, 15), _i1(I, 16), _i1(I, 17), _i1(I, 18), _f1(F, I, 19),
             _f1(F, I, 20), _i1(I, 21), _i1(I, 22), _i1(I, 23), _i1(I, 24), _i1(I, 25)[0])
    narrow = (_i1(I, 26), _i1(I, 27), _i1(I, 28), _f3(F, I, 29), _i1(I, 30), _f2(F, I, 31), _f2(F, I, 32),
              _i1(I, 33), _i1(I, 34), _i1(I, 35), _i1(I, 36), _f2(F, I, 37), _f2(F, I, 38), _f2(F, I, 39),
              _i1(I, 40))
    return chain, broad, narrow, _i1(I, 41), _i1(I, 42), _f2(F, I, 43)


@njit(cache=True)
def active_rows_packed(q, F, I, d_i):
    """``active_rows`` on the world's arrays in two buffers (``World.packed``): three arrays to unbox, not 36."""
    chain, broad, narrow, pair_joint1, pair_joint2, support_mask = unpack(F, I)
    return active_rows(q, chain, broad, narrow, d_i, pair_joint1, pair_joint2, support_mask)


UNKNOWN, CLEAR, BLOCKED = 0, 1, 2  # ``contact``'s answers
CLEAR_M = _shape_kinds.CONTACT_CLEAR_M  # ``contact``: a pair whose broad-phase bound is above this (m) is clear


@njit(cache=True)
def _left_to_coal(q, chain, broad, narrow):
    """(the candidate pairs below CLEAR_M that GJK leaves to coal at q, whether GJK certified each in contact),
    GJK ending at the first pair in contact (the last one left)."""
    H = kinematics_kernel.forward(q, chain[0], chain[1], chain[2], chain[3], chain[4])
    cand = broad_kernel.candidates(H, *broad, CLEAR_M)
    if cand.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.bool_)
    _, _, _, _, left, left_hit = gjk_kernel.pair_distances(H, cand, *narrow, CLEAR_M, True)
    return left, left_hit


@njit(cache=True)
def contact(q, chain, broad, narrow):
    """At configuration q (rad): CLEAR (every pair certified more than 1 nm apart), BLOCKED (a pair certified
    in contact or intersecting: GJK's origin inside a simplex, or within 1 nm of one) or UNKNOWN (a pair GJK
    cannot decide: another shape, no convergence). The pairs of the broad phase's candidates below CLEAR_M
    (through its obstacle grid), GJK ending at the first contact: the answer does not depend on their order."""
    left, left_hit = _left_to_coal(q, chain, broad, narrow)
    out = CLEAR
    for j in range(left.shape[0]):
        if left_hit[j]:
            return BLOCKED
        out = UNKNOWN
    return out


@njit(cache=True)
def contact_packed(q, F, I):
    """``contact`` on the world's arrays in two buffers (``World.packed``)."""
    chain, broad, narrow, _, _, _ = unpack(F, I)
    return contact(q, chain, broad, narrow)


@njit(cache=True)
def undecided_packed(q, F, I):
    """The candidate pairs of ``contact`` that GJK cannot decide at q, when it answers UNKNOWN (no pair in
    contact among the others): what coal's test must still see."""
    chain, broad, narrow, _, _, _ = unpack(F, I)
    return _left_to_coal(q, chain, broad, narrow)[0]


CACHED = (active_rows, active_rows_packed, _left_to_coal, contact, contact_packed, undecided_packed)  # the functions that embed kernels of other files


def _flush_if_dependencies_changed() -> None:
    flush_if_changed(CACHED, (broad_kernel, gjk_kernel, _shape_kinds, kinematics_kernel, _cholesky_kernel,
                               __file__),
                     "_proximity_kernel.dependencies")


_flush_if_dependencies_changed()
