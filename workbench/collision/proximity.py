"""The proximity layer: every pair closer than d_i, with witness points, normals, point Jacobians and features.

Broad phase in numpy (a bounding sphere per moving geometry against each obstacle's box, sphere against sphere
for robot/robot pairs), then coal's exact signed distance on the surviving pairs only, then the Jacobian rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from workbench._arrays import writable
from workbench._numba import kernel_modules
from workbench._records import fast_frozen
from workbench.geometry.polytope import Feature
from workbench.collision.world import PAYLOAD_OBSTACLE, ROBOT_OBSTACLE, World, lower_bounds_numpy

_broad_kernel = None
_gjk_kernel = None
_proximity_kernel = None
_broad_kernel, _gjk_kernel, _proximity_kernel = kernel_modules(  # None: the numpy form and coal alone
    "workbench.collision._broad_kernel", "workbench.collision._gjk_kernel", "workbench.collision._proximity_kernel")


@fast_frozen
@dataclass(frozen=True)
class PairSet:
    """Active pairs at one configuration (all arrays have one row per pair)."""

    pair: np.ndarray  # (N,) index of the pair in the world
    kind: np.ndarray  # (N,) ROBOT_OBSTACLE, PAYLOAD_OBSTACLE, PAYLOAD_ROBOT or SELF
    obstacle: np.ndarray  # (N,) scene obstacle index, -1 for robot/robot pairs
    d: np.ndarray  # (N,) signed distance, m
    p1: np.ndarray  # (N, 3) witness point on the robot side (world frame), m
    p2: np.ndarray  # (N, 3) witness point on the other side, m
    n: np.ndarray  # (N, 3) unit normal from p1 towards p2
    J1: np.ndarray  # (N, 3, nv) linear Jacobian of p1 (fixed on its body)
    J2: np.ndarray  # (N, 3, nv) linear Jacobian of p2 (zero for an obstacle)
    grad: np.ndarray  # (N, nv) dd/dq = n^T (J2 - J1)
    features: tuple[Feature | None, ...]  # obstacle feature under p2 (None for robot/robot pairs, spheres)
    names: tuple[tuple[str, str], ...]
    placements: np.ndarray | None = None  # (njoints, 4, 4) every joint's world placement at this configuration

    def __len__(self) -> int:
        return int(self.d.shape[0])

    @property  # (not functools.cached_property, whose lock costs more than this on Python 3.11)
    def min_distance(self) -> float:
        return min(self.d.tolist()) if self.d.shape[0] else float("inf")


def point_jacobians(world: World, joints: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Linear Jacobians (N, 3, nv) of world points fixed on the bodies of ``joints`` (after computeJointJacobians).

    ``data.J`` (one binding read) holds every joint's motion subspace in the world frame; the linear velocity
    of a world point p is v - p x w, so J_p = mask_j (J_v - [p]x J_w), mask_j the columns of the joints that
    support joint j. All points in one matrix product. Rows of joint 0 (the world) are zero.
    """
    J = world.data.J  # (6, nv), world frame
    nv = J.shape[1]
    n = len(points)
    if n == 0:
        return np.zeros((0, 3, nv))
    # [e_k]x J_w for k = x, y, z side by side: (3, 3 nv); points @ it = [p]x J_w for every point.
    cross = (_SKEW_BASIS @ J[3:]).reshape(3, 3, nv).reshape(3, 3 * nv)
    out = J[:3][None, :, :] - (np.asarray(points, dtype=float) @ cross).reshape(n, 3, nv)
    out *= world.support_mask[np.asarray(joints, dtype=int)][:, None, :]
    return out


# _SKEW_BASIS @ w stacks [e_x]x w, [e_y]x w, [e_z]x w: rows (k, i) of [e_k]x.
_SKEW_BASIS = np.array([[0, 0, 0], [0, 0, -1], [0, 1, 0],
                        [0, 0, 1], [0, 0, 0], [-1, 0, 0],
                        [0, -1, 0], [1, 0, 0], [0, 0, 0]], dtype=float)


def broad_phase(world: World, d_i: float, H: np.ndarray | None = None) -> np.ndarray:
    """Indices of pairs whose bounding volumes are closer than d_i (after ``update_placements``, whose joint
    placements ``H`` spare reading them again), in increasing order."""
    if _broad_kernel is not None and H is not None:
        return _broad_kernel.candidates(H, *world.broad.kernel_args, float(d_i))
    return np.flatnonzero(pair_lower_bounds(world, H) < d_i)


def pair_lower_bounds(world: World, H: np.ndarray | None = None) -> np.ndarray:
    """Per pair, a lower bound (m) of its signed distance at the joint placements ``H`` (njoints, 4, 4) of
    ``World.update_placements`` (None: read them from pinocchio's data, after the last kinematics call).

    A bounding sphere per moving geometry against each obstacle's oriented box, sphere against sphere for
    robot/robot pairs, in one compiled loop (``_broad_kernel``) or, without numba, ``lower_bounds_numpy``.
    """
    bp = world.broad
    if H is None:
        H = world.joint_placements()
    if _broad_kernel is not None:
        return _broad_kernel.lower_bounds(H, *bp.kernel_args)
    return lower_bounds_numpy(world, H)


