"""A tree of configurations whose edges are local runs (each edge keeps the run's dense path), and the memory
of dead-locks that biases sampling (Barraquand and Latombe: escape a local minimum toward configurations at a
growing radius around it, and remember the minima already met so that the same one is not revisited forever).
"""

from __future__ import annotations

import math

import numpy as np


class Tree:
    def __init__(self, root: np.ndarray, root_ee: np.ndarray, label: int):
        self.label = label  # 0: start tree, 1: goal tree
        n = root.shape[0]
        self._q = np.zeros((64, n))
        self._q[0] = root
        self.size = 1
        self.parent = [-1]
        self.segment: list[np.ndarray] = [np.zeros((0, n))]  # configurations from the parent (excl.) to the node (incl.)
        self.ee = [np.asarray(root_ee, float)]

    @property
    def q(self) -> np.ndarray:
        return self._q[: self.size]

    def add(self, q: np.ndarray, parent: int, segment: np.ndarray, ee: np.ndarray) -> int:
        if self.size == self._q.shape[0]:
            self._q = np.vstack([self._q, np.zeros_like(self._q)])
        self._q[self.size] = q
        self.parent.append(int(parent))
        self.segment.append(np.asarray(segment, float))
        self.ee.append(np.asarray(ee, float))
        self.size += 1
        return self.size - 1

    def nearest(self, q: np.ndarray) -> tuple[int, float]:
        d = np.linalg.norm(self.q - q, axis=1)
        k = int(np.argmin(d))
        return k, float(d[k])

    def path_to_root(self, k: int) -> np.ndarray:
        """Dense configurations from node k back to the root (k first, the root last)."""
        parts = [self.q[k][None]]
        while self.parent[k] >= 0:
            seg = self.segment[k]  # parent (excl.) -> k (incl.)
            parts.append(seg[::-1][1:])  # k is already there
            parts.append(self.q[self.parent[k]][None])
            k = self.parent[k]
        return np.vstack(parts)


class DeadlockMemory:
    """Remembered dead-locks: where runs stopped progressing. Sampling around one grows its radius each time."""

    def __init__(self, *, radius_rad: float, growth: float, merge_rad: float):
        self.q: list[np.ndarray] = []
        self.ee: list[tuple[float, float, float]] = []
        self.hits: list[int] = []  # how many runs ended at it
        self.uses: list[int] = []  # how many samples were drawn around it
        self.radius_rad, self.growth, self.merge_rad = radius_rad, growth, merge_rad

    def __len__(self) -> int:
        return len(self.q)

    def add(self, q: np.ndarray, ee) -> tuple[int, bool]:
        """Remember a dead-lock; returns (index, new?)."""
        for i, r in enumerate(self.q):
            if np.max(np.abs(r - q)) < self.merge_rad:
                self.hits[i] += 1
                return i, False
        self.q.append(np.array(q, float))
        self.ee.append(tuple(float(x) for x in ee))
        self.hits.append(1)
        self.uses.append(0)
        return len(self.q) - 1, True

    def sample(self, rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, int, float]:
        """A configuration at a growing radius around a dead-lock, preferring the ones met most often and
        used least (so a cycle that keeps ending at the same place gets wider and wider escapes)."""
        hits, uses = np.array(self.hits, float), np.array(self.uses, float)
        w = hits / (1.0 + uses)
        i = int(rng.choice(len(self.q), p=w / w.sum()))
        span = float(np.max(upper - lower))
        # radius_rad x growth^uses, up to the joint span (in logarithms: a dead-lock used a thousand times in a
        # long plan would overflow the power)
        grown = self.uses[i] * math.log(max(self.growth, 1.0))
        if self.radius_rad <= 0.0:
            radius = 0.0
        elif grown >= math.log(max(span, 1e-12) / self.radius_rad):
            radius = span
        else:
            radius = self.radius_rad * self.growth ** self.uses[i]
        radius = min(radius, span)
        self.uses[i] += 1
        q = self.q[i] + rng.uniform(-radius, radius, size=self.q[i].shape)
        return np.clip(q, lower, upper), i, radius
