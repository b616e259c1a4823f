"""Joint-position limits as velocity dampers (the law of eq. 4 in joint space) and per-iteration velocity limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench._numba import kernel_modules

_kernel, _limit_kernel = kernel_modules("workbench.collision._broad_kernel", "workbench.planner._limit_kernel")  # None: numpy


@dataclass
class JointLimitDamper:
    """For a joint closer than ``d_i_rad`` to a limit: dq toward the limit <= xi (dist - d_s) / (d_i - d_s).

    ``d_s_rad`` may be one value per joint: a joint whose start or goal lies closer to a limit than d_s gets half
    that margin as its own d_s (the rule of the per-pair security distance), so such a goal can be reached."""

    lower: np.ndarray  # rad
    upper: np.ndarray  # rad
    xi_rad: float  # rad per iteration
    d_i_rad: float
    d_s_rad: float | np.ndarray
    name: str = "joint_limit"

    def __post_init__(self) -> None:
        self._d_s = np.broadcast_to(np.asarray(self.d_s_rad, dtype=float), np.shape(self.lower)).copy()  # rad
        self._bounds = tuple(zip(np.asarray(self.lower, float).tolist(), np.asarray(self.upper, float).tolist()))

    @property
    def d_s_joint_rad(self) -> np.ndarray:
        """(nv,) the security distance of each joint's limits, rad (never written)."""
        return self._d_s

    def near_a_limit(self, q: np.ndarray) -> bool:
        """Some joint closer than d_i to a limit: q_j - lower_j < d_i or upper_j - q_j < d_i (the kernel's test)."""
        d_i = self.d_i_rad
        for qj, (lo, hi) in zip(q.tolist(), self._bounds):
            if qj - lo < d_i or hi - qj < d_i:
                return True
        return False

    def rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nv = q.shape[0]
        if not self.near_a_limit(q):  # most iterations: no rows, without the kernel's call or numpy's operations
            return _no_rows(nv)
        d_s = self._d_s
        if _limit_kernel is not None:
            return _limit_kernel.limit_rows(q, self.lower, self.upper, float(self.xi_rad), float(self.d_i_rad), d_s)
        dist = np.concatenate([q - self.lower, self.upper - q])  # to the lower limits, then to the upper ones
        near = np.flatnonzero(dist < self.d_i_rad)  # not empty: near_a_limit made the same comparisons
        j = near % nv
        G = np.zeros((near.size, nv))
        G[np.arange(near.size), j] = np.where(near < nv, -1.0, 1.0)  # -dq_j (toward lower), +dq_j (toward upper)
        h = self.xi_rad * (dist[near] - d_s[j]) / (self.d_i_rad - d_s[j])
        return G, h


_NO_ROWS: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # shared empty rows (never written)


def _no_rows(nv: int) -> tuple[np.ndarray, np.ndarray]:
    return _NO_ROWS.get(nv) or _NO_ROWS.setdefault(nv, (np.zeros((0, nv)), np.zeros(0)))


def step_bounds(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, step_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity limit of one iteration (|dq_j| <= step_rad) intersected with the hard position limits."""
    if _limit_kernel is not None:  # one compiled call instead of six numpy operations (the same arithmetic)
        return _limit_kernel.step_bounds(q, lower, upper, float(step_rad))
    lb = np.maximum(-step_rad, lower - q)
    ub = np.minimum(step_rad, upper - q)
    # A configuration already outside a limit must be allowed back in, never pushed further out.
    lb = np.minimum(lb, 0.0)
    ub = np.maximum(ub, 0.0)
    return lb, ub


class SweepLimit:
    """No robot point may move more than ``d_i - d_s`` in one iteration.

    The dampers (eq. 4-5) only see pairs within d_i; a pair farther away has no row, so a long step could carry a
    finger through a thin obstacle between two iterations (seen on MotionBenchMaker with d_i = 5 cm: a 0.05 rad
    step moved a finger 7 cm). A point of a body moves at most sum_j |dq_j| r_j, r_j the largest distance from
    joint j to a point of the bodies it carries (revolute; 1 for a prismatic joint); the step is scaled down so
    that bound stays below d_i - d_s: a pair beyond d_i then stays beyond d_s, obstacle and self pairs alike (the
    relative motion of two links comes only from the joints between them)."""

    def __init__(self, world):
        model = world.model
        self.world = world
        moving = np.flatnonzero(world.geom_parent > 0)
        self.geoms = moving
        # For every velocity index j: the joint id carrying it, and which moving geometries it carries.
        self.joint_of_v = np.zeros(model.nv, dtype=np.int64)
        self.prismatic = np.zeros(model.nv, dtype=bool)
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            for k in range(jm.nv):
                self.joint_of_v[jm.idx_v + k] = jid
                self.prismatic[jm.idx_v + k] = "P" in jm.shortname().replace("JointModel", "")[:2]
        ancestors = [set() for _ in range(model.njoints)]
        for jid in range(1, model.njoints):
            ancestors[jid] = ancestors[model.parents[jid]] | {jid}
        parent = world.geom_parent[moving]
        self.carries = np.array([[self.joint_of_v[v] in ancestors[int(p)] for p in parent]
                                 for v in range(model.nv)], dtype=bool)  # (nv, G)
        self.parent = parent.astype(np.int64)
        # bounding-sphere centres in their joint frames, homogeneous, m
        self.centre_h = np.hstack([world.geom_centre_local[moving], np.ones((len(moving), 1))])
        self.radius = world.geom_radius[moving]

    def reach_m(self, H: np.ndarray | None = None) -> np.ndarray:
        """(nv,) r_j at the joint placements ``H`` (``World.update_placements``; None: those of the last forward
        kinematics, read from pinocchio)."""
        H = self.world.joint_placements() if H is None else H
        centres = np.einsum("gij,gj->gi", H[self.parent, :3], self.centre_h)  # (G, 3)
        origins = H[self.joint_of_v, :3, 3]  # (nv, 3)
        dist = np.linalg.norm(centres[None, :, :] - origins[:, None, :], axis=2) + self.radius[None, :]  # (nv, G)
        r = np.where(self.carries, dist, 0.0).max(axis=1)
        return np.where(self.prismatic, 1.0, r)

    def sweep_m(self, dq: np.ndarray, H: np.ndarray | None = None) -> float:
        """sum_j |dq_j| r_j, m: the bound on any point's motion for the step ``dq`` from the joint placements
        ``H`` (as ``reach_m``)."""
        if _kernel is None:
            return float(np.abs(dq) @ self.reach_m(H))
        H = self.world.joint_placements() if H is None else H
        return _kernel.sweep_m(H, self.parent, self.centre_h, self.joint_of_v, self.radius, self.carries,
                               self.prismatic, dq if dq.flags.writeable else dq.copy())

    def scale(self, dq: np.ndarray, limit_m: float, H: np.ndarray | None = None) -> float:
        """The factor in (0, 1] that keeps the largest point motion of ``dq`` below ``limit_m`` (``H``: as
        ``reach_m``)."""
        sweep = self.sweep_m(dq, H)
        return 1.0 if sweep <= limit_m else limit_m / sweep
