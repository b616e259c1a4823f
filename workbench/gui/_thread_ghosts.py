"""The planner thread's start, goal and obstacle edits: IK for a dragged gizmo, a joint slider, an obstacle moved;
each edit checks validity (limits, collision). A start or goal edit discards the plan in progress; an obstacle
move does not (a running plan meets the obstacle where it now is)."""

from __future__ import annotations

import math

import numpy as np

from workbench.errors import WorkbenchError
from workbench.gui._commands import SetGhostJoint, SetGhostPose, SetObstaclePose
from workbench.gui._frames import Frame, GhostFrame
from workbench.gui._ghost import GHOSTS, Ghost
from workbench.gui._scene_view import wxyz_from_se3
from workbench.model.ik import solve_ik
from workbench.scene.model import Pose

class GhostCommands:
    """Mixed into ``PlannerThread`` (``_planner_thread``): it runs on the planner thread and uses its state."""

    def _check_ghost(self, which: str, q: np.ndarray, ik_error: str | None) -> Ghost:
        problem = self._require_problem()
        robot = problem.world.robot
        violations = robot.limit_violations(q)
        clearance, pair = problem.world.clearance(q)
        if ik_error:
            return Ghost(q, False, ik_error)
        if violations:
            return Ghost(q, False, "outside joint limits: " + "; ".join(violations))
        if clearance <= 0.0:
            return Ghost(q, False, f"in collision ({pair}, {clearance * 1000:.1f} mm)")
        return Ghost(q, True, f"clearance {clearance * 1000:.1f} mm")

    def _ghost_frame(self, which: str, *, move_gizmo: bool) -> GhostFrame:
        assert self._placements is not None
        g = self.ghosts[which]
        ee = self._placements.ee_pose(g.q)
        return GhostFrame(self._placements(g.q), g.q.copy(), g.valid, g.message, np.array(ee.translation),
                          wxyz_from_se3(ee), move_gizmo)

    def _ghost_status(self) -> None:
        lines = []
        for which in GHOSTS:
            g = self.ghosts[which]
            lines.append(f"**{which}:** {'valid' if g.valid else 'INVALID'} ({g.message})" if g.message
                         else f"**{which}:** {'valid' if g.valid else 'INVALID'}")
        self.sink.ghost_status("  \n".join(lines))

    def _ghost_changed(self, which: str, *, move_gizmo: bool) -> None:
        self._cancel_compare()
        self._discard_plan(publish=False)
        ghosts = {which: self._ghost_frame(which, move_gizmo=move_gizmo)}
        robot = self._placements(self.ghosts["start"].q) if self._placements else None  # idle: the robot at start
        self._publish(Frame(robot=robot, ghosts=ghosts, status=self._status(), plot=self._plot(), events=(),
                            clear_plan=True))
        self._ghost_status()

    def _on_SetGhostPose(self, cmd: SetGhostPose) -> None:
        problem = self._require_problem()
        g = self.ghosts[cmd.which]
        w, x, y, z = (float(v) for v in cmd.wxyz)
        res = solve_ik(problem.world.robot, np.asarray(cmd.position, dtype=float), np.array([x, y, z, w], dtype=float),
                       q_init=g.q, data=self._ik_data, restarts=2, max_iterations=100)
        ik_error = None if res.success else (f"IK failed (position error {res.position_error_m * 1000:.1f} mm, "
                                             f"orientation error {res.orientation_error_rad:.3f} rad)")
        self.ghosts[cmd.which] = self._check_ghost(cmd.which, np.array(res.q, dtype=float), ik_error)
        self._ghost_changed(cmd.which, move_gizmo=False)

    def _on_SetGhostJoint(self, cmd: SetGhostJoint) -> None:
        self._require_problem()
        q = self.ghosts[cmd.which].q.copy()
        q[cmd.index] = float(cmd.value)
        self.ghosts[cmd.which] = self._check_ghost(cmd.which, q, None)
        self._ghost_changed(cmd.which, move_gizmo=True)

    def _on_SetObstaclePose(self, cmd: SetObstaclePose) -> None:
        problem = self._require_problem()
        # By the scene's obstacle index (the view's): a point cloud is several world obstacles (its tiles, all of
        # one name, moved together by set_obstacle_pose), so obstacle_info's indices are not the scene's.
        if not 0 <= cmd.index < len(problem.world.obstacles):
            raise WorkbenchError(f"no obstacle {cmd.index} in this scene (it has {len(problem.world.obstacles)})")
        name = problem.world.obstacles[cmd.index].name
        w, x, y, z = cmd.wxyz
        n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
        pose = Pose(tuple(float(v) for v in cmd.position), (x / n, y / n, z / n, w / n))  # type: ignore[arg-type]
        self._cancel_compare()
        problem.world.set_obstacle_pose(name, pose)
        problem.scene = problem.scene.with_obstacle_pose(name, pose)
        for which in GHOSTS:  # validity may change; the q does not
            self.ghosts[which] = self._check_ghost(which, self.ghosts[which].q, None)
        moved = ((cmd.index, np.asarray(cmd.position, dtype=float), np.array([w, x, y, z], dtype=float) / n),)
        self._publish(Frame(ghosts={w_: self._ghost_frame(w_, move_gizmo=False) for w_ in GHOSTS}, obstacles=moved))
        self._ghost_status()
