"""Forward kinematics, world Jacobians and the position-only IK solve of a chain of 1-DoF joints, compiled by
numba when it is installed (``kinematics.py`` is the public side and says when this path is used).

Why: reading the joints' placements out of pinocchio costs one binding call per joint (about 0.7 µs each, 6 µs
per broad phase and again per sweep bound), and an IK iteration through pinocchio is three binding calls
plus the step. Here a configuration's placements of every joint cost about 1 µs, and a whole IK attempt of
the local graph (up to 25 damped least-squares iterations) is one call.

Arithmetic (pinocchio's, reordered): oMi_j = oMi_parent(j) * jointPlacement_j * M_j(q), M_j a rotation about
the joint's axis (revolute: cos/sin of q) or a translation along it (prismatic). The world Jacobian column of
joint j is its motion subspace in the world frame, (v, w) = (p_j x a_j, a_j) for a revolute joint of world axis
a_j through p_j, (a_j, 0) for a prismatic one (pinocchio's ``data.J`` after ``computeJointJacobians``).
The same source runs uncompiled when numba is missing or ``WORKBENCH_NO_NUMBA`` is set.

The damped least-squares step of the IK (``dls_step``, ``position_step``) lives here too, in the same file as
the attempt that calls it: numba's on-disk cache of a function does not notice edits to another file's
function it calls, so a step kept elsewhere could run stale inside the cached attempt.

The step (``_dls_step``): one damped-least-squares iteration with joint-limit clamping. In numpy it cost about
25 µs of per-call overhead on 3 x 7 arrays (two ``np.linalg.solve``, a projector, clips), here about 1 µs.
Clamping (an active set on the joint limits): a joint that the step would push past its limit is frozen (its
Jacobian column and posture term set to zero) and the step is solved again, up to ``n`` times. Without it, a
joint sitting at its limit keeps absorbing part of every step, the clip removes that part, and the iteration
settles a few millimetres off the target (measured at the paper_insertion dead-lock, joint 6 at its limit: 20
of 26 cells "unreachable" with 0.1-2.8 mm left).
"""

from __future__ import annotations

import math

import numpy as np

from workbench import _numba
from workbench._cholesky_kernel import cholesky_into, cholesky_solve_into
from workbench.model._joint_kinds import PRISMATIC, REVOLUTE  # noqa: F401  (the kernels' globals)


def _forward(q, parent, placement, kind, axis, idx_q):
    """(njoints, 4, 4) world placements of every joint at ``q`` (row 0: the world)."""
    H = np.zeros((parent.shape[0], 4, 4))
    _forward_into(H, np.zeros((3, 4)), q, parent, placement, kind, axis, idx_q)
    return H


def _forward_into(H, L, q, parent, placement, kind, axis, idx_q):
    """``_forward`` written into ``H`` (njoints, 4, 4; its last rows and row 0 are only ever set to the
    identity's), with ``L`` (3, 4) as scratch: the IK's iterations reuse both."""
    nj = parent.shape[0]
    for a in range(4):
        for b in range(4):
            H[0, a, b] = 1.0 if a == b else 0.0
    for j in range(1, nj):
        P = placement[j]
        x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
        v = q[idx_q[j]]
        if kind[j] == REVOLUTE:  # Rodrigues: R = c I + s [a]x + (1 - c) a a^T
            c, s = math.cos(v), math.sin(v)
            t = 1.0 - c
            m00, m01, m02 = c + t * x * x, t * x * y - s * z, t * x * z + s * y
            m10, m11, m12 = t * x * y + s * z, c + t * y * y, t * y * z - s * x
            m20, m21, m22 = t * x * z - s * y, t * y * z + s * x, c + t * z * z
            for a in range(3):
                L[a, 0] = P[a, 0] * m00 + P[a, 1] * m10 + P[a, 2] * m20
                L[a, 1] = P[a, 0] * m01 + P[a, 1] * m11 + P[a, 2] * m21
                L[a, 2] = P[a, 0] * m02 + P[a, 1] * m12 + P[a, 2] * m22
                L[a, 3] = P[a, 3]
        else:  # prismatic: translation v a
            for a in range(3):
                L[a, 0], L[a, 1], L[a, 2] = P[a, 0], P[a, 1], P[a, 2]
                L[a, 3] = P[a, 3] + v * (P[a, 0] * x + P[a, 1] * y + P[a, 2] * z)
        Hp = H[parent[j]]
        for a in range(3):
            for b in range(4):
                H[j, a, b] = Hp[a, 0] * L[0, b] + Hp[a, 1] * L[1, b] + Hp[a, 2] * L[2, b]
            H[j, a, 3] += Hp[a, 3]
        H[j, 3, 0], H[j, 3, 1], H[j, 3, 2], H[j, 3, 3] = 0.0, 0.0, 0.0, 1.0


