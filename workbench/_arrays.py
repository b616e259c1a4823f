"""Small array helpers shared by the wrappers of the compiled kernels."""

from __future__ import annotations

import numpy as np


def writable(a: np.ndarray) -> np.ndarray:
    """``a``, or a copy when it is read-only (a snapshot's array): the compiled kernels take writable arrays."""
    return a if a.flags.writeable else a.copy()
