"""Inverse kinematics: end-effector position (optionally orientation) to joint values within limits.

Damped least squares with joint-limit clamping and a few restarts. Failure is reported, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from workbench.robot import Robot


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray
    success: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int


def solve_ik(robot: Robot, position: np.ndarray, quat_xyzw: np.ndarray | None = None, *,
             q_init: np.ndarray | None = None, data: pin.Data | None = None,
             position_tol_m: float = 1e-4, orientation_tol_rad: float = 1e-3, max_iterations: int = 200,
             damping: float = 1e-3, restarts: int = 8, seed: int = 0, posture_weight: float = 0.0,
             step_limit_rad: float = 0.5, q_posture: np.ndarray | None = None) -> IKResult:
    """Solve for the end-effector frame at ``position`` (m, world) and, if given, orientation (x, y, z, w).

    ``posture_weight`` > 0 pulls the null space towards ``q_posture`` (default ``q_init``: keeps the arm close
    to where it was).
    """
    model = robot.model
    data = data or model.createData()
    target_p = np.asarray(position, dtype=float)
    target_R = None
    if quat_xyzw is not None:
        x, y, z, w = quat_xyzw
        target_R = pin.Quaternion(w, x, y, z).normalized().matrix()
    rng = np.random.default_rng(seed)
    q0 = robot.neutral() if q_init is None else np.clip(np.asarray(q_init, float), robot.q_lower, robot.q_upper)
    best: IKResult | None = None
    fid = robot.ee_frame_id
    for attempt in range(restarts + 1):
        if attempt == 0:
            q = q0.copy()
        elif attempt == 1:
            q = 0.5 * (robot.q_lower + robot.q_upper)
        else:
            q = rng.uniform(robot.q_lower, robot.q_upper)
        q_ref = q.copy() if q_posture is None else np.asarray(q_posture, float)
        for it in range(max_iterations):
            pin.framesForwardKinematics(model, data, q)
            M = data.oMf[fid]
            ep = target_p - M.translation
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            if target_R is not None:
                eo = pin.log3(target_R @ M.rotation.T)
                err = np.concatenate([ep, eo])
                Jt = J
            else:
                eo = np.zeros(3)
                err = ep
                Jt = J[:3]
            pe, oe = float(np.linalg.norm(ep)), float(np.linalg.norm(eo))
            if pe < position_tol_m and oe < orientation_tol_rad:
                return IKResult(q, True, pe, oe, it)
            A = Jt @ Jt.T + damping * np.eye(Jt.shape[0])
            dq = Jt.T @ np.linalg.solve(A, err)
            if posture_weight > 0:
                N = np.eye(model.nv) - np.linalg.pinv(Jt) @ Jt
                dq += posture_weight * N @ (q_ref - q)
            scale = np.max(np.abs(dq)) / step_limit_rad
            if scale > 1:
                dq /= scale
            q = np.clip(q + dq, robot.q_lower, robot.q_upper)
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        pe = float(np.linalg.norm(target_p - M.translation))
        oe = float(np.linalg.norm(pin.log3(target_R @ M.rotation.T))) if target_R is not None else 0.0
        res = IKResult(q, pe < position_tol_m and oe < orientation_tol_rad, pe, oe, max_iterations)
        if best is None or pe + 0.1 * oe < best.position_error_m + 0.1 * best.orientation_error_rad:
            best = res
        if res.success:
            return res
    assert best is not None
    return best
