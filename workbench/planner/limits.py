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