def _world_jacobian(H, kind, axis, idx_v, nv):
    """(6, nv) motion subspaces of every joint in the world frame: (v at the world origin, w)."""
    J = np.zeros((6, nv))
    _world_jacobian_into(J, H, kind, axis, idx_v)
    return J


def _world_jacobian_into(J, H, kind, axis, idx_v):
    """``_world_jacobian`` written into ``J`` (6, nv), every column of which a joint sets."""
    for j in range(1, H.shape[0]):
        c = idx_v[j]
        R = H[j]
        wx = R[0, 0] * axis[j, 0] + R[0, 1] * axis[j, 1] + R[0, 2] * axis[j, 2]
        wy = R[1, 0] * axis[j, 0] + R[1, 1] * axis[j, 1] + R[1, 2] * axis[j, 2]
        wz = R[2, 0] * axis[j, 0] + R[2, 1] * axis[j, 1] + R[2, 2] * axis[j, 2]
        if kind[j] == REVOLUTE:
            px, py, pz = R[0, 3], R[1, 3], R[2, 3]
            J[0, c], J[1, c], J[2, c] = py * wz - pz * wy, pz * wx - px * wz, px * wy - py * wx
            J[3, c], J[4, c], J[5, c] = wx, wy, wz
        else:
            J[0, c], J[1, c], J[2, c] = wx, wy, wz
            J[3, c], J[4, c], J[5, c] = 0.0, 0.0, 0.0


def _point_jacobian(J, mask, p):
    """(6, nv) world-aligned Jacobian at the world point ``p`` fixed on a body whose support columns are
    ``mask``: linear part v + w x p, angular part w."""
    nv = J.shape[1]
    out = np.zeros((6, nv))
    for c in range(nv):
        if mask[c] == 0.0:
            continue
        wx, wy, wz = J[3, c], J[4, c], J[5, c]
        out[0, c] = J[0, c] + wy * p[2] - wz * p[1]
        out[1, c] = J[1, c] + wz * p[0] - wx * p[2]
        out[2, c] = J[2, c] + wx * p[1] - wy * p[0]
        out[3, c], out[4, c], out[5, c] = wx, wy, wz
    return out


def _frame_position(H, joint, frame_placement):
    """World position (m) of a frame fixed on ``joint``'s body, at ``frame_placement`` (4 x 4) in it."""
    p = np.empty(3)
    Hj = H[joint]
    for a in range(3):
        p[a] = (Hj[a, 0] * frame_placement[0, 3] + Hj[a, 1] * frame_placement[1, 3]
                + Hj[a, 2] * frame_placement[2, 3] + Hj[a, 3])
    return p


def _position_at(q, parent, placement, kind, axis, idx_q, frame_joint, frame_placement):
    """World position (m) of a frame (on ``frame_joint``, at ``frame_placement`` in it) at ``q``."""
    return _frame_position(_forward(q, parent, placement, kind, axis, idx_q), frame_joint, frame_placement)


def _chol_solve(A, b):
    """Solve A x = b for a small symmetric positive-definite A (``_cholesky_kernel``)."""
    m = A.shape[0]
    L = np.zeros((m, m))
    x = np.zeros(m)
    cholesky_into(A, L, m)
    cholesky_solve_into(L, b, x, m)
    return x


