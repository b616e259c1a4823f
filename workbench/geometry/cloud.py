"""The collision model of a point cloud: its occupied voxels.

A cloud's points (in its obstacle's frame, the sensor's) fall into a grid of cubes of edge ``resolution`` (m),
aligned with that frame: voxel (i, j, k) is ``[i r, (i + 1) r) x [j r, (j + 1) r) x [k r, (k + 1) r)``. The model
is the union of the occupied cubes, the grid coal's ``OcTree`` (octomap) builds from the same points, so the
planner's compiled narrow phase and the verifier's coal answer the same question.

Error bound: every point lies inside its cube, so the model contains the cloud and a distance to the model is
never more than the distance to the points (the planner's d_s, kept from the model, is kept from the points).
The model's surface is at most one cube diagonal, ``resolution * sqrt(3)``, from the nearest point (a lone point
in a cube's corner); ``error_bound_m`` states it.

For the planner a cloud is cut into tiles of ``TILE_M`` (each a world obstacle with its own pairs: a link between
two walls of one cloud gets a damper row from each, as it would from two boxes). A tile's cubes are merged into
boxes (``merge_boxes``: the same union, a flat face one box), sorted into blocks of ``BLOCK_VOXELS``^3 cells by
their low corner, whose bounding spheres let the narrow phase skip most boxes of a tile.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

TILE_M = 0.2  # edge of a tile, m: about a link's length, so a link near two walls sees each in its own tile
BLOCK_VOXELS = 4  # voxels per block edge


@dataclass(frozen=True)
class CloudTile:
    """One tile: its frame's origin in the cloud's frame (a multiple of the resolution, so the tile's grid is the
    cloud's), its voxel centres in the tile frame, the same cubes merged into boxes, and the boxes' blocks."""

    origin: np.ndarray  # (3,) m, in the cloud's frame
    half: np.ndarray  # (3,) m: the voxels' cubes lie within [-half, half] of the tile's origin
    centres: np.ndarray  # (M, 3) voxel centres in the tile frame, m
    boxes: np.ndarray  # (K, 6): centre and half extents (tile frame, m) of boxes whose union is the cubes'
    block_centre: np.ndarray  # (B, 4): block centre (tile frame, m) and the radius of a sphere holding its boxes
    block_start: np.ndarray  # (B + 1,) the boxes of block b are boxes[block_start[b]:block_start[b + 1]]


@dataclass(frozen=True)
class VoxelCloud:
    resolution: float  # m, the cubes' edge
    n_points: int  # the file's points
    voxels: np.ndarray  # (M, 3) int64 voxel indices (i, j, k) in the cloud's frame, sorted
    tiles: tuple[CloudTile, ...]

    @property
    def error_bound_m(self) -> float:
        """How far the model's surface can be from the nearest point, m."""
        return self.resolution * math.sqrt(3.0)

    @property
    def centres(self) -> np.ndarray:
        """(M, 3) voxel centres in the cloud's frame, m."""
        return (self.voxels + 0.5) * self.resolution

    @property
    def half(self) -> np.ndarray:
        """(3,) half extents (m) of the voxels' bounding box about the cloud frame's origin."""
        r = self.resolution
        return np.maximum(np.abs(self.voxels.min(axis=0) * r), np.abs((self.voxels.max(axis=0) + 1) * r))


def voxelize(points: np.ndarray, resolution: float) -> VoxelCloud:
    """The voxel model of ``points`` (N, 3) m at ``resolution`` m."""
    r = float(resolution)
    keys = np.floor(np.asarray(points, dtype=float) / r).astype(np.int64)
    voxels = np.unique(keys, axis=0)
    return VoxelCloud(r, int(len(points)), voxels, _tiles(voxels, r))


def _tiles(voxels: np.ndarray, r: float) -> tuple[CloudTile, ...]:
    per_tile = max(1, int(round(TILE_M / r)))
    tile_key = np.floor_divide(voxels, per_tile)
    order = np.lexsort((tile_key[:, 2], tile_key[:, 1], tile_key[:, 0]))
    voxels, tile_key = voxels[order], tile_key[order]
    cut = np.flatnonzero(np.any(np.diff(tile_key, axis=0) != 0, axis=1)) + 1
    tiles = []
    for vox in np.split(voxels, cut):
        lo, hi = vox.min(axis=0), vox.max(axis=0) + 1  # the cubes' box, in voxel units
        origin_k = (lo + hi) // 2  # an integer: the tile's grid stays the cloud's
        half = np.maximum(origin_k - lo, hi - origin_k) * r
        boxes_k = merge_boxes(vox - lo) + np.concatenate([lo - origin_k, [0, 0, 0]])  # (lo, size) voxel units
        boxes = np.empty((len(boxes_k), 6))
        boxes[:, 3:] = 0.5 * boxes_k[:, 3:] * r
        boxes[:, :3] = boxes_k[:, :3] * r + boxes[:, 3:]
        block_key = np.floor_divide(boxes_k[:, :3], BLOCK_VOXELS)
        border = np.lexsort((block_key[:, 2], block_key[:, 1], block_key[:, 0]))
        boxes, block_key = boxes[border], block_key[border]
        bcut = np.flatnonzero(np.any(np.diff(block_key, axis=0) != 0, axis=1)) + 1
        start = np.concatenate([[0], bcut, [len(boxes)]]).astype(np.int64)
        bc = np.empty((len(start) - 1, 4))
        for b in range(len(start) - 1):
            bx = boxes[start[b]:start[b + 1]]
            mid = 0.5 * ((bx[:, :3] - bx[:, 3:]).min(axis=0) + (bx[:, :3] + bx[:, 3:]).max(axis=0))
            bc[b, :3] = mid
            bc[b, 3] = float(np.sqrt((((np.abs(bx[:, :3] - mid) + bx[:, 3:]) ** 2).sum(axis=1))).max())
        centres = ((vox - origin_k) + 0.5) * r
        tiles.append(CloudTile(origin_k * r, half, np.ascontiguousarray(centres), np.ascontiguousarray(boxes), bc,
                               start))
    return tuple(tiles)


def merge_boxes(vox: np.ndarray) -> np.ndarray:
    """Occupied cells (M, 3) (non-negative integers) as boxes (K, 6) of (low corner, size) in cells, whose union
    is exactly the cells: greedy, each box grown from its lowest free cell along x, then y, then z while the
    whole new row or slab is occupied. A face of a box on the grid becomes one box, a slanted one a few rows."""
    dims = vox.max(axis=0) + 1
    occ = np.zeros(dims, dtype=bool)
    occ[vox[:, 0], vox[:, 1], vox[:, 2]] = True
    out = []
    for x0, y0, z0 in vox[np.lexsort((vox[:, 0], vox[:, 1], vox[:, 2]))].tolist():  # z, then y, then x order
        if not occ[x0, y0, z0]:
            continue
        x1 = x0 + 1
        while x1 < dims[0] and occ[x1, y0, z0]:
            x1 += 1
        y1 = y0 + 1
        while y1 < dims[1] and occ[x0:x1, y1, z0].all():
            y1 += 1
        z1 = z0 + 1
        while z1 < dims[2] and occ[x0:x1, y0:y1, z1].all():
            z1 += 1
        occ[x0:x1, y0:y1, z0:z1] = False
        out.append((x0, y0, z0, x1 - x0, y1 - y0, z1 - z0))
    return np.array(out, dtype=np.int64).reshape(-1, 6)


def load_voxel_cloud(path: str, resolution: float) -> VoxelCloud:
    """The voxel model of the cloud file ``path`` (kept while the file is unchanged)."""
    st = os.stat(path)
    return _cached(path, st.st_mtime_ns, st.st_size, float(resolution))


@lru_cache(maxsize=16)
def _cached(path: str, mtime_ns: int, size: int, resolution: float) -> VoxelCloud:
    from workbench.geometry.cloud_files import read_cloud

    return voxelize(read_cloud(path), resolution)
