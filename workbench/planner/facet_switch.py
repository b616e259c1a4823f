"""The facet-switch displacement (section 2.2, Fig. 1, eq. 7 and 8).

For an active robot/obstacle pair with witness points x1 (robot) and x2 (obstacle), x2 lies on a feature of the
obstacle (a face, an edge or a vertex). For every facet F_i adjacent to that feature, V_i is the vector from x2 to
the nearest point of F_i: sliding the contact by V_i puts the closest point on another facet, which switches the
constraint. On the robot side the contact moves by -V_i; V'_i is the projection of -V_i on the robot's facet at x1,
whose normal we take as the contact normal n (exact when the robot's feature is a face).

Reading of the garbled selection formula "min_i ||V_i|| + ||V_i||": we read it as min_i (||V_i|| + ||V'_i||), the
total sliding needed on both objects, so the chosen displacement is the one that switches the set of
constraints soonest. For a face-to-face contact this is the nearest edge.

The chosen direction becomes a Cartesian displacement dx_i of length ``facet_step_m`` at x1, mapped to joints by
the damped pseudo-inverse dq_i = J^T (J J^T + lambda^2 I)^-1 dx_i (eq. 8), J the 3 x n Jacobian of x1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench._numba import kernel_module
from workbench._records import fast_frozen
from workbench.planner.damper import alpha
from workbench.collision.proximity import PairSet
from workbench.collision.world import World

_kernels = None
# Compiled kernels (numba, compiled at import); the numpy forms below are the fallback and the reference.
_kernels = kernel_module("workbench.planner._facet_kernels")

MIN_V_NORM_M = 1e-6


@fast_frozen
@dataclass(frozen=True)
class FacetVectors:
    """All V_i of one iteration, one row per (pair, adjacent facet)."""

    pair: np.ndarray  # (M,) row of the pair in its PairSet
    facet: np.ndarray  # (M,) adjacent facet index on the obstacle
    origin: np.ndarray  # (M, 3) x2, world, m
    v: np.ndarray  # (M, 3) V_i, world, m
    v_robot: np.ndarray  # (M, 3) V'_i = projection of -V_i on the robot facet (normal n), m
    score: np.ndarray  # (M,) ||V_i|| + ||V'_i||, m
    chosen: np.ndarray  # (M,) bool, one per pair that has vectors

    def __len__(self) -> int:
        return int(self.pair.shape[0])

    def chosen_for(self, k: int) -> np.ndarray | None:
        rows = np.flatnonzero((self.pair == k) & self.chosen)
        return self.v[rows[0]] if rows.size else None


NO_VECTORS = FacetVectors(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)),
                          np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool))  # no V_i (shared, never written)


# Box faces in the order of ``box_polytope``: (axis, sign).
_BOX_AXIS = np.array([0, 0, 1, 1, 2, 2])
_BOX_SIGN = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
_BOX_TOL_M = 1e-4
_FACE_AXIS = np.eye(3, dtype=np.int8)[_BOX_AXIS]  # (6, 3) one-hot axis of each face
_OTHER_AXIS = (1 - _FACE_AXIS).T.astype(np.int8)  # (3, 6): 1 where the face's axis differs


def _box_vectors(p_local: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points on boxes (K, 3) with half extents (K, 3): V to all 6 faces (K, 6, 3) and the adjacency mask.

    The closest point of face (axis a, sign s) to p is clip(p, -h, h) with coordinate a set to s h_a.
    """
    C = np.repeat(np.clip(p_local, -half, half)[:, None, :], 6, axis=1)
    C[:, np.arange(6), _BOX_AXIS] = _BOX_SIGN[None, :] * half[:, _BOX_AXIS]
    V = C - p_local[:, None, :]
    on = np.abs(p_local[:, _BOX_AXIS] - _BOX_SIGN[None, :] * half[:, _BOX_AXIS]) < _BOX_TOL_M  # (K, 6)
    none_on = ~on.any(axis=1)
    if none_on.any():  # numerically off the surface: take the nearest face
        gap = np.abs(p_local[:, _BOX_AXIS] - _BOX_SIGN[None, :] * half[:, _BOX_AXIS])
        on[none_on, np.argmin(gap[none_on], axis=1)] = True
    # Adjacent facets: share an edge with a facet containing the point = a different axis; minus those containing it.
    axis_on = (on.astype(np.int8) @ _FACE_AXIS) > 0  # (K, 3): axes of the facets containing the point
    neighbour = (axis_on.astype(np.int8) @ _OTHER_AXIS) > 0  # (K, 6): facet on another axis than one of those
    return V, neighbour & ~on


