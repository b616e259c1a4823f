"""The arm's kinematics as flat arrays, evaluated by the compiled kernels of ``_kinematics_kernel``.

``ChainKinematics.from_model`` reads a pinocchio model once: per joint its parent, its placement in the
parent, its kind and axis. Every joint must be 1-DoF revolute or prismatic (``JointModelR{X,Y,Z}``,
``RevoluteUnaligned``, ``P{X,Y,Z}``, ``PrismaticUnaligned``: every arm this tool loads); for any other model
``from_model`` returns None and callers keep pinocchio's own calls. Tests check placements and Jacobians
against pinocchio and central finite differences (tests/test_kinematics.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from workbench import _numba
from workbench._arrays import writable as _writable
from workbench.model._joint_kinds import PRISMATIC, REVOLUTE

_K = None  # _kinematics_kernel, imported (so compiled, or loaded from numba's cache) at the first evaluation


def _kernel():
    global _K
    if _K is None:
        from workbench.model import _kinematics_kernel

        _K = _kinematics_kernel
    return _K

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def kinematics_compiled() -> bool:
    """The kernels are compiled (numba present, ``WORKBENCH_NO_NUMBA`` unset). Uncompiled they are correct but
    slower than pinocchio's own calls, so the world and the IK then keep pinocchio's. Answered without importing
    numba: the kernels compile at their first use."""
    return _numba.available()


@dataclass(frozen=True)
class ChainKinematics:
    parent: np.ndarray  # (njoints,) parent joint id (row 0: the world)
    placement: np.ndarray  # (njoints, 4, 4) joint placement in its parent's frame
    kind: np.ndarray  # (njoints,) REVOLUTE or PRISMATIC
    axis: np.ndarray  # (njoints, 3) unit axis in the joint frame
    idx_q: np.ndarray  # (njoints,) configuration index of each joint
    idx_v: np.ndarray  # (njoints,) velocity index
    nv: int
    support_mask: np.ndarray  # (njoints, nv) 1 where a column moves a point fixed on the joint's body

    @classmethod
    def from_model(cls, model: pin.Model) -> "ChainKinematics | None":
        nj = model.njoints
        kind = np.zeros(nj, dtype=np.int64)
        axis = np.zeros((nj, 3))
        for j in range(1, nj):
            jm = model.joints[j]
            if jm.nq != 1 or jm.nv != 1:
                return None
            name = jm.shortname().replace("JointModel", "")
            if name in ("RX", "RY", "RZ"):
                kind[j], axis[j] = REVOLUTE, _AXES[name[1]]
            elif name in ("PX", "PY", "PZ"):
                kind[j], axis[j] = PRISMATIC, _AXES[name[1]]
            elif name in ("RevoluteUnaligned", "PrismaticUnaligned"):
                kind[j] = REVOLUTE if name.startswith("R") else PRISMATIC
                axis[j] = np.asarray(jm.extract().axis, dtype=float)
            else:
                return None
        mask = np.zeros((nj, model.nv))
        for j in range(1, nj):
            for s in model.supports[j]:
                if s > 0:
                    mask[j, model.idx_vs[s]] = 1.0
        return cls(parent=np.array(model.parents, dtype=np.int64),
                   placement=np.array([model.jointPlacements[j].homogeneous for j in range(nj)]),
                   kind=kind, axis=axis, idx_q=np.array([max(model.idx_qs[j], 0) for j in range(nj)], dtype=np.int64),
                   idx_v=np.array([max(model.idx_vs[j], 0) for j in range(nj)], dtype=np.int64), nv=int(model.nv),
                   support_mask=mask)

    @property
    def kernel_args(self) -> tuple:
        """The arrays of ``K.forward`` after q, as the kernels that embed it take them."""
        return (self.parent, self.placement, self.kind, self.axis, self.idx_q)

    def placements(self, q: np.ndarray) -> np.ndarray:
        """(njoints, 4, 4) world placement of every joint at ``q`` (row 0: the world), pinocchio's ``oMi``."""
        return _kernel().forward(_writable(q), self.parent, self.placement, self.kind, self.axis, self.idx_q)

    def world_jacobian(self, H: np.ndarray) -> np.ndarray:
        """(6, nv) every joint's motion subspace in the world frame at placements ``H`` (pinocchio's ``data.J``)."""
        return _kernel().world_jacobian(H, self.kind, self.axis, self.idx_v, self.nv)


@dataclass(frozen=True)
class FrameIK:
    """The compiled position-only IK of one frame (``ik.solve_ik`` uses it when the model is a chain)."""

    chain: ChainKinematics
    joint: int  # the frame's parent joint
    placement: np.ndarray  # (4, 4) the frame in its joint's frame
    mask: np.ndarray  # (nv,) support columns of the frame's joint

    @classmethod
    def from_model(cls, model: pin.Model, frame_id: int) -> "FrameIK | None":
        chain = ChainKinematics.from_model(model)
        if chain is None:
            return None
        f = model.frames[frame_id]
        j = int(f.parentJoint)
        return cls(chain, j, np.array(f.placement.homogeneous), chain.support_mask[j].copy())

    def position(self, q: np.ndarray) -> np.ndarray:
        """World position (m) of the frame at ``q``."""
        c = self.chain
        return _kernel().position_at(_writable(q), c.parent, c.placement, c.kind, c.axis, c.idx_q, self.joint, self.placement)

    def solve(self, q0: np.ndarray, target: np.ndarray, q_ref: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
              damping: float, posture_weight: float, step_limit_rad: float, tol_m: float, max_iterations: int,
              stall_ratio: float, stall_iterations: int) -> tuple[np.ndarray, float, int, bool]:
        """One attempt from ``q0``: (q, position error m, iterations, converged)."""
        c = self.chain
        q0, target, q_ref = _writable(q0), _writable(np.asarray(target, dtype=float)), _writable(q_ref)
        return _kernel().solve_position(q0, target, q_ref, lower, upper, float(damping), float(posture_weight),
                                float(step_limit_rad), float(tol_m), int(max_iterations), float(stall_ratio),
                                int(stall_iterations), c.parent, c.placement, c.kind, c.axis, c.idx_q, c.idx_v,
                                self.joint, self.placement, self.mask)
