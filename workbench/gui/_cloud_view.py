"""A point-cloud obstacle in the 3D view: a frame node at the obstacle's pose holding its points (viser's point
cloud) and, made the first time the "cloud voxels" box is ticked, its collision model (one mesh of the voxels'
visible faces). Both are drawn from a ``CloudDisplay`` (``_cloud_display``); nothing here reads files."""

from __future__ import annotations

import numpy as np
import viser

from workbench.gui import _palette as C
from workbench.gui._cloud_display import CloudDisplay

# The page's default lights come from above and below: a vertical face of an opaque cube would be near black.
# Slightly translucent, the voxels read as the scene's other obstacles do (those are 0.45).
VOXEL_OPACITY_ALONE = 0.75
VOXEL_OPACITY_WITH_POINTS = 0.45  # with the points: they show through


class CloudView:
    """The points and the voxels of one cloud under the node ``root`` (moved as one by ``root``'s pose)."""

    def __init__(self, server: viser.ViserServer, *, root: str, display: CloudDisplay, position: np.ndarray,
                 wxyz: np.ndarray, points: bool = True, voxels: bool = False):
        self.server = server
        self.root = root
        self.display = display
        self.frame: viser.FrameHandle = server.scene.add_frame(root, show_axes=False, position=position, wxyz=wxyz)
        self.points: viser.PointCloudHandle = server.scene.add_point_cloud(
            f"{root}/points", points=display.points, colors=display.colors, point_size=display.point_size_m,
            point_shape="square", precision="float32", visible=points)
        self.voxels: viser.MeshHandle | None = None  # made when first shown (it is the heavier of the two)
        self.set_layers(points=points, voxels=voxels)

    def set_layers(self, *, points: bool, voxels: bool) -> None:
        self.points.visible = points
        if voxels and self.voxels is None and len(self.display.voxel_faces):
            self.voxels = self.server.scene.add_mesh_simple(
                f"{self.root}/voxels", self.display.voxel_vertices, self.display.voxel_faces, color=C.VOXEL,
                opacity=VOXEL_OPACITY_ALONE, flat_shading=True, cast_shadow=False, receive_shadow=False)
        if self.voxels is not None:
            self.voxels.visible = voxels
            opacity = VOXEL_OPACITY_WITH_POINTS if points else VOXEL_OPACITY_ALONE
            if self.voxels.opacity != opacity:
                self.voxels.opacity = opacity

    @property
    def layers(self) -> dict[str, bool]:
        """Which layers are shown (read by tests)."""
        return {"points": bool(self.points.visible), "voxels": self.voxels is not None and bool(self.voxels.visible)}

    def remove(self) -> None:
        if self.voxels is not None:
            self.voxels.remove()
            self.voxels = None
        self.points.remove()
        self.frame.remove()