def facet_vectors(world: World, pairs: PairSet, rows: np.ndarray) -> FacetVectors:
    """The V_i of the obstacle pairs ``rows`` (robot/robot pairs and smooth obstacles have none)."""
    rows = np.asarray(rows, dtype=np.int64)
    if _kernels is None:
        return _facet_vectors_numpy(world, pairs, rows)
    obstacle = pairs.obstacle[rows]
    is_box = world.obs_is_box[obstacle]
    b = rows[is_box]
    pair, facet, v = _kernels.box_facets(b, pairs.p2, obstacle[is_box], world.obs_rotation, world.obs_translation,
                                         world.obs_half, _BOX_TOL_M)
    if not is_box.all():  # hulls and prisms (cylinders): the polytope's own feature lookup
        p_, f_, v_ = _polytope_rows(world, pairs, rows[~is_box])
        if p_:
            pair = np.concatenate([pair, np.array(p_, dtype=np.int64)])
            facet = np.concatenate([facet, np.array(f_, dtype=np.int64)])
            v = np.concatenate([v, np.array(v_).reshape(-1, 3)])
    if pair.size == 0:
        return NO_VECTORS
    pair, facet, v, v_robot, score, chosen = _kernels.finish_vectors(pair, facet, np.ascontiguousarray(v),
                                                                     pairs.n, MIN_V_NORM_M)
    return FacetVectors(pair, facet, pairs.p2[pair], v, v_robot, score, chosen)


def _polytope_rows(world: World, pairs: PairSet, rows: np.ndarray):
    out_pair, out_facet, out_v = [], [], []
    for k in rows.tolist():
        info = world.obstacle_info[int(pairs.obstacle[k])]
        if info.polytope is None:
            continue
        R, t = info.rotation, info.translation
        x2_local = R.T @ (pairs.p2[k] - t)
        feature = info.polytope.feature_at(x2_local)
        for facet in feature.adjacent:
            out_pair.append(k)
            out_facet.append(facet)
            out_v.append(R @ (info.polytope.closest_point_on_facet(facet, x2_local) - x2_local))
    return out_pair, out_facet, out_v


def _facet_vectors_numpy(world: World, pairs: PairSet, rows: np.ndarray) -> FacetVectors:
    """The same as ``facet_vectors`` in numpy only (used when numba is not installed)."""
    out_pair, out_facet, out_v = [], [], []
    rows = np.asarray(rows, dtype=int)
    obstacle = pairs.obstacle[rows]
    is_box = world.obs_is_box[obstacle]
    if is_box.any():
        b = rows[is_box]
        o = obstacle[is_box]
        R, t, half = world.obs_rotation[o], world.obs_translation[o], world.obs_half[o]
        p_local = np.einsum("kji,kj->ki", R, pairs.p2[b] - t)
        V_local, mask = _box_vectors(p_local, half)
        kk, ff = np.nonzero(mask)
        out_pair.append(b[kk])
        out_facet.append(ff)
        out_v.append(np.einsum("kij,kj->ki", R[kk], V_local[kk, ff]))
    p_, f_, v_ = _polytope_rows(world, pairs, rows[~is_box])  # the same hull facets as the compiled path
    if p_:
        out_pair.append(np.array(p_, dtype=int))
        out_facet.append(np.array(f_, dtype=int))
        out_v.append(np.array(v_))
    if not out_pair:
        return NO_VECTORS
    pair = np.concatenate(out_pair)
    facet = np.concatenate(out_facet)
    v = np.concatenate(out_v)
    norm = np.linalg.norm(v, axis=1)
    ok = np.isfinite(norm) & (norm > MIN_V_NORM_M)
    pair, facet, v, norm = pair[ok], facet[ok], v[ok], norm[ok]
    n = pairs.n[pair]
    v_robot = -v + (n * v).sum(axis=1, keepdims=True) * n  # projection of -V_i on the plane of normal n
    score = norm + np.linalg.norm(v_robot, axis=1)
    chosen = np.zeros(len(pair), dtype=bool)
    order = np.lexsort((score, pair))  # by pair, then score: the first row of each pair is its best
    first = np.ones(len(order), dtype=bool)
    first[1:] = pair[order][1:] != pair[order][:-1]
    chosen[order[first]] = True
    return FacetVectors(pair, facet, pairs.p2[pair], v, v_robot, score, chosen)