def _dls_step(Jt, err, q, q_ref, lower, upper, damping, posture_weight, step_limit_rad):
    """q after one clamped DLS step toward ``err`` (m, or m and rad) with the null space pulled to ``q_ref``.

    dq = Jf^T (Jf Jf^T + damping I)^-1 err + w (I - Jf^+ Jf)(q_ref - q), Jf = Jt with frozen columns zeroed,
    scaled so that max |dq_j| <= step_limit_rad, then clipped to the limits.
    """
    m, n = Jt.shape
    free = np.ones(n)
    dq = np.zeros(n)
    Jf = np.empty((m, n))
    JJ = np.empty((m, m))
    v = np.empty(n)
    for _ in range(n):
        for i in range(m):  # Jf: frozen columns zeroed; JJ = Jf Jf^T
            for j in range(n):
                Jf[i, j] = Jt[i, j] * free[j]
        for i in range(m):
            for k in range(i + 1):
                s = 0.0
                for j in range(n):
                    s += Jf[i, j] * Jf[k, j]
                JJ[i, k] = s
                JJ[k, i] = s
        A = JJ.copy()
        for i in range(m):
            A[i, i] += damping
        y = _chol_solve(A, err)
        for j in range(n):  # dq = Jf^T y
            s = 0.0
            for i in range(m):
                s += Jf[i, j] * y[i]
            dq[j] = s
        if posture_weight > 0.0:
            for j in range(n):
                v[j] = posture_weight * (q_ref[j] - q[j]) * free[j]
            A0 = JJ.copy()
            Jv = np.zeros(m)
            for i in range(m):
                A0[i, i] += 1e-10  # the projector's inverse, regularised only against exact rank loss
                for j in range(n):
                    Jv[i] += Jf[i, j] * v[j]
            z = _chol_solve(A0, Jv)
            for j in range(n):  # dq += (I - Jf^+ Jf) v
                s = 0.0
                for i in range(m):
                    s += Jf[i, j] * z[i]
                dq[j] += v[j] - s
        big = 0.0
        for j in range(n):
            big = max(big, abs(dq[j]))
        if big > step_limit_rad:
            dq *= step_limit_rad / big
        changed = False
        for j in range(n):
            if free[j] > 0.0 and ((q[j] + dq[j] > upper[j] and dq[j] > 0.0) or
                                  (q[j] + dq[j] < lower[j] and dq[j] < 0.0)):
                if (dq[j] > 0.0 and upper[j] - q[j] < 1e-9) or (dq[j] < 0.0 and q[j] - lower[j] < 1e-9):
                    free[j] = 0.0  # at the limit and pushed outward: frozen
                    changed = True
        if not changed:
            break
    out = np.empty(n)
    for j in range(n):
        out[j] = min(max(q[j] + dq[j], lower[j]), upper[j])
    return out


def _position_step(J, p, target, q, q_ref, lower, upper, damping, posture_weight, step_limit_rad):
    """(q after one ``_dls_step`` toward ``target``, position error m before it): the position-only IK
    iteration, with the error taken from the end-effector position ``p`` (m) and the 6 x nv Jacobian ``J``."""
    err = np.empty(3)
    s = 0.0
    for a in range(3):
        err[a] = target[a] - p[a]
        s += err[a] * err[a]
    return _dls_step(J[:3], err, q, q_ref, lower, upper, damping, posture_weight, step_limit_rad), np.sqrt(s)


