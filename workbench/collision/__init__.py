"""The collision world and its distance queries: ``World`` (the robot and its payload placed by pinocchio,
the obstacles as coal geometries beside them, their pairs and broad/narrow-phase tables) and ``active_pairs``
(every pair closer than d_i with witness points, normals and the gradients of the velocity dampers), with their
compiled kernels."""

from __future__ import annotations

from workbench._lazy import lazy_face

_EXPORTS = {
    "World": "world", "PAIR_KINDS": "world",
    "PairSet": "proximity", "active_pairs": "proximity", "near_pairs": "proximity", "coal_distances": "proximity",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