def damped_pinv_step(J: np.ndarray, dx: np.ndarray, damping: float) -> np.ndarray:
    """dq = J^T (J J^T + damping I)^-1 dx (eq. 8, damped so a singular J J^T gives a finite step)."""
    A = J @ J.T + damping * np.eye(J.shape[0])
    try:
        y = np.linalg.solve(A, dx)
    except np.linalg.LinAlgError:
        return np.zeros(J.shape[1])
    dq = J.T @ y
    return dq if np.all(np.isfinite(dq)) else np.zeros(J.shape[1])


def facet_switch_steps(vectors: FacetVectors, pairs: PairSet, rows: np.ndarray, facet_step_m: float,
                       damping: float, *, step_rad: float, dq_goal: np.ndarray | None = None,
                       null_space_weight: float = 0.0) -> list[np.ndarray | None]:
    """dq_i for each pair of ``rows`` from its chosen V_i, None for a pair without facet vectors.

    dq_i = J^+ dx_i (eq. 8), rescaled so its largest joint moves ``step_rad`` (the scale of the goal step it
    is blended with), plus ``null_space_weight`` x the goal step projected on the null space of J,
    (I - J^+ J) dq_g: motion that does not move the witness point, so switching one constraint does not stop
    the rest of the task (with weight 0, eq. 8 exactly).
    """
    out: list[np.ndarray | None] = [None] * len(rows)
    sel = np.flatnonzero(vectors.chosen)
    if sel.size == 0:
        return out
    where = {int(k): i for i, k in enumerate(rows)}
    ks = vectors.pair[sel]
    v = vectors.v[sel]
    if _kernels is not None:
        use_goal = dq_goal is not None and null_space_weight > 0
        goal = np.ascontiguousarray(dq_goal, dtype=float) if use_goal else np.zeros(pairs.J1.shape[2])
        try:
            dq, ok = _kernels.switch_steps(np.ascontiguousarray(v), np.ascontiguousarray(pairs.J1[ks]),
                                           float(facet_step_m), float(damping), float(step_rad), goal,
                                           float(null_space_weight), use_goal)
        except Exception:  # noqa: BLE001  (a singular or non-finite system: no facet step, as below)
            return out
        for k, row, good in zip(ks.tolist(), dq, ok.tolist()):
            if good:
                out[where[k]] = row
        return out
    dx = facet_step_m * v / np.linalg.norm(v, axis=1, keepdims=True)
    J = pairs.J1[ks]  # (K, 3, nv)
    A = J @ np.swapaxes(J, 1, 2) + damping * np.eye(3)
    try:
        y = np.linalg.solve(A, dx[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        return out
    dq = np.einsum("kin,ki->kn", J, y)  # J^T (J J^T + damping I)^-1 dx
    dq *= step_rad / np.maximum(np.abs(dq).max(axis=1, keepdims=True), 1e-12)
    if dq_goal is not None and null_space_weight > 0:
        Jg = np.einsum("kin,n->ki", J, dq_goal)
        yg = np.linalg.solve(A, Jg[:, :, None])[:, :, 0]
        dq += null_space_weight * (dq_goal[None, :] - np.einsum("kin,ki->kn", J, yg))
    for k, row in zip(ks, dq):
        if np.all(np.isfinite(row)):
            out[where[int(k)]] = row
    return out


def blend(dq_goal: np.ndarray, alphas: np.ndarray, dq_switch: list[np.ndarray | None]) -> np.ndarray:
    """Eq. 7, averaged over the N active constraints so the result keeps the scale of one step:

    dq = 1/N sum_k [alpha^k dq_g + (1 - alpha^k) dq_i^k]. A pair without a facet step contributes dq_g.
    """
    if len(dq_switch) == 0:
        return dq_goal
    S = np.array([dq_goal if dqi is None else dqi for dqi in dq_switch])  # a None row gives dq_g either way
    a = np.asarray(alphas, dtype=float)[:, None]
    return (a * dq_goal + (1.0 - a) * S).mean(axis=0)


def facet_displacement(world: World, pairs: PairSet, rows: np.ndarray, d_s: np.ndarray, d_i: float,
                       dq_goal: np.ndarray, *, facet_step_m: float, damping: float, step_rad: float,
                       null_space_weight: float = 0.0) -> tuple[FacetVectors, np.ndarray, np.ndarray, np.ndarray]:
    """Section 2.2 for the active obstacle pairs ``rows``: (the V_i, the eq. 7 blend of the goal step with the
    eq. 8 steps, which pairs have a facet step (one per pair of ``pairs``), each V_i's eq. 7 weight).

    ``d_s`` (m) is each pair's security distance, alpha^k = clip((d - d_s) / (d_i - d_s), 0, 1) its eq. 7
    weight. When every obstacle of ``rows`` is a box or smooth, one compiled call (``_facet_kernels.facet_step``) does
    it all; otherwise ``facet_vectors``, ``facet_switch_steps`` and ``blend`` in turn (the same arithmetic).
    """
    n = len(pairs)
    rows = np.asarray(rows, dtype=np.int64)
    if rows.size == 0:  # no active obstacle pair: eq. 7 is the goal step
        return NO_VECTORS, dq_goal, np.zeros(n, bool), np.zeros(0)
    if _kernels is not None:  # every obstacle of ``rows`` a box or smooth (the kernel checks): one call
        use_goal = null_space_weight > 0
        pair, facet, origin, v, v_robot, score, chosen, dq, switched, vec_weight, solved = _kernels.facet_step(
            rows, n, pairs.d, d_s, float(d_i), pairs.p2, pairs.n, pairs.J1, pairs.obstacle, world.obs_rotation,
            world.obs_translation, world.obs_half, world.obs_facets, _BOX_TOL_M, MIN_V_NORM_M, float(facet_step_m),
            float(damping), float(step_rad), dq_goal, float(null_space_weight), use_goal)
        if solved:
            return FacetVectors(pair, facet, origin, v, v_robot, score, chosen), dq, switched, vec_weight
    alphas = alpha(pairs.d[rows], d_s[rows], d_i)
    vectors = facet_vectors(world, pairs, rows)
    switch = facet_switch_steps(vectors, pairs, rows, facet_step_m, damping, step_rad=step_rad, dq_goal=dq_goal,
                                null_space_weight=null_space_weight)
    dq_des = blend(dq_goal, alphas, switch)  # eq. 7
    switched = np.zeros(n, bool)
    switched[rows] = [s is not None for s in switch]
    weight_of_pair = np.zeros(n)
    weight_of_pair[rows] = (1.0 - alphas) / len(rows)  # the share of dq_i^k in the averaged eq. 7
    return vectors, dq_des, switched, weight_of_pair[vectors.pair]
