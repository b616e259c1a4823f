"""Joint-position limits as velocity dampers (the law of eq. 4 in joint space) and per-iteration velocity limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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

    def rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nv = q.shape[0]
        to_low, to_high = q - self.lower, self.upper - q
        d_s = np.broadcast_to(np.asarray(self.d_s_rad, dtype=float), (nv,))
        rows, rhs = [], []
        eye = np.eye(nv)
        for j in np.flatnonzero(to_low < self.d_i_rad):
            rows.append(-eye[j])  # -dq_j <= ...  (moving toward the lower limit)
            rhs.append(self.xi_rad * (to_low[j] - d_s[j]) / (self.d_i_rad - d_s[j]))
        for j in np.flatnonzero(to_high < self.d_i_rad):
            rows.append(eye[j])
            rhs.append(self.xi_rad * (to_high[j] - d_s[j]) / (self.d_i_rad - d_s[j]))
        if not rows:
            return np.zeros((0, nv)), np.zeros(0)
        return np.array(rows), np.array(rhs)


def step_bounds(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, step_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity limit of one iteration (|dq_j| <= step_rad) intersected with the hard position limits."""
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
        self.joint_of_v = np.zeros(model.nv, dtype=int)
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
        self.parent = parent
        self.centre_local = world.geom_centre_local[moving]  # bounding-sphere centres in their joint frames, m
        self.radius = world.geom_radius[moving]

    def reach_m(self) -> np.ndarray:
        """(nv,) r_j at the configuration of the last forward kinematics."""
        data = self.world.data
        centres = np.array([data.oMi[int(p)].act(c) for p, c in zip(self.parent, self.centre_local)])
        origins = np.array([data.oMi[int(j)].translation for j in self.joint_of_v])  # (nv, 3)
        dist = np.linalg.norm(centres[None, :, :] - origins[:, None, :], axis=2) + self.radius[None, :]  # (nv, G)
        r = np.where(self.carries, dist, 0.0).max(axis=1)
        return np.where(self.prismatic, 1.0, r)

    def scale(self, dq: np.ndarray, limit_m: float) -> float:
        """The factor in (0, 1] that keeps the largest point motion of ``dq`` below ``limit_m``."""
        sweep = float(np.abs(dq) @ self.reach_m())
        return 1.0 if sweep <= limit_m else limit_m / sweep
