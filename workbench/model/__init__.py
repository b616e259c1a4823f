"""The robot: its model and collision geometry (``Robot``, ``load_robot``), its self-collision pairs, its chain
kinematics (compiled when numba is there) and the inverse kinematics of its end-effector (``solve_ik``).

Nothing here knows the obstacles: ``workbench.collision`` builds the world of robot and obstacles on top."""

from __future__ import annotations

from workbench._lazy import lazy_face

_EXPORTS = {
    "Robot": "robot", "load_robot": "robot", "ee_pose": "robot",
    "SelfCollisionModel": "self_collision", "select_self_pairs": "self_collision",
    "ChainKinematics": "kinematics", "FrameIK": "kinematics", "kinematics_compiled": "kinematics",
    "IKResult": "ik", "solve_ik": "ik",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
