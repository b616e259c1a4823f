"""The constraint-source protocol: each source returns its inequality rows ``G dq <= h`` for the current state.

Sources (velocity dampers, joint-limit dampers) live in their own modules; the step only stacks rows.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class ConstraintSource(Protocol):
    name: str

    def rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``(G, h)`` with ``G`` of shape (m, nv): the step must satisfy ``G dq <= h``."""


def stack(sources: list[ConstraintSource], q: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    Gs, hs, labels = [], [], []
    for s in sources:
        G, h = s.rows(q)
        if G.shape[0]:
            Gs.append(G)
            hs.append(h)
            labels += [s.name] * G.shape[0]
    if not Gs:
        return np.zeros((0, nv)), np.zeros(0), []
    if len(Gs) == 1:
        return Gs[0], hs[0], labels
    return np.concatenate(Gs), np.concatenate(hs), labels  # (every G is (m, nv): np.vstack's checks not needed)
