"""Straight joint-space segments certified collision-free by conservative advancement.

Motion bound: a point of moving geometry g, under a joint displacement Dq, moves at most ``reach[g] . |Dq|``
metres, ``reach[g][i]`` an upper bound (independent of the configuration) of the distance from joint i's origin
to any point of g (the joint offsets from i down to g's joint, plus g's bounding sphere): 0 when joint i does not
carry g. For a robot/obstacle pair the bound of g alone applies; for a self pair, the sum of both geometries'.

Advancement along a -> b: at q(t) the pairs whose bounding volumes are within ``lookahead_m`` get an exact
distance d_k (the others are at least ``lookahead_m`` apart); the segment is clear up to
t + min_k (d_k - margin) / M_k(b - a). Any pair closer than ``margin_m`` fails the segment. In open space one
distance query clears several centimetres of motion, where fixed-resolution collision checks (RRTConnect's)
need one query per centimetre.

It uses the world's own kinematics and geometry data (the planner is single-threaded); every query updates
the placements, so nothing relies on what another caller left there.
"""

from __future__ import annotations

import numpy as np

from workbench.collision import proximity as _prox
from workbench.collision.proximity import pair_lower_bounds

MIN_ADVANCE = 1e-4  # fraction of the segment: a pair this close to the margin counts as blocking


class SegmentChecker:
    def __init__(self, world, *, margin_m: float = 0.003, lookahead_m: float = 0.12, max_queries: int = 0):
        self.world = world
        self.margin_m = float(margin_m)
        self.lookahead_m = float(lookahead_m)
        self.max_queries = int(max_queries)  # > 0: a segment needing more distance queries counts as blocked
        self.gave_up = 0
        self.budget: int | None = None  # distance queries left (None: unbounded); at 0 every segment is blocked
        self.pair_reach = pair_reach(world)  # (P, nv)
        self.lower, self.upper = world.robot.q_lower, world.robot.q_upper
        self.queries = 0
        self.quick_checks = 0
        self.exact = 0  # exact distance computations (compiled GJK or coal)
        self.prefilter = True

    def _distances(self, q: np.ndarray) -> np.ndarray:
        """Per pair, a lower bound (m) of its signed distance at q: the exact distance for the pairs whose
        broad-phase bound is below ``lookahead_m`` (the compiled GJK, coal for what it leaves), the broad-phase
        bound (bounding sphere against box or sphere) for the others."""
        self.queries += 1
        if self.budget is not None:
            self.budget -= 1
        w = self.world
        H = w.update_placements(q)
        lower = pair_lower_bounds(w, H)
        cand = np.flatnonzero(lower < self.lookahead_m)
        self.exact += len(cand)
        if _prox._gjk_kernel is not None:
            keep, d, _, _, left = _prox._gjk_kernel.candidates_distances(H, cand, *w.narrow.kernel_args, np.inf)
            lower[keep] = d
            cand = left
        for k in cand.tolist():
            lower[k] = w.coal_distance(k).min_distance
        return lower

    def _within_limits(self, q: np.ndarray) -> bool:
        return not (np.any(q < self.lower - 1e-9) or np.any(q > self.upper + 1e-9))

    def free(self, q: np.ndarray) -> bool:
        if not self._within_limits(q):
            return False
        return bool(self._distances(q).min() >= self.margin_m) if self.world.n_pairs else True

    def quick_reject(self, a: np.ndarray, b: np.ndarray, spacing_rad: float = 0.1) -> bool:
        """A cheap necessary test: plain collision checks every ``spacing_rad`` (max joint), middle first.
        True when the segment is certainly blocked; most failing shortcuts end here."""
        n = int(np.ceil(float(np.max(np.abs(b - a))) / spacing_rad))
        w = self.world
        for k in _bisection(n):
            self.quick_checks += 1
            if w.in_collision(a + (b - a) * (k / n)):
                return True
        return False

    def segment_free(self, a: np.ndarray, b: np.ndarray, *, ends: bool = False) -> bool:
        """Is the straight segment a -> b clear by ``margin_m``? ``ends=False`` assumes a and b are valid
        configurations (they are checked anyway as part of the advancement)."""
        if not (self._within_limits(a) and self._within_limits(b)):
            return False  # (the joint box is convex: ends inside keep the whole segment inside)
        if self.prefilter and self.quick_reject(a, b):
            return False
        delta = np.abs(b - a)
        if not np.any(delta):
            return self.free(a)
        M = self.pair_reach @ delta  # (P,) metres per unit of t
        moving = M > 0
        M_moving = M[moving]
        if not M_moving.size:
            return self.free(a)
        # Advance from both ends toward the middle: a blocked segment is often blocked near one end.
        t_lo, t_hi = 0.0, 1.0
        n_queries = 0
        while t_lo < t_hi:
            if (self.max_queries and n_queries >= self.max_queries) or (self.budget is not None and self.budget <= 0):
                # A segment that grazes an obstacle needs hundreds of queries (the step is (d - margin) / M):
                # calling it blocked is always safe, and bounds the cost of one check.
                self.gave_up += 1
                return False
            n_queries += 2
            for side in (0, 1):
                t = t_lo if side == 0 else t_hi
                d = self._distances(a + (b - a) * t)
                if float(d.min()) < self.margin_m:
                    return False
                # No pair can close its gap (d_k - margin) before t advances by (d_k - margin) / M_k.
                step = max(float(np.min((d[moving] - self.margin_m) / M_moving)), MIN_ADVANCE)
                if side == 0:
                    t_lo += step
                else:
                    t_hi -= step
                if t_lo >= t_hi:
                    return True
        return True


def _bisection(n: int) -> list[int]:
    """1..n-1, coarse to fine (the middle first)."""
    out, seen, step = [], set(), 1
    while step < n:
        step *= 2
    while step >= 1:
        for k in range(step, n, 2 * step) if step < n else ():
            if k not in seen:
                seen.add(k)
                out.append(k)
        if step == 1:
            break
        step //= 2
    return [k for k in out if 0 < k < n] + [k for k in range(1, n) if k not in seen]


def pair_reach(world) -> np.ndarray:
    """(P, nv): per pair and joint, metres its two geometries can approach each other per radian of that joint
    (the bound of the moving side for a robot/obstacle pair, the sum of both for a self pair)."""
    reach_g = _geometry_reach(world)  # (G, nv)
    g1, g2 = world.pair_geoms[:, 0], world.pair_geoms[:, 1]
    moving2 = world.geom_parent[g2] > 0
    return reach_g[g1] + np.where(moving2[:, None], reach_g[g2], 0.0)


def _geometry_reach(world) -> np.ndarray:
    """(G, nv): for each geometry, per joint, an upper bound of the distance (m) from the joint's origin to any
    point of the geometry, for every configuration; 0 for joints that do not move it."""
    model = world.model
    out = np.zeros((len(world.geom_parent), model.nv))
    for g, j in enumerate(world.geom_parent.tolist()):
        if j == 0:
            continue
        own = float(np.linalg.norm(world.geom_centre_local[g])) + float(world.geom_radius[g])
        dist = own  # from joint j's origin
        k = j
        while k > 0:
            idx = model.joints[k].idx_v
            for s in range(model.joints[k].nv):
                out[g, idx + s] = dist
            dist += float(np.linalg.norm(model.jointPlacements[k].translation))  # to the parent's origin
            k = model.parents[k]
    return out
