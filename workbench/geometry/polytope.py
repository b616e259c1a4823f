"""Convex polytopes with facets, their adjacency, and the feature (face, edge, vertex) under a surface point.

Boxes and convex hulls of meshes are exact polytopes; a cylinder is described, for the facet-switch step only,
by a prism with ``CYLINDER_SIDES`` sides (its collision geometry stays the exact cylinder).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CYLINDER_SIDES = 16
FEATURE_TOL_M = 1e-4  # a point within 0.1 mm of a facet plane lies on that facet


@dataclass(frozen=True)
class Feature:
    """Where a witness point lies on an obstacle: ``kind`` is face, edge, vertex or smooth (no facets)."""

    kind: str
    faces: tuple[int, ...]  # facets containing the point
    adjacent: tuple[int, ...]  # facets sharing an edge with one of ``faces``, not containing the point


@dataclass(frozen=True)
class Polytope:
    """A convex polytope in its local frame: facet planes ``n . x = offset`` and facet polygons."""

    normals: np.ndarray  # (F, 3) outward unit normals
    offsets: np.ndarray  # (F,)
    vertices: np.ndarray  # (V, 3)
    facets: tuple[np.ndarray, ...]  # per facet, vertex indices in order around the polygon
    neighbours: tuple[frozenset[int], ...]  # per facet, facets sharing an edge
    # Per facet, precomputed edge data for ``closest_point_on_facet``: start points, edge vectors, inward
    # in-plane normals and squared lengths, each (E, 3) or (E,).
    edges: tuple[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], ...] = ()

    def feature_at(self, p_local: np.ndarray, tol: float = FEATURE_TOL_M) -> Feature:
        on = np.flatnonzero(np.abs(self.normals @ p_local - self.offsets) < tol)
        if on.size == 0:  # numerically inside or off the surface: take the nearest facet
            on = np.array([int(np.argmax(self.normals @ p_local - self.offsets))])
        faces = tuple(int(i) for i in on)
        kind = {1: "face", 2: "edge"}.get(len(faces), "vertex")
        adjacent = sorted(set().union(*(self.neighbours[i] for i in faces)) - set(faces))
        return Feature(kind, faces, tuple(adjacent))

    def closest_point_on_facet(self, facet: int, p_local: np.ndarray) -> np.ndarray:
        """Closest point of the facet polygon (in 3-D) to ``p_local``."""
        n = self.normals[facet]
        a, edge, inward, len2 = self.edges[facet]
        x = p_local - (n @ p_local - self.offsets[facet]) * n  # projection on the facet plane
        rel = x - a
        # Inside test: x on the inner side of every edge (polygon ordered counter-clockwise about n).
        if ((rel * inward).sum(axis=1) >= -1e-12).all():
            return x
        t = np.clip((rel * edge).sum(axis=1) / len2, 0.0, 1.0)
        candidates = a + t[:, None] * edge
        diff = candidates - p_local
        return candidates[int(np.argmin((diff * diff).sum(axis=1)))]


def _from_vertices_and_planes(vertices: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                              tol: float = 1e-7) -> Polytope:
    facets, edges_of = [], []
    for n, o in zip(normals, offsets):
        idx = np.flatnonzero(np.abs(vertices @ n - o) < tol * max(1.0, abs(o)) + 1e-9)
        pts = vertices[idx]
        c = pts.mean(axis=0)
        u = pts[0] - c
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        ang = np.arctan2((pts - c) @ v, (pts - c) @ u)
        ordered = idx[np.argsort(ang)]
        facets.append(ordered)
        edges_of.append({frozenset((int(a), int(b))) for a, b in zip(ordered, np.roll(ordered, -1))})
    neighbours = []
    for i, ei in enumerate(edges_of):
        neighbours.append(frozenset(j for j, ej in enumerate(edges_of) if j != i and ei & ej))
    edges = []
    for n, ordered in zip(normals, facets):
        a = vertices[ordered]
        e = np.roll(a, -1, axis=0) - a
        edges.append((a, e, np.cross(n, e), np.maximum((e * e).sum(axis=1), 1e-18)))
    return Polytope(normals, offsets, vertices, tuple(facets), tuple(neighbours), tuple(edges))


def box_polytope(size: tuple[float, float, float]) -> Polytope:
    h = 0.5 * np.asarray(size, dtype=float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    vertices = signs * h
    normals = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], dtype=float)
    offsets = np.array([h[0], h[0], h[1], h[1], h[2], h[2]])
    return _from_vertices_and_planes(vertices, normals, offsets)


def prism_polytope(radius: float, length: float, sides: int = CYLINDER_SIDES) -> Polytope:
    ang = 2 * np.pi * (np.arange(sides) + 0.5) / sides
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1) * radius / np.cos(np.pi / sides)
    vertices = np.concatenate([np.c_[ring, np.full(sides, -length / 2)], np.c_[ring, np.full(sides, length / 2)]])
    side_ang = 2 * np.pi * (np.arange(sides) + 1.0) / sides
    normals = np.concatenate([np.c_[np.cos(side_ang), np.sin(side_ang), np.zeros(sides)],
                              [[0, 0, -1.0], [0, 0, 1.0]]])
    offsets = np.concatenate([np.full(sides, radius), [length / 2, length / 2]])
    return _from_vertices_and_planes(vertices, normals, offsets)


def hull_polytope(points: np.ndarray) -> Polytope:
    """The convex hull of ``points`` as a polytope with merged coplanar facets."""
    import trimesh

    hull = trimesh.Trimesh(vertices=np.asarray(points, dtype=float)).convex_hull
    normals, offsets = [], []
    covered = np.zeros(len(hull.faces), dtype=bool)
    for facet, n in zip(hull.facets, hull.facets_normal):
        covered[facet] = True
        normals.append(n)
        offsets.append(float(n @ hull.vertices[hull.faces[facet[0]][0]]))
    for fi in np.flatnonzero(~covered):
        n = hull.face_normals[fi]
        normals.append(n)
        offsets.append(float(n @ hull.vertices[hull.faces[fi][0]]))
    return _from_vertices_and_planes(np.asarray(hull.vertices), np.asarray(normals), np.asarray(offsets), tol=1e-6)
