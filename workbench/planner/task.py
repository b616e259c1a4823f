"""The task: a straight line to the goal in C-space (eq. 2, 3 and 6)."""

from __future__ import annotations

import numpy as np

from workbench._arrays import max_abs_of


def goal_step(q: np.ndarray, q_target: np.ndarray, step_rad: float) -> np.ndarray:
    """The displacement along the straight line from ``q`` to ``q_target`` (eq. 6).

    tau = q - q_f (eq. 2). Eq. 3 asks for tau_dot = tau / max_i |tau^i|, which as printed points away from the
    goal: we take the descent direction -tau / max_i |tau^i|, scaled so the largest joint moves ``step_rad``
    (rad), and never past the target.
    """
    tau = (q - q_target).tolist()  # eq. 2 (a 7-vector: as a list, without numpy's per-operation dispatch)
    largest = max_abs_of(tau) if tau else 0.0  # max_i |tau^i|
    if largest < 1e-12:
        return np.zeros_like(q)
    scale = min(step_rad, largest)
    return np.array([-t / largest * scale for t in tau])  # eq. 3 / 6
