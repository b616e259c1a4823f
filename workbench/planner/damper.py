"""Velocity-damper anti-collision constraints (eq. 4 and 5).

For every pair closer than d_i:  (dd/dq) dq >= -xi (d - d_s) / (d_i - d_s) dt, with dt = one iteration, so xi
is in metres per iteration. dd/dq = n^T (J2 - J1) (= -n^T J1 for a static obstacle), n from the robot witness
point to the other one. As rows of ``G dq <= h``: -(dd/dq) dq <= xi (d - d_s) / (d_i - d_s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench._numba import kernel_module
from workbench.collision.proximity import PairSet

_damper_kernel = kernel_module("workbench.planner._damper_kernel")  # None: the numpy form below


def alpha(d: np.ndarray, d_s: float, d_i: float) -> np.ndarray:
    """The eq. 7 weight (d - d_s) / (d_i - d_s), clipped to [0, 1]: 0 at the security distance, 1 at d_i."""
    return np.minimum(np.maximum((d - d_s) / (d_i - d_s), 0.0), 1.0)  # np.clip, without its 3 µs of dispatch


@dataclass
class VelocityDamper:
    """Rows of eq. 5 for the pairs of one proximity query."""

    pairs: PairSet
    xi_m: float
    d_i_m: float
    d_s_m: float
    name: str = "damper"

    def rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        del q  # the pairs were computed at this configuration
        d_s = self.d_s_m
        if _damper_kernel is not None and type(d_s) is np.ndarray and d_s.shape == self.pairs.d.shape:
            try:  # one compiled call, the same floats (``_damper_kernel``)
                return _damper_kernel.damper_rows(self.pairs.grad, self.pairs.d, d_s, float(self.xi_m),
                                                  float(self.d_i_m))
            except TypeError:  # an array the signature refuses (read-only, another layout): the numpy form
                pass
        G = -self.pairs.grad
        h = self.xi_m * (self.pairs.d - self.d_s_m) / (self.d_i_m - self.d_s_m)  # eq. 4-5, m per iteration
        return G, h
