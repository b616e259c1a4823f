"""The proximity layer: every pair closer than d_i, with witness points, normals, point Jacobians and features.

Broad phase in numpy (a bounding sphere per moving geometry against each obstacle's box, sphere against sphere
for robot/robot pairs), then coal's exact signed distance on the surviving pairs only, then the Jacobian rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from workbench.geometry.polytope import Feature
from workbench.world import PAYLOAD_OBSTACLE, ROBOT_OBSTACLE, World

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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

    def __len__(self) -> int:
        return int(self.d.shape[0])

    @property
    def min_distance(self) -> float:
        return float(self.d.min()) if len(self) else float("inf")


def point_jacobians(world: World, joints: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Linear Jacobians (N, 3, nv) of world points fixed on the bodies of ``joints`` (after computeJointJacobians).

    J_p = J_v - [p - o_j]x J_w, with J_v, J_w the joint's Jacobian in LOCAL_WORLD_ALIGNED; one binding call per
    distinct joint, the rest in numpy. Rows of joint 0 (the world) are zero.
    """
    model, data = world.model, world.data
    n = len(joints)
    out = np.zeros((n, 3, model.nv))
    moving = np.flatnonzero(joints > 0)
    if moving.size == 0:
        return out
    uniq, inverse = np.unique(joints[moving], return_inverse=True)
    J6 = np.empty((len(uniq), 6, model.nv))
    origin = np.empty((len(uniq), 3))
    for u, j in enumerate(uniq):
        J6[u] = pin.getJointJacobian(model, data, int(j), _LWA)
        origin[u] = data.oMi[int(j)].translation
    Jv, Jw = J6[inverse, :3], J6[inverse, 3:]
    r = points[moving] - origin[inverse]  # (m, 3)
    rx, ry, rz = r[:, 0, None], r[:, 1, None], r[:, 2, None]
    out[moving, 0] = Jv[:, 0] - (ry * Jw[:, 2] - rz * Jw[:, 1])
    out[moving, 1] = Jv[:, 1] - (rz * Jw[:, 0] - rx * Jw[:, 2])
    out[moving, 2] = Jv[:, 2] - (rx * Jw[:, 1] - ry * Jw[:, 0])
    return out


def broad_phase(world: World, d_i: float) -> np.ndarray:
    """Indices of pairs whose bounding volumes are closer than d_i (after ``update_placements``)."""
    bp = world.broad
    oMi = world.data.oMi
    centres = bp.centres  # static rows (the base) stay as written at build time
    for j, rows, local in bp.groups:  # one SE3 read per joint, not per geometry
        m = oMi[j]
        centres[rows] = local @ m.rotation.T + m.translation
    lower = np.empty(world.n_pairs)
    c = centres[bp.obs_g1]
    diff = c - bp.obs_t
    local = np.einsum("nji,nj->ni", bp.obs_R, diff)  # R^T (c - t)
    outside = np.maximum(np.abs(local) - bp.obs_half, 0.0)
    lower[bp.obs_pairs] = np.sqrt(np.einsum("ni,ni->n", outside, outside)) - bp.obs_r
    diff = centres[bp.rr_g1] - centres[bp.rr_g2]
    lower[bp.rr_pairs] = np.sqrt(np.einsum("ni,ni->n", diff, diff)) - bp.rr_r
    return np.flatnonzero(lower < d_i)


def active_pairs(world: World, q: np.ndarray, d_i: float, *, features: bool = True) -> PairSet:
    """Every pair with signed distance below ``d_i`` (m) at configuration ``q``."""
    model, data = world.model, world.data
    gm, gd = world.geometry_model, world.geometry_data
    pin.computeJointJacobians(model, data, q)  # runs forward kinematics too
    pin.updateGeometryPlacements(model, data, gm, gd)
    candidates = broad_phase(world, d_i)
    d_list, p1_list, p2_list, n_list, keep = [], [], [], [], []
    for k in candidates:
        res = pin.computeDistance(gm, gd, int(k))
        d = res.min_distance
        if d < d_i:
            keep.append(k)
            d_list.append(d)
            p1_list.append(res.getNearestPoint1())
            p2_list.append(res.getNearestPoint2())
            n_list.append(res.normal)
    nv = model.nv
    if not keep:
        e3 = np.zeros((0, 3))
        return PairSet(np.zeros(0, int), np.zeros(0, int), np.zeros(0, int), np.zeros(0), e3, e3, e3,
                       np.zeros((0, 3, nv)), np.zeros((0, 3, nv)), np.zeros((0, nv)), (), ())
    idx = np.array(keep, dtype=int)
    d = np.array(d_list)
    p1, p2, n = np.array(p1_list), np.array(p2_list), np.array(n_list)
    n = _safe_normals(n, p1, p2, d)
    g1, g2 = world.pair_geoms[idx, 0], world.pair_geoms[idx, 1]
    J1 = point_jacobians(world, world.geom_parent[g1], p1)
    J2 = point_jacobians(world, world.geom_parent[g2], p2)
    grad = np.einsum("ni,niv->nv", n, J2 - J1)
    kind = world.pair_kind[idx]
    obstacle = world.pair_obstacle[idx]
    feats: list[Feature | None] = []
    for i in range(len(idx)):
        feats.append(obstacle_feature(world, int(obstacle[i]), p2[i]) if features and obstacle[i] >= 0 else None)
    names = tuple((world.geom_names[a], world.geom_names[b]) for a, b in zip(g1, g2))
    return PairSet(idx, kind, obstacle, d, p1, p2, n, J1, J2, grad, tuple(feats), names)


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
