"""The broad phase of ``proximity.pair_lower_bounds`` as one compiled loop (numba, cached on disk).

The numpy form costs about 30 µs per call on the paper scenes (a dozen array operations on (spheres x
obstacles) arrays, each a few µs of overhead); this loop computes only the bounds of the world's pairs, about 2
µs. Same arithmetic: a bounding sphere per moving geometry against each obstacle's oriented box, sphere
against sphere for robot/robot pairs. ``proximity.lower_bounds_numpy`` is the fallback and the reference (``WORKBENCH_NO_NUMBA``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit("float64[:, :](float64[:, :, :], int64[:], float64[:, :])", cache=True)
def _centres(H, joint, local_h):
    """World bounding-sphere centres: H[joint[g]] @ [local; 1] for every geometry g, m."""
    c = np.empty((joint.shape[0], 3))
    for g in range(joint.shape[0]):
        Hs = H[joint[g]]
        for a in range(3):
            c[g, a] = Hs[a, 0] * local_h[g, 0] + Hs[a, 1] * local_h[g, 1] + Hs[a, 2] * local_h[g, 2] + Hs[a, 3]
    return c


@njit(inline="always", cache=True)  # inlined: it runs once per pair, a call would cost more than its arithmetic
def _box_gap(c, g, obs_R, obs_t, obs_half, o):
    """The distance (m) from sphere centre c[g] to obstacle o's oriented box (0 inside): the centre in the box
    frame, R^T (c - t), outside the half extents."""
    s2 = 0.0
    for a in range(3):
        x = 0.0
        for i in range(3):
            x += obs_R[o, i, a] * (c[g, i] - obs_t[o, i])
        e = abs(x) - obs_half[o, a]
        if e > 0.0:
            s2 += e * e
    return np.sqrt(s2)


@njit("float64[:](float64[:, :], float64[:, :], int64[:], int64[:], int64[:], float64[:])", cache=True)
def _robot_pair_bounds(c, centres, moving, rr_g1, rr_g2, rr_r):
    """The lower bounds (m) of the robot/robot pairs: sphere against sphere, the moving spheres' centres ``c``
    written into ``centres`` (whose fixed rows stay as the world wrote them)."""
    for g in range(moving.shape[0]):
        for a in range(3):
            centres[moving[g], a] = c[g, a]
    out = np.empty(rr_g1.shape[0])
    for p in range(rr_g1.shape[0]):
        s2 = 0.0
        for a in range(3):
            x = centres[rr_g1[p], a] - centres[rr_g2[p], a]
            s2 += x * x
        out[p] = np.sqrt(s2) - rr_r[p]
    return out


@njit(inline="always", cache=True)
def _push(out, m, value):
    """``out`` with ``value`` at m, doubled first when full."""
    if m == out.shape[0]:
        grown = np.empty(2 * max(m, 1), np.int64)
        grown[:m] = out
        out = grown
    out[m] = value
    return out


_BROAD = ("float64[:, :, :], int64[:], float64[:, :], float64[:, :, :], float64[:, :], float64[:, :], int64[:], "
          "int64[:], int64[:], float64[:], float64[:, :], int64[:], int64[:], int64[:], int64[:], float64[:], "
          "float64[:], int64[:], int64[:], int64[:], int64[:], int64")  # H, then World.broad.kernel_args


@njit("float64[:](" + _BROAD + ")", cache=True)
def lower_bounds(H, moving_joint, local_h, obs_R, obs_t, obs_half, obs_pairs, obs_slot, obs_o, obs_r,
                 centres, moving, rr_pairs, rr_g1, rr_g2, rr_r, grid, grid_dims, cell_start, cell_obs, slot_first,
                 n_pairs):
    """Per pair, the lower bound (m) of its distance from the bounding volumes."""
    c = _centres(H, moving_joint, local_h)
    lower = np.full(n_pairs, np.inf)
    for p in range(obs_pairs.shape[0]):
        lower[obs_pairs[p]] = _box_gap(c, obs_slot[p], obs_R, obs_t, obs_half, obs_o[p]) - obs_r[p]
    if rr_pairs.shape[0]:
        rr = _robot_pair_bounds(c, centres, moving, rr_g1, rr_g2, rr_r)
        for p in range(rr_pairs.shape[0]):
            lower[rr_pairs[p]] = rr[p]
    return lower


@njit("int64[:](" + _BROAD + ", float64)", cache=True)
def candidates(H, moving_joint, local_h, obs_R, obs_t, obs_half, obs_pairs, obs_slot, obs_o, obs_r,
               centres, moving, rr_pairs, rr_g1, rr_g2, rr_r, grid, grid_dims, cell_start, cell_obs, slot_first,
               n_pairs, d_i):
    """The pairs whose ``lower_bounds`` are below ``d_i``, in increasing order (``np.flatnonzero(lower < d_i)``
    in the same call). With a grid (``grid_dims`` not zero: many obstacles), each moving sphere's obstacles
    come from the grid's cells its ball grown by d_i overlaps, so the cost follows the obstacles near the robot,
    not their number; the bounds and the answer are the same."""
    if grid_dims[0] == 0:
        lower = lower_bounds(H, moving_joint, local_h, obs_R, obs_t, obs_half, obs_pairs, obs_slot, obs_o, obs_r,
                             centres, moving, rr_pairs, rr_g1, rr_g2, rr_r, grid, grid_dims, cell_start, cell_obs,
                             slot_first, n_pairs)
        out = np.empty(n_pairs, np.int64)
        m = 0
        for k in range(n_pairs):
            if lower[k] < d_i:
                out[m] = k
                m += 1
        return out[:m]
    c = _centres(H, moving_joint, local_h)
    n_obs = obs_t.shape[0]
    seen = np.full(n_obs, -1, np.int64)
    out = np.empty(64, np.int64)
    m = 0
    cell_m = grid[3]
    for g in range(slot_first.shape[0]):  # the moving geometries' obstacle pairs: slot_first[g] + o
        f = slot_first[g]
        if f < 0:
            continue
        reach = obs_r[f] + d_i + 1e-9
        lo = np.empty(3, np.int64)
        hi = np.empty(3, np.int64)
        empty = False
        for a in range(3):
            lo[a] = max(int(np.floor((c[g, a] - reach - grid[a]) / cell_m)), 0)
            hi[a] = min(int(np.floor((c[g, a] + reach - grid[a]) / cell_m)), grid_dims[a] - 1)
            if lo[a] > hi[a]:
                empty = True
        if empty:
            continue
        for i in range(lo[0], hi[0] + 1):
            for j in range(lo[1], hi[1] + 1):
                for k in range(lo[2], hi[2] + 1):
                    cell = (i * grid_dims[1] + j) * grid_dims[2] + k
                    for e in range(cell_start[cell], cell_start[cell + 1]):
                        o = cell_obs[e]
                        if seen[o] == g:
                            continue
                        seen[o] = g
                        if _box_gap(c, g, obs_R, obs_t, obs_half, o) - obs_r[f + o] < d_i:
                            out = _push(out, m, obs_pairs[f + o])
                            m += 1
    if rr_pairs.shape[0]:
        rr = _robot_pair_bounds(c, centres, moving, rr_g1, rr_g2, rr_r)
        for p in range(rr_pairs.shape[0]):
            if rr[p] < d_i:
                out = _push(out, m, rr_pairs[p])
                m += 1
    return np.sort(out[:m])


@njit("float64(float64[:, :, :], int64[:], float64[:, :], int64[:], float64[:], boolean[:, :], boolean[:], "
      "float64[:])", cache=True)
def sweep_m(H, parent_joint, centre_h, v_joint, radius, carries, prismatic, dq):
    """sum_j |dq_j| r_j of ``limits.SweepLimit``: r_j the largest distance from joint j's origin to a bounding
    sphere it carries (plus the radius), 1 for a prismatic joint."""
    g_n = parent_joint.shape[0]
    c = _centres(H, parent_joint, centre_h)
    total = 0.0
    for j in range(dq.shape[0]):
        a_j = abs(dq[j])
        if a_j == 0.0:
            continue
        if prismatic[j]:
            total += a_j
            continue
        Ho = H[v_joint[j]]
        r = 0.0
        for g in range(g_n):
            if carries[j, g]:
                s2 = 0.0
                for a in range(3):
                    x = c[g, a] - Ho[a, 3]
                    s2 += x * x
                r = max(r, np.sqrt(s2) + radius[g])
        total += a_j * r
    return total


@njit("Tuple((float64[:, :], float64[:, :], float64[:, :, :], float64[:, :, :], float64[:, :], boolean))("
      "float64[:, :], float64[:, :], float64[:, :], float64[:], int64[:], int64[:], float64[:, :])", cache=True)
def pair_rows(J, p1, n_raw, d, joint1, joint2, support_mask):
    """(unit normals, p2, J1, J2, grad, ok) of ``proximity.active_pairs`` for its kept pairs: the normals
    normalised, p2 = p1 + d n, the point Jacobians J_p = mask_j (J_v - [p]x J_w) of p1 on joint1's body and of p2
    on joint2's (zero when joint2 < 0: an obstacle), and dd/dq = n^T (J2 - J1). ``ok`` is False when a normal
    is zero or not finite (the caller then takes the numpy path, which repairs it)."""
    N = p1.shape[0]
    nv = J.shape[1]
    n = np.empty((N, 3))
    p2 = np.empty((N, 3))
    J1 = np.zeros((N, 3, nv))
    J2 = np.zeros((N, 3, nv))
    grad = np.zeros((N, nv))
    for i in range(N):
        s = np.sqrt(n_raw[i, 0] ** 2 + n_raw[i, 1] ** 2 + n_raw[i, 2] ** 2)
        if not s >= 0.5:
            return n, p2, J1, J2, grad, False
        for a in range(3):
            n[i, a] = n_raw[i, a] / s
            p2[i, a] = p1[i, a] + d[i] * n[i, a]
    for i in range(N):
        for side in range(2):
            j = joint1[i] if side == 0 else joint2[i]
            if j < 0:
                continue
            p = p1[i] if side == 0 else p2[i]
            out = J1 if side == 0 else J2
            sign = -1.0 if side == 0 else 1.0
            for c in range(nv):
                m = support_mask[j, c]
                if m == 0.0:
                    continue
                wx, wy, wz = J[3, c], J[4, c], J[5, c]
                vx = (J[0, c] - (p[1] * wz - p[2] * wy)) * m
                vy = (J[1, c] - (p[2] * wx - p[0] * wz)) * m
                vz = (J[2, c] - (p[0] * wy - p[1] * wx)) * m
                out[i, 0, c] = vx
                out[i, 1, c] = vy
                out[i, 2, c] = vz
                grad[i, c] += sign * (n[i, 0] * vx + n[i, 1] * vy + n[i, 2] * vz)
    return n, p2, J1, J2, grad, True
