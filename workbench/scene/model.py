"""The scene: what every importer produces and every consumer (planner, GUI, bench) reads.

All lengths are metres, all angles radians, quaternions are (x, y, z, w).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping

SHAPES = ("box", "cylinder", "sphere", "mesh", "pointcloud")
DEFAULT_CLOUD_RESOLUTION_M = 0.01  # voxel edge of a point cloud's collision model (workbench/geometry/cloud.py)


@dataclass(frozen=True)
class Pose:
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Shape:
    """A collision primitive. ``size`` is a box's full extents (m); a cylinder's axis is local z."""

    kind: str
    size: tuple[float, float, float] | None = None  # box: full extents, m
    radius: float | None = None  # cylinder, sphere: m
    length: float | None = None  # cylinder: full length along local z, m
    mesh: str | None = None  # mesh: absolute path to a file trimesh can read
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)  # mesh: per-axis scale
    cloud: str | None = None  # pointcloud: absolute path to a .ply, .pcd or .npy file of points in metres
    resolution: float | None = None  # pointcloud: voxel edge of its collision model, m

    def bounding_radius(self) -> float:
        """Radius (m) of a sphere centred on the shape's origin that contains it."""
        if self.kind == "box":
            assert self.size is not None
            return 0.5 * sum(s * s for s in self.size) ** 0.5
        if self.kind == "sphere":
            return float(self.radius)
        if self.kind == "cylinder":
            return (float(self.radius) ** 2 + (0.5 * float(self.length)) ** 2) ** 0.5
        return float("inf")


@dataclass(frozen=True)
class Obstacle:
    name: str
    shape: Shape
    pose: Pose = Pose()


@dataclass(frozen=True)
class Payload:
    """An object carried by the end-effector; ``pose`` is relative to the end-effector frame."""

    shape: Shape
    pose: Pose = Pose()
    name: str = "payload"


@dataclass(frozen=True)
class Target:
    """A start or goal: joint values (rad), or an end-effector pose solved by IK."""

    joints: tuple[float, ...] | None = None
    ee_position: tuple[float, float, float] | None = None  # m, world frame
    ee_quat_xyzw: tuple[float, float, float, float] | None = None  # None: position only


@dataclass(frozen=True)
class RobotSpec:
    name: str = "panda"  # an example-robot-data arm, or a label when ``urdf`` is given
    urdf: str | None = None
    srdf: str | None = None
    ee_frame: str | None = None  # None: the robot's default tool frame
    gripper_opening_m: float | None = None  # value of every locked finger joint; None: robot default
    # A MoveIt problem of any arm (workbench.scene.moveit): the arm's joints (None: the chain from the root to
    # ee_frame), the value (rad or m) of every other joint, the scene's allowed collision matrix as
    # (link1, link2, checked) entries, extra folders for package:// meshes, and where each came from.
    arm_joints: tuple[str, ...] | None = None
    joint_values: tuple[tuple[str, float], ...] = ()
    collision_matrix: tuple[tuple[str, str, bool], ...] = ()
    package_dirs: tuple[str, ...] = ()
    # (what, where it came from), for `workbench check`; not part of the robot's identity (the loaded robot is
    # cached by spec, and problems of one family name their own files)
    origins: tuple[tuple[str, str], ...] = field(default=(), compare=False)


@dataclass(frozen=True)
class RobotFiles:
    """The robot of MoveIt problems whose ``robot_model_name`` is not a known arm (``--urdf``, ``--srdf``,
    ``--package-dir`` of the commands)."""

    urdf: str | None = None
    srdf: str | None = None
    package_dirs: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return self.urdf is not None or self.srdf is not None or bool(self.package_dirs)


def _frozen(mapping: Mapping[str, float] | None) -> Mapping[str, float]:
    return MappingProxyType(dict(mapping or {}))


@dataclass(frozen=True)
class Scene:
    name: str
    source: str  # file (and #FAMILY/INDEX) it was read from
    robot: RobotSpec
    obstacles: tuple[Obstacle, ...]
    start: Target
    goal: Target
    payload: Payload | None = None
    params: Mapping[str, float] = field(default_factory=lambda: _frozen({}))
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.params, MappingProxyType):
            object.__setattr__(self, "params", _frozen(self.params))

    def with_obstacle_pose(self, name: str, pose: Pose) -> "Scene":
        obstacles = tuple(replace(o, pose=pose) if o.name == name else o for o in self.obstacles)
        return replace(self, obstacles=obstacles)