def near_witnesses(world: World, d_i: float, H: np.ndarray | None = None
                   ) -> tuple[list[int], np.ndarray, np.ndarray, np.ndarray]:
    """(pair indices, signed distances m, robot-side witness points, raw normals) of every pair closer than
    ``d_i`` (after ``update_placements``, which gave ``H``), in increasing pair order: the broad phase, then the
    compiled GJK over the candidates (``_gjk_kernel``) with coal for the pairs it leaves (other shapes, contact,
    penetration), or coal for every candidate without numba."""
    cand = broad_phase(world, d_i, H)
    if _gjk_kernel is not None and H is not None:
        keep, d, p1, n, left = _gjk_kernel.candidates_distances(H, cand, *world.narrow.kernel_args, float(d_i))
        return _with_coal(world, keep, d, p1, n, left, d_i)
    return _coal_witnesses(world, cand.tolist(), d_i)


def _with_coal(world: World, keep: np.ndarray, d: np.ndarray, p1: np.ndarray, n: np.ndarray, left: np.ndarray,
               d_i: float) -> tuple[list[int], np.ndarray, np.ndarray, np.ndarray]:
    """GJK's kept pairs merged in pair order with coal's answer for the pairs it ``left`` (pinocchio's geometry
    placements must be those of the configuration)."""
    if not left.shape[0]:
        return keep.tolist(), d, p1, n
    k2, d2, p12, n2 = _coal_witnesses(world, left.tolist(), d_i)
    if not k2:
        return keep.tolist(), d, p1, n
    pairs = np.concatenate([keep, np.array(k2, dtype=np.int64)])
    order = np.argsort(pairs, kind="stable")
    return (pairs[order].tolist(), np.concatenate([d, d2])[order], np.concatenate([p1, p12])[order],
            np.concatenate([n, n2])[order])


def _coal_witnesses(world: World, cand: list[int], d_i: float) -> tuple[list[int], np.ndarray, np.ndarray, np.ndarray]:
    """``near_witnesses`` of the pairs ``cand`` by one coal call each (pinocchio's geometry placements must be
    those of the configuration: ``update_placements`` sets them)."""
    distance = world.coal_distance
    keep, d_list, p1_list, n_list = [], [], [], []
    for k in cand:
        res = distance(k)
        d = res.min_distance
        if d < d_i:
            keep.append(k)
            d_list.append(d)
            p1_list.append(res.getNearestPoint1())
            n_list.append(res.normal)
    if not keep:
        return keep, np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    return keep, np.array(d_list), np.array(p1_list), np.array(n_list)


