"""A problem: a scene loaded from a PROBLEM name, its world, and the start and goal as joint values.

PROBLEM is ``PATH`` (a scene file: .toml, or a MoveIt scene .yaml), ``PATH#FAMILY/INDEX`` (one problem of a
MotionBenchMaker JSON file, or of a folder or archive of MoveIt problems in MotionBenchMaker's layout), or
``FOLDER#INDEX`` (one problem of a family folder): see ``workbench.scene.mbm_layout``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.errors import InvalidProblem, RobotError, SceneError
from workbench.model.ik import solve_ik
from workbench.paths import ASSETS_DIR, PROJECT_ROOT, SCENES_DIR, scene_path  # noqa: F401  (re-exported)
from workbench.planner.params import PlannerParams
from workbench.scene.model import RobotFiles, Scene, Target
from workbench.collision.world import World


def load_scene(spec: str | Path, *, robot_files: RobotFiles | None = None) -> Scene:
    """Read a scene from a PROBLEM name (see module docstring). ``robot_files`` (a URDF, an SRDF, mesh folders)
    give the robot of MoveIt problems whose arm is not a known one."""
    text = str(spec)
    path_part, _, fragment = text.partition("#")
    path = scene_path(path_part)
    if not path.exists():
        raise SceneError(path_part, "", "file does not exist")
    from workbench.scene import mbm_layout

    if path.is_dir() or mbm_layout.is_archive(path):  # MotionBenchMaker's MoveIt layout: FOLDER#INDEX, ...
        pair = mbm_layout.resolve(path, fragment)
        from workbench.scene.moveit import load_moveit_problem
        return load_moveit_problem(pair.scene, request=pair.request, source=text, name=f"{pair.family}#{pair.index}",
                                   robot_files=robot_files)
    suffix = path.suffix.lower()
    # (robot_files apply to MoveIt problems only: a .toml scene names its robot, MotionBenchMaker JSON is the Panda)
    if suffix == ".toml":
        if fragment:
            raise SceneError(text, "", "a #FAMILY/INDEX suffix applies to MotionBenchMaker .json files and to folders or "
                             "archives of MoveIt problems, not to a .toml scene")
        from workbench.scene.toml_format import load_scene_toml
        return load_scene_toml(path, assets_root=ASSETS_DIR)
    if suffix == ".json":
        from workbench.scene.mbm import load_mbm_problem
        return load_mbm_problem(path, fragment)
    if suffix in (".yaml", ".yml"):
        from workbench.scene.moveit import load_moveit_problem
        return load_moveit_problem(path, fragment, robot_files=robot_files)
    raise SceneError(path, "", f"unknown scene file type {suffix!r} (expected .toml, .json or .yaml)")


@dataclass
class TargetCheck:
    q: np.ndarray | None
    in_limits: bool
    in_collision: bool
    clearance_m: float
    closest_pair: str
    ik_error: str | None = None
    limit_violations: list[str] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return self.q is not None and self.in_limits and not self.in_collision and self.ik_error is None

    def reason(self) -> str:
        if self.ik_error:
            return self.ik_error
        if not self.in_limits:
            return "outside joint limits: " + "; ".join(self.limit_violations)
        if self.in_collision:
            return f"in collision ({self.closest_pair}, {self.clearance_m * 1000:.1f} mm)"
        return "valid"


@dataclass
class Problem:
    scene: Scene
    world: World
    start: TargetCheck
    goal: TargetCheck
    params: PlannerParams

    @property
    def valid(self) -> bool:
        return self.start.valid and self.goal.valid

    def require_valid(self) -> None:
        for label, check in (("start", self.start), ("goal", self.goal)):
            if not check.valid:
                raise InvalidProblem(f"{self.scene.source}: {label} {check.reason()}")

    @property
    def q_start(self) -> np.ndarray:
        assert self.start.q is not None
        return self.start.q

    @property
    def q_goal(self) -> np.ndarray:
        assert self.goal.q is not None
        return self.goal.q


def resolve_target(world: World, target: Target, label: str, source: str,
                   q_seed: np.ndarray | None = None) -> TargetCheck:
    robot = world.robot
    if target.joints is not None:
        q = np.asarray(target.joints, dtype=float)
        if q.shape != (robot.nq,):
            raise SceneError(source, f"{label}.joints", f"expected {robot.nq} joint values for {robot.name}",
                             list(target.joints))
        ik_error = None
    else:
        res = solve_ik(robot, np.asarray(target.ee_position), None if target.ee_quat_xyzw is None
                       else np.asarray(target.ee_quat_xyzw), q_init=q_seed, posture_weight=0.1)
        q = res.q
        ik_error = None if res.success else (f"end-effector pose unreachable by IK (position error "
                                              f"{res.position_error_m * 1000:.1f} mm, orientation error "
                                              f"{res.orientation_error_rad:.3f} rad)")
    violations = robot.limit_violations(q)
    clearance, pair = world.clearance(q)
    return TargetCheck(q=q, in_limits=not violations, in_collision=clearance <= 0.0, clearance_m=clearance,
                       closest_pair=pair, ik_error=ik_error, limit_violations=violations)


def load_problem(spec: str | Path, *, params: PlannerParams | None = None, scene: Scene | None = None,
                 robot_files: RobotFiles | None = None) -> Problem:
    """Load a problem and resolve start and goal (IK for pose targets). Never raises for an invalid start or
    goal: the returned checks say what is wrong (``require_valid`` raises ``InvalidProblem``). ``robot_files``:
    the robot of MoveIt problems of an arm that is not a known one (see ``load_scene``)."""
    scene = scene or load_scene(spec, robot_files=robot_files)
    try:
        world = World.from_scene(scene)
    except RobotError as exc:  # the robot a scene names: report it against the scene's file and field
        raise SceneError(scene.source, "robot.urdf" if scene.robot.urdf else "robot.name", str(exc),
                         show_value=False) from None
    start = resolve_target(world, scene.start, "start", scene.source)
    goal = resolve_target(world, scene.goal, "goal", scene.source, q_seed=start.q)
    base = params or PlannerParams()
    try:
        merged = base.with_mapping(dict(scene.params)) if params is None else base
    except Exception as exc:  # ParameterError
        raise SceneError(scene.source, "params", str(exc)) from None
    return Problem(scene=scene, world=world, start=start, goal=goal, params=merged)
