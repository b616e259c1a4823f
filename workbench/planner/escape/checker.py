"""Straight joint-space segments checked densely, with a clearance margin, on a private copy of the world's
collision data (the world's own ``GeometryData`` is shared with other planners of the same process).

Density: no robot point moves more than ``resolution_m`` between two checked configurations, bounded per joint
by ``reach_m[j]`` (an upper bound of the distance from joint j's origin to any point carried by it: the sum of
the distal joint offsets plus the largest distal geometry's bounding radius), so a segment Dq gets
``ceil(sum_j reach_m[j] |Dq_j| / resolution_m)`` checks. Each checked configuration needs ``margin_m`` clearance
(coal's ``security_margin``); with ``margin_m >= resolution_m / 2`` every point between two checks is clear
too. Checks run in bisection order (the middle first), so a blocked segment is usually refused after a few.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class SegmentChecker:
    def __init__(self, world, *, resolution_m: float = 0.01, margin_m: float = 0.006):
        self.world = world
        self.model = world.model
        self.data = world.model.createData()
        self.gmodel = world.geometry_model
        self.gdata = pin.GeometryData(self.gmodel)
        for req in self.gdata.collisionRequests:
            req.security_margin = float(margin_m)
        self.resolution_m = float(resolution_m)
        self.margin_m = float(margin_m)
        self.reach_m = _reach(world)
        self.lower, self.upper = world.robot.q_lower, world.robot.q_upper
        self.checks = 0

    def free(self, q: np.ndarray) -> bool:
        self.checks += 1
        if np.any(q < self.lower - 1e-9) or np.any(q > self.upper + 1e-9):
            return False
        return not pin.computeCollisions(self.model, self.data, self.gmodel, self.gdata, q, True)

    def count(self, a: np.ndarray, b: np.ndarray) -> int:
        return max(1, int(np.ceil(float(self.reach_m @ np.abs(b - a)) / self.resolution_m)))

    def segment_free(self, a: np.ndarray, b: np.ndarray, *, ends: bool = False) -> bool:
        """Is the straight segment a -> b clear? ``ends``: also check a and b themselves."""
        n = self.count(a, b)
        if ends and not (self.free(a) and self.free(b)):
            return False
        for k in _bisection_order(n):
            if not self.free(a + (b - a) * (k / n)):
                return False
        return True


def _bisection_order(n: int) -> list[int]:
    """1..n-1 in the order middle, quarters, eighths..."""
    out, seen = [], set()
    step = n
    while step > 1:
        half = step // 2 if step > 1 else 1
        for k in range(half, n, step if step > 1 else 1):
            if k not in seen and 0 < k < n:
                seen.add(k)
                out.append(k)
        step = half if half < step else step - 1
    out += [k for k in range(1, n) if k not in seen]
    return out


def _reach(world) -> np.ndarray:
    """Per joint (of the reduced model, nv entries), an upper bound of the distance (m) from its origin to any
    point of any geometry it carries, independent of the configuration."""
    model = world.model
    gm = world.geometry_model
    nv = model.nv
    radius_of_joint = np.zeros(model.njoints)
    for g, r, c_local in zip(gm.geometryObjects, world.geom_radius, world.geom_centre_local):
        j = int(g.parentJoint)
        if j > 0:
            radius_of_joint[j] = max(radius_of_joint[j], float(np.linalg.norm(c_local)) + float(r))
    # reach(j) = max(own geometries, max over children (offset to child + reach(child)))
    reach = radius_of_joint.copy()
    for j in range(model.njoints - 1, 0, -1):
        parent = model.parents[j]
        if parent > 0:
            reach[parent] = max(reach[parent], float(np.linalg.norm(model.jointPlacements[j].translation)) + reach[j])
    out = np.zeros(nv)
    for j in range(1, model.njoints):
        idx = model.joints[j].idx_v
        for k in range(model.joints[j].nv):
            out[idx + k] = reach[j]
    return out
