"""Robot, ghost, payload, obstacle and floor rendering (a point-cloud obstacle's points and voxels: ``_cloud_view``).

Geometry comes from pinocchio: the robot's *visual* model gives one viser mesh per geometry object, and every frame
moves each mesh to its ``oMg`` placement from ``pin.updateGeometryPlacements``. That pinocchio call lives in
``VisualPlacements``, which only the planner thread uses; the view classes here only push poses and colours to viser.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin
import trimesh
import viser

from workbench.geometry.shapes import display_mesh, se3
from workbench.gui._cloud_display import CloudDisplay
from workbench.gui._cloud_view import CloudView
from workbench.model.robot import Robot
from workbench.scene.model import Obstacle, Payload

START_RGB = (60, 190, 110)
GOAL_RGB = (70, 130, 255)
INVALID_RGB = (235, 40, 40)
GHOST_OPACITY = 0.35
OBSTACLE_RGB = (150, 160, 185)
OBSTACLE_OPACITY = 0.45
PAYLOAD_RGB = (230, 160, 40)
GIZMO_SCALE = 0.14
SUBGOAL_ARM_RGB = (220, 0, 140)  # the sub-goal colour of _palette
N_SUBGOAL_ARMS = 3
# Triangle budgets of what the page draws. The page renders on demand, and under software WebGL (no GPU) a frame
# costs about 1.5 us per triangle: the Panda's visual meshes (135k triangles) and hulls (25k per ghost) made one
# frame cost 250-350 ms while a plan moved the arm. Display meshes are decimated (quadric error, per colour part)
# to these budgets; the collision model is untouched.
DISPLAY_FACES_PER_GEOMETRY = 1500
GHOST_HULL_POINTS = 60  # a ghost is the convex hull of at most this many of the display mesh's vertices


@dataclass(frozen=True)
class VisualGeometry:
    """One displayable geometry of the robot (or the payload), in its own frame."""

    name: str
    vertices: np.ndarray  # (V, 3) float32, m
    faces: np.ndarray  # (F, 3) uint32
    glb: bytes  # the same mesh with its material colours, for the solid robot
    rgb: tuple[int, int, int]  # representative colour
    hull_vertices: np.ndarray  # (H, 3) float32: convex hull, for the translucent ghosts (far fewer triangles)
    hull_faces: np.ndarray  # (G, 3) uint32


@dataclass(frozen=True)
class Placements:
    """World poses of every displayed geometry: ``wxyz`` (N, 4), ``position`` (N, 3)."""

    wxyz: np.ndarray
    position: np.ndarray


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = pin.Quaternion(np.asarray(rotation)).coeffs()
    return np.array([w, x, y, z], dtype=float)


def wxyz_from_se3(m: pin.SE3) -> np.ndarray:
    return _wxyz(m.rotation)


# ---------------------------------------------------------------------------------------------- geometry loading
def _primitive_mesh(geom) -> trimesh.Trimesh | None:
    kind = type(geom).__name__
    if kind == "Box":
        return trimesh.creation.box(extents=2.0 * np.asarray(geom.halfSide))
    if kind == "Sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=float(geom.radius))
    if kind == "Cylinder":
        return trimesh.creation.cylinder(radius=float(geom.radius), height=2.0 * float(geom.halfLength), sections=24)
    if kind == "Capsule":
        return trimesh.creation.capsule(height=2.0 * float(geom.halfLength), radius=float(geom.radius))
    return None


def _mesh_with_colours(path: str, scale: np.ndarray, fallback_rgba: np.ndarray) -> trimesh.Trimesh:
    """Load a mesh file (``.dae``, ``.stl``, ``.obj``...) as one mesh with per-face material colours."""
    scene = trimesh.load(path, force="scene")
    parts = []
    for node in scene.graph.nodes_geometry:
        transform, geometry_name = scene.graph[node]
        sub = scene.geometry[geometry_name]
        if not isinstance(sub, trimesh.Trimesh) or len(sub.faces) == 0:
            continue
        rgba = None
        try:
            material = sub.visual.material  # type: ignore[union-attr]
            rgba = np.asarray(material.main_color, dtype=np.uint8)
        except AttributeError:
            try:
                if sub.visual.kind == "face" or sub.visual.kind == "vertex":  # type: ignore[union-attr]
                    rgba = np.asarray(sub.visual.face_colors[0], dtype=np.uint8)  # type: ignore[union-attr]
            except (AttributeError, IndexError):
                rgba = None
        if rgba is None:
            rgba = np.asarray(np.clip(fallback_rgba * 255, 0, 255), dtype=np.uint8)
        part = trimesh.Trimesh(np.asarray(sub.vertices), np.asarray(sub.faces), process=True)
        part.apply_transform(transform)
        parts.append((part, rgba))
    if not parts:
        raise ValueError(f"{path}: no triangles")
    total = sum(len(part.faces) for part, _ in parts)
    coloured = []
    for part, rgba in parts:
        part = decimate(part, max(12, int(DISPLAY_FACES_PER_GEOMETRY * len(part.faces) / total)))
        part.visual = trimesh.visual.ColorVisuals(part, face_colors=np.tile(rgba, (len(part.faces), 1)))
        coloured.append(part)
    parts = coloured
    mesh = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    mesh.apply_scale(np.asarray(scale, dtype=float))
    return mesh


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """``mesh`` with at most about ``max_faces`` triangles (quadric-error decimation); small meshes unchanged."""
    n = len(mesh.faces)
    if n <= max_faces:
        return mesh
    import fast_simplification

    points, faces = fast_simplification.simplify(np.asarray(mesh.vertices, dtype=np.float64),
                                                 np.asarray(mesh.faces, dtype=np.int64),
                                                 target_reduction=1.0 - max_faces / n)
    if len(faces) == 0:
        return mesh
    return trimesh.Trimesh(points, faces, process=False)


def _hull(mesh: trimesh.Trimesh, max_points: int = GHOST_HULL_POINTS) -> trimesh.Trimesh:
    """A light convex hull: of the mesh's hull vertices, at most ``max_points`` spread ones (farthest-point)."""
    hull = mesh.convex_hull
    v = np.asarray(hull.vertices, dtype=float)
    if len(v) <= max_points:
        return hull
    chosen = [int(np.argmax(np.linalg.norm(v - v.mean(axis=0), axis=1)))]
    d = np.linalg.norm(v - v[chosen[0]], axis=1)
    for _ in range(max_points - 1):
        k = int(np.argmax(d))
        chosen.append(k)
        d = np.minimum(d, np.linalg.norm(v - v[k], axis=1))
    return trimesh.Trimesh(v[chosen]).convex_hull


