"""The geometry kinds of the compiled narrow phase and the constants the world's tables share with it (a leaf:
``world.py`` lays its tables out without importing numba, ``_gjk_kernel`` reads the same values)."""

# a vertex list (convex hull), an oriented box, anything else (coal), a cylinder along its z axis (coal's: half
# extents row = radius, half length), a sphere (row = radius), a point cloud's tile (its merged voxel boxes,
# beside the table of kinds)
POINTS, BOX, OTHER, CYLINDER, SPHERE, CLOUD = 0, 1, 2, 3, 4, 5
SCAN_VERTICES = 24  # hulls up to this size are scanned whole, larger ones climbed
CONTACT_CLEAR_M = 1e-6  # the collision test: a pair whose broad-phase bound is above this (m) is not in contact
# (``_proximity_kernel.contact`` and ``World.coal_in_collision`` take the same candidates)


def _dop_directions():
    import itertools
    import math

    dirs = []
    for v in itertools.product((-1, 0, 1), repeat=3):
        if any(v):
            n = math.sqrt(sum(c * c for c in v))
            dirs.append(tuple(c / n for c in v))
    return tuple(dirs)


# The 26 unit directions of a geometry's k-DOP (axes, face and corner diagonals of a cube): the narrow phase keeps
# a shape's support value along each, and max_k (u_k . x - h_k) bounds a point's distance to the shape from below.
DOP_DIRECTIONS = _dop_directions()
