"""Inverse kinematics: end-effector position (optionally orientation) to joint values within limits.

Damped least squares with joint-limit clamping and a few restarts. Failure is reported, never hidden.

The local graph calls this 26 times per level-1 evaluation from a warm start (the dead-lock configuration,
a few iterations each), so the per-call and per-iteration overhead is kept small: one kinematics call and one
Jacobian read per iteration, the null-space projector through the 3 x 3 (or 6 x 6) system the step already
builds instead of an SVD pseudo-inverse, and the random generator of the restarts created only when a
restart needs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from workbench.robot import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_EYE = {k: np.eye(k) for k in (3, 6)}


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray
    success: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int


def _null_space_step(Jt: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(I - J^+ J) v, with J^+ = J^T (J J^T)^-1 for a full-rank J (the SVD pseudo-inverse otherwise)."""
    try:
        return v - Jt.T @ np.linalg.solve(Jt @ Jt.T, Jt @ v)
    except np.linalg.LinAlgError:
        return v - np.linalg.pinv(Jt) @ (Jt @ v)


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
        x, y, z, w = (float(v) for v in quat_xyzw)
        target_R = pin.Quaternion(w, x, y, z).normalized().matrix()
    lower, upper = robot.q_lower, robot.q_upper
    q0 = robot.neutral() if q_init is None else np.minimum(np.maximum(np.asarray(q_init, float), lower), upper)
    q_posture_arr = None if q_posture is None else np.asarray(q_posture, float)
    rng = None
    best: IKResult | None = None
    fid = robot.ee_frame_id
    eye = _EYE[3 if target_R is None else 6] * damping
    for attempt in range(restarts + 1):
        if attempt == 0:
            q = q0.copy()
        elif attempt == 1:
            q = 0.5 * (lower + upper)
        else:
            if rng is None:  # first needed at attempt 2: the same draws as a generator made up front
                rng = np.random.default_rng(seed)
            q = rng.uniform(lower, upper)
        q_ref = q.copy() if q_posture_arr is None else q_posture_arr
        for it in range(max_iterations):
            pin.computeJointJacobians(model, data, q)  # forward kinematics and every joint's Jacobian
            M = pin.updateFramePlacement(model, data, fid)
            ep = target_p - M.translation
            J = pin.getFrameJacobian(model, data, fid, _LWA)
            if target_R is not None:
                eo = pin.log3(target_R @ M.rotation.T)
                err = np.concatenate([ep, eo])
                Jt = J
                oe = math.sqrt(float(eo @ eo))
            else:
                err = ep
                Jt = J[:3]
                oe = 0.0
            pe = math.sqrt(float(ep @ ep))
            if pe < position_tol_m and oe < orientation_tol_rad:
                return IKResult(q, True, pe, oe, it)
            dq = Jt.T @ np.linalg.solve(Jt @ Jt.T + eye, err)
            if posture_weight > 0:
                dq += posture_weight * _null_space_step(Jt, q_ref - q)
            scale = float(np.abs(dq).max()) / step_limit_rad
            if scale > 1:
                dq /= scale
            q = np.minimum(np.maximum(q + dq, lower), upper)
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