def _visual(name: str, mesh: trimesh.Trimesh) -> VisualGeometry:
    try:
        fc = np.asarray(mesh.visual.face_colors)[:, :3]  # type: ignore[union-attr]
        rgb = tuple(int(c) for c in np.median(fc, axis=0))
    except (AttributeError, IndexError):
        rgb = (220, 220, 220)
    glb = mesh.export(file_type="glb")
    try:
        hull = _hull(mesh)
    except Exception:  # degenerate (flat) geometry: show it as it is
        hull = mesh
    return VisualGeometry(name, np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32),
                          glb, rgb, np.asarray(hull.vertices, dtype=np.float32),  # type: ignore[arg-type]
                          np.asarray(hull.faces, dtype=np.uint32))


_CACHE: dict[tuple, tuple[VisualGeometry, ...]] = {}
_CACHE_LOCK = threading.Lock()


def robot_visuals(robot: Robot) -> tuple[VisualGeometry, ...]:
    """One ``VisualGeometry`` per object of the robot's visual model (same order); cached per robot."""
    key = (robot.name, robot.urdf_path, len(robot.visual_model.geometryObjects), id(robot.visual_model))
    with _CACHE_LOCK:
        if key in _CACHE:
            return _CACHE[key]
    out = []
    for g in robot.visual_model.geometryObjects:
        mesh = None
        if g.meshPath and os.path.isfile(g.meshPath):
            try:
                mesh = _mesh_with_colours(g.meshPath, np.asarray(g.meshScale), np.asarray(g.meshColor))
            except (ValueError, OSError, KeyError, IndexError, AttributeError):
                mesh = None
        if mesh is None:
            mesh = _primitive_mesh(g.geometry)
            if mesh is not None:
                mesh = decimate(mesh, DISPLAY_FACES_PER_GEOMETRY)
                rgba = np.asarray(np.clip(np.asarray(g.meshColor) * 255, 0, 255), dtype=np.uint8)
                mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.tile(rgba, (len(mesh.faces), 1)))
        if mesh is None:  # unknown geometry type: a small placeholder keeps the indices aligned
            mesh = trimesh.creation.icosphere(subdivisions=1, radius=0.01)
        out.append(_visual(g.name, mesh))
    result = tuple(out)
    with _CACHE_LOCK:
        _CACHE[key] = result
    return result


