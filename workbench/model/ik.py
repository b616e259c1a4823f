"""Inverse kinematics: end-effector position (optionally orientation) to joint values within limits.

Damped least squares with joint-limit clamping and a few restarts. Failure is reported, never hidden.

The local graph calls this 26 times per level-1 evaluation from a warm start (the dead-lock configuration,
a few iterations each), so the per-call overhead is kept small: for a position target on a chain of 1-DoF
joints (every arm this tool loads) a whole attempt is one compiled call (``kinematics.FrameIK``: forward
kinematics, the frame Jacobian and the step of ``_kinematics_kernel.dls_step``: damped least squares, the null-space
pull, joint-limit clamping); otherwise each iteration is one pinocchio kinematics call and one Jacobian read
around the same compiled step. The random generator of the restarts is created only when a restart needs it.
An attempt whose error stops falling below its best (``STALL_RATIO`` over ``STALL_ITERATIONS`` iterations: a
target out of reach, a posture pull that balances the task at a limit, or the two-iteration limit cycle a
clamped joint can fall into, which a comparison with the previous error alone never catches) ends early.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from workbench.model.kinematics import FrameIK, kinematics_compiled
from workbench.model.robot import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
STALL_RATIO = 0.98  # an iteration whose error is above this fraction of the attempt's best makes no progress
STALL_ITERATIONS = 3  # this many in a row end the attempt (a limit cycle as well as a plateau)


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray
    success: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int


_FRAME_IK: dict[tuple[int, int], tuple[pin.Model, FrameIK | None]] = {}
_FRAME_IK_KEPT = 16  # models whose compiled IK is kept (the oldest is dropped first)


def _steps():
    """``_kinematics_kernel`` (its ``dls_step`` and ``position_step``), imported at the first IK solve."""
    from workbench.model import _kinematics_kernel

    return _kinematics_kernel


def frame_ik(robot: Robot) -> FrameIK | None:
    """The compiled position IK of the robot's end-effector frame, built once per model (None when its model is
    not a 1-DoF chain or the kernels are not compiled: ``solve_ik`` then iterates through pinocchio)."""
    if not kinematics_compiled():
        return None
    key = (id(robot.model), robot.ee_frame_id)
    hit = _FRAME_IK.get(key)
    if hit is None or hit[0] is not robot.model:  # the model is kept in the entry: its id is not reused
        if len(_FRAME_IK) >= _FRAME_IK_KEPT:
            _FRAME_IK.pop(next(iter(_FRAME_IK)))
        hit = _FRAME_IK[key] = (robot.model, FrameIK.from_model(robot.model, robot.ee_frame_id))
    return hit[1]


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
    compiled = frame_ik(robot) if target_R is None else None
    step = _steps()  # the damped least-squares steps of the iterations outside the compiled attempt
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
        prev, stalled, it = math.inf, 0, -1
        if compiled is not None:  # position only on a chain: the whole attempt in one compiled call
            q, pe, n_it, ok = compiled.solve(q, target_p, q_ref, lower, upper, damping=damping,
                                             posture_weight=float(posture_weight), step_limit_rad=step_limit_rad,
                                             tol_m=position_tol_m, max_iterations=max_iterations,
                                             stall_ratio=STALL_RATIO, stall_iterations=STALL_ITERATIONS)
            res = IKResult(q, ok, pe, 0.0, n_it)
            if ok:
                return res
            if best is None or pe < best.position_error_m:
                best = res
            continue
        if target_R is None:  # position only: error, test and step in one compiled call per iteration
            for it in range(max_iterations):
                pin.computeJointJacobians(model, data, q)  # forward kinematics and every joint's Jacobian
                p = pin.updateFramePlacement(model, data, fid).translation
                J = pin.getFrameJacobian(model, data, fid, _LWA)
                q_next, pe = step.position_step(J, p, target_p, q, q_ref, lower, upper, damping, float(posture_weight),
                                           step_limit_rad)
                if pe < position_tol_m:
                    return IKResult(q, True, pe, 0.0, it)
                stalled = stalled + 1 if pe > STALL_RATIO * prev else 0
                if stalled >= STALL_ITERATIONS:
                    break
                prev, q = min(prev, pe), q_next
        else:
            for it in range(max_iterations):
                pin.computeJointJacobians(model, data, q)
                M = pin.updateFramePlacement(model, data, fid)
                ep = target_p - M.translation
                eo = pin.log3(target_R @ M.rotation.T)
                pe, oe = math.sqrt(float(ep @ ep)), math.sqrt(float(eo @ eo))
                if pe < position_tol_m and oe < orientation_tol_rad:
                    return IKResult(q, True, pe, oe, it)
                stalled = stalled + 1 if pe + oe > STALL_RATIO * prev else 0
                if stalled >= STALL_ITERATIONS:
                    break
                prev = min(prev, pe + oe)
                J = pin.getFrameJacobian(model, data, fid, _LWA)
                q = step.dls_step(J, np.concatenate([ep, eo]), q, q_ref, lower, upper, damping, float(posture_weight),
                             step_limit_rad)
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        pe = float(np.linalg.norm(target_p - M.translation))
        oe = float(np.linalg.norm(pin.log3(target_R @ M.rotation.T))) if target_R is not None else 0.0
        res = IKResult(q, pe < position_tol_m and oe < orientation_tol_rad, pe, oe, it + 1)
        if best is None or pe + 0.1 * oe < best.position_error_m + 0.1 * best.orientation_error_rad:
            best = res
        if res.success:
            return res
    assert best is not None
    return best
