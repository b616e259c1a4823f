"""The cloud form of a scene: its obstacles' surfaces sampled into one point cloud, the obstacle a depth sensor
would give the planner instead of the primitives.

Samples are uniform over each surface (area-weighted: a face, a cylinder's side or cap, a mesh triangle gets
points in proportion to its area) and random, from a numpy ``Generator`` seeded by ``seed``: the same scene,
density and seed give the same points. An obstacle of ``round(density * area)`` points, at least 1; an obstacle
that is already a point cloud keeps its points. The cloud is in the world frame, one ``pointcloud`` obstacle at
the identity pose, modelled by the planner as voxels of edge ``resolution`` (``workbench/geometry/cloud.py``).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np

from workbench.errors import SceneError, WorkbenchError
from workbench.scene.model import DEFAULT_CLOUD_RESOLUTION_M, Obstacle, Pose, Scene, Shape

# Samples per m^2 of surface. The voxel model has edge r (DEFAULT_CLOUD_RESOLUTION_M, 1 cm): a surface is modelled
# without holes when the sampling spacing is below the voxel edge, i.e. a density well above 1 / r^2 = 10,000 per
# m^2. The samples on a voxel-sized patch of surface (r^2 = 1 cm^2) are Poisson with mean density * r^2: at 40,000
# per m^2 that is 4 samples, the mean spacing 1 / sqrt(40,000) = 5 mm is half the voxel edge, and a patch stays
# empty with probability e^-4, about 2 % (measured: 98 % of the voxels of a grid-aligned 1 m^2 wall occupied), a
# gap one voxel wide, far narrower than any link. At 10,000 (spacing = the voxel edge) e^-1 = 37 % stay empty
# (measured 63 % occupied); 80,000 fills 99.97 % but doubles the files (24 bytes a point: about 1 MB per m^2 at
# 40,000). A depth camera (640 x 480 over ~60 deg) at 1.5 m has a pixel footprint of about 2.5 mm, some 150,000
# points per m^2 of surface facing it: 40,000 is such a camera at 3 m, or its cloud through a 5 mm voxel filter,
# the kind of cloud a planner is usually given.
DEFAULT_CLOUD_DENSITY_PER_M2 = 40_000.0
CLOUD_OBSTACLE_NAME = "cloud"


# ---------------------------------------------------------------------------------------------- options
def check_density(value: float, what: str = "density_per_m2") -> float:
    """A sampling density (points per m^2): finite and positive, else one line naming ``what``."""
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise WorkbenchError(f"{what} must be a positive number of points per m^2 (got {value!r})")
    return value


def check_resolution(value: float, what: str = "resolution_m") -> float:
    """A voxel edge (m) within the range a scene file accepts for a point cloud."""
    from workbench.scene.toml_format import MAX_CLOUD_RESOLUTION_M, MIN_CLOUD_RESOLUTION_M

    value = float(value)
    if not (math.isfinite(value) and MIN_CLOUD_RESOLUTION_M <= value <= MAX_CLOUD_RESOLUTION_M):
        raise WorkbenchError(f"{what} must be a voxel edge from {MIN_CLOUD_RESOLUTION_M:g} to "
                             f"{MAX_CLOUD_RESOLUTION_M:g} m (got {value!r})")
    return value


# ---------------------------------------------------------------------------------------------- one shape
@lru_cache(maxsize=32)
def _scaled_mesh(path: str, scale: tuple[float, float, float]):
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # noqa: BLE001  (trimesh raises many kinds)
        raise SceneError(path, "", f"cannot read the mesh ({type(exc).__name__}: {exc})") from None
    mesh.apply_transform(np.diag([*scale, 1.0]))
    return mesh


def surface_area_m2(shape: Shape) -> float:
    """The area of a shape's surface, m^2 (a point cloud has none: it keeps its points)."""
    if shape.kind == "box":
        sx, sy, sz = shape.size  # type: ignore[misc]
        return 2.0 * (sx * sy + sy * sz + sx * sz)
    if shape.kind == "sphere":
        return 4.0 * math.pi * float(shape.radius) ** 2
    if shape.kind == "cylinder":
        r, length = float(shape.radius), float(shape.length)
        return 2.0 * math.pi * r * length + 2.0 * math.pi * r * r
    if shape.kind == "mesh":
        return float(_scaled_mesh(str(shape.mesh), tuple(shape.scale)).area)
    return 0.0


def _box_points(size: Sequence[float], n: int, rng: np.random.Generator) -> np.ndarray:
    half = 0.5 * np.asarray(size, dtype=float)
    sx, sy, sz = size
    face_area = np.array([sy * sz, sx * sz, sx * sy])  # the two faces normal to x, to y, to z
    axis = rng.choice(3, size=n, p=face_area / face_area.sum())
    points = rng.uniform(-half, half, size=(n, 3))
    points[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1.0, 1.0) * half[axis]
    return points


def _cylinder_points(radius: float, length: float, n: int, rng: np.random.Generator) -> np.ndarray:
    side = rng.random(n) < length / (length + radius)  # side 2 pi r L against the caps 2 pi r^2
    theta = rng.uniform(0.0, 2.0 * math.pi, n)
    rho = np.where(side, radius, radius * np.sqrt(rng.random(n)))  # uniform over a disc
    z = np.where(side, rng.uniform(-0.5 * length, 0.5 * length, n),
                 np.where(rng.random(n) < 0.5, -0.5, 0.5) * length)
    return np.column_stack([rho * np.cos(theta), rho * np.sin(theta), z])