def payload_visual(payload: Payload) -> VisualGeometry:
    mesh = display_mesh(payload.shape)
    rgba = np.array([*PAYLOAD_RGB, 255], dtype=np.uint8)
    mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.tile(rgba, (len(mesh.faces), 1)))
    return _visual(payload.name, mesh)


# ---------------------------------------------------------------------------------------------- kinematics (planner thread)
class VisualPlacements:
    """Placements of the visual geometry (+ payload) for a configuration. Planner thread only: pinocchio work."""

    def __init__(self, *, robot: Robot, payload: Payload | None):
        self.robot = robot
        self.model = robot.model
        self.vmodel = robot.visual_model
        self.data = robot.model.createData()
        self.gdata = pin.GeometryData(self.vmodel)
        self.payload_in_ee = se3(payload.pose) if payload is not None else None

    def __call__(self, q: np.ndarray) -> Placements:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.vmodel, self.gdata)
        poses = [self.gdata.oMg[i] for i in range(len(self.vmodel.geometryObjects))]
        if self.payload_in_ee is not None:
            pin.updateFramePlacement(self.model, self.data, self.robot.ee_frame_id)
            poses.append(self.data.oMf[self.robot.ee_frame_id] * self.payload_in_ee)
        wxyz = np.array([_wxyz(m.rotation) for m in poses]).reshape(-1, 4)
        position = np.array([np.asarray(m.translation) for m in poses]).reshape(-1, 3)
        return Placements(wxyz, position)

    def ee_pose(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[self.robot.ee_frame_id])


# ---------------------------------------------------------------------------------------------- viser views
class RobotView:
    """One robot drawn as one viser mesh per visual geometry: ``solid`` (material colours) or a translucent ghost."""

    def __init__(self, server: viser.ViserServer, *, root: str, geometries: Sequence[VisualGeometry],
                 ghost_rgb: tuple[int, int, int] | None = None, opacity: float = GHOST_OPACITY):
        self.root = root
        self.geometries = tuple(geometries)
        self.ghost_rgb = ghost_rgb
        self._rgb = ghost_rgb
        self.handles: list[viser.MeshHandle | viser.GlbHandle] = []
        for k, g in enumerate(self.geometries):
            name = f"{root}/g{k}"
            if ghost_rgb is None:
                self.handles.append(server.scene.add_glb(name, g.glb, cast_shadow=False, receive_shadow=False))
            else:
                self.handles.append(server.scene.add_mesh_simple(
                    name, g.hull_vertices, g.hull_faces, color=ghost_rgb, opacity=opacity, cast_shadow=False,
                    receive_shadow=False, flat_shading=True))
        self.updates = 0

    def set_placements(self, placements: Placements) -> None:
        n = min(len(self.handles), len(placements.position))
        for k in range(n):
            h = self.handles[k]
            h.wxyz = placements.wxyz[k]
            h.position = placements.position[k]
        self.updates += 1

    def set_rgb(self, rgb: tuple[int, int, int]) -> None:
        if self.ghost_rgb is None or rgb == self._rgb:
            return
        self._rgb = rgb
        for h in self.handles:
            h.color = rgb  # type: ignore[union-attr]

    @property
    def rgb(self) -> tuple[int, int, int] | None:
        return self._rgb

    def set_visible(self, visible: bool) -> None:
        for h in self.handles:
            h.visible = visible

    def remove(self) -> None:
        for h in self.handles:
            h.remove()
        self.handles = []


class GhostView:
    """A start or goal ghost: a translucent robot plus a transform gizmo at the end-effector."""

    def __init__(self, server: viser.ViserServer, *, which: str, geometries: Sequence[VisualGeometry],
                 rgb: tuple[int, int, int]):
        self.which = which
        self.rgb = rgb
        self.robot = RobotView(server, root=f"/ghosts/{which}", geometries=geometries, ghost_rgb=rgb)
        self.gizmo: viser.TransformControlsHandle = server.scene.add_transform_controls(
            f"/ghosts/{which}_gizmo", scale=GIZMO_SCALE, depth_test=False, line_width=2.0)
        self.label: viser.LabelHandle = server.scene.add_label(f"/ghosts/{which}_gizmo/label", which,
                                                               position=(0.0, 0.0, 0.05), font_screen_scale=0.8)
        self.valid = True

    def update(self, *, placements: Placements | None, valid: bool, ee_wxyz: np.ndarray | None,
               ee_position: np.ndarray | None, move_gizmo: bool) -> None:
        if placements is not None:
            self.robot.set_placements(placements)
        self.valid = valid
        self.robot.set_rgb(self.rgb if valid else INVALID_RGB)
        self.label.text = self.which if valid else f"{self.which}: invalid"
        if move_gizmo and ee_position is not None and ee_wxyz is not None:
            self.gizmo.position = ee_position
            self.gizmo.wxyz = ee_wxyz

    def set_gizmo_visible(self, visible: bool) -> None:
        self.gizmo.visible = visible

    def remove(self) -> None:
        self.robot.remove()
        self.label.remove()
        self.gizmo.remove()


