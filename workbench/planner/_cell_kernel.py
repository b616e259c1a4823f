"""The local graph's cells, compiled: every new neighbour of one parent cell in one call (numba, cached).

``LocalGraph._cell`` is the reference: per cell, up to two IK attempts (the goal-pulled posture, then the
least-motion one), the straight C-space segment from the parent checked at a few interior points, and the
cell's own test (the pairs within d_i, a pair closer than its security distance is a collision). Written in
Python it costs a few dozen compiled or C++ calls per cell, each paying numba's or pybind's entry and the
boxing of its arrays: on the reference VM a level-1 graph took 5.5 ms for 26 cells, most of it in those
crossings. ``neighbour_cells`` does the same work for every cell of a parent in one call, on the same
compiled parts (the IK attempt of ``_kinematics_kernel``, the broad phase of ``_broad_kernel``, the GJK of
``_gjk_kernel``), so its cells are the reference's to the last digit of the IK and of the distances.

What GJK cannot certify (a shape it does not know, no convergence; a pair in contact where its own security
distance is not above 1 nm) makes the cell ``UNDECIDED``: the caller evaluates that cell the reference way,
with coal. A pair GJK certifies in contact (closer than 1 nm, or intersecting) is a collision, for the segment
test as for the cell's; its signed distance needs coal's EPA: the kernel returns those pairs (at most
``MAX_CONTACTS`` per cell) and the caller asks coal for their distances alone, the smallest distance of the
cell being the smaller of theirs and of the pairs GJK measured. Coal's test (``world.coal_in_collision``)
reports contact at zero distance, this one within 1 nm: it rejects a segment that grazes an obstacle by less
than a nanometre, the conservative side. The segment test is ``_proximity_kernel.contact``, which
``world.in_collision`` runs too.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench.collision import _broad_kernel as broad_kernel
from workbench.collision import _gjk_kernel as gjk_kernel
from workbench.collision import _proximity_kernel as proximity_kernel
from workbench.model import _kinematics_kernel as kinematics_kernel
from workbench import _cholesky_kernel
from workbench._kernel_cache import flush_if_changed

FREE, COLLISION, UNREACHABLE, UNDECIDED = 0, 1, 2, 3
CLEAR_M = proximity_kernel.CLEAR_M  # the segment test: a pair whose broad-phase bound is above this is not in contact
MAX_CONTACTS = 8  # pairs in contact a cell reports for coal; a cell with more is evaluated the reference way
_UNKNOWN, _CLEAR, _BLOCKED = proximity_kernel.UNKNOWN, proximity_kernel.CLEAR, proximity_kernel.BLOCKED


@njit(cache=True)
def _cell_test(q, d_i, d_s_pair, constraint_id, mark, chain, broad, narrow):
    """The cell's own test at q: (UNDECIDED or not, in collision, k active constraints, smallest distance m
    over the pairs GJK measured (inf when none), the pairs GJK certified in contact, whose signed distances
    need coal). ``mark`` is scratch, one slot per constraint id, left zeroed."""
    H = kinematics_kernel.forward(q, chain[0], chain[1], chain[2], chain[3], chain[4])
    cand = broad_kernel.candidates(H, *broad, d_i)
    keep, dist, _, _, left, left_hit = gjk_kernel.pair_distances(H, cand, *narrow, d_i, False)
    colliding = False
    dmin = np.inf
    for j in range(left.shape[0]):
        if not left_hit[j] or d_s_pair[left[j]] <= gjk_kernel.CONTACT_M:
            return True, False, 0, np.nan, left
        colliding = True
    k = 0
    for j in range(keep.shape[0]):
        c = constraint_id[keep[j]]
        if mark[c] == 0:
            mark[c] = 1
            k += 1
        if dist[j] < d_s_pair[keep[j]]:
            colliding = True
        if dist[j] < dmin:
            dmin = dist[j]
    for j in range(left.shape[0]):
        c = constraint_id[left[j]]
        if mark[c] == 0:
            mark[c] = 1
            k += 1
    for j in range(keep.shape[0]):
        mark[constraint_id[keep[j]]] = 0
    for j in range(left.shape[0]):
        mark[constraint_id[left[j]]] = 0
    return False, colliding, k, dmin, left


cell_test = _cell_test  # the test alone, for the centre of a graph


@njit(cache=True)
def neighbour_cells(seed_q, targets, postures, lower, upper, ik_tol_m, ik_iterations, posture_weight, damping,
                    step_limit_rad, stall_ratio, stall_iterations, max_jump_rad, fractions, d_i, d_s_pair,
                    constraint_id, n_constraints, chain, broad, narrow):
    """The cells at ``targets`` (m, 3; end-effector positions, m) reached from the parent at ``seed_q``: per
    cell (status, q, k, smallest distance m over the pairs GJK measured, the number of pairs in contact and
    the first ``MAX_CONTACTS`` of them (-1 padded; set for a COLLISION cell only): their distances are coal's
    to ask), in the order of ``LocalGraph._cell``: for each posture of ``postures`` (rows), the IK from
    ``seed_q`` pulled toward it, the jump and the segment test at ``fractions`` of the way from the cell back
    to the parent, the cell's test; the first free posture is the cell (FREE), else the first colliding one
    (COLLISION), else UNREACHABLE. ``chain`` is the arm's
    kinematics (parent, placement, kind, axis, idx_q, idx_v, the frame's joint, placement, support mask),
    ``broad`` and ``narrow`` the world's kernel arguments."""
    m = targets.shape[0]
    nv = seed_q.shape[0]
    status = np.full(m, UNREACHABLE, np.int64)
    q_out = np.zeros((m, nv))
    k_out = np.zeros(m, np.int64)
    d_out = np.full(m, np.nan)
    n_contact = np.zeros(m, np.int64)
    contacts = np.full((m, MAX_CONTACTS), -1, np.int64)
    mark = np.zeros(n_constraints, np.int64)
    q0 = np.empty(nv)
    for j in range(nv):
        q0[j] = min(max(seed_q[j], lower[j]), upper[j])
    point = np.empty(nv)
    for c in range(m):
        have_fallback = False
        for p in range(postures.shape[0]):
            q, _, _, ok = kinematics_kernel.solve_position(
                q0, targets[c], postures[p], lower, upper, damping, posture_weight, step_limit_rad, ik_tol_m,
                ik_iterations, stall_ratio, stall_iterations, chain[0], chain[1], chain[2], chain[3], chain[4],
                chain[5], chain[6], chain[7], chain[8])
            if not ok:
                continue
            jump = 0.0
            for j in range(nv):
                jump = max(jump, abs(q[j] - seed_q[j]))
            if jump > max_jump_rad:
                continue
            seg = _CLEAR
            for s in fractions:
                for j in range(nv):
                    point[j] = seed_q[j] + s * (q[j] - seed_q[j])
                seg = proximity_kernel.contact(point, chain, broad, narrow)
                if seg != _CLEAR:
                    break
            if seg == _UNKNOWN:
                status[c] = UNDECIDED
                n_contact[c] = 0
                break
            if seg == _BLOCKED:
                continue
            undecided, colliding, k, dmin, touching = _cell_test(q, d_i, d_s_pair, constraint_id, mark, chain,
                                                                 broad, narrow)
            if undecided:
                status[c] = UNDECIDED
                n_contact[c] = 0
                break
            if colliding:
                if not have_fallback:
                    have_fallback = True
                    status[c] = COLLISION
                    q_out[c] = q
                    k_out[c] = k
                    d_out[c] = dmin
                    n_contact[c] = touching.shape[0]
                    for j in range(min(touching.shape[0], MAX_CONTACTS)):
                        contacts[c, j] = touching[j]
                continue
            status[c] = FREE
            q_out[c] = q
            k_out[c] = k
            d_out[c] = dmin
            n_contact[c] = 0  # a colliding posture before may have set them
            break
    return status, q_out, k_out, d_out, n_contact, contacts


CACHED = (_cell_test, neighbour_cells)  # the functions that embed kernels of other files


def _flush_if_dependencies_changed() -> None:
    flush_if_changed(CACHED, (broad_kernel, gjk_kernel, proximity_kernel, kinematics_kernel, _cholesky_kernel, __file__),
                     "_cell_kernel.dependencies")


_flush_if_dependencies_changed()