def unit_normals(world: World, keep: list[int], d: np.ndarray, p1: np.ndarray,
                 n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit normals, other-side witness points) from ``near_witnesses``' raw normals: p2 = p1 + d n (coal:
    p2 - p1 == d n, also in penetration), a zero or non-finite normal (coincident witness points) repaired
    from the stored p2 (``_safe_normals``)."""
    norm = np.sqrt(np.einsum("ni,ni->n", n, n))
    bad = np.flatnonzero(~(norm >= 0.5))  # rare
    p2_bad = None
    if bad.size:  # p2 from coal at the configuration's placements (which its callers have set)
        p2_bad = np.array([world.coal_distance(keep[i]).getNearestPoint2() for i in bad.tolist()])
        n = n.copy()
        n[bad] = _safe_normals(n[bad], p1[bad], p2_bad, d[bad])
        norm[bad] = 1.0
    n = n / norm[:, None]
    p2 = p1 + d[:, None] * n
    if p2_bad is not None:
        p2[bad] = p2_bad
    return n, p2


def rows_pair_set(world: World, keep: np.ndarray, d, p1, p2, n, J1, J2, grad, H, *, features: bool) -> PairSet:
    """The ``PairSet`` of the compiled proximity's sound rows (``_proximity_kernel.active_rows``: the kept pair
    indices and their rows), with the obstacle features under p2 when ``features``."""
    names = world.pair_names
    obstacle = world.pair_obstacle[keep]
    feats = _features(world, obstacle, p2) if features and keep.shape[0] else (None,) * keep.shape[0]
    return PairSet(keep, world.pair_kind[keep], obstacle, d, p1, p2, n, J1, J2, grad, feats,
                   tuple([names[k] for k in keep.tolist()]), H)


def active_pairs(world: World, q: np.ndarray, d_i: float, *, features: bool = True) -> PairSet:
    """Every pair with signed distance below ``d_i`` (m) at configuration ``q``."""
    model, data = world.model, world.data
    if (_proximity_kernel is not None and _gjk_kernel is not None and _broad_kernel is not None
            and world.chain is not None):  # one compiled call (``_proximity_kernel``, which embeds both)
        packed = world.packed  # the world's arrays in two buffers: three arrays to unbox instead of 36
        H, keep_a, d, p1, n, left, n_u, p2, J1, J2, grad, ok = _proximity_kernel.active_rows_packed(
            writable(np.ascontiguousarray(q, dtype=float)), packed.F, packed.I, float(d_i))
        if ok:
            return rows_pair_set(world, keep_a, d, p1, p2, n_u, J1, J2, grad, H, features=features)
        world.update_pinocchio(q, jacobians=True)  # what GJK left goes to coal, which reads the placements; data.J
        keep, d, p1, n = _with_coal(world, keep_a, d, p1, n, left, d_i)
    else:
        H = world.update_placements(q, jacobians=True)
        keep, d, p1, n = near_witnesses(world, d_i, H)
    nv = model.nv
    if not keep:
        e3 = np.zeros((0, 3))
        return PairSet(np.zeros(0, int), np.zeros(0, int), np.zeros(0, int), np.zeros(0), e3, e3, e3,
                       np.zeros((0, 3, nv)), np.zeros((0, 3, nv)), np.zeros((0, nv)), (), (), H)
    idx = np.array(keep)
    obstacle = world.pair_obstacle[idx]
    kind = world.pair_kind[idx]
    pair_names = world.pair_names
    names = tuple([pair_names[k] for k in keep])
    if _broad_kernel is not None:  # the chain's world Jacobians when it is one, as the one-call form's
        J = world.chain.world_jacobian(H) if world.chain is not None else data.J
        n_u, p2, J1, J2, grad, ok = _broad_kernel.pair_rows(J, p1, n, d, world.pair_joint1[idx],
                                                            world.pair_joint2[idx], world.support_mask)
        if ok:
            feats = _features(world, obstacle, p2) if features else (None,) * len(keep)
            return PairSet(idx, kind, obstacle, d, p1, p2, n_u, J1, J2, grad, feats, names, H)
    g1, g2 = world.pair_geoms[idx, 0], world.pair_geoms[idx, 1]
    n, p2 = unit_normals(world, keep, d, p1, n)
    J1 = point_jacobians(world, world.geom_parent[g1], p1)
    J2 = np.zeros_like(J1)
    rr = np.flatnonzero(obstacle < 0)
    if rr.size:
        J2[rr] = point_jacobians(world, world.geom_parent[g2[rr]], p2[rr])
        grad = np.einsum("ni,niv->nv", n, J2 - J1)
    else:
        grad = -np.einsum("ni,niv->nv", n, J1)
    feats = _features(world, obstacle, p2) if features else (None,) * len(keep)
    return PairSet(idx, kind, obstacle, d, p1, p2, n, J1, J2, grad, feats, names, H)


def near_pairs(world: World, q: np.ndarray, d_i: float) -> tuple[np.ndarray, np.ndarray]:
    """(pair indices, signed distances m) of every pair closer than ``d_i`` at ``q``: the distances of
    ``active_pairs`` without normals or Jacobians (the local graph's cell test needs only these)."""
    H = world.update_placements(q)
    if _gjk_kernel is not None:
        keep, d, _, _ = near_witnesses(world, d_i, H)
        return np.array(keep, dtype=int), d
    distance = world.coal_distance
    keep, d_list = [], []
    for k in broad_phase(world, d_i, H).tolist():
        d = distance(k).min_distance
        if d < d_i:
            keep.append(k)
            d_list.append(d)
    return np.array(keep, dtype=int), np.array(d_list, dtype=float)


def coal_distances(world: World, q: np.ndarray, pairs: Sequence[int]) -> list[float]:
    """Signed distances (m) of the world pairs ``pairs`` at ``q``, by coal (its EPA inside a penetration): what
    the compiled GJK certifies in contact without measuring it."""
    world.update_pinocchio(q)
    return [world.coal_distance(int(k)).min_distance for k in pairs]


def _features(world: World, obstacle: np.ndarray, p2: np.ndarray) -> tuple[Feature | None, ...]:
    return tuple(obstacle_feature(world, int(o), p2[i]) if o >= 0 else None for i, o in enumerate(obstacle.tolist()))


def obstacle_feature(world: World, obstacle: int, p_world: np.ndarray) -> Feature | None:
    info = world.obstacle_info[obstacle]
    if info.polytope is None:
        return Feature("smooth", (), ())
    local = info.rotation.T @ (p_world - info.translation)
    return info.polytope.feature_at(local)


def _safe_normals(n: np.ndarray, p1: np.ndarray, p2: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Replace zero-length or non-finite normals (coincident witness points) by p2 - p1, else by +z."""
    norm = np.linalg.norm(n, axis=1)
    bad = ~np.isfinite(norm) | (norm < 0.5)
    if np.any(bad):
        alt = p2[bad] - p1[bad]
        an = np.linalg.norm(alt, axis=1, keepdims=True)
        fallback = np.where(an > 1e-12, alt / np.maximum(an, 1e-12) * np.sign(d[bad] + 1e-300)[:, None],
                            np.array([0.0, 0.0, 1.0]))
        n = n.copy()
        n[bad] = fallback
    return n / np.linalg.norm(n, axis=1, keepdims=True)


KIND_OBSTACLE = (ROBOT_OBSTACLE, PAYLOAD_OBSTACLE)
