"""The geometry kinds of the compiled narrow phase and the constants the world's tables share with it (a leaf:
``world.py`` lays its tables out without importing numba, ``_gjk_kernel`` reads the same values)."""

# a vertex list (convex hull), an oriented box, anything else (coal), a cylinder along its z axis (coal's: half
# extents row = radius, half length), a sphere (row = radius)
POINTS, BOX, OTHER, CYLINDER, SPHERE = 0, 1, 2, 3, 4
SCAN_VERTICES = 24  # hulls up to this size are scanned whole, larger ones climbed
