"""Small array helpers shared by the wrappers of the compiled kernels and the stepper's per-iteration checks.

On a 7-vector a numpy reduction (``a.max()``, ``a.sum()``, ``a @ a``) costs 3-4 µs of dispatch on the machines we
measure on, a dozen of them per iteration; the same figure from the values as a Python list costs well under
1 µs. These helpers take 1-D float arrays.
"""

from __future__ import annotations

import math

import numpy as np


def writable(a: np.ndarray) -> np.ndarray:
    """``a``, or a copy when it is read-only (a snapshot's array): the compiled kernels take writable arrays."""
    return a if a.flags.writeable else a.copy()


def max_abs(a: np.ndarray) -> float:
    """max_i |a_i| (0 for an empty vector). For finite values (the stepper's): with a NaN, as with
    max(map(abs, ...)), the result depends on where the NaN is."""
    return max_abs_of(a.tolist()) if a.shape[0] else 0.0


def max_abs_of(values: list[float]) -> float:
    """max_i |v_i| of a non-empty list: the value of max(map(abs, values)), in a third of its time."""
    return max(max(values), -min(values))


def norm(a: np.ndarray) -> float:
    """The Euclidean norm ||a||."""
    return math.hypot(*a.tolist())


def all_finite(a: np.ndarray) -> bool:
    """No NaN nor infinity in ``a`` (one sum: a NaN or an infinity anywhere makes it non-finite)."""
    return math.isfinite(sum(a.tolist()))
