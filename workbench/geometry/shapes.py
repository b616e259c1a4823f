"""Scene shapes to coal collision geometry, polytopes (for facets) and trimesh meshes (for display)."""

from __future__ import annotations

from functools import lru_cache

import coal
import numpy as np
import pinocchio as pin

from workbench.geometry.polytope import Polytope, box_polytope, hull_polytope, prism_polytope
from workbench.scene.model import Pose, Shape


def se3(pose: Pose) -> pin.SE3:
    x, y, z, w = pose.quat_xyzw
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.asarray(pose.position, dtype=float))


def pose_from_se3(m: pin.SE3) -> Pose:
    q = pin.Quaternion(m.rotation)
    return Pose(tuple(float(v) for v in m.translation), (float(q.x), float(q.y), float(q.z), float(q.w)))


@lru_cache(maxsize=256)
def _mesh_hull_points(path: str, scale: tuple[float, float, float]) -> np.ndarray:
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    pts = np.asarray(mesh.convex_hull.vertices, dtype=float) * np.asarray(scale)
    return pts


def collision_geometry(shape: Shape) -> coal.CollisionGeometry:
    if shape.kind == "box":
        return coal.Box(*shape.size)  # full side lengths
    if shape.kind == "sphere":
        return coal.Sphere(shape.radius)
    if shape.kind == "cylinder":
        return coal.Cylinder(shape.radius, shape.length)
    return convex_from_points(_mesh_hull_points(shape.mesh, tuple(shape.scale)))


def convex_from_points(points: np.ndarray) -> coal.CollisionGeometry:
    """coal's convex hull of a point set (via a triangle BVH: coal's convexHull binding takes no numpy)."""
    import trimesh

    hull = trimesh.Trimesh(vertices=np.asarray(points, dtype=float)).convex_hull
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(hull.faces), len(hull.vertices))
    for face in hull.faces:
        bvh.addTriangle(*(np.asarray(hull.vertices[i], dtype=float) for i in face))
    bvh.endModel()
    bvh.buildConvexHull(True, "Qt")
    return bvh.convex


def polytope(shape: Shape) -> Polytope | None:
    """Facets of the shape, or None for a smooth one (sphere)."""
    if shape.kind == "box":
        return box_polytope(shape.size)
    if shape.kind == "cylinder":
        return prism_polytope(shape.radius, shape.length)
    if shape.kind == "mesh":
        return hull_polytope(_mesh_hull_points(shape.mesh, tuple(shape.scale)))
    return None


def local_aabb_half(shape: Shape) -> np.ndarray:
    """Half extents (m) of the shape's bounding box in its own frame (centred at the origin)."""
    if shape.kind == "box":
        return 0.5 * np.asarray(shape.size, dtype=float)
    if shape.kind == "sphere":
        return np.full(3, shape.radius, dtype=float)
    if shape.kind == "cylinder":
        return np.array([shape.radius, shape.radius, 0.5 * shape.length])
    pts = _mesh_hull_points(shape.mesh, tuple(shape.scale))
    return np.abs(pts).max(axis=0)


def display_mesh(shape: Shape):
    import trimesh

    if shape.kind == "box":
        return trimesh.creation.box(extents=shape.size)
    if shape.kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=shape.radius)
    if shape.kind == "cylinder":
        return trimesh.creation.cylinder(radius=shape.radius, height=shape.length, sections=32)
    mesh = trimesh.load(shape.mesh, force="mesh")
    mesh.apply_scale(shape.scale)
    return mesh
