"""coal's exact narrow phase on the world's pairs, with the obstacles kept out of pinocchio.

Pinocchio holds only the robot and its payload (their placements follow the joints); an obstacle, or a cloud's
tile, is a coal geometry at a fixed world placement. A pinocchio ``GeometryModel`` resizes its pair table at
every ``addGeometryObject`` and its ``GeometryData`` keeps a solver per pair, so a thousand obstacles in it cost
seconds and hundreds of megabytes to build; here they cost a list entry each.

A pair ``k`` is ``(g1, g2)`` in the world's geometry ids (robot and payload first, then the obstacles): side 1
always moves. ``distance(k, gd)`` and ``collide(k, gd)`` place a robot geometry at ``gd.oMg`` (a
``pin.GeometryData`` of the robot's model, after ``updateGeometryPlacements``) and a fixed one (the robot's base,
an obstacle) at its own placement, and call coal with the requests pinocchio would use (the world's GJK
tolerance and iteration cap), so a distance is the one ``pin.computeDistance`` gives on the same shapes.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin


class CoalPairs:
    """Per geometry id its coal geometry and, when fixed (joint 0), its world placement; per pair its ids."""

    def __init__(self, *, geometries: list, placements: list[pin.SE3], parents: np.ndarray, pairs: np.ndarray,
                 gjk_tolerance: float, gjk_max_iterations: int) -> None:
        self.geometries = geometries  # (G,) coal collision geometries
        self.placements = placements  # (G,) each in its joint's frame (an obstacle's: the world's), written by moves
        self.fixed = np.asarray(parents) == 0  # (G,) on the world: placed at its own placement
        self.pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)  # (P, 2) geometry ids, side 1 moving
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True
        self.request.gjk_tolerance = float(gjk_tolerance)
        self.request.gjk_max_iterations = int(gjk_max_iterations)
        self.collision_request = coal.CollisionRequest()
        self.collision_request.num_max_contacts = 1
        self.collision_request.enable_contact = False

    def _placement(self, g: int, gd: pin.GeometryData) -> pin.SE3:
        return self.placements[g] if self.fixed[g] else gd.oMg[g]

    def distance(self, k: int, gd: pin.GeometryData) -> coal.DistanceResult:
        """Pair ``k``'s signed distance by coal (its EPA inside a penetration), witness points and normal from
        side 1 towards side 2 (``p2 - p1 == d * n``)."""
        g1, g2 = self.pairs[k].tolist()
        res = coal.DistanceResult()
        coal.distance(self.geometries[g1], self._placement(g1, gd), self.geometries[g2], self._placement(g2, gd),
                      self.request, res)
        return res

    def collide(self, k: int, gd: pin.GeometryData) -> bool:
        """Are pair ``k``'s shapes in contact or interpenetrating (coal's boolean test)?"""
        g1, g2 = self.pairs[k].tolist()
        return coal.collide(self.geometries[g1], self._placement(g1, gd), self.geometries[g2],
                            self._placement(g2, gd), self.collision_request, coal.CollisionResult()) > 0
