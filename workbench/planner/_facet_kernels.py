"""Compiled kernels of the facet-switch step (numba, cached on disk): see ``facet_switch.py``.

The numpy forms of the same computations (``facet_switch._facet_vectors_numpy`` and the batched solve in
``facet_switch_steps``) cost about 100-125 µs per iteration for 1-3 binding pairs, nearly all of it numpy's
per-call overhead on (K, 6, 3) arrays; these kernels do the same arithmetic in one call each.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Explicit signatures: compiled (or loaded from the on-disk cache) when this module is imported, never inside a
# planning step whose time budget is running. Arrays of any layout ("A").
_SIG_BOX = "Tuple((int64[:], int64[:], float64[:, :]))(int64[:], float64[:, :], int64[:], float64[:, :, :], " \
           "float64[:, :], float64[:, :], float64)"
_SIG_FINISH = "Tuple((int64[:], int64[:], float64[:, :], float64[:, :], float64[:], boolean[:]))(int64[:], " \
              "int64[:], float64[:, :], float64[:, :], float64)"
_SIG_SWITCH = "Tuple((float64[:, :], boolean[:]))(float64[:, :], float64[:, :, :], float64, float64, float64, " \
              "float64[:], float64, boolean)"

_BOX_AXIS = np.array([0, 0, 1, 1, 2, 2], dtype=np.int64)
_BOX_SIGN = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0])


@njit(_SIG_BOX, cache=True)
def box_facets(rows, p2, obstacle, obs_R, obs_t, obs_half, tol):
    """Raw (pair, facet, V) rows for pairs ``rows`` whose obstacle (``obstacle[i]``) is a box."""
    K = rows.shape[0]
    pair = np.empty(6 * K, np.int64)
    facet = np.empty(6 * K, np.int64)
    v = np.empty((6 * K, 3))
    m = 0
    pl = np.empty(3)
    c = np.empty(3)
    vl = np.empty(3)
    on = np.empty(6, np.bool_)
    axis_on = np.empty(3, np.bool_)
    for i in range(K):
        k = rows[i]
        o = obstacle[i]
        R = obs_R[o]
        h = obs_half[o]
        for a in range(3):  # R^T (p2 - t)
            s = 0.0
            for j in range(3):
                s += R[j, a] * (p2[k, j] - obs_t[o, j])
            pl[a] = s
            c[a] = min(max(pl[a], -h[a]), h[a])
        any_on = False
        for f in range(6):
            a = _BOX_AXIS[f]
            on[f] = abs(pl[a] - _BOX_SIGN[f] * h[a]) < tol
            any_on = any_on or on[f]
        if not any_on:  # numerically off the surface: the nearest face
            best, fb = np.inf, 0
            for f in range(6):
                a = _BOX_AXIS[f]
                g = abs(pl[a] - _BOX_SIGN[f] * h[a])
                if g < best:
                    best, fb = g, f
            on[fb] = True
        for a in range(3):
            axis_on[a] = False
        for f in range(6):
            if on[f]:
                axis_on[_BOX_AXIS[f]] = True
        for f in range(6):
            a = _BOX_AXIS[f]
            neighbour = False
            for b in range(3):
                if b != a and axis_on[b]:
                    neighbour = True
            if not neighbour or on[f]:
                continue
            for j in range(3):
                vl[j] = c[j] - pl[j]
            vl[a] = _BOX_SIGN[f] * h[a] - pl[a]
            for j in range(3):
                s = 0.0
                for l in range(3):
                    s += R[j, l] * vl[l]
                v[m, j] = s
            pair[m] = k
            facet[m] = f
            m += 1
    return pair[:m], facet[:m], v[:m]


@njit(_SIG_FINISH, cache=True)
def finish_vectors(pair, facet, v, n, min_norm):
    """Drop near-zero or non-finite V_i; V'_i, the score ||V_i|| + ||V'_i|| and the best row of each pair."""
    M = pair.shape[0]
    keep = np.empty(M, np.bool_)
    norm = np.empty(M)
    cnt = 0
    for r in range(M):
        s = v[r, 0] * v[r, 0] + v[r, 1] * v[r, 1] + v[r, 2] * v[r, 2]
        norm[r] = np.sqrt(s)
        keep[r] = np.isfinite(norm[r]) and norm[r] > min_norm
        if keep[r]:
            cnt += 1
    pair_o = np.empty(cnt, np.int64)
    facet_o = np.empty(cnt, np.int64)
    v_o = np.empty((cnt, 3))
    vr_o = np.empty((cnt, 3))
    score = np.empty(cnt)
    chosen = np.zeros(cnt, np.bool_)
    i = 0
    for r in range(M):
        if not keep[r]:
            continue
        k = pair[r]
        dot = n[k, 0] * v[r, 0] + n[k, 1] * v[r, 1] + n[k, 2] * v[r, 2]
        s = 0.0
        for j in range(3):
            vr_o[i, j] = -v[r, j] + dot * n[k, j]
            s += vr_o[i, j] * vr_o[i, j]
            v_o[i, j] = v[r, j]
        pair_o[i] = k
        facet_o[i] = facet[r]
        score[i] = norm[r] + np.sqrt(s)
        i += 1
    # the best (lowest score, first on ties) row of each pair
    for r in range(cnt):
        best = True
        for q in range(cnt):
            if q != r and pair_o[q] == pair_o[r] and (score[q] < score[r] or (score[q] == score[r] and q < r)):
                best = False
                break
        chosen[r] = best
    return pair_o, facet_o, v_o, vr_o, score, chosen


@njit(_SIG_SWITCH, cache=True)
def switch_steps(v, J, facet_step_m, damping, step_rad, dq_goal, null_space_weight, use_goal):
    """dq_i = J^T (J J^T + damping I)^-1 dx_i (eq. 8) rescaled to ``step_rad``, plus the goal step's
    null-space part; one row per chosen V_i. Rows that are not finite are flagged False."""
    S = v.shape[0]
    nv = J.shape[2]
    out = np.empty((S, nv))
    ok = np.empty(S, np.bool_)
    A = np.empty((3, 3))
    dx = np.empty(3)
    for r in range(S):
        nrm = np.sqrt(v[r, 0] * v[r, 0] + v[r, 1] * v[r, 1] + v[r, 2] * v[r, 2])
        for i in range(3):
            dx[i] = facet_step_m * v[r, i] / nrm
            for j in range(3):
                s = 0.0
                for c in range(nv):
                    s += J[r, i, c] * J[r, j, c]
                A[i, j] = s + (damping if i == j else 0.0)
        y = np.linalg.solve(A, dx)
        big = 0.0
        for c in range(nv):
            s = 0.0
            for i in range(3):
                s += J[r, i, c] * y[i]
            out[r, c] = s
            big = max(big, abs(s))
        scale = step_rad / max(big, 1e-12)
        for c in range(nv):
            out[r, c] *= scale
        if use_goal:
            Jg = np.empty(3)
            for i in range(3):
                s = 0.0
                for c in range(nv):
                    s += J[r, i, c] * dq_goal[c]
                Jg[i] = s
            yg = np.linalg.solve(A, Jg)
            for c in range(nv):
                s = 0.0
                for i in range(3):
                    s += J[r, i, c] * yg[i]
                out[r, c] += null_space_weight * (dq_goal[c] - s)
        fin = True
        for c in range(nv):
            if not np.isfinite(out[r, c]):
                fin = False
        ok[r] = fin
    return out, ok


_SIG_STEP = ("Tuple((int64[:], int64[:], float64[:, :], float64[:, :], float64[:, :], float64[:], boolean[:], "
             "float64[:], boolean[:], float64[:], boolean))(int64[:], int64, float64[:], float64[:], float64, "
             "float64[:, :], float64[:, :], float64[:, :, :], int64[:], float64[:, :, :], float64[:, :], "
             "float64[:, :], int64[:], float64, float64, float64, float64, float64, float64[:], float64, boolean)")


FACETS_NONE, FACETS_BOX, FACETS_POLYTOPE = 0, 1, 2  # world.obs_facets: an obstacle's facets for the V_i


@njit(_SIG_STEP, cache=True)
def facet_step(rows, n_pairs, d, d_s, d_i, p2, n, J1, obstacle, obs_R, obs_t, obs_half, obs_facets, tol, min_norm,
               facet_step_m, damping, step_rad, dq_goal, null_space_weight, use_goal):
    """The whole facet-switch displacement of ``facet_switch.facet_displacement`` for pairs ``rows`` whose
    obstacles are boxes or smooth, in one call: the V_i (``box_facets``, ``finish_vectors``), the eq. 8 steps of the
    chosen ones (``switch_steps``), the eq. 7 weights alpha = clip((d - d_s) / (d_i - d_s), 0, 1) and the
    averaged blend. Returns the vectors (pair, facet, origin x2, V, V', score, chosen), the blended step, which
    pairs (of ``n_pairs``) have a facet step, each vector's eq. 7 weight, and False when an obstacle of ``rows``
    is a polytope other than a box (``obs_facets``: its facets are the Python path's) or a 3 x 3 system could not
    be solved (the caller then takes the piecewise path). A smooth obstacle's pair has no V_i: its share of eq. 7
    is the goal step."""
    K = rows.shape[0]
    nv = dq_goal.shape[0]
    n_box = 0
    for i in range(K):
        kind = obs_facets[obstacle[rows[i]]]
        if kind == FACETS_POLYTOPE:
            e3 = np.zeros((0, 3))
            return (np.zeros(0, np.int64), np.zeros(0, np.int64), e3, e3, e3, np.zeros(0), np.zeros(0, np.bool_),
                    np.zeros(nv), np.zeros(n_pairs, np.bool_), np.zeros(0), False)
        if kind == FACETS_BOX:
            n_box += 1
    box_rows = np.empty(n_box, np.int64)  # a smooth obstacle (a sphere, a cloud's tile) has no V_i
    obs = np.empty(n_box, np.int64)
    j = 0
    for i in range(K):
        if obs_facets[obstacle[rows[i]]] == FACETS_BOX:
            box_rows[j] = rows[i]
            obs[j] = obstacle[rows[i]]
            j += 1
    pair, facet, v = box_facets(box_rows, p2, obs, obs_R, obs_t, obs_half, tol)
    pair, facet, v, v_robot, score, chosen = finish_vectors(pair, facet, v, n, min_norm)
    switched = np.zeros(n_pairs, np.bool_)
    weight_of_pair = np.zeros(n_pairs)
    alphas = np.empty(K)
    for i in range(K):
        k = rows[i]
        a = (d[k] - d_s[k]) / (d_i - d_s[k])
        alphas[i] = min(max(a, 0.0), 1.0)
        weight_of_pair[k] = (1.0 - alphas[i]) / K  # the share of dq_i^k in the averaged eq. 7
    S = 0
    for r in range(pair.shape[0]):
        if chosen[r]:
            S += 1
    sel = np.empty(S, np.int64)
    s = 0
    for r in range(pair.shape[0]):
        if chosen[r]:
            sel[s] = r
            s += 1
    vs = np.empty((S, 3))
    Js = np.empty((S, 3, nv))
    for s in range(S):
        vs[s] = v[sel[s]]
        Js[s] = J1[pair[sel[s]]]
    solved = True
    steps = np.zeros((S, nv))
    ok = np.zeros(S, np.bool_)
    if S:
        try:
            steps, ok = switch_steps(vs, Js, facet_step_m, damping, step_rad, dq_goal, null_space_weight, use_goal)
        except Exception:  # noqa: BLE001  (a singular system: no facet step)
            solved = False
    step_of = np.full(n_pairs, -1, np.int64)
    for s in range(S):
        if ok[s]:
            step_of[pair[sel[s]]] = s
    dq = np.zeros(nv)
    for i in range(K):  # eq. 7, averaged: 1/K sum_k [alpha^k dq_g + (1 - alpha^k) dq_i^k]
        k = rows[i]
        a = alphas[i]
        j = step_of[k]
        for c in range(nv):
            other = steps[j, c] if j >= 0 else dq_goal[c]
            dq[c] += a * dq_goal[c] + (1.0 - a) * other
        switched[k] = j >= 0
    for c in range(nv):
        dq[c] /= K
    vec_weight = np.empty(pair.shape[0])
    origin = np.empty((pair.shape[0], 3))
    for r in range(pair.shape[0]):
        vec_weight[r] = weight_of_pair[pair[r]]
        for a in range(3):
            origin[r, a] = p2[pair[r], a]
    return pair, facet, origin, v, v_robot, score, chosen, dq, switched, vec_weight, solved
