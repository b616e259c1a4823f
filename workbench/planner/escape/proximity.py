"""The proximity query of a run, lean: only what the step's QP and the snapshot read.

``workbench.proximity.active_pairs`` builds full point Jacobians (N, 3, nv) and obstacle features for every
pair; a run only needs each pair's distance and gradient dd/dq (one row of eq. 5), plus witness points and
normals for the drawing. Same pairs (signed distance below d_i, from the same coal calls on the same geometry
data), same rows: the gradient n^T J_p of a world point p fixed on a body is computed directly as
n^T J_v - (n x p)^T J_w from ``data.J`` (the world-frame joint motion subspaces, ``computeJointJacobians``),
masked by the joints that support the body. ``tests/test_escape.py`` checks it against ``active_pairs``.

The pairs, distances, witness points and unit normals are ``proximity.near_witnesses`` and ``unit_normals``
themselves (the broad phase, then one coal call per candidate), shared with ``active_pairs``. A memory of it (skip pairs whose bound minus the motion bound ``reach . |q - q_ref|`` of
``checker`` stays beyond d_i) was measured and dropped: a 0.05 rad step can move a link's bounding sphere
5-20 cm by that bound, more than d_i, so the bound had to be refreshed at 94 % of the queries (box/41).
"""

from __future__ import annotations

import numpy as np

from workbench.proximity import near_witnesses, unit_normals


class Pairs:
    """Active pairs at one configuration; the attributes the escape stepper and its snapshot read (the names
    of ``workbench.proximity.PairSet``). Arrays are fresh and read-only."""

    __slots__ = ("pair", "kind", "obstacle", "d", "p1", "p2", "n", "grad", "names", "min_distance")

    def __len__(self) -> int:
        return int(self.d.shape[0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b for (N, 3) arrays (np.cross costs about 10 us on small arrays)."""
    return a[:, [1, 2, 0]] * b[:, [2, 0, 1]] - a[:, [2, 0, 1]] * b[:, [1, 2, 0]]


def _freeze(*arrays):
    for a in arrays:
        a.flags.writeable = False


class PairQuery:
    """The pairs closer than ``d_i`` at q (one per connector: it keeps the broad-phase memory)."""

    def __init__(self, world, d_i: float):
        self.world = world
        self.d_i = float(d_i)
        g1, g2 = world.pair_geoms[:, 0], world.pair_geoms[:, 1]
        self.j1 = world.geom_parent[g1]
        self.j2 = world.geom_parent[g2]
        self.self_pair = world.pair_obstacle < 0
        self.mask = world.support_mask  # (njoints, nv)
        self.queries = 0
        nv = world.model.nv
        self._empty = Pairs()
        e = self._empty
        e.pair = e.kind = e.obstacle = np.zeros(0, int)
        e.d = np.zeros(0)
        e.p1 = e.p2 = e.n = np.zeros((0, 3))
        e.grad = np.zeros((0, nv))
        e.names = ()
        e.min_distance = float("inf")
        _freeze(e.pair, e.d, e.p1, e.grad)

    def __call__(self, q: np.ndarray) -> Pairs:
        self.queries += 1
        w = self.world
        data = w.data
        keep, d, p1, n = near_witnesses(w, self.d_i, w.update_placements(q, jacobians=True))
        if not keep:
            return self._empty
        idx = np.array(keep)
        n, p2 = unit_normals(w, keep, d, p1, n)
        J = data.J  # (6, nv) world frame
        Jv, Jw = J[:3], J[3:]
        nJv = n @ Jv  # (N, nv)
        # dd/dq = n^T (J_p2 - J_p1); n^T J_p = n^T J_v - (n x p)^T J_w on the columns supporting p's body
        grad = -(nJv - _cross(n, p1) @ Jw) * self.mask[self.j1[idx]]
        rr = np.flatnonzero(self.self_pair[idx])
        if rr.size:
            k2 = idx[rr]
            grad[rr] += (nJv[rr] - _cross(n[rr], p2[rr]) @ Jw) * self.mask[self.j2[k2]]
        out = Pairs()
        out.pair, out.d, out.p1, out.p2, out.n, out.grad = idx, d, p1, p2, n, grad
        out.kind = w.pair_kind[idx]
        out.obstacle = w.pair_obstacle[idx]
        out.names = tuple(w.pair_names[k] for k in keep)
        out.min_distance = float(d.min())
        _freeze(idx, d, p1, p2, n, grad, out.kind, out.obstacle)
        return out
