"""What the page draws of a point-cloud obstacle (pure numpy: no viser, no pinocchio), made once per scene load on
the planner thread and handed to the view as an immutable ``CloudDisplay``.

- The points, in the obstacle's frame: all of them up to ``MAX_DISPLAY_POINTS``, beyond that a uniform random
  subset of that many (seeded: the same file always shows the same points). Coloured by height in the cloud's
  frame; drawn as squares a little narrower than the points' spacing on the surface.
- The collision model (``workbench.geometry.cloud.load_voxel_cloud``, the planner's own, so what is drawn is what
  the planner avoids): the occupied voxels as cubes, drawn as one mesh of the cube faces that no other drawn cube
  covers (the faces between two occupied voxels are never seen, and a surface cloud's voxels share most of theirs,
  so the mesh has 2 to 4 triangles a voxel rather than 12). Up to ``MAX_DISPLAY_VOXELS`` voxels; beyond that a
  uniform random subset of that many, said so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from workbench.errors import SceneError
from workbench.gui import _palette as C
from workbench.scene.model import DEFAULT_CLOUD_RESOLUTION_M, Obstacle, Shape

MAX_DISPLAY_POINTS = 200_000  # points drawn of a cloud; a larger cloud shows a uniform random subset
MAX_DISPLAY_VOXELS = 100_000  # voxels of its collision model drawn; a larger model shows a uniform random subset
_SEED = 0

# The outward faces of the unit cube [0, 1]^3, one per direction: the direction, then its 4 corners counter-clockwise
# seen from outside (so the triangles (0, 1, 2) and (0, 2, 3) face outward).
_FACES = (
    ((1, 0, 0), ((1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1))),
    ((-1, 0, 0), ((0, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 0))),
    ((0, 1, 0), ((0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 1, 0))),
    ((0, -1, 0), ((0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1))),
    ((0, 0, 1), ((0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1))),
    ((0, 0, -1), ((0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0))),
)


@dataclass(frozen=True)
class CloudDisplay:
    """One point-cloud obstacle as the page draws it; every array in the obstacle's frame, metres."""

    name: str
    path: str
    n_points: int  # the file's points
    points: np.ndarray  # (K, 3) float32, the points drawn (K <= MAX_DISPLAY_POINTS)
    colors: np.ndarray  # (K, 3) uint8
    point_size_m: float
    lo: np.ndarray  # (3,) the bounding box of every point of the file
    hi: np.ndarray
    resolution_m: float  # the voxels' edge
    error_bound_m: float  # how far the model's surface may be from the nearest point
    n_voxels: int  # the collision model's voxels
    n_voxels_drawn: int
    voxel_vertices: np.ndarray  # (V, 3) float32: the drawn voxels' visible faces as one mesh
    voxel_faces: np.ndarray  # (F, 3) uint32

    @property
    def n_shown(self) -> int:
        return len(self.points)

    @property
    def centre(self) -> np.ndarray:
        """The centre of the points' bounding box (where the page puts the cloud's gizmo)."""
        return 0.5 * (self.lo + self.hi)

    @property
    def corners(self) -> np.ndarray:
        """(8, 3) corners of the points' bounding box."""
        return np.array([[x, y, z] for x in (self.lo[0], self.hi[0]) for y in (self.lo[1], self.hi[1])
                         for z in (self.lo[2], self.hi[2])])

    def summary(self) -> str:
        """One line for the page: how many of how many points and voxels are drawn."""
        points = (f"all {self.n_points:,} points shown" if self.n_shown == self.n_points else
                  f"{self.n_shown:,} of {self.n_points:,} points shown (a random subset: at most "
                  f"{MAX_DISPLAY_POINTS:,} are drawn)")
        voxels = (f"all {self.n_voxels:,} drawn" if self.n_voxels_drawn == self.n_voxels else
                  f"{self.n_voxels_drawn:,} of {self.n_voxels:,} drawn (a random subset: at most "
                  f"{MAX_DISPLAY_VOXELS:,})")
        return (f"{points}; collision model: {self.n_voxels:,} voxels of {self.resolution_m * 1000:g} mm "
                f"(surface within {self.error_bound_m * 1000:.0f} mm of the points), {voxels}")


def cloud_displays(obstacles: Sequence[Obstacle]) -> dict[int, CloudDisplay]:
    """The display of every point-cloud obstacle of ``obstacles``, by index."""
    out = {}
    for i, o in enumerate(obstacles):
        if o.shape.kind == "pointcloud":
            try:
                out[i] = cloud_display(name=o.name, shape=o.shape)
            except OSError as exc:
                raise SceneError(o.shape.cloud, f"obstacles.{o.name}", f"cannot read the point cloud: "
                                 f"{exc.strerror or exc}", show_value=False) from None
    return out