class ObstacleView:
    """A translucent obstacle mesh (a point cloud: its points and voxels, ``_cloud_view``) and, beside it (not its
    parent: hiding the gizmo must not hide the obstacle), a transform gizmo that is hidden until this obstacle is
    picked for moving. The body follows the planner's pose. A cloud's gizmo sits at the centre of its points'
    bounding box (its frame's origin may be a sensor's, far from the points): ``pose_from_gizmo`` turns the
    gizmo's pose back into the obstacle's."""

    def __init__(self, server: viser.ViserServer, *, index: int, obstacle: Obstacle, cloud: CloudDisplay | None = None,
                 cloud_layers: tuple[bool, bool] = (True, False)):
        self.name = obstacle.name
        m = se3(obstacle.pose)
        position, wxyz = np.asarray(m.translation), wxyz_from_se3(m)
        self.gizmo_offset = np.zeros(3) if cloud is None else np.asarray(cloud.centre, dtype=float)
        gizmo_position = position + np.asarray(m.rotation) @ self.gizmo_offset
        self.gizmo: viser.TransformControlsHandle = server.scene.add_transform_controls(
            f"/obstacle_gizmos/o{index}", scale=0.7 * GIZMO_SCALE, depth_test=False, line_width=1.5,
            position=gizmo_position, wxyz=wxyz, visible=False)
        self.cloud: CloudView | None = None
        if obstacle.shape.kind == "pointcloud":
            if cloud is None:
                raise ValueError(f"obstacle {obstacle.name!r}: a point cloud needs its CloudDisplay")
            self.cloud = CloudView(server, root=f"/obstacles/o{index}", display=cloud, position=position, wxyz=wxyz,
                                   points=cloud_layers[0], voxels=cloud_layers[1])
            self.mesh: viser.MeshHandle | viser.FrameHandle = self.cloud.frame
        else:
            mesh = display_mesh(obstacle.shape)
            self.mesh = server.scene.add_mesh_simple(
                f"/obstacles/o{index}", np.asarray(mesh.vertices, dtype=np.float32),
                np.asarray(mesh.faces, dtype=np.uint32), color=OBSTACLE_RGB, opacity=OBSTACLE_OPACITY,
                flat_shading=True, cast_shadow=False, receive_shadow=False, position=position, wxyz=wxyz)
        self.label: viser.LabelHandle = server.scene.add_label(f"/obstacle_gizmos/o{index}/label", obstacle.name,
                                                               font_screen_scale=0.8, visible=False)

    def pose_from_gizmo(self, *, position, wxyz) -> tuple[tuple[float, float, float], tuple[float, ...]]:
        """The obstacle's pose (position, wxyz) when its gizmo is at (``position``, ``wxyz``)."""
        import viser.transforms as tf

        q = np.asarray(wxyz, dtype=float)
        q = q / (np.linalg.norm(q) or 1.0)
        p = np.asarray(position, dtype=float) - tf.SO3(q).as_matrix() @ self.gizmo_offset
        return tuple(float(v) for v in p), tuple(float(v) for v in q)  # type: ignore[return-value]

    def set_pose(self, *, position: np.ndarray, wxyz: np.ndarray) -> None:
        self.mesh.position = np.asarray(position, dtype=float)
        self.mesh.wxyz = np.asarray(wxyz, dtype=float)

    def set_gizmo_visible(self, visible: bool) -> None:
        self.gizmo.visible = visible
        self.label.visible = visible

    def set_cloud_layers(self, *, points: bool, voxels: bool) -> None:
        if self.cloud is not None:
            self.cloud.set_layers(points=points, voxels=voxels)

    def remove(self) -> None:
        self.label.remove()
        if self.cloud is not None:
            self.cloud.remove()
        else:
            self.mesh.remove()
        self.gizmo.remove()