def _solve_position(q0, target, q_ref, lower, upper, damping, posture_weight, step_limit_rad, tol_m,
                    max_iterations, stall_ratio, stall_iterations, parent, placement, kind, axis, idx_q, idx_v,
                    frame_joint, frame_placement, frame_mask):
    """One position-only IK attempt from ``q0`` (``ik.solve_ik``'s loop): (q, position error m, iterations,
    converged). Each iteration: the frame position and Jacobian at q, the error, then one clamped DLS step
    (``_dls_step``); it stops when the error is below ``tol_m`` (q is returned unstepped), when
    the error stays above ``stall_ratio`` times the attempt's best error ``stall_iterations`` times in a row,
    or after ``max_iterations`` steps (the error is then taken at the last q)."""
    nv = q0.shape[0]
    q = q0.copy()
    best = np.inf
    stalled = 0
    err = np.empty(3)
    Jt = np.empty((3, nv))
    H = np.zeros((parent.shape[0], 4, 4))
    L = np.zeros((3, 4))
    J = np.zeros((6, nv))
    it = -1
    for it in range(max_iterations):
        _forward_into(H, L, q, parent, placement, kind, axis, idx_q)
        p = _frame_position(H, frame_joint, frame_placement)
        s = 0.0
        for a in range(3):
            err[a] = target[a] - p[a]
            s += err[a] * err[a]
        pe = math.sqrt(s)
        if pe < tol_m:
            return q, pe, it, True
        stalled = stalled + 1 if pe > stall_ratio * best else 0
        if stalled >= stall_iterations:
            return q, pe, it + 1, False
        _world_jacobian_into(J, H, kind, axis, idx_v)
        for c in range(nv):  # the frame's linear Jacobian, v + w x p (``_point_jacobian``'s first rows)
            if frame_mask[c] == 0.0:
                Jt[0, c], Jt[1, c], Jt[2, c] = 0.0, 0.0, 0.0
                continue
            wx, wy, wz = J[3, c], J[4, c], J[5, c]
            Jt[0, c] = J[0, c] + wy * p[2] - wz * p[1]
            Jt[1, c] = J[1, c] + wz * p[0] - wx * p[2]
            Jt[2, c] = J[2, c] + wx * p[1] - wy * p[0]
        q = _dls_step(Jt, err, q, q_ref, lower, upper, damping, posture_weight, step_limit_rad)
        best = min(best, pe)
    _forward_into(H, L, q, parent, placement, kind, axis, idx_q)
    p = _frame_position(H, frame_joint, frame_placement)
    s = 0.0
    for a in range(3):
        s += (target[a] - p[a]) ** 2
    pe = math.sqrt(s)
    return q, pe, it + 1, pe < tol_m


dls_step = _dls_step
position_step = _position_step
forward = _forward
world_jacobian = _world_jacobian
point_jacobian = _point_jacobian
solve_position = _solve_position
position_at = _position_at
COMPILED = False
njit = _numba.njit()
if njit is not None:
    try:

        _chol_solve = njit("float64[:](float64[:, :], float64[:])", cache=True)(_chol_solve)
        dls_step = njit("float64[:](float64[:, :], float64[:], float64[:], float64[:], float64[:], float64[:], "
                        "float64, float64, float64)", cache=True)(_dls_step)
        _dls_step = dls_step
        position_step = njit("Tuple((float64[:], float64))(float64[:, :], float64[:], float64[:], float64[:], "
                             "float64[:], float64[:], float64[:], float64, float64, float64)",
                             cache=True)(_position_step)
        _forward_into = njit("void(float64[:, :, :], float64[:, :], float64[:], int64[:], float64[:, :, :], "
                             "int64[:], float64[:, :], int64[:])", cache=True)(_forward_into)
        _world_jacobian_into = njit("void(float64[:, :], float64[:, :, :], int64[:], float64[:, :], int64[:])",
                                    cache=True)(_world_jacobian_into)
        forward = njit("float64[:, :, :](float64[:], int64[:], float64[:, :, :], int64[:], float64[:, :], "
                       "int64[:])", cache=True)(_forward)
        world_jacobian = njit("float64[:, :](float64[:, :, :], int64[:], float64[:, :], int64[:], int64)",
                              cache=True)(_world_jacobian)
        point_jacobian = njit("float64[:, :](float64[:, :], float64[:], float64[:])", cache=True)(_point_jacobian)
        _forward, _world_jacobian, _point_jacobian = forward, world_jacobian, point_jacobian
        _frame_position = njit("float64[:](float64[:, :, :], int64, float64[:, :])", cache=True)(_frame_position)
        position_at = njit("float64[:](float64[:], int64[:], float64[:, :, :], int64[:], float64[:, :], int64[:], "
                           "int64, float64[:, :])", cache=True)(_position_at)
        solve_position = njit(
            "Tuple((float64[:], float64, int64, boolean))(float64[:], float64[:], float64[:], float64[:], "
            "float64[:], float64, float64, float64, float64, int64, float64, int64, int64[:], float64[:, :, :], "
            "int64[:], float64[:, :], int64[:], int64[:], int64, float64[:, :], float64[:])", cache=True)(_solve_position)
        COMPILED = True
    except ImportError:  # pragma: no cover
        pass
    else:
        from workbench import _cholesky_kernel
        from workbench._kernel_cache import flush_if_changed

        # The cached step, attempt and solve embed the Cholesky of another file: flushed when it changes.
        flush_if_changed((_chol_solve, dls_step, position_step, solve_position), (_cholesky_kernel, __file__),
                         "_kinematics_kernel.dependencies")
del njit