def cloud_display(*, name: str, shape: Shape, max_points: int = MAX_DISPLAY_POINTS,
                  max_voxels: int = MAX_DISPLAY_VOXELS) -> CloudDisplay:
    """The display of a point-cloud shape (kept while its file is unchanged)."""
    if shape.kind != "pointcloud" or not shape.cloud:
        raise ValueError(f"obstacle {name!r} is not a point cloud")
    path = str(shape.cloud)
    st = os.stat(path)
    resolution = float(shape.resolution or DEFAULT_CLOUD_RESOLUTION_M)
    return _cached(name, path, st.st_mtime_ns, st.st_size, resolution, int(max_points), int(max_voxels))


@lru_cache(maxsize=8)
def _cached(name: str, path: str, _mtime_ns: int, _size: int, resolution: float, max_points: int,
            max_voxels: int) -> CloudDisplay:
    from workbench.geometry.cloud import load_voxel_cloud
    from workbench.geometry.cloud_files import read_cloud

    points = read_cloud(path)
    n = len(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    rng = np.random.default_rng(_SEED)
    shown = points if n <= max_points else points[np.sort(rng.choice(n, size=max_points, replace=False))]
    model = load_voxel_cloud(path, resolution)
    voxels = model.voxels
    if len(voxels) > max_voxels:
        voxels = voxels[np.sort(rng.choice(len(voxels), size=max_voxels, replace=False))]
    vertices, faces = voxel_surface(voxels, model.resolution)
    shown = np.ascontiguousarray(shown, dtype=np.float32)
    colors = height_colors(shown[:, 2])
    for a in (shown, colors, lo, hi, vertices, faces):
        a.setflags(write=False)  # shared by every load of the file (the cache): nobody may change them
    return CloudDisplay(name=name, path=path, n_points=n, points=shown, colors=colors,
                        point_size_m=point_size_m(n_shown=len(shown), n_voxels=len(model.voxels),
                                                  resolution_m=model.resolution),
                        lo=lo, hi=hi, resolution_m=model.resolution, error_bound_m=model.error_bound_m,
                        n_voxels=len(model.voxels), n_voxels_drawn=len(voxels), voxel_vertices=vertices,
                        voxel_faces=faces)


def height_colors(z: np.ndarray) -> np.ndarray:
    """(K, 3) uint8: ``C.CLOUD_LOW`` at the lowest ``z``, ``C.CLOUD_HIGH`` at the highest."""
    z = np.asarray(z, dtype=float).reshape(-1)
    span = float(z.max() - z.min()) if len(z) else 0.0
    t = (z - z.min()) / span if span > 0 else np.zeros(len(z))
    rgb = (1.0 - t)[:, None] * np.asarray(C.CLOUD_LOW, float) + t[:, None] * np.asarray(C.CLOUD_HIGH, float)
    return np.ascontiguousarray(np.round(rgb), dtype=np.uint8)


POINT_SIZE_PER_SPACING = 0.6  # a point's square, per spacing of the drawn points: a surface of points, gaps seen


def point_size_m(*, n_shown: int, n_voxels: int, resolution_m: float) -> float:
    """``POINT_SIZE_PER_SPACING`` of the drawn points' spacing on the cloud's surface (the occupied voxels cover
    about ``n_voxels * r^2`` of surface, shared by ``n_shown`` points). Between 1 mm and one voxel edge."""
    if n_shown <= 0:
        return resolution_m
    spacing = resolution_m * float(np.sqrt(max(n_voxels, 1) / n_shown))
    return float(np.clip(POINT_SIZE_PER_SPACING * spacing, 1e-3, resolution_m))


def voxel_surface(voxels: np.ndarray, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The cubes of ``voxels`` ((M, 3) integer indices; voxel (i, j, k) is ``[i r, (i + 1) r) x ...``) as one
    mesh of their faces that no other cube of ``voxels`` covers, outward, corners shared: (V, 3) float32 vertices
    (m) and (F, 3) uint32 triangles."""
    vox = np.asarray(voxels, dtype=np.int64).reshape(-1, 3)
    if not len(vox):
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    base = vox.min(axis=0) - 1  # a margin of one voxel: every neighbour and corner has a non-negative key
    local = vox - base
    dims = local.max(axis=0) + 2

    def key(a: np.ndarray) -> np.ndarray:
        return (a[:, 0] * dims[1] + a[:, 1]) * dims[2] + a[:, 2]

    keys = np.sort(key(local))
    quads = []
    for direction, corners in _FACES:
        nk = key(local + np.asarray(direction))
        at = np.minimum(np.searchsorted(keys, nk), len(keys) - 1)
        open_ = keys[at] != nk  # no cube beyond this face
        if open_.any():
            quads.append(local[open_][:, None, :] + np.asarray(corners)[None, :, :])  # (Q, 4, 3) corners
    corners_all = np.concatenate(quads).reshape(-1, 3)
    unique_keys, inverse = np.unique(key(corners_all), return_inverse=True)
    c = np.stack([unique_keys // (dims[1] * dims[2]), (unique_keys // dims[2]) % dims[1], unique_keys % dims[2]],
                 axis=1)
    vertices = ((c + base) * float(resolution_m)).astype(np.float32)
    q = inverse.reshape(-1, 4)
    faces = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]).astype(np.uint32)
    return vertices, faces
