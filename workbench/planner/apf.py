"""Khatib's artificial potential field, the classic local method the paper argues against (the baseline).

dq = dq_att + sum_k eta (1/d_k - 1/d_i) / d_k^2 (dd/dq)_k, for pairs closer than d_i, where dq_att is the
straight-line step of eq. 6 and (dd/dq)_k the distance gradient (moving along it increases d_k). The result is
scaled so the largest joint moves at most step_rad. No constraints: a collision ends the plan.
"""

from __future__ import annotations

import numpy as np

from workbench.collision.proximity import PairSet


def apf_step(dq_att: np.ndarray, pairs: PairSet, *, eta: float, d_i: float, step_rad: float) -> np.ndarray:
    dq = dq_att.copy()
    if len(pairs):
        d = np.maximum(pairs.d, 1e-4)
        gain = eta * (1.0 / d - 1.0 / d_i) / d**2  # rad per (m of gradient), eta in m^3 per iteration
        dq += (gain[:, None] * pairs.grad).sum(axis=0)
    largest = float(np.max(np.abs(dq)))
    if largest > step_rad:
        dq *= step_rad / largest
    return dq