class SceneView:
    """Everything static or kinematic in the 3D scene: floor, obstacles, the robot and the two ghosts."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.floor: viser.GridHandle = server.scene.add_grid(
            "/floor", width=3.0, height=3.0, cell_size=0.1, section_size=0.5, plane="xy",
            cell_color=(205, 205, 205), section_color=(150, 150, 150), shadow_opacity=0.0)
        self.robot: RobotView | None = None
        self.ghosts: dict[str, GhostView] = {}
        self.subgoal_arms: list[RobotView] = []  # the escape method's sub-goal configurations
        self.obstacles: list[ObstacleView] = []
        self.cloud_layers = (True, False)  # a point cloud's (points, voxels) shown
        self._cloud_lock = threading.Lock()
        self._geometry_key: tuple | None = None

    def build_robot(self, *, geometries: Sequence[VisualGeometry], key: tuple) -> bool:
        """(Re)create the robot and ghost meshes when the robot (or payload) changed; True if rebuilt."""
        if key == self._geometry_key and self.robot is not None:
            return False
        if self.robot is not None:
            self.robot.remove()
        for g in self.ghosts.values():
            g.remove()
        for arm in self.subgoal_arms:
            arm.remove()
        self.subgoal_arms = [RobotView(self.server, root=f"/subgoal_arms/a{k}", geometries=geometries,
                                       ghost_rgb=SUBGOAL_ARM_RGB, opacity=0.18) for k in range(N_SUBGOAL_ARMS)]
        for arm in self.subgoal_arms:
            arm.set_visible(False)
        self.robot = RobotView(self.server, root="/robot", geometries=geometries)
        self.ghosts = {"start": GhostView(self.server, which="start", geometries=geometries, rgb=START_RGB),
                       "goal": GhostView(self.server, which="goal", geometries=geometries, rgb=GOAL_RGB)}
        self._geometry_key = key
        return True

    def set_subgoal_arms(self, placements: Sequence[Placements]) -> None:
        """Ghost arms at (the last few of) the escape method's sub-goal configurations; hidden when none."""
        for k, arm in enumerate(self.subgoal_arms):
            if k < len(placements):
                arm.set_placements(placements[k])
                arm.set_visible(True)
            else:
                arm.set_visible(False)

    def build_obstacles(self, obstacles: Sequence[Obstacle], *, clouds: Mapping[int, CloudDisplay] | None = None
                        ) -> None:
        """(Re)create the obstacles; ``clouds``: the display of each point-cloud obstacle, by index."""
        clouds = clouds or {}
        with self._cloud_lock:
            for o in self.obstacles:
                o.remove()
            self.obstacles = [ObstacleView(self.server, index=i, obstacle=o, cloud=clouds.get(i),
                                           cloud_layers=self.cloud_layers) for i, o in enumerate(obstacles)]

    @property
    def clouds(self) -> list[CloudView]:
        return [o.cloud for o in self.obstacles if o.cloud is not None]

    def set_cloud_layers(self, *, points: bool, voxels: bool) -> None:
        """Show a point cloud's points, its collision model (the voxels), both or neither. (A viser thread calls
        this when a box is ticked while the planner thread may rebuild the obstacles: hence the lock.)"""
        with self._cloud_lock:
            self.cloud_layers = (bool(points), bool(voxels))
            for o in self.obstacles:
                o.set_cloud_layers(points=bool(points), voxels=bool(voxels))


DEFAULT_VIEW_DIRECTION = np.array([0.65, -1.1, 0.55]) / np.linalg.norm([0.65, -1.1, 0.55])  # look_at -> camera


def fit_distance_m(radius_m: float, fov_rad: float) -> float:
    """How far from a sphere of ``radius_m`` a camera of vertical field of view ``fov_rad`` stands to frame it."""
    return 1.15 * max(float(radius_m), 0.05) / np.sin(0.5 * fov_rad)


def fit_camera(camera, *, look_at: np.ndarray, radius_m: float, keep_direction: bool = True) -> None:
    """Frame a sphere (``look_at``, ``radius_m``) in a client's camera, keeping its viewing direction."""
    look_at = np.asarray(look_at, dtype=float)
    direction = DEFAULT_VIEW_DIRECTION
    if keep_direction:
        d = np.asarray(camera.position, dtype=float) - np.asarray(camera.look_at, dtype=float)
        if np.linalg.norm(d) > 1e-6 and np.isfinite(d).all():
            direction = d / np.linalg.norm(d)
    fov = float(camera.fov) if getattr(camera, "fov", 0) else np.deg2rad(50.0)
    camera.position = look_at + direction * fit_distance_m(radius_m, fov)  # position first: viser moves look_at along with it
    camera.look_at = look_at