def _sphere_points(radius: float, n: int, rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def sample_shape(shape: Shape, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform over a shape's surface, in the shape's frame (m)."""
    if shape.kind == "box":
        return _box_points(shape.size, n, rng)  # type: ignore[arg-type]
    if shape.kind == "cylinder":
        return _cylinder_points(float(shape.radius), float(shape.length), n, rng)
    if shape.kind == "sphere":
        return _sphere_points(float(shape.radius), n, rng)
    if shape.kind == "mesh":
        import trimesh

        points, _ = trimesh.sample.sample_surface(_scaled_mesh(str(shape.mesh), tuple(shape.scale)), n, seed=rng)
        return np.asarray(points, dtype=float)
    raise ValueError(f"no surface to sample on a {shape.kind!r} shape")


def _to_world(points: np.ndarray, pose: Pose) -> np.ndarray:
    from workbench.geometry.shapes import se3

    m = se3(pose)
    return points @ np.asarray(m.rotation).T + np.asarray(m.translation)


def _counts(obstacles: Sequence[Obstacle], density_per_m2: float) -> list[int]:
    """Points per obstacle: round(density * area), at least 1 (0 for a cloud: it keeps its own)."""
    return [0 if o.shape.kind == "pointcloud" else max(1, round(density_per_m2 * surface_area_m2(o.shape)))
            for o in obstacles]


# ---------------------------------------------------------------------------------------------- a scene
def sample_surfaces(obstacles: Sequence[Obstacle], *, density_per_m2: float, seed: int = 0) -> np.ndarray:
    """(N, 3) world-frame points (m) uniform over the surfaces of ``obstacles``, ``density_per_m2`` of them per
    m^2 of each (at least 1 an obstacle); a point-cloud obstacle contributes its own points."""
    from workbench.geometry.cloud_files import MAX_CLOUD_POINTS  # what a cloud file may hold

    density_per_m2 = check_density(density_per_m2)
    counts = _counts(obstacles, density_per_m2)
    if sum(counts) > MAX_CLOUD_POINTS:
        raise WorkbenchError(f"{sum(counts):,} points at {density_per_m2:g} per m^2 (at most {MAX_CLOUD_POINTS:,}): "
                             "lower the density")
    rng = np.random.default_rng(seed)
    parts = [np.empty((0, 3))]
    for i, (o, n) in enumerate(zip(obstacles, counts)):
        if o.shape.kind == "pointcloud":
            from workbench.geometry.cloud_files import read_cloud

            local = read_cloud(str(o.shape.cloud), field=f"obstacles[{i}].file")
        else:
            local = sample_shape(o.shape, n, rng)
        parts.append(_to_world(np.asarray(local, dtype=float), o.pose))
    points = np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)
    if len(points) > MAX_CLOUD_POINTS:  # with the points of cloud obstacles
        raise WorkbenchError(f"{len(points):,} points (at most {MAX_CLOUD_POINTS:,}): lower the density")
    return points


def total_area_m2(obstacles: Sequence[Obstacle]) -> float:
    """The sampled surface, m^2 (point-cloud obstacles count none)."""
    return float(sum(surface_area_m2(o.shape) for o in obstacles))


@dataclass(frozen=True)
class CloudForm:
    """A scene's cloud as written: the file, its points, the density it was sampled at and the voxel edge it is
    modelled with; or why it could not be made (``error``)."""

    path: str  # absolute path of the .npy file ("" with an error)
    resolution_m: float = DEFAULT_CLOUD_RESOLUTION_M
    density_per_m2: float = DEFAULT_CLOUD_DENSITY_PER_M2
    points: int = 0
    error: str | None = None


def with_cloud(scene: Scene, cloud: CloudForm) -> Scene:
    """``scene`` with its obstacles replaced by the cloud (one point-cloud obstacle at the identity pose)."""
    shape = Shape("pointcloud", cloud=str(Path(cloud.path).resolve()), resolution=float(cloud.resolution_m))
    text = (f"Cloud form of {scene.name}: the surfaces of its {len(scene.obstacles)} obstacles sampled at "
            f"{cloud.density_per_m2:g} points per m^2 ({cloud.points} points), voxel edge {cloud.resolution_m:g} m.")
    return replace(scene, name=f"{scene.name} (cloud)", obstacles=(Obstacle(CLOUD_OBSTACLE_NAME, shape),),
                   description=f"{text} {scene.description}".strip())


def npy_bytes(points: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(points, dtype=np.float64), allow_pickle=False)
    return buf.getvalue()


def write_cloud(scene: Scene, *, density_per_m2: float, resolution_m: float, cloud_path: str | Path,
                seed: int = 0) -> CloudForm:
    """Sample ``scene``'s obstacles and write the points to ``cloud_path`` (.npy, atomically)."""
    from workbench.atomic import write_bytes_atomic

    resolution_m = check_resolution(resolution_m)
    if not scene.obstacles:
        raise SceneError(scene.source, "obstacles", "no obstacles: nothing to sample into a cloud")
    points = sample_surfaces(scene.obstacles, density_per_m2=density_per_m2, seed=seed)
    path = write_bytes_atomic(Path(cloud_path), npy_bytes(points))
    return CloudForm(str(path.resolve()), resolution_m, float(density_per_m2), int(len(points)))


def cloud_scene(scene: Scene, *, density_per_m2: float, resolution_m: float, cloud_path: str | Path,
                seed: int = 0) -> Scene:
    """The cloud form of ``scene``: its obstacles' surfaces sampled at ``density_per_m2``, written to
    ``cloud_path`` (.npy), as one point-cloud obstacle of voxel edge ``resolution_m`` at the identity pose. The
    robot, payload, start, goal and parameters are unchanged."""
    cloud = write_cloud(scene, density_per_m2=density_per_m2, resolution_m=resolution_m, cloud_path=cloud_path,
                        seed=seed)
    return with_cloud(scene, cloud)
