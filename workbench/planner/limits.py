"""Joint-position limits as velocity dampers (the law of eq. 4 in joint space) and per-iteration velocity limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class JointLimitDamper:
    """For a joint closer than ``d_i_rad`` to a limit: dq toward the limit <= xi (dist - d_s) / (d_i - d_s)."""

    lower: np.ndarray  # rad
    upper: np.ndarray  # rad
    xi_rad: float  # rad per iteration
    d_i_rad: float
    d_s_rad: float
    name: str = "joint_limit"

    def rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nv = q.shape[0]
        to_low, to_high = q - self.lower, self.upper - q
        rows, rhs = [], []
        eye = np.eye(nv)
        scale = self.xi_rad / (self.d_i_rad - self.d_s_rad)
        for j in np.flatnonzero(to_low < self.d_i_rad):
            rows.append(-eye[j])  # -dq_j <= ...  (moving toward the lower limit)
            rhs.append(scale * (to_low[j] - self.d_s_rad))
        for j in np.flatnonzero(to_high < self.d_i_rad):
            rows.append(eye[j])
            rhs.append(scale * (to_high[j] - self.d_s_rad))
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
