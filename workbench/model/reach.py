"""A ball that holds the robot at every configuration: what decides which obstacles can matter at all.

An obstacle farther than the robot's reach plus ``REACH_MARGIN_M`` from its base can never come within any
influence distance the planner accepts (d_i is at most that margin), nor touch the robot: the world gives it no
geometry and no pair, and the verifier leaves it out, each by this bound. A thousand boxes across the room cost
nothing; a thousand within reach cost their pairs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the parameters read REACH_MARGIN_M: the command line's start loads neither
    import coal
    import pinocchio as pin

REACH_MARGIN_M = 1.0  # obstacles beyond the robot's reach plus this get no pairs; d_i may not exceed it


def robot_reach(model: pin.Model, cm: pin.GeometryModel) -> tuple[np.ndarray, float] | None:
    """A ball (centre m, radius m) that holds every robot geometry of ``cm`` at every configuration: centred on
    the origin of the first joint (fixed in the world), its radius the largest sum, over a geometry's joints, of
    each joint's offset from its parent (plus a prismatic joint's travel), plus the geometry's bounding sphere.
    None when the robot is not a tree of revolute and prismatic joints under one root joint (a mobile base)."""
    import pinocchio as pin

    if model.njoints < 2:
        return None
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    root_children = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    if len(root_children) != 1:
        return None
    reach_at = np.zeros(model.njoints)  # upper bound of |joint origin - centre|, m
    for j in range(2, model.njoints):
        name = model.joints[j].shortname()
        travel = 0.0
        if name.startswith("JointModelP"):
            travel = max(abs(float(model.lowerPositionLimit[model.idx_qs[j]])),
                         abs(float(model.upperPositionLimit[model.idx_qs[j]])))
        elif not (name.startswith("JointModelR") and model.nqs[j] in (1, 2)):
            return None
        reach_at[j] = reach_at[model.parents[j]] + float(np.linalg.norm(model.jointPlacements[j].translation)) + travel
    root = root_children[0]
    if model.joints[root].shortname().startswith("JointModelP") or not model.joints[root].shortname().startswith("JointModelR"):
        return None
    centre = np.array(data.oMi[root].translation)
    radius = 0.0
    for g in cm.geometryObjects:
        c, r = bounding_sphere(g.geometry)
        j = int(g.parentJoint)
        if j == 0:
            radius = max(radius, float(np.linalg.norm(np.asarray(g.placement.act(c)) - centre)) + r)
        else:
            radius = max(radius, reach_at[j] + float(np.linalg.norm(g.placement.act(c))) + r)
    return centre, radius



def bounding_sphere(geom: coal.CollisionGeometry) -> tuple[np.ndarray, float]:
    """A sphere (centre in the geometry frame, radius m) containing the geometry."""
    name = type(geom).__name__
    if name == "Sphere":
        return np.zeros(3), float(geom.radius)
    if name == "Box":
        return np.zeros(3), float(np.linalg.norm(geom.halfSide))
    if name == "Cylinder":
        return np.zeros(3), float(np.hypot(geom.radius, geom.halfLength))
    if name == "Capsule":
        return np.zeros(3), float(geom.radius + geom.halfLength)
    if hasattr(geom, "points"):
        pts = np.asarray(geom.points())
        c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        return c, float(np.linalg.norm(pts - c, axis=1).max())
    geom.computeLocalAABB()
    return np.array(geom.aabb_center), float(geom.aabb_radius)
